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
from typing import NamedTuple

import numpy as np
from numba import njit

from biped_gym._jit import bind
from biped_gym.controllers.config import ControllerConfig
from biped_gym.controllers.estimator import StateEstimator
from biped_gym.controllers.gait import WalkPlan
from biped_gym.controllers.wbc import WbcReference


class RefPlan(NamedTuple):
    """The plan tables the reference stage reads (n samples; rebuilt when the plan changes)."""

    com_pos: np.ndarray  # (n, 3)
    com_vel: np.ndarray
    com_acc: np.ndarray
    foot_pos: np.ndarray  # (n, 2, 3)
    foot_vel: np.ndarray
    foot_acc: np.ndarray
    contact: np.ndarray  # (n, 2) bool: planned contact
    swing_s: np.ndarray  # (n,) swing phase in [0, 1], < 0 outside swings
    ramp: np.ndarray  # (n, 2) planned contact weights (contact ramp)
    force_ref_z: np.ndarray  # (n, 2) planned normal forces [N]
    arm: np.ndarray  # (n, 3, 2) arm reference table: position, velocity, acceleration


class RefSensed(NamedTuple):
    """The estimator's arrays the reference stage reads."""

    wrench: np.ndarray  # (2, 6) measured sole wrenches
    sole_pos: np.ndarray  # (2, 3) estimated sole positions [m]
    sole_rot: np.ndarray  # (2, 3, 3) estimated sole rotations


class RefState(NamedTuple):
    """The reference stage's own state (in/out)."""

    contact: np.ndarray  # (2,) contact weights of this tick
    slope: np.ndarray  # (2,) filtered ground slope dz/dx [-], stance x [m]
    early: np.ndarray  # (2,) bool: landed before the planned touch-down
    hold: np.ndarray  # (2, 3) where an early foot landed [m]
    td_time: np.ndarray  # (2,) time of an early touch-down [s]
    late_start: np.ndarray  # (2,) start of a late touch-down's wait [s], NaN: none


class RefOut(NamedTuple):
    """The QP references written (the :class:`WbcReference`'s arrays)."""

    com_pos: np.ndarray  # (3,)
    com_vel: np.ndarray
    com_acc: np.ndarray
    foot_pos: np.ndarray  # (2, 3)
    foot_vel: np.ndarray
    foot_acc: np.ndarray
    arm_pos: np.ndarray  # (2,)
    arm_vel: np.ndarray
    arm_acc: np.ndarray
    contact: np.ndarray  # (2,) = the state's contact
    force_z: np.ndarray  # (2,) = force_ref_z[k] * contact


#: Indices into the per-tick array ``tick`` (k is stored as a float: exact).
TICK_K, TICK_T, TICK_GROUND = 0, 1, 2
#: ``par``: force_min [N], alpha, the slope deadband (2) [rad], then touchdown_logic's six
#: (early frac, force [N], ramp [s], late speed [m/s], wait [s], force frac), then
#: reference_tick's switches (1.0: on) for ground and slope following.
PAR_FORCE, PAR_ALPHA, PAR_BAND, PAR_TD, PAR_GROUND_ON, PAR_SLOPE_ON = 0, 1, 2, 4, 10, 11
PAR_LEN = 12


@njit(cache=True, nogil=True)
def plan_reference(tick: np.ndarray, plan: RefPlan, st: RefState, ref: RefOut) -> None:
    """Copy plan sample ``k`` into the QP references; heights are lifted by the ground [m]."""
    k = int(tick[TICK_K])
    ground = tick[TICK_GROUND]
    arm = plan.arm
    for j in range(2):
        ref.arm_pos[j] = arm[k, 0, j]
        ref.arm_vel[j] = arm[k, 1, j]
        ref.arm_acc[j] = arm[k, 2, j]
    for a in range(3):
        ref.com_pos[a] = plan.com_pos[k, a]
        ref.com_vel[a] = plan.com_vel[k, a]
        ref.com_acc[a] = plan.com_acc[k, a]
        for i in range(2):
            ref.foot_pos[i, a] = plan.foot_pos[k, i, a]
            ref.foot_vel[i, a] = plan.foot_vel[k, i, a]
            ref.foot_acc[i, a] = plan.foot_acc[k, i, a]
    ref.com_pos[2] += ground
    ref.foot_pos[0, 2] += ground
    ref.foot_pos[1, 2] += ground
    st.contact[0] = plan.ramp[k, 0]
    st.contact[1] = plan.ramp[k, 1]


@njit(cache=True, nogil=True)
def ground_follow(tick: np.ndarray, par: np.ndarray, plan: RefPlan, sensed: RefSensed) -> None:
    """One filter step of the ground height ``tick[TICK_GROUND]`` toward the loaded stance
    soles' height [m] (a sole counts above ``par[PAR_FORCE]``; filter ``par[PAR_ALPHA]``)."""
    k = int(tick[TICK_K])
    ground = tick[TICK_GROUND]
    force_min = par[PAR_FORCE]
    wrench, sole_pos = sensed.wrench, sensed.sole_pos
    planned = plan.contact
    w0 = wrench[0, 2] if (planned[k, 0] and wrench[0, 2] > force_min) else 0.0
    w1 = wrench[1, 2] if (planned[k, 1] and wrench[1, 2] > force_min) else 0.0
    tot = w0 + w1
    if tot <= 0.0:
        return
    target = (w0 * sole_pos[0, 2] + w1 * sole_pos[1, 2]) / tot
    tick[TICK_GROUND] = ground + par[PAR_ALPHA] * (target - ground)


