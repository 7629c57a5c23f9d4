"""Scenario files, schema validation and sampling."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from biped_gym.envs.observation import OBS_DIM, OBS_FIELDS, obs_slices, split_obs
from biped_gym.envs.scenario import (
    Choice,
    Uniform,
    list_scenarios,
    load_scenario,
    scenario_dir,
)
from biped_gym.envs.sensors import PAPER_SENSORS
from biped_gym.envs.terrain import RockingTerrain, SlopeTerrain, StairsTerrain

EXPECTED = {
    "standing", "flat_walk", "fast_walk", "push_walk", "push_walk_down",
    "fast_walk_model_error", "friction_0p7", "friction_0p4", "friction_0p3",
    "friction_0p27", "friction_0p25", "stairs", "slope_up", "slope_down", "rocking",
    "randomized",
}  # fmt: skip


def test_all_paper_scenarios_exist_and_load():
    names = set(list_scenarios())
    assert EXPECTED <= names
    for n in names:
        inst = load_scenario(n).sample(np.random.default_rng(0))
        assert inst.duration_s > 0


def test_paper_values():
    rng = np.random.default_rng(0)
    push = load_scenario("push_walk").sample(rng)
    assert push.command.speed_kmh == 1.44 and push.command.step_period_s == 0.5
    assert push.command.step_length_m == pytest.approx(0.2)
    (p,) = push.pushes
    assert p.force_n == (400.0, -20.0, 300.0) and p.t_s == 1.4 and p.duration_s == 0.1
    assert p.impulse_ns == pytest.approx((40.0, -2.0, 30.0))
    assert load_scenario("push_walk_down").sample(rng).pushes[0].force_n[2] == -300.0
    fast = load_scenario("fast_walk_model_error").sample(rng)
    assert fast.command.step_length_m == pytest.approx(0.5)
    assert fast.model_error.mass_pct == 15.0 and fast.model_error.inertia_pct == 15.0
    for mu in (0.7, 0.4, 0.3, 0.27, 0.25):
        inst = load_scenario(f"friction_{mu}".replace(".", "p")).sample(rng)
        assert inst.friction == mu and inst.command.speed_kmh == 6.0
    stairs = load_scenario("stairs").sample(rng).terrain
    assert isinstance(stairs, StairsTerrain)
    assert (stairs.n_up, stairs.n_down, stairs.step_height_m) == (2, 2, 0.04)
    up, down = (load_scenario(n).sample(rng).terrain for n in ("slope_up", "slope_down"))
    assert isinstance(up, SlopeTerrain) and up.angle_deg == 10.0 and down.angle_deg == -10.0
    rock = load_scenario("rocking").sample(rng).terrain
    assert isinstance(rock, RockingTerrain)
    assert (rock.amplitude_deg, rock.period_s, rock.axis) == (5.0, 2.5, "pitch")
    # the paper's sensor model is the shared preset
    assert load_scenario("flat_walk").sample(rng).sensors.ft_lag_s == PAPER_SENSORS["ft_lag_s"]
    assert load_scenario("standing").sample(rng).sensors.is_ideal


def test_default_duration_follows_command():
    inst = load_scenario({"command": {"n_steps": 4, "step_period_s": 0.5}}).sample()
    assert inst.duration_s == pytest.approx(0.4 + 4 * 0.5 + 1.5)
    assert load_scenario({"duration_s": 3.0}).sample().duration_s == 3.0


def test_defaults_are_flat_walk_without_disturbance():
    inst = load_scenario(None).sample()
    assert inst.terrain.kind == "flat" and inst.pushes == () and inst.sensors.is_ideal
    assert inst.command.speed_kmh == 1.44 and inst.command.n_steps == 10


def test_path_and_mapping_forms(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text(
        yaml.safe_dump(
            {"friction": 0.5, "push": [{"t_s": 1, "duration_s": 0.1, "force_n": [1, 2, 3]}]}
        )
    )
    s = load_scenario(str(f))
    assert s.name == "mine" and s.sample().friction == 0.5
    assert load_scenario(f).sample().pushes[0].body == "waist"
    assert load_scenario({"friction": 0.5}).sample().friction == 0.5
    assert scenario_dir().is_dir()


def test_distributions_drawn_from_rng():
    s = load_scenario(
        {
            "friction": {"uniform": [0.3, 0.9]},
            "command": {"n_steps": {"uniform": [2, 5]}},
            "terrain": {"choice": [{"kind": "flat"}, {"kind": "slope", "angle_deg": 5}]},
        }
    )
    assert s.is_random
    assert isinstance(s.spec["friction"], Uniform) and isinstance(s.spec["terrain"], Choice)
    a = [s.sample(np.random.default_rng(7)) for _ in range(2)]
    assert a[0] == a[1]
    draws = [s.sample(np.random.default_rng(i)) for i in range(40)]
    mus = [d.friction for d in draws]
    assert 0.3 <= min(mus) and max(mus) <= 0.9 and len(set(mus)) == 40
    steps = {d.command.n_steps for d in draws}
    assert steps <= {2, 3, 4, 5} and len(steps) > 1
    assert {d.terrain.kind for d in draws} == {"flat", "slope"}


def test_randomized_scenario_varies_everything():
    s = load_scenario("randomized")
    draws = [s.sample(np.random.default_rng(i)) for i in range(60)]
    assert {d.terrain.kind for d in draws} == {"flat", "stairs", "slope", "rocking"}
    assert len({d.friction for d in draws}) == 60
    assert {len(d.pushes) for d in draws} == {0, 1, 2}
    assert len({d.model_error.mass_pct for d in draws}) == 60
    assert len({d.sensors for d in draws}) == 3


@pytest.mark.parametrize(
    ("spec", "fragment"),
    [
        ({"frictoin": 0.7}, "frictoin: unknown key; allowed keys:"),
        ({"friction": "high"}, "friction: expected a number"),
        ({"friction": 0.0}, "friction: 0.0 is out of range; allowed: a number in [0.05, 3]"),
        ({"command": {"n_steps": 2.5}}, "command.n_steps: expected an integer"),
        ({"command": {"speed": 1}}, "command.speed: unknown key"),
        ({"push": [{"t_s": 1, "duration_s": 0.1, "force_n": [1, 2]}]}, "push[0].force_n"),
        ({"push": [{"t_s": 1, "duration_s": 0.1, "force_n": [1, 2, "x"]}]}, "push[0].force_n[2]"),
        ({"push": [{"t_s": 1, "force_n": [1, 2, 3]}]}, "push[0].duration_s: required"),
        (
            {"push": [{"t_s": 1, "duration_s": 0.1, "force_n": [1, 2, 3], "body": "arm"}]},
            "push[0].body: 'arm' is not allowed; allowed: one of 'waist'",
        ),
        ({"terrain": {"kind": "lava"}}, "terrain.kind: 'lava' is not allowed"),
        ({"terrain": {"kind": "slope", "tread_m": 0.3}}, "terrain.tread_m: unknown key"),
        ({"terrain": {"kind": "stairs", "n_up": 1, "n_down": 2}}, "terrain.n_down"),
        ({"terrain": {"kind": "rocking", "axis": "yaw"}}, "terrain.axis: 'yaw' is not allowed"),
        ({"model_error": {"mass_pct": 80}}, "model_error.mass_pct: 80.0 is out of range"),
        ({"sensors": "noisy"}, "sensors: 'noisy' is not allowed; allowed: one of 'ideal'"),
        ({"sensors": {"ft_lag": 0.05}}, "sensors.ft_lag: unknown key"),
        ({"friction": {"uniform": [0.9, 0.3]}}, "friction.uniform: expected lo <= hi"),
        ({"friction": {"uniform": [0.3, 9.0]}}, "friction.uniform[1]: 9.0 is out of range"),
        ({"friction": {"choice": []}}, "friction.choice: expected a non-empty list"),
        ({"terrain": {"uniform": [0, 1]}}, "terrain: 'uniform' is only allowed for numbers"),
        ({"duration_s": -1}, "duration_s: -1.0 is out of range"),
    ],
)
def test_bad_scenarios_name_the_key(spec, fragment):
    with pytest.raises(ValueError) as exc:
        load_scenario(spec)
    assert fragment in str(exc.value)


def test_unknown_name_lists_valid_names():
    with pytest.raises(ValueError, match="unknown scenario 'push_wlak'; valid names: .*push_walk"):
        load_scenario("push_wlak")


def test_bad_file_is_reported(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("push: [{t_s: 1, duration_s: 0.1, force_n: [1, 2, 3], colour: red}]\n")
    with pytest.raises(ValueError, match=r"bad.yaml: push\[0\].colour: unknown key"):
        load_scenario(str(f))
    with pytest.raises(ValueError, match="does not exist"):
        load_scenario(str(tmp_path / "missing.yaml"))


def test_observation_layout():
    assert OBS_DIM == 56 == sum(n for _, n in OBS_FIELDS)
    sl = obs_slices()
    assert sl["imu_quat"] == slice(0, 4) and sl["command"] == slice(52, 56)
    batch = np.arange(3 * OBS_DIM, dtype=float).reshape(3, OBS_DIM)
    parts = split_obs(batch)
    assert parts["ft_right"].shape == (3, 6)
    assert np.array_equal(parts["joint_pos"][1], batch[1, sl["joint_pos"]])
    assert split_obs(batch[0])["clock"].shape == (3,)
    with pytest.raises(ValueError):
        split_obs(np.zeros(55))


def test_readme_custom_scenario_example_is_valid(tmp_path):
    """The custom-scenario example of README.md loads and samples."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = "#" + readme.split("```yaml\n#", 1)[1].split("```", 1)[0]
    assert block.startswith("# my_scenario.yaml")
    f = tmp_path / "my_scenario.yaml"
    f.write_text(block)
    s = load_scenario(str(f))
    assert s.is_random
    inst = s.sample(np.random.default_rng(0))
    assert inst.terrain.kind == "slope" and inst.friction == 0.4
    assert inst.pushes[0].force_n[1] in (-150.0, 150.0)
    mapping = {"friction": 0.3, "terrain": {"kind": "stairs", "n_up": 3, "n_down": 1}}
    assert load_scenario(mapping).sample().terrain.n_up == 3
