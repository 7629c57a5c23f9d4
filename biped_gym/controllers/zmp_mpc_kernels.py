"""Compiled (Numba) kernels of :class:`~biped_gym.controllers.zmp_mpc.ZmpMpc`'s tick.

The only implementation; ``tests/test_zmp_mpc.py`` checks the condensed QP data against
a rebuild of the QP from the horizon's dynamics and the fast path against the solver.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class MpcConst(NamedTuple):
    """The condensed QP's constant maps (built once, read-only)."""

    F: np.ndarray  # (n, 3) linear-term map
    S: np.ndarray  # (n, 3) computed-ZMP map of x0
    KT: np.ndarray  # (3, n) minus the unconstrained gain, transposed
    M1T: np.ndarray  # (n, n) computed-ZMP map of U, transposed


class MpcIn(NamedTuple):
    """This tick's inputs (copied from the caller's), each (2,) world x, y [m]."""

    zmp_error: np.ndarray  # measured minus desired ZMP
    zmp_ref: np.ndarray  # desired ZMP
    zmp_lo: np.ndarray  # support bounds
    zmp_hi: np.ndarray


class MpcState(NamedTuple):
    """The MPC's integrated state and last input sequence (in/out)."""

    dx: np.ndarray  # (2,) CoM position offset [m]
    dxd: np.ndarray  # (2,) CoM velocity offset [m/s]
    u: np.ndarray  # (2,) applied input [m/s^2]
    last_solution: np.ndarray  # (2, n)


class MpcQp(NamedTuple):
    """This tick's condensed QP data (written by :func:`mpc_prepare`)."""

    x0: np.ndarray  # (2, 3) initial error state per axis
    lo_off: np.ndarray  # (2,) ZMP bounds relative to the reference
    hi_off: np.ndarray  # (2,)
    c2: np.ndarray  # (2, n) linear term
    hl2: np.ndarray  # (2, n) constraint bounds
    hu2: np.ndarray  # (2, n)
    uu: np.ndarray  # (2, n) unconstrained minimiser


class MpcOut(NamedTuple):
    """This tick's offsets (2,) each: position [m], velocity [m/s], acceleration [m/s^2]."""

    dx: np.ndarray
    dxd: np.ndarray
    u: np.ndarray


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
def mpc_prepare(inp: MpcIn, m: MpcConst, acc_bound: float, st: MpcState, w: MpcQp) -> int:
    """Condensed ZMP-MPC data for this tick, and the unconstrained minimiser.

    Returns 0 when the unconstrained minimiser satisfies every constraint (it is then
    the QP's optimum), 1 when the QP must be solved, 2 when an input was not finite
    (replaced by 0 / wide bounds; the caller uses its fallback).
    """
    zmp_error, zmp_ref, zmp_lo, zmp_hi = inp
    F, S, KT, M1T = m  # noqa: N806
    dx, dxd = st.dx, st.dxd
    x0, lo_off, hi_off, c2, hl2, hu2, uu = w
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
    st: MpcState,  # u given when not use_sol
    out: MpcOut,
    dt: float,
) -> None:
    """Store the solution, output this tick's offsets and integrate them over ``dt``."""
    dx, dxd, u, last_solution = st
    out_dx, out_dxd, out_u = out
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
