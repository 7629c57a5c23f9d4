"""The planner stage: from the commanded gait to the walk plan the controller follows.

:class:`GaitPlanner` holds the rules that turn the command in the observation (speed,
period, double-support ratio, steps) and the measured initial state into
:class:`~biped_gym.controllers.gait.GaitParams` (swing window, ZMP sweep, ramp steps),
plans the walk once per episode (:func:`~biped_gym.controllers.walk_planner.plan_walk`,
offline as in the paper), lowers its CoM over the initial stand and derives the contact
ramps. The reactive stepping planner (:mod:`~biped_gym.controllers.stepping`) extends it
with per-tick re-planning; another planner replaces it by offering the same ``reset`` /
``step`` and attributes.
"""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import numpy as np
from numba import njit

from biped_gym import robot
from biped_gym.controllers.config import ControllerConfig
from biped_gym.controllers.dynamics import RobotDynamics
from biped_gym.controllers.estimator import StateEstimator
from biped_gym.controllers.gait import GaitParams, WalkPlan
from biped_gym.controllers.walk_planner import STANDARD_GRAVITY_MPS2, plan_walk
from biped_gym.controllers.zmp_mpc import ZmpMpc

#: Peak |d^2 sigma / ds^2| of the horizontal swing profile sigma = 10s^3 - 15s^4 + 6s^5
#: (10 / sqrt(3), rounded as measured): peak acceleration = this x travel / T_swing^2.
SWING_PEAK_ACC_FACTOR = 5.7735
#: Step period [s] planned for a command of period 0 (a stand).
STAND_PERIOD_S = 0.5


class GaitPlanner:
    """Command -> walk plan (once per episode, offline as in the paper).

    Reads: the command and the initial estimated state (``reset``). Writes: ``plan``,
    ``contact_ramp`` (n, 2), ``window`` (the swing window); ``step_adjustments`` (empty
    here) logs the re-plans of a stepping planner.
    """

    def __init__(self, cfg: ControllerConfig) -> None:
        self.cfg = cfg
        self.gait, self.fs = cfg.gait, cfg.footstep
        self.g = STANDARD_GRAVITY_MPS2
        self.plan: WalkPlan | None = None
        self.contact_ramp = np.zeros((0, 2))
        self.window = (0.1, 0.9)  # the horizontal swing window in use
        self.n_step_adjustments = 0
        self.n_stand_recoveries = 0  # steps a stepping planner added to recover from standing
        self.n_walk_extensions = 0  # strides a stepping planner added to finish the distance
        self.n_obstacle_lifts = 0  # swings a stepping planner lifted over an obstacle met
        #: (t [s], step index, dx [m], dy [m]) of each re-plan this episode.
        self.step_adjustments: list[tuple[float, int, float, float]] = []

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
        self.n_stand_recoveries = 0
        self.n_walk_extensions = 0
        self.n_obstacle_lifts = 0
        self.step_adjustments = []
        return plan

    def step(self, k: int, t: float, dyn: RobotDynamics, mpc: ZmpMpc | None) -> WalkPlan:
        """One tick (plan sample ``k``, time ``t`` [s]); returns the plan to follow (the
        offline plan: :class:`~biped_gym.controllers.stepping.SteppingPlanner` re-plans)."""
        plan = self.plan
        assert plan is not None
        return plan


def lower_com(plan: WalkPlan, z0: float) -> WalkPlan:
    """``plan`` with its constant CoM height blended from ``z0`` [m] by a quintic over the
    first 75 % of the initial stand."""
    z1 = plan.com_height_m
    lift = np.flatnonzero(~plan.contact.all(axis=1))
    t_end = 0.75 * (lift[0] * plan.dt if len(lift) else 0.4)
    # the blend's samples (t < t_end); after them the quintic is 1 and its rates 0, which
    # are the plan's own values (z1, 0, 0): only the blend is computed (O(stand), not O(n))
    m = int(np.searchsorted(plan.t, t_end, side="left"))
    t = np.arange(m) * plan.dt
    s = np.clip(t / t_end, 0.0, 1.0)
    dz = z0 - z1
    pos, vel, acc = plan.com_pos.copy(), plan.com_vel.copy(), plan.com_acc.copy()
    pos[:m, 2] = z1 + dz * (1 - (10 * s**3 - 15 * s**4 + 6 * s**5))
    ds = 1.0 / t_end
    vel[:m, 2] = -dz * (30 * s**2 - 60 * s**3 + 30 * s**4) * ds
    acc[:m, 2] = -dz * (60 * s - 180 * s**2 + 120 * s**3) * ds * ds
    for arr in (pos, vel, acc):
        arr.setflags(write=False)
    return dataclasses.replace(plan, com_pos=pos, com_vel=vel, com_acc=acc)


def contact_ramps(contact: np.ndarray, ramp_s: float, dt: float) -> np.ndarray:
    """Contact ramp in [0, 1] per foot of a planned contact table (n, 2).

    Rises over ``ramp_s`` [s] after a planned touch-down, falls over it after lift-off.
    """
    out = np.zeros(contact.shape)
    _contact_ramps(np.ascontiguousarray(contact), max(1, int(round(ramp_s / dt))), out)
    return out


@njit(cache=True, nogil=True)
def _contact_ramps(contact: np.ndarray, n_r: int, out: np.ndarray) -> None:
    """:func:`contact_ramps`' loop: the time since the last change of each foot's contact."""
    for i in range(2):
        level = contact[0, i]
        cnt = n_r
        for k in range(contact.shape[0]):
            if contact[k, i] != level:
                level = contact[k, i]
                cnt = 0
            cnt = min(cnt + 1, n_r)
            frac = cnt / n_r
            out[k, i] = frac if level else 1.0 - frac
