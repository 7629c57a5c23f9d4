"""Tests of the speed benchmark harness (biped_gym/bench.py): structure and sanity only.

Timings are never asserted against thresholds (the machine's load varies); only that
every figure is present, finite and positive.
"""

from __future__ import annotations

import io
import math
import os

import numpy as np
import pytest

from biped_gym.tools import bench, cli


def _positive(x: float) -> bool:
    return isinstance(x, float) and math.isfinite(x) and x > 0.0


def test_stats_us():
    s = bench.stats_us([1e-6, 2e-6, 3e-6, 4e-6])
    assert s["median"] == pytest.approx(2.5) and s["max"] == pytest.approx(4.0)
    assert s["p90"] == pytest.approx(3.7) and s["mean"] == pytest.approx(2.5)
    assert all(math.isnan(v) for v in bench.stats_us([]).values())


def test_sections_and_solvers_match_the_cli():
    assert cli.BENCH_SECTIONS == bench.SECTIONS
    assert cli.BENCH_SOLVERS == bench.BENCH_SOLVERS


@pytest.mark.slow
def test_quick_run_has_every_figure():
    buf = io.StringIO()
    res = bench.run_bench("flat_walk", quick=True, stream=buf)
    text = buf.getvalue()
    for title in ("Controller closed loop", "Stepping planner", "Env steps alone",
                  "Residual agent", "Allocations"):  # fmt: skip
        assert title in text
    assert "Peak memory" in text
    assert set(res["controller"]) == {"daqp", "piqp"}
    for row in res["controller"].values():
        for k in bench.TICK_KEYS:
            assert _positive(row[k]["median"]) and row[k]["max"] >= row[k]["p90"], k
        assert _positive(row["real_time_factor"]) and _positive(row["first_tick_us"])
        assert _positive(row["real_time_factor_cpu"])
        assert row["n_ticks"] == 60 and row["n_qp_failures"] >= 0
    for mode in ("paper", "stepping"):
        row = res["stepping"][mode]
        assert _positive(row["planner"]["median"]) and _positive(row["predict"]["median"])
        assert row["n_ticks"] == 60
    own = res["env"]["BipedWBC-v0"]
    assert _positive(own["steps_per_s"]) and _positive(own["step_us"]["median"])
    assert _positive(own["steps_per_s_cpu"]) and _positive(own["steps_per_s_with_resets"])
    hum = res["env"]["Humanoid-v5"]
    assert _positive(hum["steps_per_s"]) or isinstance(hum.get("error"), str)
    assert [r["n_envs"] for r in res["residual"]] == [1, 2]
    for r in res["residual"]:
        assert _positive(r["agent_steps_per_s"]) and _positive(r["ticks_per_s"])
        assert r["decimation"] == bench.RESIDUAL_DECIMATION
        assert _positive(r["worker_max_rss_mib"])
    al = res["alloc"]
    assert al["n_ticks"] == 50
    for k in ("predict", "env_step"):
        assert math.isfinite(al[k]["net_bytes_per_tick"])
        assert al[k]["peak_bytes_max"] >= al[k]["peak_bytes_median"] >= 0.0
    assert al["tracemalloc_peak_bytes"] > 0
    mem = res["memory"]
    assert _positive(mem["max_rss_mib"]) and _positive(mem["residual_worker_max_rss_mib"])
    assert mem["tracemalloc_peak_kib"] > 0


def test_env_steps_counts_resets():
    res = bench.bench_env_steps(lambda: bench._make_bench_env({"duration_s": 0.01}), 25)
    assert res["n_steps"] == 25 and res["n_resets"] == 2  # 10 steps per episode
    assert res["steps_per_s_with_resets"] <= res["steps_per_s"]


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity here")
def test_pin_to_cpu_and_restore():
    before = os.sched_getaffinity(0)
    core = min(before)
    buf = io.StringIO()
    bench.run_bench({"duration_s": 0.05}, sections=["env"], env_steps=20, cpu=core, stream=buf)
    assert f"pinned to core {core}" in buf.getvalue()
    assert os.sched_getaffinity(0) == before
    prev = bench.pin_to_cpu(core)
    try:
        assert os.sched_getaffinity(0) == {core} and prev == before
    finally:
        os.sched_setaffinity(0, before)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"solvers": ["cplex"]},
        {"solvers": []},
        {"sections": ["gpu"]},
        {"steps": 0},
        {"env_steps": -3},
        {"cpu": 4096},
    ],
)
def test_bad_arguments_raise(kwargs):
    args = {"sections": ["env"], "env_steps": 5, **kwargs}
    with pytest.raises(ValueError):
        bench.run_bench(stream=io.StringIO(), **args)


def test_residual_wrapper_is_found():
    cls = bench.residual_wrapper_class()
    env = bench.make_residual_env({"duration_s": 0.05})
    try:
        assert isinstance(env, cls)
        obs, _ = env.reset(seed=0)
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        assert info.get("n_ticks", bench.RESIDUAL_DECIMATION) >= 1
    finally:
        env.close()
