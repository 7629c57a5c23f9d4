#!/usr/bin/env python
"""Stairs walked by layout: the `stairs` scenario moved along x relative to the footholds.

The experiment's stairs start at x = 0.47 m; the paper gives no tread or position. This runs
the same stairs shifted by each offset [m] for seeds 0..N-1 (the seed draws the sensor noise)
and prints how many walks succeed (no fall, >= 90 % of the planned 2 m) per offset.
docs/results.md, "Stairs", quotes a run of it:

    python scripts/stairs_layouts.py --seeds 10 --workers 2
    python scripts/stairs_layouts.py --policy '{"swing_height_window": [0.3, 0.65]}'
"""

from __future__ import annotations

import argparse
import copy
from typing import Any

import yaml

from biped_gym.envs.scenario import SCENARIO_DIR
from biped_gym.tools.evaluate import episode_success, evaluate, make_policy
from biped_gym.tools.experiments import run_jobs
from biped_gym.tools.parallel import BACKENDS, check_backend

STAIRS = SCENARIO_DIR / "stairs.yaml"
OFFSETS_M = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35)


def layout(offset_m: float) -> dict[str, Any]:
    """The `stairs` scenario with its stairs moved by ``offset_m`` [m] along x."""
    sc = copy.deepcopy(yaml.safe_load(STAIRS.read_text()))
    sc["terrain"]["start_x_m"] = round(float(sc["terrain"]["start_x_m"]) + offset_m, 4)
    sc["name"] = f"stairs{offset_m:+.3f}"
    return sc


def walks(scenario: dict[str, Any], seed: int, policy: str = "wbc") -> bool:
    """One episode: no fall and >= 90 % of the planned distance."""
    return bool(episode_success(evaluate(make_policy(policy), scenario, seed=seed)[0]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="number of seeds per offset")
    ap.add_argument("--first-seed", type=int, default=0, help="first seed")
    ap.add_argument("--offsets", type=float, nargs="+", default=list(OFFSETS_M), help="[m]")
    ap.add_argument("--policy", default="wbc", help="'wbc' or a JSON WBCPolicy config")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--backend", choices=list(BACKENDS), default="process",
                    help="process pool, or ray (biped_gym[ray]; local or --address)")
    ap.add_argument("--address", default=None, help="Ray cluster: 'auto' or HOST:PORT")
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.workers < 1 or args.first_seed < 0:
        ap.error("--seeds and --workers must be >= 1, --first-seed >= 0")
    try:
        check_backend(args.backend, args.address, flags=True)  # before any episode
    except (ValueError, ModuleNotFoundError) as exc:  # a bad --address; ray not installed
        ap.error(str(exc))
    make_policy(args.policy)  # a clear error for bad JSON or unknown keys, before the pool
    scenarios = [layout(off) for off in args.offsets]
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [(sc, s) for sc in scenarios for s in seeds]
    rows = run_jobs(jobs, args.policy, workers=args.workers, progress=False,
                    backend=args.backend, address=args.address)
    print(f"policy {args.policy}; seeds {seeds[0]}-{seeds[-1]}")
    total = 0
    for off, sc in zip(args.offsets, scenarios, strict=True):
        n = sum(episode_success(r) for r in rows[sc["name"]])
        total += n
        x = sc["terrain"]["start_x_m"]
        print(f"offset {off:+.3f} m (stairs start at x = {x:.3f} m): {n}/{args.seeds}")
    print(f"all: {total}/{len(jobs)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
