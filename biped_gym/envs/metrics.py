"""Measurement helpers of ``BipedWBC-v0``: the support polygon (compiled kernels).

:func:`hull` and :func:`hull_margin` are what ``BipedWBCEnv.step`` uses (through
:func:`biped_gym.envs._kernels.step_info`); :func:`convex_hull` and
:func:`support_margin` call them on arrays, for scripts and tests.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Below this total vertical force [N] the ZMP (and a foot's CoP) is undefined (NaN).
FZ_MIN_N: float = 10.0


@njit(cache=True, nogil=True)
def sum12(x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11):  # noqa: ANN001, ANN202
    """``float(np.sum(x))`` of 12 floats, bit for bit: numpy sums a contiguous float64 array
    of ``8 <= n < 16`` elements pairwise, eight partial sums combined as
    ``((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))``, then the rest one by one, added to
    the reduction's initial ``0.0`` (``tests/test_env_fast.py`` checks against numpy)."""
    r = ((x0 + x1) + (x2 + x3)) + ((x4 + x5) + (x6 + x7))
    return 0.0 + (((r + x8) + x9) + x10) + x11


@njit(cache=True, nogil=True)
def hull_margin(px: float, py: float, hx: np.ndarray, hy: np.ndarray, n: int) -> float:
    """Signed distance [m] of ``(px, py)`` to the hull ``hx[:n], hy[:n]`` (counter-clockwise,
    from :func:`hull`): positive inside, negative outside; a hull of one or two points has
    no interior (minus the distance to it). ``hypot`` is the C library's."""
    if n == 1:
        return -math.hypot(px - hx[0], py - hy[0])
    if n == 2:
        ax, ay = hx[0], hy[0]
        ex, ey = hx[1] - ax, hy[1] - ay
        den = ex * ex + ey * ey
        if den == 0.0:
            t = 0.0
        else:
            t = ((px - ax) * ex + (py - ay) * ey) / den
            t = t if t > 0.0 else 0.0  # = min(1.0, max(0.0, t)), Python's rule
            t = t if t < 1.0 else 1.0
        return -math.hypot(px - ax - t * ex, py - ay - t * ey)
    inside = True
    dmin = math.inf
    bx, by = hx[0], hy[0]
    for i in range(n - 1, -1, -1):
        ax, ay = hx[i], hy[i]
        ex, ey = bx - ax, by - ay
        dx, dy = px - ax, py - ay
        if ex * dy - ey * dx < 0.0:
            inside = False
        den = ex * ex + ey * ey
        if den == 0.0:
            t = 0.0
        else:
            t = (dx * ex + dy * ey) / den
            t = t if t > 0.0 else 0.0
            t = t if t < 1.0 else 1.0
        d = math.hypot(dx - t * ex, dy - t * ey)
        if d < dmin:
            dmin = d
        bx, by = ax, ay
    return dmin if inside else -dmin


@njit(cache=True, nogil=True)
def hull(px: np.ndarray, py: np.ndarray, n: int, hx: np.ndarray, hy: np.ndarray) -> int:
    """Convex hull of ``(px, py)[:n]`` into ``hx, hy``; returns its size.

    Andrew's monotone chain: the distinct points sorted lexicographically, lower then
    upper chain, counter-clockwise, collinear points dropped. ``px`` and ``py`` are
    sorted in place; ``hx, hy`` need ``2 n + 1`` entries.
    """
    # insertion sort on (x, y), dropping exact duplicates
    m = 0
    for i in range(n):
        x, y = px[i], py[i]
        j = m
        dup = False
        while j > 0:
            if px[j - 1] > x or (px[j - 1] == x and py[j - 1] > y):
                j -= 1
            else:
                if px[j - 1] == x and py[j - 1] == y:
                    dup = True
                break
        if dup:
            continue
        for k in range(m, j, -1):
            px[k] = px[k - 1]
            py[k] = py[k - 1]
        px[j] = x
        py[j] = y
        m += 1
    if m <= 2:
        for i in range(m):
            hx[i] = px[i]
            hy[i] = py[i]
        return m
    # lower chain
    h = 0
    for i in range(m):
        x, y = px[i], py[i]
        while h >= 2:
            ox, oy, ax, ay = hx[h - 2], hy[h - 2], hx[h - 1], hy[h - 1]
            if (ax - ox) * (y - oy) - (ay - oy) * (x - ox) <= 0:
                h -= 1
            else:
                break
        hx[h] = x
        hy[h] = y
        h += 1
    n_lower = h - 1  # lower[:-1]
    # upper chain, built after the kept lower part
    base = n_lower
    u = 0
    for i in range(m - 1, -1, -1):
        x, y = px[i], py[i]
        while u >= 2:
            ox, oy = hx[base + u - 2], hy[base + u - 2]
            ax, ay = hx[base + u - 1], hy[base + u - 1]
            if (ax - ox) * (y - oy) - (ay - oy) * (x - ox) <= 0:
                u -= 1
            else:
                break
        hx[base + u] = x
        hy[base + u] = y
        u += 1
    return n_lower + u - 1  # lower[:-1] + upper[:-1]


def convex_hull(points: np.ndarray | list) -> list[tuple[float, float]]:
    """Convex hull (counter-clockwise, first point not repeated) of 2-D points (n, 2) [m]
    (:func:`hull`; allocates, not for the hot loop)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    px, py = pts[:, 0].copy(), pts[:, 1].copy()
    hx, hy = np.zeros(2 * len(pts) + 1), np.zeros(2 * len(pts) + 1)
    n = hull(px, py, len(pts), hx, hy)
    return [(float(hx[i]), float(hy[i])) for i in range(n)]


def support_margin(point: np.ndarray, contact_points: np.ndarray | list) -> float:
    """Signed distance [m] of ``point`` to the convex hull of ``contact_points`` (n, 2)
    (:func:`hull_margin`): positive inside, negative outside, NaN when there are no contact
    points or the point is not finite. ``contact_points`` may be a :func:`convex_hull`."""
    px, py = float(point[0]), float(point[1])
    if len(contact_points) == 0 or not (math.isfinite(px) and math.isfinite(py)):
        return math.nan
    h = np.asarray(convex_hull(contact_points), dtype=float)
    return float(hull_margin(px, py, h[:, 0].copy(), h[:, 1].copy(), len(h)))
