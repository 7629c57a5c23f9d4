"""Compiled (Numba) kernels of the 1 kHz hot loop.

Each kernel writes into preallocated arrays and allocates nothing. The plain
NumPy code they replace stays in the package as the reference
(:meth:`biped_gym.controllers.wbc.WholeBodyQP.build_reference`), and
``tests/test_wbc.py`` checks that both builds agree to 1e-10 on recorded
states, so speed work cannot change behaviour.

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
#: arguments leaked about 200 B (measured with tracemalloc; 19 and 21 did not). No kernel
#: here takes this many (``tests/test_wbc.py`` checks).
LEAKY_ARG_COUNT = 20


@njit(cache=True, nogil=True)
def log3(R: np.ndarray, out: np.ndarray) -> None:  # noqa: N803 (rotation matrix)
    """Rotation vector ``log(R)`` [rad] of a 3x3 rotation matrix, written to ``out`` (3,).

    A series near the identity, ``theta / sin(theta) * vee(R - R^T) / 2`` in between,
    and near pi the axis from the symmetric part (matches ``pinocchio.log3`` to 1e-9
    in the tests, angles up to pi - 1e-6; below 1e-3 rad to 1e-12 of the angle).
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cos_t = 0.5 * (tr - 1.0)
    wx = 0.5 * (R[2, 1] - R[1, 2])
    wy = 0.5 * (R[0, 2] - R[2, 0])
    wz = 0.5 * (R[1, 0] - R[0, 1])
    if cos_t >= 1.0 - 1e-12:
        # theta ~ 0: log = (1 + theta^2/6) * vee(R - R^T)/2 with sin(theta) ~ |w|
        s2 = wx * wx + wy * wy + wz * wz
        f = 1.0 + s2 / 6.0
        out[0] = f * wx
        out[1] = f * wy
        out[2] = f * wz
        return
    theta = math.acos(max(-1.0, min(1.0, cos_t)))
    if cos_t < 0.0 and math.sin(theta) < 1e-4:
        # theta ~ pi: the axis from the symmetric part, R + R^T = 2 cos I + 2 (1 - cos) a a^T
        d = 1.0 - cos_t
        ax = math.sqrt(max(0.0, (R[0, 0] - cos_t) / d))
        ay = math.sqrt(max(0.0, (R[1, 1] - cos_t) / d))
        az = math.sqrt(max(0.0, (R[2, 2] - cos_t) / d))
        if ax >= ay and ax >= az:
            if wx < 0.0:
                ax = -ax
            ay = (R[0, 1] + R[1, 0]) / (2.0 * d * ax)
            az = (R[0, 2] + R[2, 0]) / (2.0 * d * ax)
        elif ay >= az:
            if wy < 0.0:
                ay = -ay
            ax = (R[0, 1] + R[1, 0]) / (2.0 * d * ay)
            az = (R[1, 2] + R[2, 1]) / (2.0 * d * ay)
        else:
            if wz < 0.0:
                az = -az
            ax = (R[0, 2] + R[2, 0]) / (2.0 * d * az)
            ay = (R[1, 2] + R[2, 1]) / (2.0 * d * az)
        out[0] = theta * ax
        out[1] = theta * ay
        out[2] = theta * az
        return
    f = theta / math.sin(theta)
    out[0] = f * wx
    out[1] = f * wy
    out[2] = f * wz


@njit(cache=True, nogil=True)
def _mat_t_vec3(R: np.ndarray, a: np.ndarray, out: np.ndarray) -> None:  # noqa: N803
    """out = R^T a for 3x3 R."""
    for i in range(3):
        out[i] = R[0, i] * a[0] + R[1, i] * a[1] + R[2, i] * a[2]


