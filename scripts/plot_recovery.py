"""One push recovery with stepping on: DCM, CoP and footholds over time, as a PNG.

Plots, for x and y: the measured DCM (the controller's estimate), the plan's DCM, the
measured CoP (ankle F/T) and the footholds planned before the push and taken, each at
its touch-down time::

    python scripts/plot_recovery.py --direction 180 --impulse 12.5 --phase 0 \\
        --out docs/recovery_backward.png
    python scripts/plot_recovery.py --base standing --onset 2 --duration 4 --direction 0 \\
        --impulse 25 --out docs/recovery_standing_forward_25.png
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from biped_gym.controllers import WBCPolicy
from biped_gym.envs.observation import obs_slices
from biped_gym.tools.evaluate import make_env
from biped_gym.tools.plots import _plt, _save
from biped_gym.tools.push_map import base_scenario_mapping, push_onset_s, push_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--direction", type=float, default=180.0, help="push direction [deg]")
    ap.add_argument("--impulse", type=float, default=12.5, help="push impulse [N·s]")
    ap.add_argument("--phase", type=float, default=0.0, help="push phase in step 2 [-]")
    ap.add_argument("--base", default="flat_walk", help="the scenario pushed (a walk, standing)")
    ap.add_argument("--onset", type=float, default=None, help="push start [s] (default: --phase)")
    ap.add_argument("--duration", type=float, default=None, help="episode length [s]")
    ap.add_argument("--out", default="recovery.png", help="PNG to write")
    a = ap.parse_args()
    base = base_scenario_mapping(a.base)
    if a.duration is not None:
        base["duration_s"] = a.duration
    onset = push_onset_s(base, 2, a.phase) if a.onset is None else a.onset
    env = make_env(push_scenario(base, a.direction, a.impulse, onset))
    pol = WBCPolicy({"footstep_adjustment": True})
    obs, _ = env.reset(seed=0)
    rows = []
    term = trunc = False
    while not (term or trunc):
        act, _ = pol.predict(obs)
        ctl = pol.controllers[0]
        pl = ctl.planner
        om = math.sqrt(pl.plan.g / pl.plan.com_height_m)
        k = min(ctl.n_ticks - 1, pl.plan.n - 1)
        xi = ctl.dyn.com[:2] + ctl.dyn.com_vel[:2] / om
        xi_plan = pl.plan.com_pos[k, :2] + pl.plan.com_vel[k, :2] / om
        t = float(obs[obs_slices()["clock"].start])
        rows.append((t, *xi, *xi_plan, *ctl.est.zmp))
        obs, _, term, trunc, info = env.step(act)
    r = np.array(rows)
    m = info["episode_metrics"]
    plan = pl.plan
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for ax_i, (ax, name) in enumerate(zip(axes, ("x", "y"), strict=True)):
        ax.plot(r[:, 0], r[:, 1 + ax_i], label="DCM (measured)", lw=1.2)
        ax.plot(r[:, 0], r[:, 3 + ax_i], label="DCM (plan)", lw=1.0, ls="--")
        ax.plot(r[:, 0], r[:, 5 + ax_i], label="CoP (F/T)", lw=0.8, alpha=0.7)
        td = plan.step_times[:, 1]
        ax.plot(td, pl._orig_steps[:, ax_i], "o", mfc="none", label="foothold planned")
        ax.plot(td, plan.footsteps[:, ax_i], "x", label="foothold taken")
        ax.axvspan(onset, onset + 0.1, color="tab:red", alpha=0.15, lw=0)
        ax.set_ylabel(f"{name} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    axes[1].set_xlabel("t [s]")
    fell = f"fell ({m.get('fall_reason')})" if not m.get("survived") else "survived"
    when = f"phase {a.phase:g}" if a.onset is None else f"t = {a.onset:g} s"
    axes[0].set_title(f"{a.base}, {a.impulse:g} N·s at {a.direction:g}°, {when}: {fell}, "
                      f"{m.get('distance_m', float('nan')):.2f} m, "
                      f"{pl.n_step_adjustments} re-plans", fontsize=9)  # fmt: skip
    print(f"wrote {_save(fig, a.out)}")


if __name__ == "__main__":
    main()
