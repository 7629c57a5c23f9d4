"""Push-recovery map: bisection, push scenario construction, a tiny real run and its files."""

from __future__ import annotations

import csv
import json
import math

import gymnasium as gym
import numpy as np
import pytest

from biped_gym.tools.cli import main
from biped_gym.envs.scenario import load_scenario
from biped_gym.tools.policy_spec import parse_policy_spec
from biped_gym.tools.push_map import (
    PushMapConfig,
    base_scenario_mapping,
    bisect_limit,
    format_push_map_table,
    push_force,
    push_onset_s,
    push_scenario,
    run_push_maps,
    write_push_map,
)

# --------------------------------------------------------------------------- bisection


class Counter:
    """Fake survive function: survives(J) = pred(J); records every call."""

    def __init__(self, pred) -> None:
        self.pred = pred
        self.calls: list[float] = []

    def __call__(self, j: float) -> bool:
        self.calls.append(j)
        return bool(self.pred(j))


def test_bisect_threshold_on_grid():
    f = Counter(lambda j: j <= 17.3)
    res = bisect_limit(f, 80.0, 2.5, verify=False)
    assert res.limit_ns == 15.0  # largest grid point <= 17.3
    assert not res.censored and res.monotone and res.check_ns is None
    assert len(f.calls) == len(set(f.calls)) == 5  # log2(32) runs, none repeated
    assert all(j not in (0.0, 80.0) for j in f.calls)  # ends are assumed, not run
    assert res.evaluations == [(j, j <= 17.3) for j in f.calls]


@pytest.mark.parametrize("threshold", [0.0, 2.5, 40.0, 77.5, 79.0])
def test_bisect_matches_brute_force(threshold):
    f = Counter(lambda j: j <= threshold)
    res = bisect_limit(f, 80.0, 2.5, verify=True)
    assert res.limit_ns == 2.5 * math.floor(threshold / 2.5 + 1e-9)
    assert res.monotone and res.conservative_limit_ns == res.limit_ns


def test_bisect_censored_and_all_fail():
    f = Counter(lambda j: True)
    res = bisect_limit(f, 80.0, 5.0, verify=False)
    assert res.limit_ns == 80.0 and res.censored
    assert f.calls[-1] == 80.0  # the top is run only once the search reaches it
    g = Counter(lambda j: False)
    res = bisect_limit(g, 80.0, 5.0, verify=True)
    assert res.limit_ns == 0.0 and not res.censored and res.check_ns is None


def test_bisect_flags_non_monotone_survival():
    # survives up to 30 N*s except a failing band 12.5..17.5 N*s
    f = Counter(lambda j: j <= 30.0 and not 12.5 <= j <= 17.5)
    res = bisect_limit(f, 80.0, 2.5, verify=True)
    assert res.limit_ns == 30.0  # what bisection alone finds
    assert res.check_ns == 15.0 and not res.monotone
    assert res.conservative_limit_ns == 10.0  # the search below the failed check
    assert len(f.calls) == len(set(f.calls))


def test_bisect_check_passes_when_monotone():
    res = bisect_limit(Counter(lambda j: j <= 30.0), 80.0, 2.5, verify=True)
    assert res.limit_ns == 30.0 and res.check_ns == 15.0 and res.monotone


@pytest.mark.parametrize(
    ("hi", "res", "match"),
    [(80.0, 0.0, "resolution_ns"), (80.0, 3.0, "multiple"), (0.0, 2.5, "multiple")],
)
def test_bisect_bad_grid(hi, res, match):
    with pytest.raises(ValueError, match=match):
        bisect_limit(lambda j: True, hi, res)


# --------------------------------------------------------------------------- scenarios


def test_onset_times_follow_the_gait():
    base = base_scenario_mapping("flat_walk")
    # step k occupies [0.4 + kT, 0.4 + (k+1)T], T = 0.5 s: step 2 starts at 1.4 s (paper)
    got = [push_onset_s(base, 2, p) for p in (0.0, 0.25, 0.5, 0.75)]
    assert got == pytest.approx([1.4, 1.525, 1.65, 1.775])
    assert push_onset_s(base, 3, 0.5) == pytest.approx(2.15)
    with pytest.raises(ValueError, match="step_index 10"):
        push_onset_s(base, 10, 0.0)
    with pytest.raises(ValueError, match="fixed"):
        push_onset_s(base_scenario_mapping("randomized"), 0, 0.0)


