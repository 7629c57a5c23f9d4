"""The reference stage: what the whole-body QP tracks this tick.

:class:`ReferenceStage` turns plan sample ``k`` into the QP's :class:`WbcReference` and
adapts it to the ground the sensors find (the plan assumes flat, level ground):

1. ground following: the vertical references follow the loaded stance soles' height;
2. plan lookup: CoM, feet, contact ramps and arm swing of sample ``k``;
3. slope following: heights on the sensed ground plane;
4. touch-down rules: early (step up) and late (step down) contacts, reference forces.

Its outputs, ``ref.com_*``, ``ref.foot_*``, ``ref.arm_*``, ``ref.contact``, ``ref.force_z``
(and ``ref.base_rot``, the torso reference), are the one place where offsets on the
controller's references belong (the MPC's CoM offsets are added after it by the ZMP stage).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from biped_gym.controllers.config import ControllerConfig
from biped_gym.controllers.estimator import StateEstimator
from biped_gym.controllers.gait import WalkPlan
from biped_gym.controllers.wbc import WbcReference

@njit(cache=True, nogil=True)
def plan_reference(
    k: int,
    ground: float,
    com_pos: np.ndarray,  # plan (n, 3)
    com_vel: np.ndarray,
    com_acc: np.ndarray,
    foot_pos: np.ndarray,  # plan (n, 2, 3)
    foot_vel: np.ndarray,
    foot_acc: np.ndarray,
    ramp: np.ndarray,  # plan contact ramp (n, 2)
    r_com_pos: np.ndarray,  # out (3,)
    r_com_vel: np.ndarray,
    r_com_acc: np.ndarray,
    r_foot_pos: np.ndarray,  # out (2, 3)
    r_foot_vel: np.ndarray,
    r_foot_acc: np.ndarray,
    contact: np.ndarray,  # out (2,)
    arm: np.ndarray,  # (n, 3, 2) arm reference table: position, velocity, acceleration
    use_arm: bool,  # copy the arm references (False: leave them)
    r_arm_pos: np.ndarray,  # out (2,)
    r_arm_vel: np.ndarray,
    r_arm_acc: np.ndarray,
) -> None:
    """Copy plan sample ``k`` into the QP references; heights are lifted by ``ground`` [m].

    (21 arguments: see :data:`biped_gym._jit.LEAKY_ARG_COUNT`.)
    """
    if use_arm:
        for j in range(2):
            r_arm_pos[j] = arm[k, 0, j]
            r_arm_vel[j] = arm[k, 1, j]
            r_arm_acc[j] = arm[k, 2, j]
    for a in range(3):
        r_com_pos[a] = com_pos[k, a]
        r_com_vel[a] = com_vel[k, a]
        r_com_acc[a] = com_acc[k, a]
        for i in range(2):
            r_foot_pos[i, a] = foot_pos[k, i, a]
            r_foot_vel[i, a] = foot_vel[k, i, a]
            r_foot_acc[i, a] = foot_acc[k, i, a]
    r_com_pos[2] += ground
    r_foot_pos[0, 2] += ground
    r_foot_pos[1, 2] += ground
    contact[0] = ramp[k, 0]
    contact[1] = ramp[k, 1]


@njit(cache=True, nogil=True)
def ground_follow(
    planned: np.ndarray,  # (2,) bool: feet in planned contact at this sample
    wrench: np.ndarray,  # (2, 6) measured sole wrenches
    sole_pos: np.ndarray,  # (2, 3) estimated sole positions
    force_min: float,  # a sole counts when its normal force exceeds this [N]
    alpha: float,  # first-order filter coefficient dt / (dt + tau)
    ground: float,
) -> float:
    """One filter step of the ground height toward the loaded stance soles' height [m]."""
    w0 = wrench[0, 2] if (planned[0] and wrench[0, 2] > force_min) else 0.0
    w1 = wrench[1, 2] if (planned[1] and wrench[1, 2] > force_min) else 0.0
    tot = w0 + w1
    if tot <= 0.0:
        return ground
    target = (w0 * sole_pos[0, 2] + w1 * sole_pos[1, 2]) / tot
    return ground + alpha * (target - ground)