@njit(cache=True, nogil=True)
def build_wbc_qp(
    M: np.ndarray,  # noqa: N803 (18, 18) full
    h: np.ndarray,  # (18,)
    v: np.ndarray,  # (18,)
    J_sole: np.ndarray,  # noqa: N803 (2, 6, 18) LOCAL_WORLD_ALIGNED
    J_local: np.ndarray,  # noqa: N803 (2, 6, 18) sole frame
    dJv_sole: np.ndarray,  # noqa: N803 (2, 6)
    sole_pos: np.ndarray,  # (2, 3)
    sole_rot: np.ndarray,  # (2, 3, 3)
    J_com: np.ndarray,  # noqa: N803 (3, 18)
    dJv_com: np.ndarray,  # noqa: N803 (3,)
    com: np.ndarray,
    com_vel: np.ndarray,
    J_base: np.ndarray,  # noqa: N803 (3, 18) base angular
    dJv_base: np.ndarray,  # noqa: N803 (3,)
    base_rot: np.ndarray,  # (3, 3)
    r_com_pos: np.ndarray,  # reference (3,)
    r_com_vel: np.ndarray,
    r_com_acc: np.ndarray,
    r_foot_pos: np.ndarray,  # (2, 3)
    r_foot_vel: np.ndarray,
    r_foot_acc: np.ndarray,
    r_foot_rot: np.ndarray,  # (2, 3, 3)
    r_base_rot: np.ndarray,  # (3, 3)
    r_arm_pos: np.ndarray,  # (2,)
    r_arm_vel: np.ndarray,  # (2,)
    r_arm_acc: np.ndarray,  # (2,)
    r_contact: np.ndarray,  # (2,)
    r_cop: np.ndarray,  # (2, 2)
    r_force_z: np.ndarray,  # (2,)
    q_arm: np.ndarray,
    v_arm: np.ndarray,
    gains: np.ndarray,  # packed, see WholeBodyQP._pack_gains
    reg: np.ndarray,  # (30,)
    tau_max: np.ndarray,  # (12,)
    wrench_ub: np.ndarray,  # (6,)
    qdd_max: float,
    A_dense: np.ndarray,  # noqa: N803 scratch (27, 18)
    b_dense: np.ndarray,  # scratch (27,)
    w_dense: np.ndarray,  # scratch (27,)
    err: np.ndarray,  # scratch (3,)
    rot: np.ndarray,  # scratch (3, 3)
    H: np.ndarray,  # noqa: N803 out (30, 30)
    g: np.ndarray,  # out (30,)
    A_eq: np.ndarray,  # noqa: N803 out (6, 30)
    b_eq: np.ndarray,  # out (6,)
    G: np.ndarray,  # noqa: N803 out (32, 30): rows 0..11 written, the rest constant
    h_l: np.ndarray,  # out (32,): entries 0..11 written
    h_u: np.ndarray,
    x_l: np.ndarray,  # out (30,)
    x_u: np.ndarray,
) -> None:
    """Write the whole-body QP of :class:`~biped_gym.controllers.wbc.WholeBodyQP` in place.

    Same numbers as ``WholeBodyQP.build_reference`` (the NumPy build), with the
    cost assembled row by row: ``H = sum w^2 a^T a + diag(reg)``, ``g = -sum w^2 a b``.
    """
    # ---- packed gains
    w_cf = gains[0]
    w_base = gains[7]
    w_fr = gains[14]
    w_arm = gains[21]
    w_zmp = gains[26]
    w_force = gains[27]
    w_contact = gains[28]
    # ---- dynamics rows: equality (floating base) and torque rows
    for r in range(6):
        for c in range(NV):
            A_eq[r, c] = M[r, c]
        b_eq[r] = -h[r]
    for r in range(NA):
        for c in range(NV):
            G[r, c] = M[6 + r, c]
        h_u[r] = tau_max[r] - h[6 + r]
        h_l[r] = -tau_max[r] - h[6 + r]
    for i in range(2):
        c0 = NV + 6 * i
        for k in range(6):
            for r in range(6):
                A_eq[r, c0 + k] = -J_local[i, k, r]
            for r in range(NA):
                G[r, c0 + k] = -J_local[i, k, 6 + r]
    # ---- dense task rows on qdd (27 x 18)
    row = 0
    # COM -> foot (3 rows per foot)
    for i in range(2):
        for a in range(3):
            s = 0.0
            for c in range(NV):
                A_dense[row + a, c] = J_sole[i, a, c] - J_com[a, c]
                s += J_sole[i, a, c] * v[c]
            pd = s - com_vel[a]
            pp = sole_pos[i, a] - com[a]
            p_ref = r_foot_pos[i, a] - r_com_pos[a]
            v_ref = r_foot_vel[i, a] - r_com_vel[a]
            a_ref = r_foot_acc[i, a] - r_com_acc[a]
            acc = gains[1 + a] * (p_ref - pp) + gains[4 + a] * (v_ref - pd) + a_ref
            b_dense[row + a] = acc - (dJv_sole[i, a] - dJv_com[a])
            w_dense[row + a] = w_cf
        row += 3
    # stance-foot zero acceleration (6 rows per foot)
    for i in range(2):
        for a in range(6):
            for c in range(NV):
                A_dense[row + a, c] = J_sole[i, a, c]
            b_dense[row + a] = -dJv_sole[i, a]
            w_dense[row + a] = w_contact * r_contact[i]
        row += 6
    # base orientation: err = log3(R_ref R^T)
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(3):
                s += r_base_rot[a, k] * base_rot[b, k]
            rot[a, b] = s
    log3(rot, err)
    for a in range(3):
        s = 0.0
        for c in range(NV):
            A_dense[row + a, c] = J_base[a, c]
            s += J_base[a, c] * v[c]
        b_dense[row + a] = gains[8 + a] * err[a] - gains[11 + a] * s - dJv_base[a]
        w_dense[row + a] = w_base * gains[29 + a]
    row += 3
    # swing-foot orientation
    for i in range(2):
        for a in range(3):
            for b in range(3):
                s = 0.0
                for k in range(3):
                    s += r_foot_rot[i, a, k] * sole_rot[i, b, k]
                rot[a, b] = s
        log3(rot, err)
        for a in range(3):
            s = 0.0
            for c in range(NV):
                A_dense[row + a, c] = J_sole[i, 3 + a, c]
                s += J_sole[i, 3 + a, c] * v[c]
            b_dense[row + a] = gains[15 + a] * err[a] - gains[18 + a] * s - dJv_sole[i, 3 + a]
            w_dense[row + a] = w_fr * (1.0 - r_contact[i])
        row += 3
    # ---- cost: H = sum w^2 a^T a + diag(reg), g = -sum w^2 a b
    nx = H.shape[0]
    for a in range(nx):
        for b in range(nx):
            H[a, b] = 0.0
        g[a] = 0.0
    n_dense = row
    for r in range(n_dense):
        w2 = w_dense[r] * w_dense[r]
        if w2 == 0.0:
            continue
        for a in range(NV):
            ar = A_dense[r, a]
            if ar == 0.0:
                continue
            wa = w2 * ar
            g[a] -= wa * b_dense[r]
            for b in range(a, NV):
                H[a, b] += wa * A_dense[r, b]
    # arms: rows on qdd[16], qdd[17]
    w2 = w_arm * w_arm
    for k in range(2):
        b_arm = (
            r_arm_acc[k]
            + gains[22 + k] * (r_arm_pos[k] - q_arm[k])
            + gains[24 + k] * (r_arm_vel[k] - v_arm[k])
        )
        H[NV - 2 + k, NV - 2 + k] += w2
        g[NV - 2 + k] -= w2 * b_arm
    # ZMP rows (b = 0): p*_x Fz + My and p*_y Fz - Mx, per foot
    for i in range(2):
        c0 = NV + 6 * i
        w2 = (w_zmp * r_contact[i]) ** 2
        px = r_cop[i, 0]
        py = r_cop[i, 1]
        # row 0: a[c0+2] = px, a[c0+4] = 1 ; row 1: a[c0+2] = py, a[c0+3] = -1
        H[c0 + 2, c0 + 2] += w2 * (px * px + py * py)
        H[c0 + 2, c0 + 4] += w2 * px
        H[c0 + 4, c0 + 4] += w2
        H[c0 + 2, c0 + 3] += -w2 * py
        H[c0 + 3, c0 + 3] += w2
    # force reference rows: identity on the wrenches, b = [0 0 Fz_ref 0 0 0]
    w2 = w_force * w_force
    for k in range(12):
        H[NV + k, NV + k] += w2
    g[NV + 2] -= w2 * r_force_z[0]
    g[NV + 8] -= w2 * r_force_z[1]
    for a in range(nx):
        H[a, a] += reg[a]
        for b in range(a + 1, nx):
            H[b, a] = H[a, b]
    # ---- bounds
    for c in range(NV):
        x_l[c] = -qdd_max
        x_u[c] = qdd_max
    for i in range(2):
        c0 = NV + 6 * i
        s = r_contact[i]
        for k in range(6):
            x_u[c0 + k] = wrench_ub[k] * s
            x_l[c0 + k] = wrench_ub[k] * (-s)
        x_l[c0 + 2] = 0.0


