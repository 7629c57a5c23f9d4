"""The planner stage: from the commanded gait to the walk plan the controller follows.

:class:`GaitPlanner` holds the rules that turn the command in the observation (speed,
period, double-support ratio, steps) and the measured initial state into
:class:`~biped_gym.controllers.gait.GaitParams` (swing window, ZMP sweep, ramp steps),
plans the walk once per episode (:func:`~biped_gym.controllers.walk_planner.plan_walk`,
offline as in the paper), lowers its CoM over the initial stand and derives the contact
ramps. Per tick it may move the next footholds (optional footstep adjustment). A
different planner (a reactive stepping planner) replaces it by offering the same
``reset`` / ``step`` and attributes.
"""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import numpy as np

from biped_gym import robot
from biped_gym.controllers.config import ControllerConfig
from biped_gym.controllers.dynamics import RobotDynamics
from biped_gym.controllers.estimator import StateEstimator
from biped_gym.controllers.footstep import adjust_plan, clamp_shift, next_step
from biped_gym.controllers.gait import GaitParams, WalkPlan
from biped_gym.controllers.walk_planner import STANDARD_GRAVITY_MPS2, plan_walk
from biped_gym.controllers.zmp_mpc import ZmpMpc

#: Peak |d^2 sigma / ds^2| of the horizontal swing profile sigma = 10s^3 - 15s^4 + 6s^5
#: (10 / sqrt(3), rounded as measured): peak acceleration = this x travel / T_swing^2.
SWING_PEAK_ACC_FACTOR = 5.7735
#: Step period [s] planned for a command of period 0 (a stand).
STAND_PERIOD_S = 0.5


class GaitPlanner:
    """Command -> walk plan (once per episode); footstep adjustment (per tick, optional).

    Reads: the command and the initial estimated state (``reset``); the estimated CoM and
    the MPC's offsets (``step``, footstep adjustment only). Writes: ``plan``,
    ``contact_ramp`` (n, 2), ``window`` (the swing window); with footstep adjustment, ``plan`` is
    replaced by the patched one and ``step_adjustments`` logs each move.
    """

    def __init__(self, cfg: ControllerConfig) -> None:
        self.cfg = cfg
        self.gait, self.fs = cfg.gait, cfg.footstep
        self.g = STANDARD_GRAVITY_MPS2
        self.plan: WalkPlan | None = None
        self.contact_ramp = np.zeros((0, 2))
        self.window = (0.1, 0.9)  # the horizontal swing window in use
        self.n_step_adjustments = 0
        #: (t [s], step index, dx [m], dy [m]) of each footstep adjustment this episode.
        self.step_adjustments: list[tuple[float, int, float, float]] = []
        self._step_shift: dict[int, np.ndarray] = {}  # total shift of each moved step [m]

    # ------------------------------------------------------------ gait rules
    def swing_window(self, speed: float, period: float, ds: float) -> tuple[float, float]:
        """The swing's horizontal window: the configured one, or the acceleration rule."""
        gait = self.gait
        if gait.swing_xy_window is not None:
            return (float(gait.swing_xy_window[0]), float(gait.swing_xy_window[1]))
        t_swing = max(period, 1e-3) * (1.0 - ds)
        travel = 2.0 * speed * period  # a regular swing moves its foot two step lengths
        need = math.sqrt(SWING_PEAK_ACC_FACTOR * travel / gait.swing_acc_budget_mps2) / t_swing
        a = min(0.1, max(0.02, 0.5 * (1.0 - need)))  # need = 1 - 2a
        return (a, 1.0 - a)

    def zmp_sweep(self, step_m: float, com_z0: float) -> tuple[float, float]:
        """The single-support ZMP sweep: the configured one, or the acceleration rule."""
        gait = self.gait
        if gait.zmp_sweep_m is not None:
            return (float(gait.zmp_sweep_m[0]), float(gait.zmp_sweep_m[1]))
        z = com_z0 - gait.com_lowering_m
        lo, hi = gait.zmp_sweep_acc_mps2
        a0 = self.g / max(z, 1e-3) * 0.5 * abs(step_m)
        s = min(1.0, max(0.0, (a0 - lo) / max(hi - lo, 1e-9)))
        if s == 0.0:
            return (0.0, 0.0)
        m = gait.zmp_sweep_margin_m
        return (s * (robot.SOLE_X_MIN + m), s * (robot.SOLE_X_MAX - m))

    def ramp_steps(self, speed: float) -> int:
        """Acceleration/deceleration steps: the configured number, or the fewest that keep
        the speed change per step within ``gait.max_speed_change_per_step_mps``."""
        gait = self.gait
        ramp = gait.ramp_steps
        if ramp is None:
            ramp = max(0, math.ceil(speed / gait.max_speed_change_per_step_mps - 1e-9) - 1)
        return int(ramp)

    # ----------------------------------------------------------------- stage
    def reset(self, command: np.ndarray, est: StateEstimator, dyn: RobotDynamics) -> WalkPlan:
        """Plan the episode's walk from the ``command`` (speed [m/s], period [s], double
        support ratio, steps) and the initial state."""
        cfg, gait = self.cfg, self.gait
        speed, period, ds, n_steps = (float(x) for x in command)
        ramp = self.ramp_steps(speed)
        self.window = self.swing_window(speed, period, ds)
        ground = est.sole_pos[:, 2].mean()
        com = dyn.com
        params = GaitParams(
            speed_mps=speed,
            step_period_s=period if period > 0 else STAND_PERIOD_S,
            double_support_ratio=ds,
            n_steps=int(round(n_steps)) if speed > 0 else 0,
            step_width_m=gait.step_width_m,
            swing_height_m=gait.swing_height_m,
            swing_height_window=(
                None
                if gait.swing_height_window is None
                else cast("tuple[float, float]", tuple(gait.swing_height_window))  # a valid pair
            ),
            swing_xy_window=self.window,
            ramp_steps=ramp,
            zmp_sweep_m=self.zmp_sweep(speed * period, float(com[2] - ground)),
            swing_zmp_mass_kg=gait.swing_zmp_mass_kg,
        )
        feet_xy = est.sole_pos[:, :2].copy()
        plan = plan_walk(
            params,
            init_feet_xy=feet_xy,
            com_height_m=float(com[2] - ground) - gait.com_lowering_m,
            total_mass_kg=dyn.total_mass,
            dt=cfg.dt,
            preview_time_s=gait.preview_time_s,
            init_com_xy=com[:2].copy(),
            g=self.g,
        )
        if gait.com_lowering_m != 0.0:
            plan = lower_com(plan, float(com[2] - ground))
        self.plan = plan
        self.contact_ramp = contact_ramps(plan.contact, gait.contact_ramp_s, cfg.dt)
        self.n_step_adjustments = 0
        self.step_adjustments = []
        self._step_shift = {}
        return plan

    def step(self, k: int, t: float, dyn: RobotDynamics, mpc: ZmpMpc | None) -> WalkPlan:
        """One tick (plan sample ``k``, time ``t`` [s]); returns the plan to follow."""
        if self.cfg.footstep_adjustment:
            self._adjust_footsteps(k, t, dyn, mpc)
        plan = self.plan
        assert plan is not None
        return plan

    def _adjust_footsteps(self, k: int, t: float, dyn: RobotDynamics, mpc: ZmpMpc | None) -> None:
        """Move the next footholds when the measured DCM leaves the plan's (see footstep.py)."""
        fs, plan = self.fs, self.plan
        assert plan is not None
        omega = math.sqrt(plan.g / plan.com_height_m)
        # Error against the reference the QP tracks: the plan plus the MPC's offsets.
        dc = dyn.com[:2] - plan.com_pos[k, :2]
        dv = dyn.com_vel[:2] - plan.com_vel[k, :2]
        if mpc is not None:
            mdx, mdv = mpc.offsets
            dc -= mdx
            dv -= mdv
        err = dc + dv / omega
        if not np.isfinite(err).all() or math.hypot(err[0], err[1]) < fs.threshold_m:
            return
        step = next_step(plan, t, fs.min_time_s)
        if step is None:
            return
        t_td = float(plan.step_times[step, 1])
        delta = fs.gain * err * math.exp(omega * (t_td - t))
        if step in self._step_shift:  # each step moves at most once
            return
        delta = clamp_shift(delta, plan, step, fs.max_shift_m, fs.min_width_m)
        if math.hypot(delta[0], delta[1]) < fs.min_shift_m:
            return
        self._step_shift[step] = delta
        if mpc is not None:  # the shifted plan absorbs the measured offset: restart
            mpc.reset()
            dc = dyn.com[:2] - plan.com_pos[k, :2]
        self.plan = adjust_plan(plan, k, step, delta, dc, self.window)
        self.n_step_adjustments += 1
        self.step_adjustments.append((t, step, float(delta[0]), float(delta[1])))