@pytest.mark.parametrize(
    ("deg", "expect"),
    [
        (0.0, [400.0, 0.0, 0.0]),
        (90.0, [0.0, 400.0, 0.0]),
        (180.0, [-400.0, 0.0, 0.0]),
        (270.0, [0.0, -400.0, 0.0]),
        (225.0, [-400 / math.sqrt(2), -400 / math.sqrt(2), 0.0]),
    ],
)
def test_force_vector(deg, expect):
    f = push_force(deg, 40.0, 0.1)
    assert f == pytest.approx(expect, abs=1e-9)
    assert f[2] == 0.0  # horizontal only


def test_push_scenario_is_a_valid_walk_with_one_push():
    base = base_scenario_mapping("flat_walk")
    scen = push_scenario(base, 45.0, 30.0, 1.525, 0.1, "waist")
    assert base.get("push") is None  # the base is not modified
    inst = load_scenario(scen).sample(None)
    assert len(inst.pushes) == 1
    p = inst.pushes[0]
    assert p.t_s == 1.525 and p.duration_s == 0.1 and p.body == "waist"
    assert math.hypot(*p.impulse_ns[:2]) == pytest.approx(30.0)
    assert p.force_n[0] == pytest.approx(p.force_n[1])
    assert inst.command.n_steps == 10 and inst.command.speed_kmh == 1.44
    assert load_scenario(push_scenario(base, 0.0, 0.0, 1.4)).sample(None).pushes == ()
    with pytest.raises(ValueError, match="impulse_ns"):
        push_scenario(base, 0.0, -1.0, 1.4)


def test_env_applies_the_push_at_the_onset(hold_pd):
    """The env's push force equals J/T (cos θ, sin θ, 0) exactly in [onset, onset + T)."""
    base = base_scenario_mapping("flat_walk")
    onset = push_onset_s(base, 2, 0.5)  # 1.65 s
    scen = push_scenario(base, 135.0, 3.0, onset, 0.1)
    env = gym.make("biped_gym:BipedWBC-v0", scenario=scen)
    env.reset(seed=0)
    pd = hold_pd(env)
    expect = np.array(push_force(135.0, 3.0, 0.1))
    seen = []
    for _ in range(int(round((onset + 0.15) / env.unwrapped.dt))):
        _, _, term, trunc, info = env.step(pd())
        assert not (term or trunc)
        t = info["sim_time"] - env.unwrapped.dt  # the step's force acted from t to t + dt
        f = np.asarray(info["push_force"])
        if onset - 1e-9 <= t < onset + 0.1 - 1e-9:
            np.testing.assert_allclose(f, expect, atol=1e-9)
            seen.append(t)
        else:
            assert np.all(f == 0.0), (t, f)
    assert len(seen) == 100  # 0.1 s at 1 kHz
    env.close()


def test_config_validation():
    with pytest.raises(ValueError, match="phases"):
        PushMapConfig(phases=(1.0,))
    with pytest.raises(ValueError, match="multiple"):
        PushMapConfig(resolution_ns=3.0)
    with pytest.raises(ValueError, match="step_index"):
        PushMapConfig(step_index=-1)
    with pytest.raises(ValueError, match="duration_s"):
        PushMapConfig(duration_s=0.0)
    with pytest.raises(ValueError, match="criterion"):
        PushMapConfig(criterion="upright")
    with pytest.raises(ValueError, match="policies"):
        run_push_maps({}, PushMapConfig())
    with pytest.raises(ValueError, match="workers"):
        run_push_maps({"a": "wbc"}, PushMapConfig(), workers=0)


def test_parse_policy_spec():
    assert parse_policy_spec("wbc") == "wbc"
    assert parse_policy_spec('{"mpc_R": 1e-4}') == {"mpc_R": 1e-4}
    with pytest.raises(ValueError, match="JSON"):
        parse_policy_spec("{mpc_R: 1}")


# --------------------------------------------------------------------------- a tiny real run

#: A 4-step walk: a push in step 1 (t = 0.9 s) and 1.1 s to fall or finish.
SHORT_WALK = {
    "name": "short_walk",
    "duration_s": 3.5,
    "command": {
        "speed_kmh": 1.44,
        "step_period_s": 0.5,
        "double_support_ratio": 0.05,
        "n_steps": 4,
    },
    "sensors": "paper",
}
TINY = PushMapConfig(
    base_scenario=SHORT_WALK,
    step_index=1,
    phases=(0.0,),
    directions_deg=(0.0, 90.0),
    impulse_max_ns=60.0,
    resolution_ns=20.0,
    verify=False,
)


def _strip(m):
    """The cells without wall times (which vary run to run)."""
    return [
        {
            **{k: v for k, v in c.items() if k not in ("wall_s", "episodes")},
            "episodes": [{k: v for k, v in e.items() if k != "wall_s"} for e in c["episodes"]],
        }
        for c in m["cells"]
    ]


