"""Measurement helpers of ``BipedWBC-v0``: ZMP/CoP from F/T wrenches, support polygon."""

from __future__ import annotations

import math

import numpy as np

#: Below this total vertical force [N] the ZMP (and a foot's CoP) is undefined (NaN).
FZ_MIN_N: float = 10.0


def cop_in_sole(wrench: np.ndarray) -> np.ndarray:
    """Centre of pressure [m] in the sole frame from a sole-frame wrench at the sole origin.

    ``cop = (-My/Fz, Mx/Fz)``; NaN when ``Fz <`` :data:`FZ_MIN_N`.
    """
    fz = wrench[2]
    if not fz >= FZ_MIN_N:
        return np.array([math.nan, math.nan])
    return np.array([-wrench[4] / fz, wrench[3] / fz])


def zmp_world(
    wrenches: tuple[np.ndarray, np.ndarray],
    positions: tuple[np.ndarray, np.ndarray],
    rotations: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, float]:
    """World-frame ZMP [m] of two sole wrenches.

    Each wrench (sole frame, at the sole origin) is rotated to the world and
    moved to the world origin; the ZMP is where the summed moment has no
    horizontal component, on the horizontal plane at the Fz-weighted height of
    the sole origins: ``px = (pz*Fx - My)/Fz``, ``py = (pz*Fy + Mx)/Fz``.

    Args:
        wrenches: (Fx, Fy, Fz, Mx, My, Mz) per foot, sole frame [N, N*m].
        positions: Sole origins, world frame [m].
        rotations: Sole rotation matrices (3, 3), sole to world.

    Returns:
        ``(zmp_xy, total_fz)``; ``zmp_xy`` is NaN when ``total_fz <`` :data:`FZ_MIN_N`.
    """
    fx = fy = fz = mx = my = wz = 0.0
    for w, p, r in zip(wrenches, positions, rotations, strict=True):
        f = r @ w[:3]
        m = r @ w[3:]
        f0, f1, f2 = float(f[0]), float(f[1]), float(f[2])
        p0, p1, p2 = float(p[0]), float(p[1]), float(p[2])
        fx += f0
        fy += f1
        fz += f2
        mx += float(m[0]) + p1 * f2 - p2 * f1
        my += float(m[1]) + p2 * f0 - p0 * f2
        wz += max(f2, 0.0) * p2
    if not fz >= FZ_MIN_N:
        return np.array([math.nan, math.nan]), fz
    pz = wz / fz
    return np.array([(pz * fx - my) / fz, (pz * fy + mx) / fz]), fz


def _cross(o: tuple, a: tuple, b: tuple) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: np.ndarray) -> list[tuple[float, float]]:
    """Convex hull (counter-clockwise, first point not repeated) of 2-D points (n, 2)."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return pts
    lower: list[tuple] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _seg_dist(px: float, py: float, a: tuple, b: tuple) -> float:
    ex, ey = b[0] - a[0], b[1] - a[1]
    den = ex * ex + ey * ey
    t = 0.0 if den == 0.0 else min(1.0, max(0.0, ((px - a[0]) * ex + (py - a[1]) * ey) / den))
    return math.hypot(px - a[0] - t * ex, py - a[1] - t * ey)


def support_margin(point: np.ndarray, contact_points: np.ndarray | list) -> float:
    """Signed distance [m] of ``point`` to the convex hull of ``contact_points`` (n, 2).

    ``contact_points`` may also be a hull already returned by :func:`convex_hull`.
    Positive inside, negative outside. A hull of one or two points (a point or
    a segment) has no interior: the margin is minus the distance to it. NaN
    when there are no contact points or the point is NaN.
    """
    px, py = float(point[0]), float(point[1])
    if len(contact_points) == 0 or not (math.isfinite(px) and math.isfinite(py)):
        return math.nan
    hull = contact_points if isinstance(contact_points, list) else convex_hull(contact_points)
    n = len(hull)
    if n == 1:
        return -math.hypot(px - hull[0][0], py - hull[0][1])
    if n == 2:
        return -_seg_dist(px, py, hull[0], hull[1])
    inside = True
    dmin = math.inf
    for i in range(n):
        a, b = hull[i], hull[(i + 1) % n]
        if (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0]) < 0.0:
            inside = False
        dmin = min(dmin, _seg_dist(px, py, a, b))
    return dmin if inside else -dmin


def rpy_from_matrix(r: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [rad] (ZYX convention, ``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
    roll = math.atan2(r[2, 1], r[2, 2])
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    yaw = math.atan2(r[1, 0], r[0, 0])
    return np.array([roll, pitch, yaw])
