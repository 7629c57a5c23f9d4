"""Rotation helpers of the compiled kernels."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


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