@pytest.fixture(scope="module")
def tiny_maps():
    return run_push_maps({"paper-faithful": "wbc"}, TINY, workers=2, progress=False)


@pytest.mark.slow
def test_tiny_map_runs_and_is_deterministic(tiny_maps):
    m = tiny_maps["paper-faithful"]
    assert m["unpushed"]["success"]
    assert [(c["direction_deg"], c["phase"]) for c in m["cells"]] == [(0.0, 0.0), (90.0, 0.0)]
    for c in m["cells"]:
        assert c["onset_s"] == pytest.approx(0.9)
        assert c["limit_ns"] in (0.0, 20.0, 40.0, 60.0)
        assert c["force_n"] == pytest.approx(c["limit_ns"] / 0.1)
        # every impulse above the limit that was run failed, every one at or below survived
        for e in c["episodes"]:
            assert e["success"] == (e["impulse_ns"] <= c["limit_ns"])
    assert m["min_over_phases_ns"] == {
        "0": m["cells"][0]["limit_ns"],
        "90": m["cells"][1]["limit_ns"],
    }
    serial = run_push_maps({"paper-faithful": "wbc"}, TINY, workers=1, progress=False)
    assert _strip(serial["paper-faithful"]) == _strip(m)


@pytest.mark.slow
def test_tables_files_and_plot(tiny_maps, tmp_path):
    two = {"paper-faithful": tiny_maps["paper-faithful"], "other": tiny_maps["paper-faithful"]}
    txt = format_push_map_table(two)
    assert "paper-faithful: φ=0 %" in txt and "other: min" in txt and "90° left" in txt
    md = format_push_map_table(two, markdown=True).splitlines()
    assert md[0].count("|") == 6 and len(md) == 4  # direction + 2 × (1 phase + min)
    paths = write_push_map(two, tmp_path)
    data = json.loads(paths["json"].read_text())
    assert set(data) == {"paper-faithful", "other"}
    assert data["other"]["config"]["directions_deg"] == [0.0, 90.0]
    rows = list(csv.DictReader(paths["csv"].open()))
    assert len(rows) == 4 and {r["map"] for r in rows} == {"paper-faithful", "other"}
    assert paths["png"].stat().st_size > 5000
    assert paths["md"].read_text().startswith("| direction")


def test_cli_pushmap(tmp_path, capsys, monkeypatch):
    import biped_gym.tools.push_map as pm

    calls = {}

    def fake_run(policies, cfg, workers, progress, **kw):
        calls["policies"], calls["cfg"] = policies, cfg
        return {label: {**_fake_map(cfg), "policy": str(spec)} for label, spec in policies.items()}

    monkeypatch.setattr(pm, "run_push_maps", fake_run)
    rc = main(
        [
            "pushmap",
            "--compare",
            '{"mpc_R": 1e-4}',
            "--compare-label",
            "R=1e-4",
            "--phases",
            "0",
            "0.5",
            "--resolution",
            "5",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert rc == 0
    assert calls["policies"] == {"paper-faithful": "wbc", "R=1e-4": {"mpc_R": 1e-4}}
    assert calls["cfg"].phases == (0.0, 0.5) and calls["cfg"].resolution_ns == 5.0
    assert "R=1e-4: min" in capsys.readouterr().out
    assert (tmp_path / "push_map.png").is_file()
    assert main(["pushmap", "--resolution", "3", "--out", str(tmp_path)]) == 2


def _fake_map(cfg: PushMapConfig) -> dict:
    cells = [
        {
            "direction_deg": float(d),
            "phase": float(p),
            "onset_s": 1.4,
            "limit_ns": 10.0 + d / 45.0,
            "censored": False,
            "force_n": 100.0,
            "delta_v_mps": 0.25,
            "monotone": True,
            "check_ns": 5.0,
            "conservative_limit_ns": 10.0,
            "episodes": [],
            "wall_s": 0.0,
        }
        for d in cfg.directions_deg
        for p in cfg.phases
    ]
    return {
        "config": {
            "directions_deg": list(cfg.directions_deg),
            "phases": list(cfg.phases),
            "step_index": cfg.step_index,
            "resolution_ns": cfg.resolution_ns,
            "impulse_max_ns": cfg.impulse_max_ns,
            "duration_s": cfg.duration_s,
        },
        "unpushed": {"success": True},
        "cells": cells,
        "min_over_phases_ns": {f"{float(d):g}": 10.0 + d / 45.0 for d in cfg.directions_deg},
        "n_episodes": 1,
        "wall_s": 0.0,
        "workers": 1,
    }
