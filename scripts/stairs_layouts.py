#!/usr/bin/env python
"""Stairs walked by layout: the `stairs` scenario moved along x relative to the footholds.

The experiment's stairs start at x = 0.47 m; the paper gives no tread or position. This runs
the same stairs shifted by each offset [m] for seeds 0..N-1 (the seed draws the sensor noise)
and prints how many walks succeed (no fall, >= 90 % of the planned 2 m) per offset. README,
"Notes on the fails", stairs, quotes a run of it:

    python scripts/stairs_layouts.py --seeds 10 --workers 2
    python scripts/stairs_layouts.py --policy '{"swing_height_window": [0.3, 0.65]}'
"""

from __future__ import annotations

import argparse
import copy
import multiprocessing as mp
from pathlib import Path
from typing import Any

import yaml

from biped_gym import evaluate
from biped_gym.evaluate import make_policy
from biped_gym.push_map import episode_success

STAIRS = Path(__file__).resolve().parents[1] / "configs" / "scenarios" / "stairs.yaml"
OFFSETS_M = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35)


def _run(job: tuple[dict[str, Any], str, int]) -> bool:
    scenario, policy, seed = job
    rows = evaluate(make_policy(policy), scenario, episodes=1, seed=seed)
    return bool(episode_success(rows[0]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 per offset")
    ap.add_argument("--offsets", type=float, nargs="+", default=list(OFFSETS_M), help="[m]")
    ap.add_argument("--policy", default="wbc", help="'wbc' or a JSON WBCPolicy config")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.workers < 1:
        ap.error("--seeds and --workers must be >= 1")
    make_policy(args.policy)  # a clear error for bad JSON or unknown keys, before the pool
    base = yaml.safe_load(STAIRS.read_text())
    start = float(base["terrain"]["start_x_m"])
    jobs, keys = [], []
    for off in args.offsets:
        sc = copy.deepcopy(base)
        sc["terrain"]["start_x_m"] = round(start + off, 4)
        for s in range(args.seeds):
            jobs.append((sc, args.policy, s))
            keys.append(off)
    with mp.get_context("spawn").Pool(args.workers) as pool:
        ok = pool.map(_run, jobs, chunksize=1)
    total = 0
    print(f"policy {args.policy}; seeds 0-{args.seeds - 1}")
    for off in args.offsets:
        n = sum(o for o, k in zip(ok, keys, strict=True) if k == off)
        total += n
        print(f"offset {off:+.3f} m (stairs start at x = {start + off:.3f} m): {n}/{args.seeds}")
    print(f"all: {total}/{len(ok)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
