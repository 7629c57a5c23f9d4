"""SHA-256 of every action ``WBCPolicy`` takes in one episode of each named scenario.

A refactor that must not change behaviour keeps these bit-identical:

    python scripts/action_hashes.py --out hashes.json        # record
    python scripts/action_hashes.py --check hashes.json      # compare (exit 1 if any differs)
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np

from biped_gym.controllers import WBCPolicy
from biped_gym.tools.evaluate import make_env

SCENARIOS = ("flat_walk", "fast_walk", "stairs", "slope_up", "rocking", "push_walk")


def episode_hash(scenario: str, seed: int = 0) -> dict[str, object]:
    env = make_env(scenario)
    policy = WBCPolicy()
    obs, _ = env.reset(seed=seed)
    h = hashlib.sha256()
    n = 0
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = policy.predict(obs, deterministic=True)
        h.update(np.ascontiguousarray(action, dtype=np.float32).tobytes())
        obs, _, terminated, truncated, _ = env.step(action)
        n += 1
    env.close()
    return {"sha256": h.hexdigest(), "steps": n, "terminated": bool(terminated)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the hashes to this JSON file")
    ap.add_argument("--check", help="compare with the hashes in this JSON file")
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    args = ap.parse_args()
    res = {s: episode_hash(s) for s in args.scenarios}
    print(json.dumps(res, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(res, f, indent=1)
    if args.check:
        with open(args.check) as f:
            ref = json.load(f)
        bad = [s for s in res if s in ref and res[s] != ref[s]]
        print("DIFFER: " + ", ".join(bad) if bad else "all identical")
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