def lower_com(plan: WalkPlan, z0: float) -> WalkPlan:
    """``plan`` with its constant CoM height blended from ``z0`` [m] by a quintic over the
    first 75 % of the initial stand."""
    z1 = plan.com_height_m
    lift = np.flatnonzero(~plan.contact.all(axis=1))
    t_end = 0.75 * (lift[0] * plan.dt if len(lift) else 0.4)
    t = np.arange(plan.n) * plan.dt
    s = np.clip(t / t_end, 0.0, 1.0)
    dz = z0 - z1
    pos, vel, acc = plan.com_pos.copy(), plan.com_vel.copy(), plan.com_acc.copy()
    pos[:, 2] = z1 + dz * (1 - (10 * s**3 - 15 * s**4 + 6 * s**5))
    in_ramp = t < t_end
    ds = 1.0 / t_end
    vel[:, 2] = np.where(in_ramp, -dz * (30 * s**2 - 60 * s**3 + 30 * s**4) * ds, 0.0)
    acc[:, 2] = np.where(in_ramp, -dz * (60 * s - 180 * s**2 + 120 * s**3) * ds * ds, 0.0)
    for arr in (pos, vel, acc):
        arr.setflags(write=False)
    return dataclasses.replace(plan, com_pos=pos, com_vel=vel, com_acc=acc)


def contact_ramps(contact: np.ndarray, ramp_s: float, dt: float) -> np.ndarray:
    """Contact ramp in [0, 1] per foot of a planned contact table (n, 2).

    Rises over ``ramp_s`` [s] after a planned touch-down, falls over it after lift-off.
    """
    n_r = max(1, int(round(ramp_s / dt)))
    out = np.zeros(contact.shape)
    for i in range(2):
        c = contact[:, i].astype(float)
        # time since last change, forward pass
        r = np.zeros(len(c))
        level = c[0]
        cnt = n_r
        for k in range(len(c)):
            if c[k] != level:
                level = c[k]
                cnt = 0
            cnt = min(cnt + 1, n_r)
            frac = cnt / n_r
            r[k] = frac if level > 0 else 1.0 - frac
        out[:, i] = r
    return out