@njit(cache=True, nogil=True)
def slope_follow(
    tick: np.ndarray, par: np.ndarray, plan: RefPlan, sensed: RefSensed, st: RefState,
    ref: RefOut,
) -> None:  # fmt: skip
    """Slope following: height references on the sensed ground plane instead of a level one.

    The ground slope along x is read from the loaded stance soles' orientation (the sole
    x axis' rise over run, force-weighted, low-passed with ``par[PAR_ALPHA]``), and the
    stance x likewise (``st.slope``). The CoM's and the feet's height references then get
    ``s (x - x_stance)`` (with their velocities and accelerations), where ``s`` is the slope
    faded in between the deadband's angles ``par[PAR_BAND:PAR_BAND + 2]`` (0 on flat
    ground, nothing changes).
    """
    k = int(tick[TICK_K])
    force_min = par[PAR_FORCE]
    alpha = par[PAR_ALPHA]
    b0 = par[PAR_BAND]
    b1 = par[PAR_BAND + 1]
    wrench, sole_pos, sole_rot = sensed
    planned = plan.contact
    state = st.slope
    w0 = wrench[0, 2] if (planned[k, 0] and wrench[0, 2] > force_min) else 0.0
    w1 = wrench[1, 2] if (planned[k, 1] and wrench[1, 2] > force_min) else 0.0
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
    if ang <= b0:
        return
    if ang < b1:
        s *= (ang - b0) / (b1 - b0)
    com_pos, com_vel, com_acc = ref.com_pos, ref.com_vel, ref.com_acc
    foot_pos, foot_vel, foot_acc = ref.foot_pos, ref.foot_vel, ref.foot_acc
    com_pos[2] += s * (com_pos[0] - state[1])
    com_vel[2] += s * com_vel[0]
    com_acc[2] += s * com_acc[0]
    for i in range(2):
        foot_pos[i, 2] += s * (foot_pos[i, 0] - state[1])
        foot_vel[i, 2] += s * foot_vel[i, 0]
        foot_acc[i, 2] += s * foot_acc[i, 0]


@njit(cache=True, nogil=True)
def touchdown_logic(
    tick: np.ndarray, par: np.ndarray, plan: RefPlan, sensed: RefSensed, st: RefState,
    ref: RefOut,
) -> None:  # fmt: skip
    """Early and late touch-downs (the reference stage's rules, per foot).

    With ``p = par[PAR_TD : PAR_TD + 6]``: early (a step up): a swinging foot past ``p[0]`` of its
    swing whose F/T sees more than ``p[1]`` is held where it landed, its contact ramping
    in over ``p[2]``, until its planned contact has fully ramped in. Late (a step down): a
    foot whose planned contact begins while its F/T sees less than ``p[5] p[1]`` keeps
    descending at ``p[3]`` for at most ``p[4]`` [s].
    """
    k = int(tick[TICK_K])
    t = tick[TICK_T]
    early_s, f_td, ramp_s, late_v = par[PAR_TD], par[PAR_TD + 1], par[PAR_TD + 2], par[PAR_TD + 3]
    late_wait, late_frac = par[PAR_TD + 4], par[PAR_TD + 5]
    wrench, sole_pos = sensed.wrench, sensed.sole_pos
    plan_contact, swing_s, contact_ramp = plan.contact, plan.swing_s, plan.ramp
    contact, early, hold, td_time, late_start = (
        st.contact, st.early, st.hold, st.td_time, st.late_start
    )
    foot_pos, foot_vel, foot_acc = ref.foot_pos, ref.foot_vel, ref.foot_acc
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
        ref.contact[i] = contact[i]
        ref.force_z[i] = plan.force_ref_z[k, i] * contact[i]


