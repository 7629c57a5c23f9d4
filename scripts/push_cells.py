"""Every cell of a push grid run once (no bisection): one row per direction and phase, one
letter per impulse: W walked, s survived short of 90 % of the walk, . fell.

The cells are the push map's (``biped_gym.tools.push_map``: the paper's walk, a 0.1 s waist
push in step 2 at the given phase, seed 0). Usage::

    python scripts/push_cells.py --policy '{"footstep_adjustment": true}'
    python scripts/push_cells.py --policy wbc --directions 0 180 --impulses 10 20 30
    python scripts/push_cells.py --policy '{"footstep_adjustment": true}' --duration-s 9.9

``--duration-s`` lets the episode run longer than the walk's own 6.9 s (a walk a push sets
back takes more steps to finish its distance).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from biped_gym.tools.parallel import parallel_map
from biped_gym.tools.policy_spec import parse_policy_spec
from biped_gym.tools.push_map import _episode, cell_scenario

IMPULSES = [5.0 + 2.5 * i for i in range(11)]  # 5 ... 30 N·s


def _cell(job: tuple[Any, float, float, float, float | None]) -> dict[str, Any]:
    policy, direction, impulse, phase, duration = job
    scenario = cell_scenario(direction, impulse, phase)
    if duration is not None:
        scenario["duration_s"] = duration
    return _episode(policy, scenario, 0, "walk")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="wbc", help="'wbc' or a JSON WBCPolicy config")
    ap.add_argument("--directions", type=float, nargs="+", default=[0.0, 90.0, 180.0, 270.0])
    ap.add_argument("--phases", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--impulses", type=float, nargs="+", default=IMPULSES, help="[N·s]")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration-s", type=float, default=None,
                    help="episode length [s] (default: the walk's own)")  # fmt: skip
    a = ap.parse_args()
    policy = parse_policy_spec(a.policy)
    jobs = [(policy, d, j, ph, a.duration_s) for d in a.directions for ph in a.phases
            for j in a.impulses]  # fmt: skip
    res = parallel_map(_cell, jobs, workers=a.workers)
    n = len(a.impulses)
    print("impulses [N·s]:", " ".join(f"{j:g}" for j in a.impulses))
    for r, (d, ph) in enumerate((d, ph) for d in a.directions for ph in a.phases):
        cells = res[r * n : (r + 1) * n]
        row = "".join("W" if c["success"] else ("s" if c["survived"] else ".") for c in cells)
        print(f"{d:5.0f}°  φ {ph:4.0%}  {row}")
    print(json.dumps({"walked": sum(c["success"] for c in res),
                      "fell": sum(not c["survived"] for c in res), "cells": len(res)}))  # fmt: skip


if __name__ == "__main__":
    main()
