"""Compiled (Numba) kernels of :class:`~biped_gym.controllers.estimator.StateEstimator`.

The only implementation; ``tests/test_estimator.py`` checks them against MuJoCo's true
state (sole poses and velocities, the base state, the ZMP of the F/T wrenches).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from biped_gym.controllers.dynamics_kernels import NA

#: 99 % quantile of the chi-square distribution with 3 degrees of freedom (innovation gate).
CHI2_3_99 = 11.345


class EstKin(NamedTuple):
    """The kinematics state of this tick (written by :func:`estimator_pre`)."""

    quat: np.ndarray  # (4,) normalised IMU quaternion, w x y z
    joint_vel: np.ndarray  # (12,) low-passed encoder velocities
    qk: np.ndarray  # (19,) Pinocchio q with the base at the origin
    vk: np.ndarray  # (18,) Pinocchio v with zero base linear velocity


class EstFk(NamedTuple):
    """The soles relative to the base (written by :func:`sole_kinematics`)."""

    r: np.ndarray  # (2, 3) sole positions relative to the base, world axes
    u: np.ndarray  # (2, 3) sole velocities relative to the base
    sole_rot: np.ndarray  # (2, 3, 3)
    base_rot: np.ndarray  # (3, 3)


class EstOut(NamedTuple):
    """The estimates (written by :func:`estimator_post`)."""

    wrench: np.ndarray  # (2, 6) measured sole wrenches
    contact: np.ndarray  # (2,) contact weights
    anchor: np.ndarray  # (2, 3) odometry anchors (in/out)
    base_pos: np.ndarray  # (3,) (in/out)
    base_vel: np.ndarray  # (3,) world frame (in/out)
    sole_pos: np.ndarray  # (2, 3)
    site_vel: np.ndarray  # (3,) IMU site velocity, world frame (in/out)
    weight: np.ndarray  # (2,) odometry weights: the contact weight of a sole at rest, else 0
    gate_var: np.ndarray  # (1,) variance the prediction gathered since accepted odometry
    q: np.ndarray  # (19,)
    v: np.ndarray  # (18,)
    zmp: np.ndarray  # (2,), NaN without enough normal force


class EstObs(NamedTuple):
    """This tick's sensor readings (copied from the observation)."""

    quat: np.ndarray  # (4,) IMU quaternion, w x y z
    joint_pos: np.ndarray  # (12,) [rad]
    joint_vel: np.ndarray  # (12,) [rad/s]
    gyro: np.ndarray  # (3,) [rad/s], base frame
    acc: np.ndarray  # (3,) specific force at the IMU site [m/s^2], base frame
    ft_right: np.ndarray  # (6,) sole wrenches [N, N*m]
    ft_left: np.ndarray  # (6,)


class KinViews(NamedTuple):
    """Views of the estimator's ``pinocchio.Data`` after ``computeJointJacobians``."""

    J: np.ndarray  # (6, 18) joint Jacobians, world frame at the origin
    t0: np.ndarray  # (3,) right sole position
    t1: np.ndarray  # (3,) left sole position
    R0: np.ndarray  # (3, 3)
    R1: np.ndarray  # (3, 3)
    R_base: np.ndarray  # (3, 3)


@njit(cache=True, nogil=True)
def estimator_pre(
    obs: EstObs,
    a_jv: float,  # joint-velocity filter coefficient
    kin: EstKin,  # out (joint_vel in/out)
) -> None:
    """Normalise the IMU quaternion, low-pass the joint velocities, fill the kinematics state."""
    quat_obs, joint_pos, joint_vel_obs, gyro = obs.quat, obs.joint_pos, obs.joint_vel, obs.gyro
    quat, joint_vel, qk, vk = kin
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
def sole_kinematics(p: KinViews, masks: np.ndarray, vk: np.ndarray, fk: EstFk) -> None:
    """Sole placements and linear velocities (J moved to the sole) @ vk, for the estimator.

    ``masks`` (2, 18): 1 on the columns of each sole's supporting chain; ``vk`` (18,) the
    velocity with zero base linear velocity.
    """
    J_world, t0, t1, R0, R1, R_base = p  # noqa: N806
    r, u, sole_rot, base_rot = fk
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