@njit(cache=True, nogil=True)
def slope_follow(
    planned: np.ndarray,  # (2,) bool: feet in planned contact at this sample
    wrench: np.ndarray,  # (2, 6) measured sole wrenches
    sole_pos: np.ndarray,  # (2, 3) estimated sole positions
    sole_rot: np.ndarray,  # (2, 3, 3) estimated sole rotations
    force_min: float,  # a sole counts when its normal force exceeds this [N]
    alpha: float,  # first-order filter coefficient dt / (dt + tau)
    band: np.ndarray,  # (2,) deadband [rad]: no effect below band[0], full above band[1]
    state: np.ndarray,  # in/out (2,): filtered ground slope dz/dx [-], stance x [m]
    com_pos: np.ndarray,  # in/out (3,) CoM reference
    com_vel: np.ndarray,  # in/out (3,)
    com_acc: np.ndarray,  # in/out (3,)
    foot_pos: np.ndarray,  # in/out (2, 3) foot references
    foot_vel: np.ndarray,  # in/out (2, 3)
    foot_acc: np.ndarray,  # in/out (2, 3)
) -> None:
    """Slope following: height references on the sensed ground plane instead of a level one.

    The ground slope along x is read from the loaded stance soles' orientation (the sole
    x axis' rise over run, force-weighted, low-passed with ``alpha``), and the stance x
    likewise. The CoM's and the feet's height references then get ``s (x - x_stance)``
    (with their velocities and accelerations), where ``s`` is the slope faded in between
    the deadband's angles (0 on flat ground, nothing changes).
    """
    w0 = wrench[0, 2] if (planned[0] and wrench[0, 2] > force_min) else 0.0
    w1 = wrench[1, 2] if (planned[1] and wrench[1, 2] > force_min) else 0.0
    tot = w0 + w1
    if tot > 0.0:
        s_meas = 0.0
        x_meas = 0.0
        for i in range(2):
            w = w0 if i == 0 else w1
            if w > 0.0:
                r00, r10, r20 = sole_rot[i, 0, 0], sole_rot[i, 1, 0], sole_rot[i, 2, 0]
                s_meas += w * r20 / math.sqrt(r00 * r00 + r10 * r10)
                x_meas += w * sole_pos[i, 0]
        state[0] += alpha * (s_meas / tot - state[0])
        state[1] += alpha * (x_meas / tot - state[1])
    s = state[0]
    ang = abs(math.atan(s))
    if ang <= band[0]:
        return
    if ang < band[1]:
        s *= (ang - band[0]) / (band[1] - band[0])
    com_pos[2] += s * (com_pos[0] - state[1])
    com_vel[2] += s * com_vel[0]
    com_acc[2] += s * com_acc[0]
    for i in range(2):
        foot_pos[i, 2] += s * (foot_pos[i, 0] - state[1])
        foot_vel[i, 2] += s * foot_vel[i, 0]
        foot_acc[i, 2] += s * foot_acc[i, 0]


