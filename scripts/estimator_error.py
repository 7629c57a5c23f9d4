"""The estimator's CoM, CoM-velocity and DCM errors against MuJoCo's state in one episode.

A diagnostic: MuJoCo's state is read here only, never by the controller. Usage::

    python scripts/estimator_error.py                      # the unpushed flat walk
    python scripts/estimator_error.py --direction 0 --impulse 25 --phase 0.5 \\
        --policy '{"footstep_adjustment": true}'
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from biped_gym.controllers import WBCPolicy
from biped_gym.tools.evaluate import make_env
from biped_gym.tools.push_map import cell_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--direction", type=float, default=0.0, help="push direction [deg]")
    ap.add_argument("--impulse", type=float, default=0.0, help="push impulse [N·s] (0: none)")
    ap.add_argument("--phase", type=float, default=0.0, help="push phase in step 2 [-]")
    ap.add_argument("--policy", default="{}", help="WBCPolicy config as JSON")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    env = make_env(cell_scenario(a.direction, a.impulse, a.phase))
    pol = WBCPolicy(json.loads(a.policy))
    obs, _ = env.reset(seed=a.seed)
    data = env.unwrapped.data
    t, est_c, est_v, true_c = [], [], [], []
    term = trunc = False
    while not (term or trunc):
        act, _ = pol.predict(obs)
        ctl = pol.controllers[0]
        t.append(data.time)
        est_c.append(ctl.dyn.com.copy())
        est_v.append(ctl.dyn.com_vel.copy())
        true_c.append(data.subtree_com[1].copy())  # the whole robot's CoM
        obs, _, term, trunc, _ = env.step(act)
    tt, ec, ev, tc = (np.asarray(x) for x in (t, est_c, est_v, true_c))
    tv = np.gradient(tc, tt, axis=0)
    omega = math.sqrt(9.81 / float(ctl.planner.plan.com_height_m))
    e_c, e_v = ec - tc, ev - tv
    e_dcm = e_c[:, :2] + e_v[:, :2] / omega
    print(f"episode: {tt[-1]:.2f} s, {'fell' if term else 'ended'}; max |error| (x, y) over it:")
    print(f"  CoM          {np.abs(e_c[:, :2]).max(0).round(4)} m")
    print(f"  CoM velocity {np.abs(e_v[:, :2]).max(0).round(4)} m/s")
    print(f"  DCM          {np.abs(e_dcm).max(0).round(4)} m")


if __name__ == "__main__":
    main()