@njit(cache=True, nogil=True)
def wbc_torques(
    x_sol: np.ndarray,
    M: np.ndarray,  # noqa: N803
    h: np.ndarray,
    J_local: np.ndarray,  # noqa: N803
    x: np.ndarray,
    tau_max: np.ndarray,
    tau: np.ndarray,
) -> bool:
    """Accept a QP solution: False if ``x_sol`` has a non-finite entry (nothing written).

    Otherwise ``x = x_sol`` and tau = M_a qdd + h_a - sum_i J_{a,i}^T w_i, clipped to
    +-tau_max [N*m], in place, and True.
    """
    for c in range(x_sol.size):
        if not math.isfinite(x_sol[c]):
            return False
    x[:] = x_sol
    for r in range(NA):
        s = h[6 + r]
        for c in range(NV):
            s += M[6 + r, c] * x[c]
        for i in range(2):
            c0 = NV + 6 * i
            for k in range(6):
                s -= J_local[i, k, 6 + r] * x[c0 + k]
        tau[r] = min(max(s, -tau_max[r]), tau_max[r])
    return True


@njit(cache=True, nogil=True)
def estimator_pre(
    quat_obs: np.ndarray,  # (4,) w x y z
    joint_pos: np.ndarray,  # (12,)
    joint_vel_obs: np.ndarray,  # (12,)
    gyro: np.ndarray,  # (3,)
    a_jv: float,
    quat: np.ndarray,  # out (4,) normalised, w x y z
    joint_vel: np.ndarray,  # in/out (12,) low-passed encoder velocities
    qk: np.ndarray,  # out (19,) Pinocchio q with the base at the origin
    vk: np.ndarray,  # out (18,) Pinocchio v with zero base linear velocity
) -> None:
    """Normalise the IMU quaternion, low-pass the joint velocities, fill the kinematics state."""
    nrm = math.sqrt(quat_obs[0] ** 2 + quat_obs[1] ** 2 + quat_obs[2] ** 2 + quat_obs[3] ** 2)
    for k in range(4):
        quat[k] = quat_obs[k] / nrm
    for k in range(NA):
        joint_vel[k] += a_jv * (joint_vel_obs[k] - joint_vel[k])
    for k in range(3):
        qk[k] = 0.0
        vk[k] = 0.0
        vk[3 + k] = gyro[k]
    qk[3] = quat[1]
    qk[4] = quat[2]
    qk[5] = quat[3]
    qk[6] = quat[0]
    for k in range(NA):
        qk[7 + k] = joint_pos[k]
        vk[6 + k] = joint_vel[k]