@njit(cache=True, nogil=True)
def touchdown_logic(
    k: int,  # plan sample
    t: float,  # time [s]
    plan_contact: np.ndarray,  # (n, 2) bool: planned contact
    swing_s: np.ndarray,  # (n,) swing phase in [0, 1], < 0 outside swings
    wrench: np.ndarray,  # (2, 6) measured sole wrenches
    sole_pos: np.ndarray,  # (2, 3) estimated sole positions [m]
    contact_ramp: np.ndarray,  # (n, 2) planned contact weights
    par: np.ndarray,  # early frac, force [N], ramp [s], late speed [m/s], wait [s], force frac
    early: np.ndarray,  # in/out (2,) bool: landed before the planned touch-down
    hold: np.ndarray,  # in/out (2, 3) where an early foot landed [m]
    td_time: np.ndarray,  # in/out (2,) time of an early touch-down [s]
    late_start: np.ndarray,  # in/out (2,) start of a late touch-down's wait [s], NaN: none
    contact: np.ndarray,  # in/out (2,) contact weights of this tick
    foot_pos: np.ndarray,  # in/out (2, 3) foot references
    foot_vel: np.ndarray,  # in/out (2, 3)
    foot_acc: np.ndarray,  # in/out (2, 3)
    ref_contact: np.ndarray,  # out (2,) = contact
    force_ref_z: np.ndarray,  # (n, 2) planned normal forces [N]
    force_z: np.ndarray,  # out (2,) = force_ref_z[k] * contact
) -> None:
    """Early and late touch-downs (the reference stage's rules, per foot).

    Early (a step up): a swinging foot past ``par[0]`` of its swing whose F/T sees more
    than ``par[1]`` is held where it landed, its contact ramping in over ``par[2]``,
    until its planned contact has fully ramped in. Late (a step down): a foot whose
    planned contact begins while its F/T sees less than ``par[5] par[1]`` keeps descending
    at ``par[3]`` for at most ``par[4]`` [s].
    """
    early_s, f_td, ramp_s, late_v = par[0], par[1], par[2], par[3]
    late_wait, late_frac = par[4], par[5]
    for i in range(2):
        fz = wrench[i, 2]
        if not plan_contact[k, i]:
            s = swing_s[k]
            if early[i] or (s > early_s and fz > f_td):
                if not early[i]:
                    early[i] = True
                    for a in range(3):
                        hold[i, a] = sole_pos[i, a]
                    td_time[i] = t
                for a in range(3):
                    foot_pos[i, a] = hold[i, a]
                    foot_vel[i, a] = 0.0
                    foot_acc[i, a] = 0.0
                x = (t - td_time[i]) / ramp_s
                contact[i] = x if x < 1.0 else 1.0  # == min(1.0, x)
            continue
        if early[i]:
            for a in range(3):
                foot_pos[i, a] = hold[i, a]
            c = contact[i]
            contact[i] = 1.0 if 1.0 > c else c  # == max(c, 1.0)
            if contact[i] >= 1.0 and contact_ramp[k, i] >= 1.0:
                early[i] = False
            continue
        if contact[i] < 1.0 and fz < late_frac * f_td and swing_s[max(k - 1, 0)] >= 0:
            if math.isnan(late_start[i]):
                late_start[i] = t
            dt_late = t - late_start[i]
            foot_pos[i, 2] -= late_v * dt_late
            foot_vel[i, 2] = -late_v
            contact[i] = 0.0
            if dt_late > late_wait:
                late_start[i] = math.nan
            continue
        late_start[i] = math.nan
    for i in range(2):
        ref_contact[i] = contact[i]
        force_z[i] = force_ref_z[k, i] * contact[i]