@njit(cache=True, nogil=True)
def reference_tick(
    tick: np.ndarray, par: np.ndarray, plan: RefPlan, sensed: RefSensed, st: RefState,
    ref: RefOut,
) -> None:  # fmt: skip
    """The stage's tick in one call (the bundles are unboxed once): ground following (if
    on), the plan lookup, slope following (if on), the touch-down rules."""
    if par[PAR_GROUND_ON] != 0.0:
        ground_follow(tick, par, plan, sensed)
    plan_reference(tick, plan, st, ref)
    if par[PAR_SLOPE_ON] != 0.0:
        slope_follow(tick, par, plan, sensed, st, ref)
    touchdown_logic(tick, par, plan, sensed, st, ref)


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
        self._ground_alpha = cfg.dt / (cfg.dt + self.ground_tau_s)
        band = ad.slope_follow.deadband_deg
        self._slope_band = None if band is None else np.radians(np.asarray(band, dtype=float))
        self._slope = np.zeros(2)
        # The kernels' parameters (see PAR_*) and per-tick scalars k, t, ground (TICK_*).
        self._par = np.zeros(PAR_LEN)
        self._par[PAR_GROUND_ON] = 1.0 if self.ground_tau_s > 0.0 else 0.0
        self._par[PAR_SLOPE_ON] = 0.0 if self._slope_band is None else 1.0
        self._par[PAR_FORCE] = self.force_n
        self._par[PAR_ALPHA] = self._ground_alpha
        if self._slope_band is not None:
            self._par[PAR_BAND : PAR_BAND + 2] = self._slope_band
        self._par[PAR_TD : PAR_TD + 6] = [
            td.early_swing_frac,
            td.force_n,
            cfg.gait.contact_ramp_s,
            td.late_speed_mps,
            td.late_wait_s,
            td.late_force_frac,
        ]
        self._tick = np.zeros(3)
        self._state = RefState(
            self.contact, self._slope, self._early, self._hold, self._td_time, self._late_start
        )
        self._out = RefOut(
            ref.com_pos, ref.com_vel, ref.com_acc, ref.foot_pos, ref.foot_vel, ref.foot_acc,
            ref.arm_pos, ref.arm_vel, ref.arm_acc, ref.contact, ref.force_z,
        )  # fmt: skip
        self._plan_src: WalkPlan | None = None
        self._est_src: StateEstimator | None = None

    @property
    def ground(self) -> float:
        """The followed ground height [m]."""
        return float(self._tick[TICK_GROUND])

    def reset(
        self, plan: WalkPlan, contact_ramp: np.ndarray, est: StateEstimator, arm0: np.ndarray
    ) -> None:
        """New episode: ``contact_ramp`` (n, 2) of the plan, ``arm0`` the arms' initial
        angles (2,) [rad]; the ground starts at the mean sole height."""
        ref = self.ref
        self._contact_ramp = contact_ramp
        self._tick[TICK_GROUND] = est.sole_pos[:, 2].mean()
        self._slope[0] = 0.0
        self._slope[1] = float(np.mean(est.sole_pos[:, 0]))
        ref.base_rot[:] = np.eye(3)
        ref.arm_pos[:] = arm0
        self._arm0 = ref.arm_pos.copy()
        self._arm_ref = self._arm_table(plan)
        for i in range(2):
            ref.foot_rot[i] = np.eye(3)
        self._early[:] = False
        self._late_start[:] = np.nan
        self._bind(plan, est)

    def _arm_table(self, plan: WalkPlan) -> np.ndarray:
        """The arm swing reference (n, 3, 2) (position, velocity, acceleration) from the
        planned feet: ``arm0 + g (x_R - x_L) (1, -1)`` and its rates."""
        g = self.arm_gain
        fp, fv, fa = plan.foot_pos, plan.foot_vel, plan.foot_acc
        sep = fp[:, 0, 0] - fp[:, 1, 0]
        sep -= sep[0]
        sgn = np.array([1.0, -1.0])
        # (n, 3, 2): arm0 + g sep sgn, g (v_R - v_L) sgn, g (a_R - a_L) sgn, in place
        arm = np.empty((sep.shape[0], 3, 2))
        for i, d in enumerate((sep, fv[:, 0, 0] - fv[:, 1, 0], fa[:, 0, 0] - fa[:, 1, 0])):
            np.multiply(g, d[:, None], out=arm[:, i])
            np.multiply(arm[:, i], sgn, out=arm[:, i])
        np.add(self._arm0, arm[:, 0], out=arm[:, 0])
        return arm

    def follow(self, plan: WalkPlan, contact_ramp: np.ndarray) -> None:
        """The planner replaced its plan (a longer one, :class:`SteppingPlanner`'s recovery
        from standing): its contact ramps and the arm table of its feet from here on."""
        self._contact_ramp = contact_ramp
        self._arm_ref = self._arm_table(plan)
        self._plan_src = None  # rebound at the next step

    def _bind(self, plan: WalkPlan, est: StateEstimator) -> None:
        """The bundles of ``plan``'s tables and ``est``'s arrays and the kernels bound to
        them (at reset, and again when the planner replaces the plan)."""
        self._plan_src, self._est_src = plan, est
        self._plan = RefPlan(
            plan.com_pos, plan.com_vel, plan.com_acc, plan.foot_pos, plan.foot_vel,
            plan.foot_acc, plan.contact, plan.swing_s, self._contact_ramp, plan.force_ref_z,
            self._arm_ref,
        )  # fmt: skip
        self._sensed = RefSensed(est.wrench, est.sole_pos, est.sole_rot)
        self._args = (self._tick, self._par, self._plan, self._sensed, self._state, self._out)
        self._reference_tick = bind(reference_tick, *self._args)

    def step(self, k: int, t: float, plan: WalkPlan, est: StateEstimator) -> None:
        """One tick: plan sample ``k`` at time ``t`` [s]."""
        if plan is not self._plan_src or est is not self._est_src:
            self._bind(plan, est)
        tick = self._tick
        tick[TICK_K] = k
        tick[TICK_T] = t
        self._reference_tick(*self._args)