@njit(cache=True, nogil=True)
def estimator_post(
    quat: np.ndarray,  # (4,) normalised, w x y z
    joint_pos: np.ndarray,  # (12,)
    gyro: np.ndarray,  # (3,)
    ft_right: np.ndarray,  # (6,)
    ft_left: np.ndarray,  # (6,)
    joint_vel: np.ndarray,  # (12,) low-passed
    r: np.ndarray,  # (2, 3) sole positions relative to the base, world axes
    u: np.ndarray,  # (2, 3) sole velocities relative to the base
    sole_rot: np.ndarray,  # (2, 3, 3)
    base_rot: np.ndarray,  # (3, 3)
    params: np.ndarray,  # a_bv, contact_force_lo, contact_force_hi, dt
    zmp_min: float,  # below this total normal force there is no ZMP [N]
    wrench: np.ndarray,  # out (2, 6)
    contact: np.ndarray,  # out (2,)
    anchor: np.ndarray,  # in/out (2, 3)
    base_pos: np.ndarray,  # in/out (3,)
    base_vel: np.ndarray,  # in/out (3,) world frame
    sole_pos: np.ndarray,  # out (2, 3)
    q: np.ndarray,  # out (19,)
    v: np.ndarray,  # out (18,)
    zmp: np.ndarray,  # out (2,), NaN without enough normal force
) -> None:
    """Contact weights, leg odometry, the Pinocchio state and the measured ZMP.

    The plain NumPy version of the same steps is ``StateEstimator.update_reference``.
    (21 arguments: see :data:`LEAKY_ARG_COUNT`.)
    """
    a_bv = params[0]
    f_lo = params[1]
    f_hi = params[2]
    dt = params[3]
    for k in range(6):
        wrench[0, k] = ft_right[k]
        wrench[1, k] = ft_left[k]
    for i in range(2):
        c = (wrench[i, 2] - f_lo) / (f_hi - f_lo)
        contact[i] = min(max(c, 0.0), 1.0)
    cs = contact[0] + contact[1]
    if cs > 1e-6:
        w0 = contact[0] / cs
        w1 = contact[1] / cs
        for k in range(3):
            base_pos[k] = w0 * (anchor[0, k] - r[0, k]) + w1 * (anchor[1, k] - r[1, k])
            vel = -(w0 * u[0, k] + w1 * u[1, k])
            base_vel[k] += a_bv * (vel - base_vel[k])
    else:  # ballistic: no foot on the ground
        base_vel[2] -= 9.81 * dt
        for k in range(3):
            base_pos[k] += base_vel[k] * dt
    for i in range(2):
        if contact[i] < 0.5:
            for k in range(3):
                anchor[i, k] = base_pos[k] + r[i, k]
    for i in range(2):
        for k in range(3):
            sole_pos[i, k] = base_pos[k] + r[i, k]
    for k in range(3):
        q[k] = base_pos[k]
    q[3] = quat[1]
    q[4] = quat[2]
    q[5] = quat[3]
    q[6] = quat[0]
    for k in range(NA):
        q[7 + k] = joint_pos[k]
        v[6 + k] = joint_vel[k]
    for k in range(3):
        bv = base_vel
        v[k] = base_rot[0, k] * bv[0] + base_rot[1, k] * bv[1] + base_rot[2, k] * bv[2]
        v[3 + k] = gyro[k]
    # measured ZMP (eq. 18 per foot, combined by normal force), world frame
    tot = 0.0
    zx = 0.0
    zy = 0.0
    for i in range(2):
        fz = wrench[i, 2]
        if fz > 1.0:
            cx = -wrench[i, 4] / fz
            cy = wrench[i, 3] / fz
            R = sole_rot[i]  # noqa: N806
            px = sole_pos[i, 0] + R[0, 0] * cx + R[0, 1] * cy
            py = sole_pos[i, 1] + R[1, 0] * cx + R[1, 1] * cy
            zx += fz * px
            zy += fz * py
            tot += fz
    if tot > zmp_min:
        zmp[0] = zx / tot
        zmp[1] = zy / tot
    else:
        zmp[0] = np.nan
        zmp[1] = np.nan


