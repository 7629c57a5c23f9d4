"""Tests of the paper's experiment table (biped_gym/experiments.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_gym.tools.experiments import (
    FRICTION_SCENARIOS,
    SEED_FRACTION,
    SEEDS,
    default_experiments,
    fig3_simulation,
    format_table,
    jobs_for,
    measure_all,
    run_jobs,
    select_experiments,
    settle_time,
    verdict,
)


def fake_row(
    scenario,
    *,
    survived=True,
    distance=2.0,
    planned=2.0,
    tilt_deg=0.2,
    seed=0,
    peak_kmh=6.1,
    yaw=8.0,
    pushes=(),
):
    n = 3000
    t = np.arange(n) * 1e-3
    rpy = np.zeros((n, 3))
    rpy[:, 0] = math.radians(tilt_deg) * np.sin(t)
    rpy[:, 1] = math.radians(tilt_deg) * np.cos(t)
    com = np.zeros((n, 3))
    com[:, 0] = np.linspace(0, distance, n)
    sole = np.zeros((n, 2, 3))
    trace = {
        "t": t,
        "com": com,
        "com_vel": np.zeros((n, 3)),
        "zmp": np.zeros((n, 2)),
        "base_rpy": rpy,
        "push_force": np.zeros((n, 3)),
        "foot_yaw_torque": np.zeros((n, 2)),
        "sole_pos": sole,
        "reward": np.zeros(n),
    }
    return {
        "scenario": scenario,
        "seed": seed,
        "survived": survived,
        "distance_m": distance,
        "planned_distance_m": planned,
        "planned_steps": 4,
        "step_period_s": 0.5,
        "sim_time_s": t[-1],
        "fall_reason": None if survived else "tilt",
        "peak_speed_mps": peak_kmh / 3.6,
        "max_abs_foot_yaw_torque_nm": yaw,
        "pushes": list(pushes),
        "max_tilt_rad": 0.01,
        "trace": trace,
    }


def all_rows(**over):
    rows = {}
    for e in default_experiments():
        for r in e.runs:
            dist = 0.0 if r.scenario == "standing" else 2.0
            rows[r.scenario] = [fake_row(r.scenario, seed=s, distance=dist) for s in r.seeds]
    rows.update(over)
    return rows


def by_name(results):
    return {e.name: o for e, o in results}


def test_experiment_table_is_complete():
    exps = default_experiments()
    names = [e.name for e in exps]
    assert len(names) == len(set(names))
    for key in (
        "zmp_mpc",
        "push",
        "fast walk",
        "friction",
        "stairs",
        "slope up",
        "slope down",
        "rocking",
        "flat_walk",
        "standing",
    ):
        assert any(n.startswith(key) for n in names), key
    for e in exps:
        assert e.claim and e.criterion
    scen = {s for s, _ in jobs_for(exps)}
    assert {"push_walk", "push_walk_down", "fast_walk_model_error", "rocking"} <= scen
    assert len([s for s, _ in jobs_for(exps) if s == "fast_walk_model_error"]) == len(SEEDS)
    # every walking experiment over the same seeds (one seed is not enough: the stairs
    # walk succeeded on 8 of seeds 0-29, seed 0 among them)
    for name in ("stairs", "slope_up", "slope_down", "rocking", "flat_walk", "friction_0p25"):
        assert [sd for sc, sd in jobs_for(exps) if sc == name] == list(SEEDS), name


def test_select_experiments():
    assert [e.name for e in select_experiments(["rocking"])] == ["rocking (Fig. 12)"]
    with pytest.raises(ValueError, match="unknown experiment"):
        select_experiments(["nope"])


def test_verdicts_follow_measurements():
    push = [{"t_s": 1.4, "duration_s": 0.1, "force_n": [400, -20, 300]}]
    rows = all_rows(push_walk=[fake_row("push_walk", pushes=push)])
    res = by_name(measure_all([e for e in default_experiments() if e.runs], rows))
    assert all(o.passed for o in res.values()), {k: o.measured for k, o in res.items()}
    # failures are reported as failures
    rows = all_rows(
        rocking=[fake_row("rocking", tilt_deg=0.6)],
        friction_0p25=[fake_row("friction_0p25", survived=False, distance=0.5)],
        stairs=[fake_row("stairs", distance=1.0)],
        fast_walk_model_error=[
            fake_row("fast_walk_model_error", seed=s, peak_kmh=5.0) for s in range(3)
        ],
    )
    res = by_name(measure_all(default_experiments()[1:], rows))
    assert res["rocking (Fig. 12)"].passed is False
    assert res["friction sweep"].passed is False
    assert "lowest μ that walks (≥ 90% of seeds): 0.27" in res["friction sweep"].measured
    assert res["stairs"].passed is False
    assert res["fast walk ±15 % (Fig. 10)"].passed is False
    assert len(FRICTION_SCENARIOS) == 5


def test_walking_verdicts_need_enough_seeds():
    """A walking experiment passes on >= SEED_FRACTION of its seeds, not on one lucky seed."""
    assert SEED_FRACTION == 0.9 and len(SEEDS) == 10
    exp = select_experiments(["stairs"])

    def stairs(n_fail):
        rows = {"stairs": [fake_row("stairs", seed=s, distance=1.0 if s < n_fail else 2.0)
                           for s in SEEDS]}  # fmt: skip
        return measure_all(exp, rows)[0][1]

    assert stairs(0).passed is True and stairs(1).passed is True
    low = stairs(2)
    assert low.passed is False and "8/10 seeds (failed: 0, 1)" in low.measured
    rock = select_experiments(["rocking"])
    tilts = [0.6 if s == 3 else 0.2 for s in SEEDS]
    rows = {
        "rocking": [
            fake_row("rocking", seed=s, tilt_deg=d) for s, d in zip(SEEDS, tilts, strict=True)
        ]
    }
    out = measure_all(rock, rows)[0][1]
    assert out.passed is True and "< 0.5° on 9/10" in out.measured
    rows["rocking"][4] = fake_row("rocking", seed=4, tilt_deg=0.7)
    assert measure_all(rock, rows)[0][1].passed is False


def test_missing_results_are_not_a_pass():
    res = measure_all(select_experiments(["stairs"]), {})
    assert res[0][1].passed is None and "not measured" in res[0][1].measured
    assert verdict(None) == "n/a"


def test_settle_time():
    t = np.arange(2001) * 1e-3
    err = np.where(t >= 1.0, 0.15 * np.exp(-(t - 1.0) / 0.02), 0.0)
    expected = -0.02 * math.log(0.05)
    assert settle_time(t, err) == pytest.approx(expected, abs=2e-3)
    assert settle_time(t, np.full_like(t, 0.15)) == math.inf


def test_fig3_simulation_runs():
    sims = fig3_simulation((1e-4,))
    s = sims[1e-4]
    assert s["dp_rel"].max() == pytest.approx(0.15, abs=1e-6)
    assert math.isfinite(settle_time(s["t"], s["dp_rel"]))


def test_format_table():
    res = measure_all(select_experiments(["stairs"]), all_rows())
    txt = format_table(res)
    for h in ("experiment", "paper's claim", "our measured figure", "pass/fail", "PASS"):
        assert h in txt
    md = format_table(res, markdown=True).splitlines()
    assert md[0].startswith("| experiment |") and len(md) == 3


def test_run_jobs_parallel_and_deterministic():
    scen = {"name": "tiny", "duration_s": 0.05, "command": {"n_steps": 0, "speed_kmh": 0.0}}
    par = run_jobs([(scen, 0), (scen, 1)], "zero", workers=2, progress=False)
    ser = run_jobs([(scen, 1), (scen, 0)], "zero", workers=1, progress=False)
    assert [r["seed"] for r in par["tiny"]] == [0, 1]
    for a, b in zip(par["tiny"], ser["tiny"], strict=True):
        np.testing.assert_array_equal(a["trace"]["com"], b["trace"]["com"])


def test_experiment_table_is_validated_naming_the_key(tmp_path):
    import yaml

    import biped_gym
    from biped_gym.tools.experiments import EXPERIMENTS_FILE, load_experiments

    data = yaml.safe_load(EXPERIMENTS_FILE.read_text(encoding="utf-8"))
    assert [e.name for e in load_experiments(EXPERIMENTS_FILE)] == [
        e["name"] for e in data["experiments"]
    ]
    bad = tmp_path / "bad.yaml"
    for mutate, key in (
        (lambda d: d["experiments"][2].update(measure="nope"), "measure"),
        (lambda d: d["experiments"][2].update(colour="red"), "colour"),
        (lambda d: d["experiments"][2]["runs"][0].update(seeds="most"), "runs[0].seeds"),
        (lambda d: d["experiments"][3].update(measure_args={"scene": "x"}), "measure_args"),
        (lambda d: d["experiments"][1].pop("claim"), "claim"),
    ):
        d = yaml.safe_load(EXPERIMENTS_FILE.read_text(encoding="utf-8"))
        mutate(d)
        bad.write_text(yaml.safe_dump(d, allow_unicode=True), encoding="utf-8")
        with pytest.raises(biped_gym.ConfigError) as info:
            load_experiments(bad)
        assert isinstance(info.value, ValueError)
        assert info.value.key.endswith(key) and key in str(info.value), (key, str(info.value))