class ReferenceStage:
    """Plan sample -> QP references, adapted to the sensed ground.

    Reads: the plan (sample ``k``), the time, the measured wrenches and estimated sole
    poses. Writes: ``ref`` (CoM, feet, arms, contact weights, reference normal forces),
    ``contact`` (this tick's contact weights), its ground and slope filters and the
    touch-down state.
    """

    def __init__(self, cfg: ControllerConfig, ref: WbcReference) -> None:
        self.ref = ref
        td, ad = cfg.touchdown, cfg.adaptations
        self.force_n = td.force_n  # a sole is loaded above this normal force [N]
        self.ground_tau_s = ad.ground_follow.tau_s
        self.arm_gain = ad.arm_swing.gain
        self.contact = np.zeros(2)
        self._early = np.zeros(2, dtype=bool)
        self._hold = np.zeros((2, 3))
        self._td_time = np.zeros(2)
        self._late_start = np.full(2, np.nan)
        # touchdown_logic's parameters (see its ``par``)
        self._td_par = np.array(
            [
                td.early_swing_frac,
                td.force_n,
                cfg.gait.contact_ramp_s,
                td.late_speed_mps,
                td.late_wait_s,
                td.late_force_frac,
            ]
        )
        self.ground = 0.0
        self._ground_alpha = cfg.dt / (cfg.dt + self.ground_tau_s)
        band = ad.slope_follow.deadband_deg
        self._slope_band = None if band is None else np.radians(np.asarray(band, dtype=float))
        self._slope = np.zeros(2)

    def reset(
        self, plan: WalkPlan, contact_ramp: np.ndarray, est: StateEstimator, arm0: np.ndarray
    ) -> None:
        """New episode: ``contact_ramp`` (n, 2) of the plan, ``arm0`` the arms' initial
        angles (2,) [rad]; the ground starts at the mean sole height."""
        ref = self.ref
        self._contact_ramp = contact_ramp
        self.ground = est.sole_pos[:, 2].mean()
        self._slope = np.array([0.0, float(np.mean(est.sole_pos[:, 0]))])
        ref.base_rot[:] = np.eye(3)
        ref.arm_pos[:] = arm0
        arm0 = ref.arm_pos.copy()
        # Arm swing reference (position, velocity, acceleration) from the planned feet.
        g = self.arm_gain
        fp, fv, fa = plan.foot_pos, plan.foot_vel, plan.foot_acc
        sep = fp[:, 0, 0] - fp[:, 1, 0]
        sep = sep - sep[0]
        sgn = np.array([1.0, -1.0])
        self._arm_ref = np.stack(
            [
                arm0 + g * sep[:, None] * sgn,
                g * (fv[:, 0, 0] - fv[:, 1, 0])[:, None] * sgn,
                g * (fa[:, 0, 0] - fa[:, 1, 0])[:, None] * sgn,
            ],
            axis=1,
        )  # (n, 3, 2)
        for i in range(2):
            ref.foot_rot[i] = np.eye(3)
        self._early[:] = False
        self._late_start = np.full(2, np.nan)

    def step(self, k: int, t: float, plan: WalkPlan, est: StateEstimator) -> None:
        """One tick: plan sample ``k`` at time ``t`` [s]."""
        ref, contact = self.ref, self.contact
        if self.ground_tau_s > 0.0:
            self.ground = ground_follow(
                plan.contact[k], est.wrench, est.sole_pos, self.force_n,
                self._ground_alpha, self.ground,
            )  # fmt: skip
        plan_reference(
            k, self.ground, plan.com_pos, plan.com_vel, plan.com_acc, plan.foot_pos,
            plan.foot_vel, plan.foot_acc, self._contact_ramp, ref.com_pos, ref.com_vel,
            ref.com_acc, ref.foot_pos, ref.foot_vel, ref.foot_acc, contact, self._arm_ref,
            True, ref.arm_pos, ref.arm_vel, ref.arm_acc,
        )  # fmt: skip
        if self._slope_band is not None:
            slope_follow(
                plan.contact[k], est.wrench, est.sole_pos, est.sole_rot, self.force_n,
                self._ground_alpha, self._slope_band, self._slope, ref.com_pos, ref.com_vel,
                ref.com_acc, ref.foot_pos, ref.foot_vel, ref.foot_acc,
            )  # fmt: skip
        touchdown_logic(
            k, t, plan.contact, plan.swing_s, est.wrench, est.sole_pos, self._contact_ramp,
            self._td_par, self._early, self._hold, self._td_time, self._late_start, contact,
            ref.foot_pos, ref.foot_vel, ref.foot_acc, ref.contact, plan.force_ref_z, ref.force_z,
        )  # fmt: skip