def _finite_or(x: float, nan: float, big: float) -> float:
    """``x`` if finite, ``nan`` for NaN, ``±big`` for ±inf (as ``np.nan_to_num``)."""
    if x != x:
        return nan
    if x == math.inf:
        return big
    if x == -math.inf:
        return -big
    return x


_finite_or_jit = njit(cache=True, nogil=True)(_finite_or)


@njit(cache=True, nogil=True)
def mpc_prepare(
    zmp_error: np.ndarray,  # (2,)
    dx: np.ndarray,  # (2,)
    dxd: np.ndarray,  # (2,)
    zmp_ref: np.ndarray,  # (2,)
    zmp_lo: np.ndarray,  # (2,)
    zmp_hi: np.ndarray,  # (2,)
    F: np.ndarray,  # noqa: N803 (n, 3) linear-term map
    S: np.ndarray,  # noqa: N803 (n, 3) computed-ZMP map of x0
    KT: np.ndarray,  # noqa: N803 (3, n) minus the unconstrained gain, transposed
    M1T: np.ndarray,  # noqa: N803 (n, n) computed-ZMP map of U, transposed
    acc_bound: float,
    x0: np.ndarray,  # out (2, 3)
    lo_off: np.ndarray,  # out (2,)
    hi_off: np.ndarray,  # out (2,)
    c2: np.ndarray,  # out (2, n) linear term
    hl2: np.ndarray,  # out (2, n)
    hu2: np.ndarray,  # out (2, n)
    uu: np.ndarray,  # out (2, n) unconstrained minimiser
) -> int:
    """Condensed ZMP-MPC data for this tick, and the unconstrained minimiser.

    Returns 0 when the unconstrained minimiser satisfies every constraint (it is then
    the QP's optimum), 1 when the QP must be solved, 2 when an input was not finite
    (replaced by 0 / wide bounds; the caller uses its fallback).
    """
    n = F.shape[0]
    bad_in = False
    for ax in range(2):
        x0[ax, 0] = zmp_error[ax]
        x0[ax, 1] = dx[ax]
        x0[ax, 2] = dxd[ax]
        lo_off[ax] = zmp_lo[ax] - zmp_ref[ax]
        hi_off[ax] = zmp_hi[ax] - zmp_ref[ax]
        for k in range(3):
            if not math.isfinite(x0[ax, k]):
                bad_in = True
                x0[ax, k] = 0.0
        if not (math.isfinite(lo_off[ax]) and math.isfinite(hi_off[ax])):
            bad_in = True
            lo_off[ax] = _finite_or_jit(lo_off[ax], -1.0, 1e3)
            hi_off[ax] = _finite_or_jit(hi_off[ax], 1.0, 1e3)
    feasible = True
    for ax in range(2):
        for k in range(n):
            c = 0.0
            s = 0.0
            u = 0.0
            for j in range(3):
                c += F[k, j] * x0[ax, j]
                s += S[k, j] * x0[ax, j]
                u += x0[ax, j] * KT[j, k]
            c2[ax, k] = c
            lo = lo_off[ax] - s
            hi = hi_off[ax] - s
            if lo > hi:  # an inverted box would be infeasible: collapse it to its middle
                lo = hi = 0.5 * (lo + hi)
            hl2[ax, k] = lo
            hu2[ax, k] = hi
            uu[ax, k] = u
            if abs(u) > acc_bound:
                feasible = False
        for k in range(n):
            gz = 0.0
            for j in range(n):
                gz += uu[ax, j] * M1T[j, k]
            if gz < hl2[ax, k] or gz > hu2[ax, k]:
                feasible = False
    if bad_in:
        return 2
    return 0 if feasible else 1


