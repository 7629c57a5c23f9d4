"""Bad input is refused up front, naming the dotted key (issue 19's rows)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import biped_gym  # noqa: F401  (registers BipedWBC-v0)
from biped_gym.controllers import WBCPolicy
from biped_gym.envs.scenario import load_scenario
from biped_gym.errors import ConfigError, ScenarioError
from biped_gym.safe_yaml import load_yaml
from biped_gym.tools.evaluate import make_env
from biped_gym.tools.rollout import evaluate
from biped_gym.wrappers import ResidualWBC

NAN = float("nan")


@pytest.mark.parametrize(
    ("config", "key"),
    [
        ({"mu": "high"}, "qp.limits.mu"),
        ({"touchdown_force_n": "60"}, "touchdown.force_n"),
        ({"mu": 0}, "qp.limits.mu"),
        ({"mu": NAN}, "qp.limits.mu"),
        ({"ground_follow_tau_s": -1}, "adaptations.ground_follow.tau_s"),
        ({"arm_swing_gain": NAN}, "adaptations.arm_swing.gain"),
        ({"qp": {"gains": {"kp_base": [1, 2]}}}, "qp.gains.kp_base"),
    ],
)
def test_wbc_config_errors_name_the_key(config, key):
    with pytest.raises(ConfigError) as e:
        WBCPolicy(config)
    assert e.value.key == key and key in str(e.value)


def test_wbc_config_of_a_wrong_type():
    with pytest.raises(ConfigError, match="expected a mapping"):
        WBCPolicy([1, 2])  # type: ignore[arg-type]


def test_controller_period_mismatch_warns_in_a_bare_loop():
    env = make_env("flat_walk")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy({"dt": 0.002})
    pol.predict(obs)
    obs, *_ = env.step(np.zeros(12))
    with pytest.warns(RuntimeWarning, match="dt = 0.002"):
        pol.predict(obs)


def test_controller_period_must_match_the_env():
    with pytest.raises(ConfigError) as e:
        evaluate(WBCPolicy({"dt": 0.002}), "flat_walk", max_steps=2)
    assert e.value.key == "dt"
    with pytest.raises(ConfigError):
        ResidualWBC(make_env("flat_walk"), base_policy={"dt": 0.002})


@pytest.mark.parametrize(
    ("kw", "value"),
    [
        ("min_base_height_m", NAN),
        ("max_tilt_rad", NAN),
        ("max_tilt_rad", 0.0),
        ("ctrl_cost_weight", NAN),
        ("tracking_sigma_mps", 0.0),
        ("tracking_sigma_mps", math.inf),
        ("width", 0),
        ("sim_timestep", "1ms"),
    ],
)
def test_env_kwargs_refused(kw, value):
    with pytest.raises(ConfigError) as e:
        gym.make("BipedWBC-v0", **{kw: value})
    assert e.value.key == kw


@pytest.fixture
def env():
    e = gym.make("BipedWBC-v0", scenario="flat_walk").unwrapped
    e.reset(seed=0)
    yield e
    e.close()


@pytest.mark.parametrize(
    "action",
    [np.zeros((3, 4)), np.zeros(12) + 1j, np.zeros(11), np.full(12, np.nan), ["a"] * 12],
    ids=["3x4", "complex", "11", "nan", "str"],
)
def test_actions_not_12_finite_reals_refused(env, action):
    t0 = env.data.time
    with pytest.raises(ValueError):
        env.step(action)
    assert env.data.time == t0  # nothing was applied


def test_batch_of_one_action_accepted(env):
    env.step(np.zeros((1, 12)))


def test_step_after_the_episode_ended_raises_until_reset():
    e = gym.make("BipedWBC-v0", scenario={"duration_s": 0.003}).unwrapped
    e.reset(seed=0)
    done = [e.step(np.zeros(12))[3] for _ in range(3)]
    assert done[-1]
    with pytest.raises(RuntimeError, match="reset"):
        e.step(np.zeros(12))
    e.reset(seed=0)
    e.step(np.zeros(12))


def test_reset_options_must_be_a_mapping(env):
    with pytest.raises(ValueError, match="options"):
        env.reset(options="stairs")  # type: ignore[arg-type]


def test_failed_reset_leaves_the_env_resettable(env):
    env.step(np.zeros(12))
    with pytest.raises(ScenarioError):
        env.reset(seed=1, options={"scenario": {"command": {"speed_kmh": -1}}})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))  # the previous episode does not go on
    obs, _ = env.reset(seed=0)
    assert np.isfinite(obs).all()
    env.step(np.zeros(12))


@pytest.mark.parametrize(
    ("mapping", "key"),
    [
        ({"command": {"speed_kmh": -1}}, "command.speed_kmh"),
        ({"command": {"n_steps": 1000, "step_period_s": 5}}, "command.n_steps"),
        ({"command": {"n_steps": {"uniform": [1, 1000]}, "step_period_s": 4}}, "command.n_steps"),
        (
            {"terrain": {"kind": "stairs", "n_up": {"uniform": [0, 2]}, "n_down": 2}},
            "terrain.n_down",
        ),
        ({"terrain": {"kind": "stairs", "n_up": 1}}, "terrain.n_down"),  # default n_down 2
        (
            {"terrain": {"choice": [{"kind": "flat"}, {"kind": "stairs", "n_up": 1, "n_down": 2}]}},
            "terrain.n_down",
        ),
    ],
)
def test_scenario_rules_over_the_whole_range(mapping, key):
    with pytest.raises(ScenarioError) as e:
        load_scenario(mapping)
    assert e.value.key == key


def test_random_stairs_within_the_rule_load_and_draw():
    s = load_scenario({"terrain": {"kind": "stairs", "n_up": {"uniform": [2, 4]}, "n_down": 2}})
    for seed in range(20):
        s.sample(np.random.default_rng(seed))


_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n"
    for i in range(11)
)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (_BOMB, "aliases"),
        ("a: " + "[" * 3000 + "]" * 3000, "nesting"),
        ("a: " + "9" * 400, "digits"),
        ("a: 1\nb: 2\na: 3\n", "duplicate key 'a'"),
        (b"a: \xe9t\xe9\n", "UTF-8"),
    ],
    ids=["alias-bomb", "deep", "bigint", "duplicate", "latin1"],
)
def test_yaml_loader_refuses(tmp_path, text, match):
    p = tmp_path / "bad.yaml"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ConfigError, match=match) as e:
        load_yaml(p)
    assert str(p) in str(e.value)
    if not isinstance(text, bytes):  # the same through the scenario loader
        with pytest.raises(ScenarioError, match=match):
            load_scenario(str(p))


def test_yaml_scalar_aliases_still_load(tmp_path):
    p = tmp_path / "ok.yaml"
    p.write_text("a: &x hello\nb: *x\nc: {d: [1, 2.5]}\n")
    assert load_yaml(p) == {"a": "hello", "b": "hello", "c": {"d": [1, 2.5]}}


def _zip(path, name="data", text="{}"):
    import zipfile

    with zipfile.ZipFile(path, "w") as z:
        z.writestr(name, text)
    return path


def test_a_zip_that_is_not_a_model_names_the_file(tmp_path):
    pytest.importorskip("stable_baselines3")
    from biped_gym.errors import PolicySpecError
    from biped_gym.tools.policy_spec import load_agent_policy

    p = _zip(tmp_path / "agent.zip", "hello.txt", "hi")
    with pytest.raises(PolicySpecError, match="not a Stable-Baselines3") as e:
        load_agent_policy(p)
    assert str(p) in str(e.value)


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", '{"algo": "ppo"}'])
def test_a_bad_sidecar_names_the_file(tmp_path, text):
    from biped_gym.errors import PolicySpecError
    from biped_gym.tools.policy_spec import read_agent_meta, residual_meta_path

    p = tmp_path / "agent.zip"
    residual_meta_path(p).write_text(text)
    with pytest.raises(PolicySpecError) as e:
        read_agent_meta(p)
    assert str(residual_meta_path(p)) in str(e.value)


def test_a_bad_vecnormalize_file_names_the_file(tmp_path):
    pytest.importorskip("stable_baselines3")
    import json
    import shutil

    from biped_gym.errors import PolicySpecError
    from biped_gym.tools.policy_spec import load_agent_policy, read_agent_meta, residual_meta_path

    src = "models/residual_ppo_push.zip"
    info = read_agent_meta(src)
    if info is None or not info.get("vecnormalize"):
        pytest.skip("the shipped agent has no VecNormalize file")
    p = tmp_path / "agent.zip"
    shutil.copy(src, p)
    residual_meta_path(p).write_text(json.dumps(info))
    bad = tmp_path / str(info["vecnormalize"])
    bad.write_bytes(b"not a pickle")
    with pytest.raises(PolicySpecError, match="VecNormalize") as e:
        load_agent_policy(p)
    assert str(bad) in str(e.value)


def test_an_empty_gains_override_is_the_defaults_and_acts():
    env = make_env("flat_walk")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy({"gains": {}})
    assert np.array_equal(pol.config.qp.gains.kp_base, WBCPolicy().config.qp.gains.kp_base)
    for _ in range(5):
        a, _ = pol.predict(obs)
        obs, *_ = env.step(a)
    assert np.isfinite(a).all()
