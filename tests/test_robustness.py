"""Robustness sweep: causes, drawn-scenario records, summary/table/files, a tiny real sweep."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from biped_gym.tools.cli import main
from biped_gym.envs.scenario import load_scenario
from biped_gym.envs.sensors import PAPER_SENSORS, SensorConfig
from biped_gym.tools.evaluate import evaluate
from biped_gym.tools.robustness import (
    drawn_scenario,
    failure_cause,
    format_sweep_table,
    run_sweep,
    sensors_kind,
    summarize_sweep,
    write_sweep,
)


def test_failure_cause():
    ok = {"survived": True, "distance_m": 1.95, "planned_distance_m": 2.0}
    assert failure_cause(ok) is None
    assert failure_cause({**ok, "distance_m": 1.0}) == "short_distance"
    fell = {"survived": False, "distance_m": 0.5, "planned_distance_m": 2.0}
    assert failure_cause({**fell, "fall_reason": "tilt"}) == "tilt"
    assert failure_cause({**fell, "fall_reason": "base_height"}) == "base_height"
    assert failure_cause({**fell, "fall_reason": "non_foot_contact:r_shin"}) == "non_foot_contact"
    assert failure_cause({**fell, "fall_reason": "sim_unstable"}) == "sim_unstable"


def test_sensors_kind():
    assert sensors_kind(SensorConfig()) == "ideal"
    assert sensors_kind(SensorConfig(**PAPER_SENSORS)) == "paper"
    noisy = {**PAPER_SENSORS, "ft_force_std_n": 3.0}
    assert sensors_kind(SensorConfig(**noisy)) == "paper+noise"


def test_drawn_scenario_of_the_randomized_file():
    inst = load_scenario("randomized").sample(np.random.default_rng(3))
    d = drawn_scenario(inst)
    assert d["terrain"] in ("flat", "stairs", "slope", "rocking")
    assert d["n_pushes"] == len(d["pushes"]) in (0, 1, 2)
    for p, q in zip(d["pushes"], inst.pushes, strict=True):
        assert p["impulse_ns"] == pytest.approx([f * q.duration_s for f in q.force_n])
    assert 0.3 <= d["friction"] <= 1.0 and 0.0 <= d["mass_pct"] <= 15.0
    assert d["sensors"] in ("ideal", "paper", "paper+noise")
    json.dumps(d)  # JSON-ready


def _rec(seed, success, cause=None, terrain="flat", n_pushes=0, imp=0.0, mu=0.7):
    return {
        "seed": seed,
        "success": success,
        "cause": cause,
        "fall_reason": cause if cause not in (None, "short_distance") else None,
        "fall_detail": None,
        "after_push": bool(cause and n_pushes),
        "sim_time_s": 3.0,
        "distance_m": 1.0,
        "planned_distance_m": 1.0,
        "max_tilt_rad": 0.1,
        "wall_s": 1.0,
        "drawn": {
            "terrain": terrain,
            "n_pushes": n_pushes,
            "max_push_impulse_ns": imp,
            "friction": mu,
            "mass_pct": 3.0,
            "inertia_pct": 12.0,
            "sensors": "paper",
            "speed_kmh": 1.0,
            "step_period_s": 0.5,
            "n_steps": 6,
            "pushes": [],
        },
    }


FAKE = [
    _rec(0, True),
    _rec(1, False, "tilt", "stairs"),
    _rec(2, False, "tilt", "flat", 1, 25.0),
    _rec(3, True, None, "slope", 1, 5.0, 0.4),
    _rec(4, False, "short_distance", "rocking", 2, 15.0, 0.9),
]


def test_summary_counts_and_breakdown():
    s = summarize_sweep(FAKE)
    assert (s["episodes"], s["success"], s["failures"]) == (5, 2, 3)
    assert s["success_rate"] == pytest.approx(0.4)
    assert s["failure_causes"] == {"tilt": 2, "short_distance": 1}
    assert list(s["failure_causes"]) == ["tilt", "short_distance"]  # CAUSES order
    assert s["failed_seeds"] == [1, 2, 4] and s["after_push"] == 2
    t = s["by"]["terrain"]
    assert t["flat"] == {"episodes": 2, "success": 1, "success_rate": 0.5, "causes": {"tilt": 1}}
    assert t["stairs"]["success"] == 0
    assert set(s["by"]["push_impulse"]) == {"none", "< 10 N·s", "10–20 N·s", "≥ 20 N·s"}
    assert set(s["by"]["friction"]) == {"μ < 0.5", "μ 0.5–0.75", "μ ≥ 0.75"}
    assert s["by"]["model_error"] == {
        "≥ 10 %": {"episodes": 5, "success": 2, "success_rate": 0.4, "causes": s["failure_causes"]}
    }
    with pytest.raises(ValueError, match="empty"):
        summarize_sweep([])


def test_table_and_files(tmp_path):
    s = summarize_sweep(FAKE)
    txt = format_sweep_table(s)
    assert "tilt" in txt.splitlines()[0] and "40 %" in txt
    md = format_sweep_table(s, markdown=True).splitlines()
    assert md[0].startswith("| factor | value | episodes | success | rate | tilt | short_distance")
    paths = write_sweep(FAKE, tmp_path, meta={"scenario": "fake"})
    doc = json.loads(paths["json"].read_text())
    assert doc["meta"] == {"scenario": "fake"} and doc["summary"]["success"] == 2
    assert len(doc["records"]) == 5
    rows = list(csv.DictReader(paths["csv"].open()))
    assert [r["terrain"] for r in rows] == ["flat", "stairs", "flat", "slope", "rocking"]
    assert paths["png"].stat().st_size > 5000


def test_bad_arguments():
    with pytest.raises(ValueError, match="episodes"):
        run_sweep("wbc", "randomized", episodes=0)
    with pytest.raises(ValueError, match="workers"):
        run_sweep("wbc", "randomized", episodes=1, workers=0)
    with pytest.raises(ValueError, match="unknown scenario"):
        run_sweep("wbc", "no_such_scenario", episodes=1)


#: A cheap randomized scenario: 0.9 s, terrain/friction/push drawn.
TINY = {
    "name": "tiny_random",
    "duration_s": 0.9,
    "command": {"n_steps": 0},
    "terrain": {"choice": [{"kind": "flat"}, {"kind": "slope", "angle_deg": 5.0}]},
    "friction": {"uniform": [0.4, 1.0]},
    "push": {
        "choice": [
            [],
            [{"t_s": 0.3, "duration_s": 0.1, "force_n": [{"uniform": [-600.0, 600.0]}, 0.0, 0.0]}],
        ]
    },
    "sensors": "paper",
}


@pytest.mark.slow
def test_tiny_sweep_matches_the_env_and_is_deterministic():
    par = run_sweep("wbc", TINY, episodes=3, seed=5, workers=2, progress=False)
    ser = run_sweep("wbc", TINY, episodes=3, seed=5, workers=1, progress=False)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in par]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in ser]
    assert [r["seed"] for r in par] == [5, 6, 7]
    # what the record says was drawn is what the env ran (its own episode metrics)
    r = par[0]
    row = evaluate("wbc", TINY, episodes=1, seed=5)[0]
    assert row["terrain"] == r["drawn"]["terrain"]
    assert row["friction"] == pytest.approx(r["drawn"]["friction"])
    assert [p["force_n"] for p in row["pushes"]] == [p["force_n"] for p in r["drawn"]["pushes"]]
    assert row["survived"] == (r["cause"] not in ("tilt", "base_height", "non_foot_contact"))
    # the controller's counters, as the episode row has them
    from biped_gym.tools.rollout import CONTROLLER_COUNTERS

    assert set(r["counters"]) == set(CONTROLLER_COUNTERS)
    assert r["counters"] == {k: row[k] for k in CONTROLLER_COUNTERS}


def test_cli_robustness(tmp_path, capsys, monkeypatch):
    import biped_gym.tools.robustness as rb

    monkeypatch.setattr(rb, "run_sweep", lambda *a, **k: FAKE)
    rc = main(["robustness", "--episodes", "5", "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "success 2/5 (40 %)" in out
    assert (tmp_path / "robustness.json").is_file() and (tmp_path / "robustness.png").is_file()