@njit(cache=True, nogil=True)
def mpc_apply(
    sol: np.ndarray,  # (2, n) input sequence, or ignored when not use_sol
    use_sol: bool,
    last_solution: np.ndarray,  # out (2, n)
    u: np.ndarray,  # in/out (2,) applied input [m/s^2] (given when not use_sol)
    dx: np.ndarray,  # in/out (2,) CoM position offset [m]
    dxd: np.ndarray,  # in/out (2,) CoM velocity offset [m/s]
    dt: float,
    out_dx: np.ndarray,  # out (2,)
    out_dxd: np.ndarray,
    out_u: np.ndarray,
) -> None:
    """Store the solution, output this tick's offsets and integrate them over ``dt``."""
    n = last_solution.shape[1]
    for ax in range(2):
        if use_sol:
            for k in range(n):
                last_solution[ax, k] = sol[ax, k]
            u[ax] = sol[ax, 0]
        else:
            for k in range(n):
                last_solution[ax, k] = u[ax]
        out_dx[ax] = dx[ax]
        out_dxd[ax] = dxd[ax]
        out_u[ax] = u[ax]
        dx[ax] += dxd[ax] * dt + 0.5 * dt * dt * u[ax]
        dxd[ax] += dt * u[ax]


@njit(cache=True, nogil=True)
def frame_terms(
    J_sole: np.ndarray,  # noqa: N803 (2, 6, 18) LOCAL_WORLD_ALIGNED
    sole_rot: np.ndarray,  # (2, 3, 3)
    base_rot: np.ndarray,  # (3, 3)
    v: np.ndarray,  # (18,)
    J_local: np.ndarray,  # noqa: N803 out (2, 6, 18) sole-frame Jacobians
    sole_vel: np.ndarray,  # out (2, 6)
    J_base: np.ndarray,  # noqa: N803 out (3, 18) base angular Jacobian, world axes
) -> None:
    """Sole-frame Jacobians (R^T J), sole velocities (J v) and the base angular Jacobian.

    The free flyer's angular velocity ``v[3:6]`` is in the base frame, so the world-axes
    angular Jacobian of the base is ``[0, R_base, 0]``.
    """
    for i in range(2):
        R = sole_rot[i]  # noqa: N806
        for blk in range(2):
            o = 3 * blk
            for a in range(3):
                for c in range(NV):
                    J_local[i, o + a, c] = (
                        R[0, a] * J_sole[i, o, c]
                        + R[1, a] * J_sole[i, o + 1, c]
                        + R[2, a] * J_sole[i, o + 2, c]
                    )
        for r in range(6):
            s = 0.0
            for c in range(NV):
                s += J_sole[i, r, c] * v[c]
            sole_vel[i, r] = s
    for a in range(3):
        for c in range(NV):
            J_base[a, c] = 0.0
        for b in range(3):
            J_base[a, 3 + b] = base_rot[a, b]


