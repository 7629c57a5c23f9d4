"""``biped-gym pushmap --grid``: the named grids, YAML grids and their validation, the maps a
grid asks for, and a tiny grid run end to end."""

from __future__ import annotations

import json

import pytest

from biped_gym.errors import ConfigError
from biped_gym.tools.cli import main
from biped_gym.tools.push_map import (
    GRID_KEYS,
    PushMapConfig,
    grid_runs,
    load_grid,
)

#: A 4-step walk (3.5 s): pushes in step 2 (right foot swinging) or 3 (left) fit in it.
SHORT_WALK_YAML = """\
name: short_walk
duration_s: 3.5
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 4}
terrain: {kind: flat}
friction: 0.7
sensors: paper
"""


def test_the_fine_grid_is_the_issues_big_map():
    g = load_grid("fine")
    assert len(g.directions_deg) == 16 and g.directions_deg[:3] == (0.0, 22.5, 45.0)
    assert g.phases == tuple(i / 8 for i in range(8))
    assert g.swing_feet == ("right", "left") and len(g.speeds_kmh) == 3
    assert g.resolution_ns == 1.0 and g.modes == ("paper-faithful", "footstep adjustment")
    runs = grid_runs(g, PushMapConfig(), {"ignored": "wbc"})
    assert [name for name, _, _ in runs] == [
        f"{v:g}kmh_{f}" for v in (1.44, 2.88, 4.32) for f in ("right", "left")
    ]
    for name, cfg, pols in runs:
        assert cfg.step_index == (2 if name.endswith("right") else 3)
        assert cfg.base_scenario["command"]["speed_kmh"] == float(name.split("kmh")[0])
        assert cfg.resolution_ns == 1.0 and len(cfg.directions_deg) == 16
        stepping = {"footstep_adjustment": True}
        assert pols == {"paper-faithful": "wbc", "footstep adjustment": stepping}


def test_the_default_grid_keeps_the_config_and_policies():
    cfg = PushMapConfig(phases=(0.0, 0.5), resolution_ns=5.0)
    [(name, got, pols)] = grid_runs(load_grid("default"), cfg, {"a": "wbc"})
    assert name == "" and got == cfg and pols == {"a": "wbc"}


def test_a_yaml_grid(tmp_path):
    p = tmp_path / "g.yaml"
    p.write_text("directions: [0, 90]\nphases: 2\nswing_feet: left\nresolution_ns: 20\n")
    g = load_grid(str(p))
    assert g.directions_deg == (0.0, 90.0) and g.phases == (0.0, 0.5)
    assert g.swing_feet == ("left",) and g.resolution_ns == 20.0 and g.speeds_kmh is None
    [(name, cfg, _)] = grid_runs(g, PushMapConfig(), {"a": "wbc"})
    assert name == "" and cfg.step_index == 3 and cfg.base_scenario == "flat_walk"


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("directions: 8\nspeed_kmh: [1.0]\n", "grid.speed_kmh"),  # unknown key, named
        ("directions: 0\n", "grid.directions"),
        ("phases: [0.5, x]\n", "grid.phases"),
        ("swing_feet: [middle]\n", "grid.swing_feet"),
        ("swing_feet: [left, left]\n", "grid.swing_feet"),
        ("speeds_kmh: [-1.0]\n", "grid.speeds_kmh"),
        ("resolution_ns: 0\n", "grid.resolution_ns"),
        ("modes: [stepping]\n", "grid.modes"),
        ("- 1\n- 2\n", "--grid"),
    ],
)
def test_bad_yaml_grids_name_the_key(tmp_path, text, key):
    p = tmp_path / "g.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_grid(str(p))
    assert err.value.key == key
    if key == "grid.speed_kmh":
        assert "speed_kmh" in str(err.value) and all(k in str(err.value) for k in GRID_KEYS)


def test_bad_grid_names_and_combinations(tmp_path):
    with pytest.raises(ConfigError, match="fine"):
        load_grid("coarse")
    with pytest.raises(ConfigError, match="no such file"):
        load_grid(str(tmp_path / "missing.yaml"))
    # phases checked by the map's own config; a step beyond the walk by the walk
    with pytest.raises(ConfigError) as err:
        grid_runs(load_grid({"phases": [1.5]}), PushMapConfig(), {"a": "wbc"})
    assert err.value.key == "phases"
    with pytest.raises(ConfigError) as err:
        grid_runs(load_grid({"swing_feet": ["left"]}), PushMapConfig(step_index=10), {"a": "wbc"})
    assert err.value.key == "step_index"


def test_a_tiny_grid_run(tmp_path, capsys):
    """Two maps (two speeds, the left foot swinging), one cell each, to sub-folders."""
    walk = tmp_path / "short_walk.yaml"
    walk.write_text(SHORT_WALK_YAML)
    grid = tmp_path / "tiny.yaml"
    grid.write_text(
        "directions: [90]\nphases: [0.5]\nswing_feet: [left]\nspeeds_kmh: [1.44, 2.0]\n"
        "resolution_ns: 30\nimpulse_max_ns: 60\nmodes: [paper-faithful]\n"
    )
    out = tmp_path / "pm"
    rc = main(["pushmap", "--grid", str(grid), "--scenario", str(walk), "--no-verify",
               "--workers", "1", "--out", str(out), "--no-progress"])  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    for sub, speed in (("1.44kmh_left", 1.44), ("2kmh_left", 2.0)):
        assert f"== {sub}" in text
        data = json.loads((out / sub / "push_map.json").read_text())
        m = data["paper-faithful"]
        assert m["unpushed"]["success"]
        assert m["config"]["step_index"] == 3 and m["config"]["resolution_ns"] == 30.0
        [cell] = m["cells"]
        assert (cell["direction_deg"], cell["phase"]) == (90.0, 0.5)
        assert cell["onset_s"] == pytest.approx(0.4 + 3.5 * 0.5)
        assert cell["limit_ns"] in (0.0, 30.0, 60.0)
        assert (out / sub / "push_map.png").is_file()
        assert (out / sub / "episodes.jsonl").is_file()
        assert f"@{speed:g}kmh" in m["config"]["base_scenario"] or speed == 1.44