@njit(cache=True, nogil=True)
def estimator_post(
    obs: EstObs,
    params: np.ndarray,  # a_bv, f_lo, f_hi, dt, sigma, IMU offset (3), velocity random walk
    zmp_min: float,  # below this total normal force there is no ZMP [N]
    kin: EstKin,
    fk: EstFk,
    est: EstOut,
) -> None:
    """Contact weights, leg odometry fused with the IMU, the Pinocchio state and the ZMP.

    The base velocity is predicted by integrating the IMU's acceleration and corrected
    toward the odometry of the soles in contact (gain ``a_bv``, times the load). A sole's
    odometry counts only inside an innovation gate around the prediction: a sole that moves
    while its lagged F/T still reads load (lift-off, impact, tipping) is not an anchor.
    """
    quat, joint_vel = kin.quat, kin.joint_vel
    r, u, sole_rot, base_rot = fk
    wrench, contact, anchor, base_pos, base_vel, sole_pos, site_vel, weight, gate_var = est[:9]
    q, v, zmp = est.q, est.v, est.zmp
    joint_pos, gyro, acc = obs.joint_pos, obs.gyro, obs.acc
    ft_right, ft_left = obs.ft_right, obs.ft_left
    a_bv = params[0]
    f_lo = params[1]
    f_hi = params[2]
    dt = params[3]
    sigma = params[4]
    for k in range(6):
        wrench[0, k] = ft_right[k]
        wrench[1, k] = ft_left[k]
    for i in range(2):
        c = (wrench[i, 2] - f_lo) / (f_hi - f_lo)
        contact[i] = min(max(c, 0.0), 1.0)
    # world angular velocity w, IMU lever arm l, and w x l
    w0 = base_rot[0, 0] * gyro[0] + base_rot[0, 1] * gyro[1] + base_rot[0, 2] * gyro[2]
    w1 = base_rot[1, 0] * gyro[0] + base_rot[1, 1] * gyro[1] + base_rot[1, 2] * gyro[2]
    w2 = base_rot[2, 0] * gyro[0] + base_rot[2, 1] * gyro[1] + base_rot[2, 2] * gyro[2]
    l0 = base_rot[0, 0] * params[5] + base_rot[0, 1] * params[6] + base_rot[0, 2] * params[7]
    l1 = base_rot[1, 0] * params[5] + base_rot[1, 1] * params[6] + base_rot[1, 2] * params[7]
    l2 = base_rot[2, 0] * params[5] + base_rot[2, 1] * params[6] + base_rot[2, 2] * params[7]
    wl0 = w1 * l2 - w2 * l1
    wl1 = w2 * l0 - w0 * l2
    wl2 = w0 * l1 - w1 * l0
    # prediction: the IMU site's velocity integrates R f + g; the base's is that minus w x l
    a0 = base_rot[0, 0] * acc[0] + base_rot[0, 1] * acc[1] + base_rot[0, 2] * acc[2]
    a1 = base_rot[1, 0] * acc[0] + base_rot[1, 1] * acc[1] + base_rot[1, 2] * acc[2]
    a2 = base_rot[2, 0] * acc[0] + base_rot[2, 1] * acc[1] + base_rot[2, 2] * acc[2] - 9.81
    h0 = site_vel[0] + a0 * dt - wl0
    h1 = site_vel[1] + a1 * dt - wl1
    h2 = site_vel[2] + a2 * dt - wl2
    # innovation gate: a sole's odometry (the base velocity if that sole is at rest) is
    # accepted when inside the 99 % chi-square bound of its spread sigma plus the variance
    # the prediction has gathered since the last accepted update (gate_var)
    var = sigma * sigma + gate_var[0]
    d0 = (u[0, 0] + h0) ** 2 + (u[0, 1] + h1) ** 2 + (u[0, 2] + h2) ** 2
    d1 = (u[1, 0] + h0) ** 2 + (u[1, 1] + h1) ** 2 + (u[1, 2] + h2) ** 2
    accept_all = sigma <= 0.0 or a_bv >= 1.0  # no gate, or no prediction to gate with
    weight[0] = contact[0] if (accept_all or d0 < CHI2_3_99 * var) else 0.0
    weight[1] = contact[1] if (accept_all or d1 < CHI2_3_99 * var) else 0.0
    cs = weight[0] + weight[1]
    gate_var[0] += params[8] * dt
    if cs > 1e-6:
        s0 = weight[0] / cs
        s1 = weight[1] / cs
        g = a_bv * min(cs, 1.0)  # correction gain, less with little load
        gate_var[0] *= 1.0 - g
        base_vel[0] = h0 + g * (-(s0 * u[0, 0] + s1 * u[1, 0]) - h0)
        base_vel[1] = h1 + g * (-(s0 * u[0, 1] + s1 * u[1, 1]) - h1)
        base_vel[2] = h2 + g * (-(s0 * u[0, 2] + s1 * u[1, 2]) - h2)
        for k in range(3):  # predicted by the velocity, corrected toward the anchors
            p_hat = base_pos[k] + base_vel[k] * dt
            p_meas = s0 * (anchor[0, k] - r[0, k]) + s1 * (anchor[1, k] - r[1, k])
            base_pos[k] = p_hat + g * (p_meas - p_hat)
    else:  # no sole on the ground, or none at rest: the IMU alone
        base_vel[0] = h0
        base_vel[1] = h1
        base_vel[2] = h2
        for k in range(3):
            base_pos[k] += base_vel[k] * dt
    site_vel[0] = base_vel[0] + wl0
    site_vel[1] = base_vel[1] + wl1
    site_vel[2] = base_vel[2] + wl2
    for i in range(2):
        if weight[i] < 0.5:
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
