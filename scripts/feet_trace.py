"""The feet of one episode over a time window: each sole's position and pitch, its true
normal force, and the controller's yielding base task and uneven-ground CoP range.

One row every ``--every`` seconds from ``--start`` to ``--stop``: time, per sole (r, l) x, z
[m] and pitch [deg] (the simulator's, for diagnosis only), the true F/T normal forces [N],
``BaseRelax.s`` and ``UnevenCop.s`` (0 off … 1 on) of the first controller. Usage::

    python scripts/feet_trace.py --scenario randomized --seed 19 --start 2.5 --stop 3.2
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from biped_gym.tools.evaluate import make_env, make_policy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="randomized")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", default="wbc", help="'wbc' or a JSON WBCPolicy config")
    ap.add_argument("--start", type=float, default=0.0, help="[s]")
    ap.add_argument("--stop", type=float, default=math.inf, help="[s]")
    ap.add_argument("--every", type=float, default=0.025, help="[s]")
    a = ap.parse_args()
    policy = make_policy(a.policy)
    env = make_env(a.scenario)
    obs, _ = env.reset(seed=a.seed)
    sim = env.unwrapped
    m, d = sim.model, sim.data
    soles = [m.body(n).id for n in ("r_sole", "l_sole")]
    print(sim.scenario.terrain)
    print("  t_s   r_x    r_z  r_pitch   l_x    l_z  l_pitch  Fz_r   Fz_l  relax uneven")
    every = max(1, round(a.every / sim.dt))
    k = 0
    while True:
        act, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(act)
        k += 1
        if a.start <= d.time <= a.stop and k % every == 0:
            cols = []
            for b in soles:
                rot = d.xmat[b].reshape(3, 3)
                pitch = math.degrees(math.atan2(-rot[2, 0], rot[2, 2]))
                cols.append(f"{d.xpos[b, 0]:6.3f} {d.xpos[b, 2]:6.3f} {pitch:+7.1f}")
            fz = (info["foot_wrench_right_true"][2], info["foot_wrench_left_true"][2])
            c = policy.controllers[0]
            print(f"{d.time:5.3f} {cols[0]} {cols[1]} {fz[0]:6.0f} {fz[1]:6.0f}"
                  f"  {c.base_relax.s:4.2f}  {c.uneven_cop.s:4.2f}")  # fmt: skip
        if term or trunc:
            break
    metrics = info["episode_metrics"]
    print(f"end at {d.time:.3f} s; fall: {metrics.get('fall_reason')}; "
          f"{np.round(metrics.get('distance_m', math.nan), 2)} m")  # fmt: skip


if __name__ == "__main__":
    main()
