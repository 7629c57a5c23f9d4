#!/usr/bin/env python
"""Episodes per second (and per core) of one small robustness sweep on each backend.

Runs the same seeded episodes with the process pool (1 and 2 workers) and local Ray (1 and 2
CPUs), checks that every backend gives the same records, and prints one line per run; Ray's
own start (``ray.init``) is timed apart from the sweep. docs/push_map.md quotes a run of it:

    python scripts/sweep_throughput.py --episodes 16 --scenario randomized
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from biped_gym.tools.parallel import check_backend
from biped_gym.tools.robustness import run_sweep


def _plain(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in records]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=16, help="seeded episodes per run")
    ap.add_argument("--scenario", default="randomized", help="scenario name or YAML")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="workers / Ray CPUs")
    args = ap.parse_args(argv)
    if args.episodes < 1 or min(args.workers) < 1:
        ap.error("--episodes and --workers must be >= 1")
    check_backend("ray")  # before any episode: ray installed (biped_gym[ray])
    import ray

    ref = None
    # the process pool first: forking once Ray's threads run in this process is not safe
    for backend in ("process", "ray"):
        for w in args.workers:
            start = 0.0
            if backend == "ray":
                ray.shutdown()
                t = time.perf_counter()
                ray.init(address="local", num_cpus=w, include_dashboard=False,
                         log_to_driver=False, logging_level="WARNING")  # fmt: skip
                start = time.perf_counter() - t
            t = time.perf_counter()
            recs = run_sweep("wbc", args.scenario, args.episodes, 0, workers=w, progress=False,
                             backend=backend)  # fmt: skip
            wall = time.perf_counter() - t
            same = ref is None or _plain(recs) == ref
            ref = ref or _plain(recs)
            rate = args.episodes / wall
            print(f"{backend:7s} {w} {'CPU' if backend == 'ray' else 'worker'}(s): "
                  f"{args.episodes} episodes in {wall:6.1f} s = {rate:.2f} ep/s, "
                  f"{rate / w:.2f} ep/s per core"
                  + (f" (+ ray.init {start:.1f} s)" if backend == "ray" else "")
                  + ("" if same else "  RECORDS DIFFER"), flush=True)  # fmt: skip
    ray.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
