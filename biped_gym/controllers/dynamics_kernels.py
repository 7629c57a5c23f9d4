"""Compiled (Numba) kernels of :class:`~biped_gym.controllers.dynamics.RobotDynamics`.

They copy Pinocchio's per-tick results into the controller's arrays and add the frame
terms (sole Jacobians and velocities). The only implementation: ``tests/test_dynamics.py``
checks the results against MuJoCo and against Pinocchio's own frame functions.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from biped_gym import robot

NQ = 19
NV = 18
NA = robot.N_JOINTS


class DynTerms(NamedTuple):
    """The dynamics quantities of one tick (the arrays of ``RobotDynamics``, same names)."""

    M: np.ndarray  # (18, 18) joint-space inertia, full
    h: np.ndarray  # (18,) bias forces C v + g + D v
    v: np.ndarray  # (18,) Pinocchio velocity
    com: np.ndarray  # (3,)
    com_vel: np.ndarray  # (3,)
    J_com: np.ndarray  # (3, 18)
    dJv_com: np.ndarray  # (3,)
    sole_pos: np.ndarray  # (2, 3)
    sole_rot: np.ndarray  # (2, 3, 3)
    sole_vel: np.ndarray  # (2, 6) LOCAL_WORLD_ALIGNED
    J_sole: np.ndarray  # (2, 6, 18) LOCAL_WORLD_ALIGNED
    J_sole_local: np.ndarray  # (2, 6, 18) sole frame
    dJv_sole: np.ndarray  # (2, 6)
    base_rot: np.ndarray  # (3, 3)
    J_base_ang: np.ndarray  # (3, 18) world axes
    dJv_base_ang: np.ndarray  # (3,) zero (a free flyer has no angular drift)


class PinViews(NamedTuple):
    """Views of the ``pinocchio.Data`` buffers the extraction reads (stable per Data)."""

    M: np.ndarray  # (18, 18) data.M (upper triangle)
    nle: np.ndarray  # (18,) data.nle
    Jcom: np.ndarray  # (3, 18) data.Jcom
    com: np.ndarray  # (3,) data.com[0]
    vcom: np.ndarray  # (3,) data.vcom[0]
    acom: np.ndarray  # (3,) data.acom[0] (drift: computed with zero q̈)
    J: np.ndarray  # (6, 18) data.J: joint Jacobians, world frame at the origin
    t0: np.ndarray  # (3,) right sole position (data.oMf view)
    t1: np.ndarray  # (3,) left sole position
    R0: np.ndarray  # (3, 3) right sole rotation
    R1: np.ndarray  # (3, 3) left sole rotation
    R_base: np.ndarray  # (3, 3) base rotation (data.oMi[1])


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
    p: PinViews,
    damping: np.ndarray,  # (18,)
    masks: np.ndarray,  # (2, 18) 1 on the columns of each sole's supporting chain
    d: DynTerms,  # out (v in)
) -> None:
    """Copy Pinocchio's per-tick results into ``d``, with the frame terms.

    The sole Jacobian is the world Jacobian moved to the sole point,
    ``[I, -[p]x; 0, I] J`` on the sole's supporting chain (the same numbers as
    ``pinocchio.getFrameJacobian(..., LOCAL_WORLD_ALIGNED)``, checked in the tests).
    """
    M_pin, nle, Jcom_pin, J_world = p.M, p.nle, p.Jcom, p.J  # noqa: N806
    com_pin, vcom_pin, acom_pin = p.com, p.vcom, p.acom
    t0, t1, R0, R1, R_base = p.t0, p.t1, p.R0, p.R1, p.R_base  # noqa: N806
    M, h, v, J_com, dJv_com = d.M, d.h, d.v, d.J_com, d.dJv_com  # noqa: N806
    com, com_vel, sole_pos, sole_rot = d.com, d.com_vel, d.sole_pos, d.sole_rot
    sole_vel, J_sole, J_local = d.sole_vel, d.J_sole, d.J_sole_local  # noqa: N806
    base_rot, J_base = d.base_rot, d.J_base_ang  # noqa: N806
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
