"""Soak WBCPolicy on the ``randomized`` scenario with injected sensor faults.

Each episode gets ``--faults`` faults: a random sensor group (joint_pos, joint_vel, imu, ft,
clock), kind (nan, inf, spike, zero, freeze) and length (1-20 ms). Prints exceptions,
non-finite actions, faults injected and counted, falls by cause (beside the same seeds
without faults, ``--baseline``) and the process RSS:

    python scripts/soak.py --episodes 20 --max-steps 3000 --baseline
"""

from __future__ import annotations

import argparse
import collections
import json
import resource
import sys
import time
import traceback

import numpy as np

from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.sensor_guard import GROUPS
from biped_gym.envs.observation import obs_slices
from biped_gym.tools.evaluate import make_env

_S = obs_slices()
SLICES = {
    "joint_pos": [_S["joint_pos"]],
    "joint_vel": [_S["joint_vel"]],
    "imu": [_S["imu_quat"], _S["imu_gyro"]],
    "ft": [_S["ft_right"], _S["ft_left"]],
    "clock": [slice(_S["clock"].start, _S["clock"].start + 1)],
}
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
        for s in SLICES[group]:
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


def episode(seed: int, n_faults: int, max_steps: int | None) -> dict:
    env = make_env("randomized")
    pol = WBCPolicy()
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    horizon = int(u.scenario.duration_s / u.dt) if max_steps is None else max_steps
    faults = draw_faults(np.random.default_rng(10_000 + seed), n_faults, horizon)
    frozen: dict = {}
    rec = {"seed": seed, "faults": faults, "exception": None, "nonfinite_actions": 0}
    n, term, trunc, info = 0, False, False, {}
    try:
        while not (term or trunc) and (max_steps is None or n < max_steps):
            if faults:
                obs = obs.copy()
                inject(obs, n, faults, frozen)
            a, _ = pol.predict(obs)
            rec["nonfinite_actions"] += int(not np.isfinite(a).all())
            obs, _, term, trunc, info = env.step(a)
            n += 1
    except Exception as exc:  # noqa: BLE001  (counted and shown, the soak goes on)
        rec["exception"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc(limit=4)
    d = pol.diagnostics()
    rec.update(
        steps=n,
        fell=bool(term),
        fall_reason=(info.get("episode_metrics") or {}).get("fall_reason") if term else None,
        sensor_faults=d["n_sensor_faults"],
        stale_ticks=d["n_sensor_stale_ticks"],
        qp_failures=d["n_qp_failures"],
        step_errors=d["n_step_errors"],
    )
    env.close()
    return rec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--faults", type=int, default=3, help="faults injected per episode")
    ap.add_argument("--max-steps", type=int, default=None, help="cap on ticks per episode")
    ap.add_argument("--baseline", action="store_true", help="also the same seeds, no faults")
    ap.add_argument("--json", default=None, help="write every episode's record here")
    args = ap.parse_args()
    t0, rss0 = time.perf_counter(), rss_mb()
    runs = {"faults": [episode(args.seed + i, args.faults, args.max_steps)
                       for i in range(args.episodes)]}  # fmt: skip
    rss1 = rss_mb()
    if args.baseline:
        runs["no faults"] = [episode(args.seed + i, 0, args.max_steps)
                             for i in range(args.episodes)]  # fmt: skip
    for name, recs in runs.items():
        inj = collections.Counter(g for r in recs for g, *_ in r["faults"])
        kinds = collections.Counter(k for r in recs for _, k, *_ in r["faults"])
        counted = {g: sum(r["sensor_faults"][g] for r in recs) for g in GROUPS}
        falls = collections.Counter(r["fall_reason"] for r in recs if r["fell"])
        exc = [r for r in recs if r["exception"]]
        print(f"== {name}: {len(recs)} episodes, {sum(r['steps'] for r in recs)} ticks")
        print(f"  exceptions: {len(exc)}" + "".join(f"\n    seed {r['seed']}: {r['exception']}"
                                                     for r in exc))  # fmt: skip
        print(f"  non-finite actions: {sum(r['nonfinite_actions'] for r in recs)}")
        print(f"  faults injected (episodes x group): {dict(inj)}; kinds {dict(kinds)}")
        print(f"  readings rejected (ticks, per group): {counted}")
        print(f"  stale ticks (zero torque): {sum(r['stale_ticks'] for r in recs)}; "
              f"QP fallbacks: {sum(r['qp_failures'] for r in recs)}; "
              f"controller errors held: {sum(r['step_errors'] for r in recs)}")  # fmt: skip
        print(f"  falls: {sum(falls.values())} {dict(falls)}")
    print(f"RSS: {rss0:.0f} MB at start, {rss1:.0f} MB after the fault episodes, "
          f"{rss_mb():.0f} MB at the end; {time.perf_counter() - t0:.0f} s")  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump(runs, f, indent=1, default=str)
    return 1 if any(r["exception"] or r["nonfinite_actions"] for r in runs["faults"]) else 0


if __name__ == "__main__":
    sys.exit(main())