@njit(cache=True, nogil=True)
def dynamics_extract(
    M_pin: np.ndarray,  # noqa: N803 (18, 18) Pinocchio's data.M (upper triangle)
    nle: np.ndarray,  # (18,) data.nle
    damping: np.ndarray,  # (18,)
    v: np.ndarray,  # (18,)
    Jcom_pin: np.ndarray,  # noqa: N803 (3, 18) data.Jcom
    com_pin: np.ndarray,  # (3,) data.com[0]
    vcom_pin: np.ndarray,  # (3,) data.vcom[0]
    acom_pin: np.ndarray,  # (3,) data.acom[0] (drift: computed with zero q̈)
    J_world: np.ndarray,  # noqa: N803 (6, 18) data.J: joint Jacobians, world frame at the origin
    masks: np.ndarray,  # (2, 18) 1 on the columns of each sole's supporting chain
    t0: np.ndarray,  # (3,) right sole position (data.oMf view)
    t1: np.ndarray,  # (3,) left sole position
    R0: np.ndarray,  # noqa: N803 (3, 3) right sole rotation
    R1: np.ndarray,  # noqa: N803 (3, 3) left sole rotation
    R_base: np.ndarray,  # noqa: N803 (3, 3) base rotation (data.oMi[1])
    M: np.ndarray,  # noqa: N803 out (18, 18) full
    h: np.ndarray,  # out (18,) nle + damping v
    J_com: np.ndarray,  # noqa: N803 out (3, 18)
    com: np.ndarray,  # out (3,)
    com_vel: np.ndarray,  # out (3,)
    dJv_com: np.ndarray,  # noqa: N803 out (3,)
    sole_pos: np.ndarray,  # out (2, 3)
    sole_rot: np.ndarray,  # out (2, 3, 3)
    J_sole: np.ndarray,  # noqa: N803 out (2, 6, 18) LOCAL_WORLD_ALIGNED
    J_local: np.ndarray,  # noqa: N803 out (2, 6, 18) sole frame
    sole_vel: np.ndarray,  # out (2, 6)
    base_rot: np.ndarray,  # out (3, 3)
    J_base: np.ndarray,  # noqa: N803 out (3, 18)
) -> None:
    """Copy Pinocchio's per-tick results into the controller's arrays, with the frame terms.

    The sole Jacobian is the world Jacobian moved to the sole point,
    ``[I, -[p]x; 0, I] J`` on the sole's supporting chain (the same numbers as
    ``pinocchio.getFrameJacobian(..., LOCAL_WORLD_ALIGNED)``, checked in the tests).
    """
    n = M.shape[0]
    for i in range(n):
        for j in range(i, n):
            M[i, j] = M_pin[i, j]
            M[j, i] = M_pin[i, j]
        h[i] = nle[i] + damping[i] * v[i]
    for a in range(3):
        for c in range(n):
            J_com[a, c] = Jcom_pin[a, c]
        com[a] = com_pin[a]
        com_vel[a] = vcom_pin[a]
        dJv_com[a] = acom_pin[a]
        for b in range(3):
            base_rot[a, b] = R_base[a, b]
            sole_rot[0, a, b] = R0[a, b]
            sole_rot[1, a, b] = R1[a, b]
        sole_pos[0, a] = t0[a]
        sole_pos[1, a] = t1[a]
    for i in range(2):
        px = sole_pos[i, 0]
        py = sole_pos[i, 1]
        pz = sole_pos[i, 2]
        for c in range(n):
            if masks[i, c] == 0.0:
                for r in range(6):
                    J_sole[i, r, c] = 0.0
                continue
            wx = J_world[3, c]
            wy = J_world[4, c]
            wz = J_world[5, c]
            # v_p = v_O + w x p = v_O - p x w
            J_sole[i, 0, c] = J_world[0, c] - (py * wz - pz * wy)
            J_sole[i, 1, c] = J_world[1, c] - (pz * wx - px * wz)
            J_sole[i, 2, c] = J_world[2, c] - (px * wy - py * wx)
            J_sole[i, 3, c] = wx
            J_sole[i, 4, c] = wy
            J_sole[i, 5, c] = wz
    frame_terms(J_sole, sole_rot, base_rot, v, J_local, sole_vel, J_base)


