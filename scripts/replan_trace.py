"""Every re-plan of the stepping planner in one pushed episode: the step QP's solution and
how far the re-planned DCM starts from the measured one.

Per re-plan: time, step, du1, du2, the CoP offset dp, the time left to the touch-down, the
capture residual, and the re-planned plan's DCM at that sample minus the filtered measured
DCM the QP solved for, each from its stance foot (the plan's foothold, the measured sole: the
error the planner answers; 0 where the new footholds capture the measured DCM exactly).
Usage::

    python scripts/replan_trace.py --direction 0 --impulse 22.5 --phase 0.5
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.stepping import SteppingPlanner
from biped_gym.tools.evaluate import make_env
from biped_gym.tools.push_map import cell_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--direction", type=float, default=0.0, help="push direction [deg]")
    ap.add_argument("--impulse", type=float, default=22.5, help="push impulse [N·s]")
    ap.add_argument("--phase", type=float, default=0.5, help="push phase in step 2 [-]")
    ap.add_argument("--policy", default='{"footstep_adjustment": true}',
                    help="WBCPolicy config as JSON (stepping on)")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    env = make_env(cell_scenario(a.direction, a.impulse, a.phase))
    pol = WBCPolicy(json.loads(a.policy))
    rows = []

    def replan(self, k, t, j, sol):  # the planner's own re-plan, then a record of it
        SteppingPlanner._replan(self, k, t, j, sol)
        b, om = self._buf, self._omega
        st = 1 - int(self.plan.footstep_side[j])
        xi_new = b["com_pos"][k, :2] + b["com_vel"][k, :2] / om - b["foot_pos"][k, st, :2]
        xi_meas = self._xi_f - pol.controllers[0].dyn.sole_pos[st, :2]
        rows.append((t, j, *sol.du1, *sol.du2, *sol.dp, sol.remaining_s, *sol.residual,
                     *(xi_new - xi_meas)))  # fmt: skip

    obs, _ = env.reset(seed=a.seed)
    term = trunc = False
    while not (term or trunc):
        act, _ = pol.predict(obs)
        planner = pol.controllers[0].planner
        if isinstance(planner, SteppingPlanner) and "_replan" not in vars(planner):
            planner._replan = replan.__get__(planner)
        obs, _, term, trunc, info = env.step(act)
    head = ("t_s", "step", "du1_x", "du1_y", "du2_x", "du2_y", "dp_x", "dp_y", "left_s",
            "res_x", "res_y", "dxi_x", "dxi_y")  # fmt: skip
    print(" ".join(f"{h:>6}" for h in head))
    for r in rows:
        print(f"{r[0]:6.3f} {r[1]:6d} " + " ".join(f"{v:+6.3f}" for v in r[2:]))
    m = info["episode_metrics"]
    dxi = np.abs(np.array([r[-2:] for r in rows])) if rows else np.zeros((1, 2))
    print(f"{len(rows)} re-plans; largest |DCM mismatch| {dxi.max():.3f} m; "
          f"fall: {m.get('fall_reason')}, distance {m['distance_m']:.2f} m")


if __name__ == "__main__":
    main()
