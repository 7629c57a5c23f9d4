"""``biped-gym soak``: WBCPolicy on ``randomized`` with injected sensor faults.

Each episode gets ``faults`` faults: a random sensor group (joint_pos, joint_vel, imu, ft,
clock), kind (nan, inf, spike, zero, freeze) and length (1-20 ms). Reports exceptions,
non-finite actions, faults injected and counted, falls by cause (beside the same seeds
without faults, ``baseline``) and the process RSS::

    biped-gym soak --episodes 20 --max-steps 3000 --baseline
"""

from __future__ import annotations

import collections
import json
import os
import resource
import sys
import time
import traceback
from typing import Any, TextIO

import numpy as np

from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.sensor_guard import GROUP_SLICES, GROUPS
from biped_gym.tools.evaluate import make_env

KINDS = ("nan", "inf", "spike", "zero", "freeze")


def rss_mb() -> float:
    """Resident set size now [MB] (Linux /proc)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 1e6


def draw_faults(rng: np.random.Generator, n: int, horizon: int) -> list[tuple[str, str, int, int]]:
    """``n`` faults (group, kind, first tick, ticks) within ticks [100, horizon - 50)."""
    out = []
    for _ in range(n):
        start = int(rng.integers(100, max(101, horizon - 50)))
        group, kind = str(rng.choice(GROUPS)), str(rng.choice(KINDS))
        out.append((group, kind, start, int(rng.integers(1, 21))))
    return out


def inject(obs: np.ndarray, n: int, faults, frozen: dict) -> None:
    """Apply the faults active at tick ``n`` to ``obs`` (a copy) in place."""
    for f in faults:
        group, kind, start, length = f
        if not start <= n < start + length:
            continue
        for s in GROUP_SLICES[group]:
            if kind == "nan":
                obs[s] = np.nan
            elif kind == "inf":
                obs[s] = np.inf
            elif kind == "spike":
                obs[s] = obs[s] + 1e6
            elif kind == "zero":
                obs[s] = 0.0
            else:  # freeze: the reading of the fault's first tick
                key = (f, s.start)
                frozen.setdefault(key, obs[s].copy())
                obs[s] = frozen[key]


def episode(seed: int, n_faults: int, max_steps: int | None, scenario: Any = "randomized") -> dict:
    """One episode of seed ``seed`` with ``n_faults`` drawn faults; its record."""
    env = make_env(scenario)
    pol = WBCPolicy()
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    horizon = int(u.scenario.duration_s / u.dt) if max_steps is None else max_steps
    faults = draw_faults(np.random.default_rng(10_000 + seed), n_faults, horizon)
    frozen: dict = {}
    rec: dict[str, Any] = {"seed": seed, "faults": faults, "exception": None}
    n, bad, term, trunc, info = 0, 0, False, False, {}
    try:
        while not (term or trunc) and (max_steps is None or n < max_steps):
            if faults:
                obs = obs.copy()
                inject(obs, n, faults, frozen)
            a, _ = pol.predict(obs)
            bad += int(not np.isfinite(a).all())
            obs, _, term, trunc, info = env.step(a)
            n += 1
    except Exception as exc:  # noqa: BLE001  (counted and shown, the soak goes on)
        rec["exception"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc(limit=4)
    d = pol.diagnostics()
    rec.update(
        steps=n,
        nonfinite_actions=bad,
        fell=bool(term),
        fall_reason=(info.get("episode_metrics") or {}).get("fall_reason") if term else None,
        sensor_faults=d["n_sensor_faults"],
        sensor_frozen=d["n_sensor_frozen"],
        stale_ticks=d["n_sensor_stale_ticks"],
        qp_failures=d["n_qp_failures"],
        step_errors=d["n_step_errors"],
    )
    env.close()
    return rec


def run_soak(
    episodes: int = 20,
    seed: int = 0,
    *,
    faults: int = 3,
    max_steps: int | None = None,
    baseline: bool = False,
    scenario: Any = "randomized",
    json_out: str | os.PathLike[str] | None = None,
    stream: TextIO | None = None,
) -> dict[str, list[dict]]:
    """Run the soak, print its report to ``stream`` and return every episode's record
    (``{"faults": [...], "no faults": [...]}``); ``json_out`` also writes them."""
    stream = stream or sys.stdout
    t0, rss0 = time.perf_counter(), rss_mb()
    runs = {"faults": [episode(seed + i, faults, max_steps, scenario) for i in range(episodes)]}
    rss1 = rss_mb()
    if baseline:
        runs["no faults"] = [episode(seed + i, 0, max_steps, scenario) for i in range(episodes)]
    for name, recs in runs.items():
        inj = collections.Counter(g for r in recs for g, *_ in r["faults"])
        kinds = collections.Counter(k for r in recs for _, k, *_ in r["faults"])
        counted = {g: sum(r["sensor_faults"][g] for r in recs) for g in GROUPS}
        frozen = {g: sum(r["sensor_frozen"][g] for r in recs) for g in GROUPS}
        falls = collections.Counter(r["fall_reason"] for r in recs if r["fell"])
        exc = [r for r in recs if r["exception"]]
        lines = [
            f"== {name}: {len(recs)} episodes, {sum(r['steps'] for r in recs)} ticks",
            f"  exceptions: {len(exc)}",
            *(f"    seed {r['seed']}: {r['exception']}" for r in exc),
            f"  non-finite actions: {sum(r['nonfinite_actions'] for r in recs)}",
            f"  faults injected (episodes x group): {dict(inj)}; kinds {dict(kinds)}",
            f"  readings rejected (ticks, per group): {counted}",
            f"  frozen readings held (ticks, per group): {frozen}",
            f"  stale ticks (zero torque): {sum(r['stale_ticks'] for r in recs)}; "
            f"QP fallbacks: {sum(r['qp_failures'] for r in recs)}; "
            f"controller errors held: {sum(r['step_errors'] for r in recs)}",
            f"  falls: {sum(falls.values())} {dict(falls)}",
        ]
        print("\n".join(lines), file=stream)
    wall = time.perf_counter() - t0
    print(f"RSS: {rss0:.0f} MB at start, {rss1:.0f} MB after the fault episodes, "
          f"{rss_mb():.0f} MB at the end; {wall:.0f} s", file=stream)  # fmt: skip
    if json_out:
        from biped_gym.tools.outputs import atomic_write_text

        atomic_write_text(json_out, json.dumps(runs, indent=1, default=str))
    return runs


def soak_failed(runs: dict[str, list[dict]]) -> bool:
    """True when a fault episode raised or sent a non-finite action."""
    return any(r["exception"] or r["nonfinite_actions"] for r in runs["faults"])


__all__ = ["draw_faults", "episode", "inject", "run_soak", "soak_failed"]
