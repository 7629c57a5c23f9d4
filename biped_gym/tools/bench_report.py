"""What :func:`biped_gym.tools.bench.run_bench` reports besides its timings (the machine,
peak memory) and the tables it prints, one per section."""

from __future__ import annotations

import math
import os
import platform
import resource
import sys
from typing import Any, TextIO

import numpy as np


def machine_info() -> dict[str, Any]:
    """CPU model, core counts and this process's affinity (for the report's header)."""
    model = platform.machine()  # (platform.processor() would fork `uname`)
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    aff = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    return {
        "cpu_model": model,
        "cpu_count": os.cpu_count(),
        "affinity": aff,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def _vm_hwm_mib(pid: int) -> float:
    """Peak resident set size [MiB] of a live process (``VmHWM``); NaN if unknown."""
    try:
        with open(f"/proc/{pid}/status", encoding="utf-8") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return math.nan


def peak_memory() -> dict[str, float]:
    """Peak resident set size [MiB] of this process and of its (waited-for) children."""
    scale = 1.0 / 1024.0 if sys.platform != "darwin" else 1.0 / 1024.0**2  # KiB on Linux
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * scale
    return {"max_rss_mib": float(own), "children_max_rss_mib": float(kids)}  # see run_bench


def _fmt(x: float, nd: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def print_controller(res: dict[str, Any], scenario: Any, stream: TextIO) -> None:
    solvers = list(res)
    n = next(iter(res.values()))["n_ticks"]
    rate = next(iter(res.values()))["control_rate_hz"]
    print(
        f"\nController closed loop: WBCPolicy.predict + env.step, scenario {scenario}, "
        f"{n} ticks per solver at {rate:g} Hz, steady state [µs]",
        file=stream,
    )
    head = f"{'':22s}" + "".join(
        f"| {s + ' median':>12s} {'p90':>8s} {'max':>9s} " for s in solvers
    )
    print(head, file=stream)
    labels = {
        "predict": "predict (whole tick)",
        "env_step": "env.step",
        "tick": "predict + env.step",
        "mj_step": "bare mj_step",
    }
    from biped_gym.tools.bench import tick_keys

    for k in tick_keys():
        cells = "".join(
            f"| {_fmt(r[k]['median']):>12s} {_fmt(r[k]['p90']):>8s} {_fmt(r[k]['max']):>9s} "
            for r in res.values()
        )
        print(f"{labels.get(k, k):22s}{cells}", file=stream)
    rows = (
        (
            "/ mj_step: pred, step",
            lambda r: "{predict:.2f}x, {env_step:.2f}x".format(**r["ratio_to_mj_step"]),
        ),
        ("real-time factor", lambda r: f"{r['real_time_factor']:.2f}x"),
        ("(on CPU time)", lambda r: f"{r['real_time_factor_cpu']:.2f}x"),
        ("1st tick (plan) [µs]", lambda r: f"{r['first_tick_us']:.0f}"),
        ("episodes / QP fails", lambda r: f"{r['n_episodes']} / {r['n_qp_failures']}"),
    )
    for label, f in rows:
        print(f"{label:22s}" + "".join(f"| {f(r):>31s} " for r in res.values()), file=stream)


def print_stepping(res: dict[str, Any], solver: str, stream: TextIO) -> None:
    d, j, ph = res["scenario"]
    n = res["paper"]["n_ticks"]
    print(
        f"\nStepping planner: the walk pushed {j:g} N·s at {d:g}° in step 2 (phase {ph:g}), "
        f"{n} ticks, {solver}, steady state [µs]",
        file=stream,
    )
    print(f"{'':22s}| {'median':>8s} {'p90':>8s} {'max':>9s} | {'median':>8s} {'p90':>8s} "
          f"{'max':>9s}", file=stream)  # fmt: skip
    print(f"{'':22s}| {'paper-faithful':>27s} | {'footstep_adjustment':>27s}", file=stream)
    for k, label in (("planner", "planner stage"), ("predict", "predict (whole tick)")):
        cells = "".join(
            f"| {_fmt(r[k]['median']):>8s} {_fmt(r[k]['p90']):>8s} {_fmt(r[k]['max']):>9s} "
            for r in (res["paper"], res["stepping"])
        )
        print(f"{label:22s}{cells}", file=stream)


def print_env(res: dict[str, Any], stream: TextIO) -> None:
    print(
        "\nEnv steps alone, random actions [steps/s: wall time, CPU time, 1/median; "
        "resets not timed except in w/resets]",
        file=stream,
    )
    print(
        f"{'env':14s}{'steps/s':>9s}{'CPU time':>9s}{'median':>8s}{'w/resets':>9s}"
        f"{'median µs':>10s}{'p90 µs':>8s}{'max µs':>8s}{'resets':>7s}  note",
        file=stream,
    )
    for name, r in res.items():
        if "error" in r:
            print(f"{name:14s}{'unavailable':>9s}  {r['error']}", file=stream)
            continue
        s = r["step_us"]
        print(
            f"{name:14s}{r['steps_per_s']:9.0f}{r['steps_per_s_cpu']:9.0f}"
            f"{r['steps_per_s_median']:8.0f}{r['steps_per_s_with_resets']:9.0f}"
            f"{s['median']:10.1f}{s['p90']:8.1f}{s['max']:8.0f}{r['n_resets']:7d}  "
            f"{r.get('note', '')}",
            file=stream,
        )


def print_residual(res: list[dict[str, Any]], note: str, stream: TextIO) -> None:
    if not res:
        return
    r0 = res[0]
    print(
        f"\nResidual agent ({r0['wrapper']}, {r0['decimation']} control ticks per agent step, "
        f"WBCPolicy base) in SubprocVecEnv{note}",
        file=stream,
    )
    print(
        f"{'envs':>6s}{'agent steps/s':>15s}{'control ticks/s':>17s}{'worker peak RSS':>17s}",
        file=stream,
    )
    for r in res:
        print(
            f"{r['n_envs']:6d}{r['agent_steps_per_s']:15.1f}{r['ticks_per_s']:17.0f}"
            f"{_fmt(r['worker_max_rss_mib'], 0):>13s} MiB",
            file=stream,
        )


def print_alloc(res: dict[str, Any], solver: str, stream: TextIO) -> None:
    print(
        f"\nAllocations (tracemalloc, {res['n_ticks']} closed-loop ticks after warm-up, "
        f"solver {solver}) [bytes per tick]",
        file=stream,
    )
    print(f"{'call':18s}{'net growth':>12s}{'peak median':>13s}{'peak max':>10s}", file=stream)
    for k, label in (("predict", "WBCPolicy.predict"), ("env_step", "env.step")):
        r = res[k]
        print(
            f"{label:18s}{r['net_bytes_per_tick']:12.1f}{r['peak_bytes_median']:13.0f}"
            f"{r['peak_bytes_max']:10.0f}",
            file=stream,
        )
    for s in res["net_growth_top_sites"]:
        print(f"  net growth site: {s['site']} (+{s['bytes']} B)", file=stream)


__all__ = [
    "machine_info",
    "peak_memory","print_alloc", "print_controller", "print_env", "print_residual"]
