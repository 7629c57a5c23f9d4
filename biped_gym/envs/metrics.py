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


def zmp_from_world_wrenches(
    f_r: list[float],
    m_r: list[float],
    f_l: list[float],
    m_l: list[float],
    p_r: list[float],
    p_l: list[float],
) -> tuple[float, float, float]:
    """:func:`zmp_world` for wrenches already rotated to the world frame (same arithmetic).

    Args:
        f_r, m_r: World-frame force [N] and moment about the sole origin [N*m] (3,), right.
        f_l, m_l: The same for the left sole.
        p_r, p_l: Sole origins, world frame (3,) [m].

    Returns:
        ``(zmp_x, zmp_y, total_fz)`` [m, m, N]; the ZMP is NaN when ``total_fz <``
        :data:`FZ_MIN_N`. Bit for bit equal to :func:`zmp_world` given ``f = R @ w[:3]``
        and ``m = R @ w[3:]`` (the sums run in the same order: 0, right, left).
    """
    fr0, fr1, fr2 = f_r
    fl0, fl1, fl2 = f_l
    pr0, pr1, pr2 = p_r
    pl0, pl1, pl2 = p_l
    fx = 0.0 + fr0 + fl0
    fy = 0.0 + fr1 + fl1
    fz = 0.0 + fr2 + fl2
    mx = 0.0 + (m_r[0] + pr1 * fr2 - pr2 * fr1) + (m_l[0] + pl1 * fl2 - pl2 * fl1)
    my = 0.0 + (m_r[1] + pr2 * fr0 - pr0 * fr2) + (m_l[1] + pl2 * fl0 - pl0 * fl2)
    wz = 0.0 + max(fr2, 0.0) * pr2 + max(fl2, 0.0) * pl2
    if not fz >= FZ_MIN_N:
        return math.nan, math.nan, fz
    pz = wz / fz
    return (pz * fx - my) / fz, (pz * fy + mx) / fz, fz


def convex_hull(points: np.ndarray | list) -> list[tuple[float, float]]:
    """Convex hull (counter-clockwise, first point not repeated) of 2-D points (n, 2) [m].

    Andrew's monotone chain; collinear points are dropped. ``points`` may be an
    array or a list of ``(x, y)`` pairs.
    """
    if isinstance(points, np.ndarray):
        points = points.tolist()
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return pts
    return _chain(pts)


def _chain(pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Monotone chain over sorted, distinct points (at least three)."""
    lower: list[tuple[float, float]] = []
    for p in pts:
        px, py = p
        while len(lower) >= 2:
            (ox, oy), (ax, ay) = lower[-2], lower[-1]
            if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) <= 0:
                lower.pop()
            else:
                break
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        px, py = p
        while len(upper) >= 2:
            (ox, oy), (ax, ay) = upper[-2], upper[-1]
            if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) <= 0:
                upper.pop()
            else:
                break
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
    return _hull_margin(px, py, hull)


def _hull_margin(px: float, py: float, hull: list[tuple[float, float]]) -> float:
    """:func:`support_margin` of a finite point and a non-empty hull (same arithmetic)."""
    n = len(hull)
    if n == 1:
        return -math.hypot(px - hull[0][0], py - hull[0][1])
    if n == 2:
        return -_seg_dist(px, py, hull[0], hull[1])
    inside = True
    dmin = math.inf
    hypot = math.hypot
    bx, by = hull[0]
    for i in range(n - 1, -1, -1):
        # edge a -> b with a = hull[i], b = hull[(i + 1) % n], visited in reverse order
        ax, ay = hull[i]
        ex, ey = bx - ax, by - ay
        dx, dy = px - ax, py - ay
        if ex * dy - ey * dx < 0.0:
            inside = False
        den = ex * ex + ey * ey
        if den == 0.0:
            t = 0.0
        else:
            t = (dx * ex + dy * ey) / den
            t = t if t > 0.0 else 0.0  # = min(1.0, max(0.0, t)), same rounding and NaN rule
            t = t if t < 1.0 else 1.0
        d = hypot(dx - t * ex, dy - t * ey)
        if d < dmin:
            dmin = d
        bx, by = ax, ay
    return dmin if inside else -dmin


def sum12(x: list[float]) -> float:
    """``float(np.sum(x))`` of 12 floats, bit for bit, without a numpy call.

    numpy sums a contiguous float64 array of ``8 <= n < 16`` elements pairwise: eight
    partial sums combined as ``((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))``,
    then the rest one by one, added to the reduction's initial ``0.0``
    (``tests/test_env_fast.py`` checks this against ``np.add.reduce``).
    """
    r = ((x[0] + x[1]) + (x[2] + x[3])) + ((x[4] + x[5]) + (x[6] + x[7]))
    return 0.0 + (((r + x[8]) + x[9]) + x[10]) + x[11]


def rpy_from_matrix(r: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [rad] (ZYX convention, ``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
    roll = math.atan2(r[2, 1], r[2, 2])
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    yaw = math.atan2(r[1, 0], r[0, 0])
    return np.array([roll, pitch, yaw])
