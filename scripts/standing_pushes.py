"""Pushes while standing, each cell once: one letter per push onset, S stood, . fell.

The cells are the ``standing`` scenario (ideal sensors, seed 0) cut to ``--duration``
seconds and pushed once (0.1 s, waist) in a direction with an impulse, at each onset.
Usage::

    python scripts/standing_pushes.py --policy '{"footstep_adjustment": true}'
    python scripts/standing_pushes.py --policy wbc --onsets 2.0
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from biped_gym.tools.parallel import parallel_map
from biped_gym.tools.policy_spec import parse_policy_spec
from biped_gym.tools.push_map import _episode, base_scenario_mapping, push_scenario

#: (direction [deg], impulse [N·s]) of the default cells.
CELLS = [
    (0.0, 20.0), (0.0, 25.0), (0.0, 30.0), (180.0, 25.0), (180.0, 30.0), (180.0, 35.0),
    (90.0, 17.5), (90.0, 20.0), (90.0, 25.0), (270.0, 17.5), (270.0, 20.0), (270.0, 25.0),
    (45.0, 20.0), (135.0, 20.0), (225.0, 20.0), (315.0, 20.0),
]  # fmt: skip


def _cell(job: tuple[Any, float, float, float, float]) -> dict[str, Any]:
    policy, direction, impulse, onset, duration = job
    base = base_scenario_mapping("standing")
    base["duration_s"] = duration
    return _episode(policy, push_scenario(base, direction, impulse, onset), 0, "survive")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="wbc", help="'wbc' or a JSON WBCPolicy config")
    ap.add_argument("--onsets", type=float, nargs="+", default=[1.3, 2.0, 2.7], help="[s]")
    ap.add_argument("--duration", type=float, default=5.0, help="episode length [s]")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    policy = parse_policy_spec(a.policy)
    jobs = [(policy, d, j, t, a.duration) for d, j in CELLS for t in a.onsets]
    res = parallel_map(_cell, jobs, workers=a.workers)
    n = len(a.onsets)
    print("onsets [s]:", " ".join(f"{t:g}" for t in a.onsets))
    for i, (d, j) in enumerate(CELLS):
        row = "".join("S" if c["survived"] else "." for c in res[i * n : (i + 1) * n])
        print(f"{d:5.0f}°  {j:5.1f} N·s  {row}")
    print(json.dumps({"stood": sum(c["survived"] for c in res), "cells": len(res)}))


if __name__ == "__main__":
    main()
