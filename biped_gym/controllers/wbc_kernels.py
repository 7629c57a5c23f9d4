"""Compiled (Numba) build of the whole-body QP (:class:`~biped_gym.controllers.wbc.WholeBodyQP`).

The only implementation of the QP's numbers; ``tests/test_wbc.py`` checks the solved QPs
against their KKT conditions and the task rows against finite differences. Kernels write
into preallocated arrays, grouped in the NamedTuples below (built once, reused each tick).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from biped_gym.controllers.dynamics_kernels import NA, NV, DynTerms
from biped_gym.controllers.rotations import log3

# Offsets in the packed gains array (:meth:`WholeBodyQP.base_gains` is BASE_GAINS of it).
W_COM_FOOT, KP_COM_FOOT, KD_COM_FOOT = 0, 1, 4
W_BASE, KP_BASE, KD_BASE = 7, 8, 11
W_FOOT_ROT, KP_FOOT_ROT, KD_FOOT_ROT = 14, 15, 18
W_ARM, KP_ARM, KD_ARM = 21, 22, 24
W_ZMP, W_FORCE, W_CONTACT = 26, 27, 28
W_BASE_AXIS = 29
N_GAINS = 32
BASE_GAINS = slice(W_BASE, W_FOOT_ROT)  # weight, kp (3), kd (3) of the base task


class QpRef(NamedTuple):
    """The per-tick references (views of a :class:`~biped_gym.controllers.wbc.WbcReference`)."""

    com_pos: np.ndarray  # (3,) [m]
    com_vel: np.ndarray
    com_acc: np.ndarray
    foot_pos: np.ndarray  # (2, 3)
    foot_vel: np.ndarray
    foot_acc: np.ndarray
    foot_rot: np.ndarray  # (2, 3, 3)
    base_rot: np.ndarray  # (3, 3)
    arm_pos: np.ndarray  # (2,)
    arm_vel: np.ndarray
    arm_acc: np.ndarray
    contact: np.ndarray  # (2,) contact ramp in [0, 1]
    cop: np.ndarray  # (2, 2) desired CoP in each sole frame
    force_z: np.ndarray  # (2,) [N]


class QpParams(NamedTuple):
    """Gains and limits the build reads (written in place by the QP's setters)."""

    gains: np.ndarray  # (N_GAINS,) packed, offsets above
    reg: np.ndarray  # (30,) Hessian regularisation
    tau_max: np.ndarray  # (12,) torque bounds [N*m]
    wrench_ub: np.ndarray  # (6,) wrench bounds of a full contact


class QpScratch(NamedTuple):
    """Scratch of the build: the 27 dense task rows on q̈, a rotation and its log."""

    A_dense: np.ndarray  # (27, 18)
    b_dense: np.ndarray  # (27,)
    w_dense: np.ndarray  # (27,)
    err: np.ndarray  # (3,)
    rot: np.ndarray  # (3, 3)


class QpArrays(NamedTuple):
    """The QP ``min 1/2 x^T H x + g^T x, A x = b, h_l <= G x <= h_u, x_l <= x <= x_u``."""

    H: np.ndarray  # (30, 30)
    g: np.ndarray  # (30,)
    A_eq: np.ndarray  # (6, 30)
    b_eq: np.ndarray  # (6,)
    G: np.ndarray  # (32, 30): rows 0..11 written per tick, the rest constant
    h_l: np.ndarray  # (32,): entries 0..11 written per tick
    h_u: np.ndarray
    x_l: np.ndarray  # (30,)
    x_u: np.ndarray


@njit(cache=True, nogil=True)
def build_wbc_qp(
    d: DynTerms,
    ref: QpRef,
    arm: np.ndarray,  # (2, 2) shoulder angles [rad] (row 0) and velocities [rad/s] (row 1)
    par: QpParams,
    qdd_max: float,
    scr: QpScratch,
    out: QpArrays,
) -> None:
    """Write the whole-body QP of :class:`~biped_gym.controllers.wbc.WholeBodyQP` in place.

    The cost is assembled row by row: ``H = sum w^2 a^T a + diag(reg)``, ``g = -sum w^2 a b``.
    """
    M, h, v = d.M, d.h, d.v  # noqa: N806
    J_sole, J_local, dJv_sole = d.J_sole, d.J_sole_local, d.dJv_sole  # noqa: N806
    sole_pos, sole_rot = d.sole_pos, d.sole_rot
    J_com, dJv_com, com, com_vel = d.J_com, d.dJv_com, d.com, d.com_vel  # noqa: N806
    J_base, dJv_base, base_rot = d.J_base_ang, d.dJv_base_ang, d.base_rot  # noqa: N806
    r_com_pos, r_com_vel, r_com_acc = ref.com_pos, ref.com_vel, ref.com_acc
    r_foot_pos, r_foot_vel, r_foot_acc = ref.foot_pos, ref.foot_vel, ref.foot_acc
    r_foot_rot, r_base_rot = ref.foot_rot, ref.base_rot
    r_arm_pos, r_arm_vel, r_arm_acc = ref.arm_pos, ref.arm_vel, ref.arm_acc
    r_contact, r_cop, r_force_z = ref.contact, ref.cop, ref.force_z
    gains, reg, tau_max, wrench_ub = par.gains, par.reg, par.tau_max, par.wrench_ub
    q_arm, v_arm = arm[0], arm[1]
    A_dense, b_dense, w_dense, err, rot = scr  # noqa: N806
    H, g, A_eq, b_eq, G, h_l, h_u, x_l, x_u = out  # noqa: N806
    w_cf = gains[W_COM_FOOT]
    w_base = gains[W_BASE]
    w_fr = gains[W_FOOT_ROT]
    w_arm = gains[W_ARM]
    w_zmp = gains[W_ZMP]
    w_force = gains[W_FORCE]
    w_contact = gains[W_CONTACT]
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
            kp, kd = gains[KP_COM_FOOT + a], gains[KD_COM_FOOT + a]
            acc = kp * (p_ref - pp) + kd * (v_ref - pd) + a_ref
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
        b_dense[row + a] = gains[KP_BASE + a] * err[a] - gains[KD_BASE + a] * s - dJv_base[a]
        w_dense[row + a] = w_base * gains[W_BASE_AXIS + a]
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
            kp, kd = gains[KP_FOOT_ROT + a], gains[KD_FOOT_ROT + a]
            b_dense[row + a] = kp * err[a] - kd * s - dJv_sole[i, 3 + a]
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
            + gains[KP_ARM + k] * (r_arm_pos[k] - q_arm[k])
            + gains[KD_ARM + k] * (r_arm_vel[k] - v_arm[k])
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
    M: np.ndarray,  # noqa: N803 (18, 18)
    h: np.ndarray,  # (18,)
    J_local: np.ndarray,  # noqa: N803 (2, 6, 18) sole-frame Jacobians
    x: np.ndarray,  # out (30,)
    tau_max: np.ndarray,  # (12,)
    tau: np.ndarray,  # out (12,)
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