@njit(cache=True, nogil=True)
def sole_kinematics(
    J_world: np.ndarray,  # noqa: N803 (6, 18) data.J after computeJointJacobians
    masks: np.ndarray,  # (2, 18) supporting-chain columns per sole
    t0: np.ndarray,  # (3,) right sole position (data.oMf view)
    t1: np.ndarray,  # (3,) left sole position
    R0: np.ndarray,  # noqa: N803 (3, 3)
    R1: np.ndarray,  # noqa: N803 (3, 3)
    R_base: np.ndarray,  # noqa: N803 (3, 3)
    vk: np.ndarray,  # (18,) velocity with zero base linear velocity
    r: np.ndarray,  # out (2, 3) sole positions
    u: np.ndarray,  # out (2, 3) sole linear velocities, world axes
    sole_rot: np.ndarray,  # out (2, 3, 3)
    base_rot: np.ndarray,  # out (3, 3)
) -> None:
    """Sole placements and linear velocities (J_world moved to the sole) @ vk, for the estimator."""
    for a in range(3):
        r[0, a] = t0[a]
        r[1, a] = t1[a]
        for b in range(3):
            sole_rot[0, a, b] = R0[a, b]
            sole_rot[1, a, b] = R1[a, b]
            base_rot[a, b] = R_base[a, b]
    for i in range(2):
        px = r[i, 0]
        py = r[i, 1]
        pz = r[i, 2]
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for c in range(J_world.shape[1]):
            if masks[i, c] == 0.0:
                continue
            wx = J_world[3, c]
            wy = J_world[4, c]
            wz = J_world[5, c]
            vc = vk[c]
            ux += (J_world[0, c] - (py * wz - pz * wy)) * vc
            uy += (J_world[1, c] - (pz * wx - px * wz)) * vc
            uz += (J_world[2, c] - (px * wy - py * wx)) * vc
        u[i, 0] = ux
        u[i, 1] = uy
        u[i, 2] = uz
