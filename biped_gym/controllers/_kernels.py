"""Compiled (Numba) kernels of the controller's 1 kHz orchestration (references, touch-down
logic, bookkeeping).

Each kernel writes into preallocated arrays and allocates nothing. The kernels of the
controller's parts live beside them: :mod:`~biped_gym.controllers.wbc_kernels`,
:mod:`~biped_gym.controllers.dynamics_kernels`, :mod:`~biped_gym.controllers.estimator_kernels`,
:mod:`~biped_gym.controllers.zmp_mpc_kernels`.

Kernels are compiled on first use and cached on disk (``cache=True``), so a
new process pays the compile time (a few seconds) only once per installation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NV = 18
NA = 12

#: With Numba 0.68 every call to an njit function of exactly this many positional
#: arguments leaked about 200 B (measured with tracemalloc; 19 and 21 did not). The
#: per-tick tracemalloc test of ``tests/test_policy.py`` would see such a leak.
LEAKY_ARG_COUNT = 20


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

    (21 arguments: see :data:`LEAKY_ARG_COUNT`.)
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
def cop_reference(
    zmp_ref: np.ndarray,  # (2,) world xy
    sole_pos: np.ndarray,  # (2, 3)
    sole_rot: np.ndarray,  # (2, 3, 3)
    box: np.ndarray,  # x_min, x_max, y_min, y_max in the sole frame [m]
    cop: np.ndarray,  # out (2, 2)
) -> None:
    """The reference ZMP seen from each sole frame (z = 0 offset), clamped to ``box``."""
    for i in range(2):
        dx = zmp_ref[0] - sole_pos[i, 0]
        dy = zmp_ref[1] - sole_pos[i, 1]
        R = sole_rot[i]  # noqa: N806
        cx = R[0, 0] * dx + R[1, 0] * dy
        cy = R[0, 1] * dx + R[1, 1] * dy
        cop[i, 0] = min(max(cx, box[0]), box[1])
        cop[i, 1] = min(max(cy, box[2]), box[3])


#: Columns of the controller's packed per-tick float diagnostics (see ``finish_tick``).
DIAG_COLUMNS = {
    "t": (0, 1),
    "qp_time_s": (1, 2),
    "com_ref": (2, 5),
    "com_est": (5, 8),
    "zmp_ref": (8, 10),
    "zmp_meas": (10, 12),
    "contact": (12, 14),
    "mpc_dx": (14, 16),
    "tick_time_s": (16, 21),
}
DIAG_WIDTH = 21


@njit(cache=True, nogil=True)
def finish_tick(
    j: int,
    tau: np.ndarray,  # (12,) [N*m]
    tau_max: np.ndarray,  # (12,)
    action: np.ndarray,  # out (12,) float32 normalised torques
    stamps: np.ndarray,  # (5,) perf_counter at t0..t4 [s]
    solve_s: float,  # QP solve time [s]
    timing_sum: np.ndarray,  # in/out (5,) per-stage sums [s]
    diag: np.ndarray,  # out (n, DIAG_WIDTH) packed per-tick diagnostics
    t: float,
    com_ref: np.ndarray,
    com_est: np.ndarray,
    zmp_ref: np.ndarray,
    zmp_meas: np.ndarray,
    contact: np.ndarray,
) -> None:
    """Normalise and clip the torques, accumulate stage times, write diagnostics row ``j``."""
    for r in range(NA):
        action[r] = min(max(tau[r] / tau_max[r], -1.0), 1.0)
    row = diag[j]
    row[16] = stamps[1] - stamps[0]  # estimation
    row[17] = stamps[2] - stamps[1]  # planner
    row[18] = stamps[3] - stamps[2]  # mpc
    row[19] = (stamps[4] - stamps[3]) - solve_s  # qp build
    row[20] = solve_s
    for s in range(5):
        timing_sum[s] += row[16 + s]
    row[0] = t
    row[1] = solve_s
    for a in range(3):
        row[2 + a] = com_ref[a]
        row[5 + a] = com_est[a]
    for a in range(2):
        row[8 + a] = zmp_ref[a]
        row[10 + a] = zmp_meas[a]
        row[12 + a] = contact[a]


@njit(cache=True, nogil=True)
def soles_disagree(
    wrench: np.ndarray,  # (2, 6) measured sole wrenches
    sole_pos: np.ndarray,  # (2, 3) estimated sole positions [m]
    sole_rot: np.ndarray,  # (2, 3, 3) estimated sole orientations
    f_min: float,  # both normal forces above this [N]
    cos_tilt: float,  # cosine of the largest relative tilt of the two soles
    dz_max: float,  # largest height difference of the two soles [m]
) -> bool:
    """Whether two loaded soles stand on different ground: both F/T normal forces exceed
    ``f_min`` and the soles are tilted against each other by more than ``acos(cos_tilt)``
    or stand more than ``dz_max`` apart in height."""
    if wrench[0, 2] <= f_min or wrench[1, 2] <= f_min:
        return False
    tr = 0.0  # trace(R0^T R1) = 1 + 2 cos(relative angle)
    for a in range(3):
        for b in range(3):
            tr += sole_rot[0, a, b] * sole_rot[1, a, b]
    return 0.5 * (tr - 1.0) < cos_tilt or abs(sole_pos[0, 2] - sole_pos[1, 2]) > dz_max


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
def zmp_error(
    zmp_ref: np.ndarray,  # (2,) planned ZMP [m]
    zmp_ref_lag: np.ndarray,  # in/out (2,) the reference through the sensor lag
    alpha: float,  # lag filter coefficient
    zmp_meas: np.ndarray,  # (2,) measured ZMP (NaN without contact force)
    err: np.ndarray,  # out (2,) measured minus lagged reference
) -> bool:
    """Lag the reference like the F/T sensors; True when the measured ZMP is finite."""
    for a in range(2):
        zmp_ref_lag[a] += alpha * (zmp_ref[a] - zmp_ref_lag[a])
        err[a] = zmp_meas[a] - zmp_ref_lag[a]
    return math.isfinite(zmp_meas[0]) and math.isfinite(zmp_meas[1])


@njit(cache=True, nogil=True)
def add_com_offsets(
    dx: np.ndarray,  # (2,) [m]
    dv: np.ndarray,  # (2,) [m/s]
    da: np.ndarray,  # (2,) [m/s^2]
    com_pos: np.ndarray,  # in/out (3,)
    com_vel: np.ndarray,
    com_acc: np.ndarray,
    log: np.ndarray,  # out (2,) diagnostics row for dx
) -> None:
    """Add the MPC's CoM offsets to the reference (x, y)."""
    for a in range(2):
        com_pos[a] += dx[a]
        com_vel[a] += dv[a]
        com_acc[a] += da[a]
        log[a] = dx[a]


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
    par: np.ndarray,  # early swing fraction, touch-down force [N], ramp [s], late speed [m/s]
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
    """Early and late touch-downs (:meth:`WBCController.step`'s rules, per foot).

    Early (a step up): a swinging foot past ``par[0]`` of its swing whose F/T sees more
    than ``par[1]`` is held where it landed, its contact ramping in over ``par[2]``,
    until its planned contact has fully ramped in. Late (a step down): a foot whose
    planned contact begins while its F/T sees less than 0.3 ``par[1]`` keeps descending
    at ``par[3]`` for at most 0.3 s.
    """
    early_s, f_td, ramp_s, late_v = par[0], par[1], par[2], par[3]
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
        if contact[i] < 1.0 and fz < 0.3 * f_td and swing_s[max(k - 1, 0)] >= 0:
            if math.isnan(late_start[i]):
                late_start[i] = t
            dt_late = t - late_start[i]
            foot_pos[i, 2] -= late_v * dt_late
            foot_vel[i, 2] = -late_v
            contact[i] = 0.0
            if dt_late > 0.3:
                late_start[i] = math.nan
            continue
        late_start[i] = math.nan
    for i in range(2):
        ref_contact[i] = contact[i]
        force_z[i] = force_ref_z[k, i] * contact[i]
