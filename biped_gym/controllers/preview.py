"""Kajita preview control of the cart-table model (paper §2.1, eq. 1–4).

The centre of mass (CoM) moves at a constant height :math:`z_c` and its jerk
:math:`u = \\dddot x` is the input (eq. 1); the zero moment point (ZMP) is the
cart-table output (eq. 2)

.. math::

    X = [x, \\dot x, \\ddot x]^T, \\quad X_{k+1} = A X_k + B u_k, \\quad
    p_k = C X_k = x_k - \\frac{z_c}{g} \\ddot x_k,

with the exact zero-order-hold discretisation at the period ``dt``
(:math:`A = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]`,
:math:`B = [dt^3/6, dt^2/2, dt]^T`). The preview servo of Katayama et al. and
Kajita et al. (2003) minimises (eq. 3)

.. math::

    J = \\sum_k Q_e e_k^2 + \\Delta X_k^T Q_x \\Delta X_k + R \\Delta u_k^2,
    \\quad e_k = p_k - p^{ref}_k,

over the augmented state :math:`\\tilde x_k = [e_k, \\Delta X_k^T]^T`
(:math:`\\Delta X_k = X_k - X_{k-1}`), whose solution is the control law (eq. 4)

.. math::

    u_k = -G_i \\sum_{i \\le k} e_i - G_x X_k - \\sum_{j=1}^{N_L} G_p(j)\\, p^{ref}_{k+j}.

The gains come from the discrete algebraic Riccati equation (DARE) of the
augmented system, solved here by the structure-preserving doubling algorithm
(numpy only; cross-checked against ``scipy.linalg.solve_discrete_are`` in the
tests when scipy is available).

Preview length. What matters is the preview *time*, not :math:`N_L`. With the
paper's weights (:math:`Q_e = 1, Q_x = 0, R = 10^{-8}`) at ``dt = 1 ms`` and
:math:`z_c = 0.685` m, the cart-table ZMP of the 1.44 km/h gait planned by
:func:`biped_gym.controllers.gait.plan_walk` (0.2 m steps, 0.5 s, 5 % double
support, 0.4 s initial stand) deviates from its reference by at most
67.9 mm (x) / 44.2 mm (y) with the paper's :math:`N_L = 500` (0.5 s) but by
only 1.2 mm / 0.85 mm with 1.6 s (``tests/test_preview.py`` prints these and
asserts < 5 mm for 1.6 s and > 1 cm for 0.5 s). The
default is therefore ``preview_time_s = 1.6``. The reference is padded at the
end with its last value.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numba import njit

from biped_gym._jit import fma

__all__ = ["PreviewGains", "PreviewController", "solve_dare", "preview_gains"]


def solve_dare(
    a: np.ndarray,
    b: np.ndarray,
    q: np.ndarray,
    r: np.ndarray,
    *,
    tol: float = 1e-12,
    max_iter: int = 200,
) -> np.ndarray:
    """Solve the discrete algebraic Riccati equation by doubling.

    Finds the stabilising solution :math:`P = P^T \\succeq 0` of

    .. math::

        P = A^T P A - A^T P B (R + B^T P B)^{-1} B^T P A + Q

    with the structure-preserving doubling algorithm (SDA): starting from
    :math:`A_0 = A, G_0 = B R^{-1} B^T, H_0 = Q`, iterate
    :math:`W = I + G_k H_k`,
    :math:`A_{k+1} = A_k W^{-1} A_k`,
    :math:`G_{k+1} = G_k + A_k W^{-1} G_k A_k^T`,
    :math:`H_{k+1} = H_k + A_k^T H_k W^{-1} A_k`; :math:`H_k \\to P`
    quadratically.

    Args:
        a: State matrix, shape (n, n).
        b: Input matrix, shape (n, m).
        q: State weight, shape (n, n), symmetric positive semidefinite.
        r: Input weight, shape (m, m), symmetric positive definite.
        tol: Relative convergence tolerance on :math:`H_k`.
        max_iter: Maximum number of doubling steps.

    Returns:
        The stabilising solution ``P``, shape (n, n).

    Raises:
        ValueError: If the iteration does not converge (e.g. the pair is not
            stabilisable/detectable).
    """
    a_k = np.array(a, dtype=float)
    n = a_k.shape[0]
    g_k = b @ np.linalg.solve(np.atleast_2d(r), b.T)
    h_k = np.array(q, dtype=float)
    eye = np.eye(n)
    for _ in range(max_iter):
        w = eye + g_k @ h_k
        w_inv_a = np.linalg.solve(w, a_k)
        w_inv_g = np.linalg.solve(w, g_k)
        h_next = h_k + a_k.T @ h_k @ w_inv_a
        g_k = g_k + a_k @ w_inv_g @ a_k.T
        a_k = a_k @ w_inv_a
        h_next = 0.5 * (h_next + h_next.T)
        g_k = 0.5 * (g_k + g_k.T)
        if np.linalg.norm(h_next - h_k) <= tol * max(1.0, float(np.linalg.norm(h_next))):
            return h_next
        h_k = h_next
    raise ValueError(f"solve_dare: doubling did not converge in max_iter={max_iter} iterations")


@dataclass(frozen=True, kw_only=True)
class PreviewGains:
    """Gains of the preview servo (eq. 4) and the cart-table model.

    Attributes:
        a: Discrete cart-table state matrix, shape (3, 3).
        b: Discrete input (jerk) matrix, shape (3,) [per s^3 of jerk].
        c: ZMP output row, shape (3,) (``[1, 0, -z_c/g]``).
        gi: Integral-of-error gain :math:`G_i` [m/s^3 per m·tick].
        gx: State feedback gain :math:`G_x`, shape (3,).
        gp: Preview gains :math:`G_p(j)`, j = 1..N_L, shape (N_L,).
        p: DARE solution of the augmented system, shape (4, 4).
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    gi: float
    gx: np.ndarray
    gp: np.ndarray
    p: np.ndarray


def _cart_table(dt: float, com_height_m: float, g: float) -> tuple[np.ndarray, ...]:
    a = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([dt**3 / 6.0, dt * dt / 2.0, dt])
    c = np.array([1.0, 0.0, -com_height_m / g])
    return a, b, c


@functools.lru_cache(maxsize=32)
def preview_gains(
    dt: float,
    com_height_m: float,
    g: float = 9.81,
    n_preview: int = 1600,
    qe: float = 1.0,
    qx: float = 0.0,
    r: float = 1e-8,
) -> PreviewGains:
    """Compute (and cache) the preview-control gains.

    Augmented system (Katayama): :math:`\\tilde A = [[1, CA], [0, A]]`,
    :math:`\\tilde B = [CB; B]`, :math:`\\tilde Q = \\mathrm{diag}(Q_e, Q_x I_3)`.
    With :math:`P` the DARE solution and :math:`S = R + \\tilde B^T P \\tilde B`:
    :math:`[G_i, G_x] = S^{-1} \\tilde B^T P \\tilde A`,
    :math:`G_p(1) = -G_i`,
    :math:`G_p(j) = S^{-1} \\tilde B^T X_{j-1}` with
    :math:`X_1 = -\\tilde A_c^T P \\tilde I`, :math:`X_{j} = \\tilde A_c^T X_{j-1}`,
    :math:`\\tilde A_c = \\tilde A - \\tilde B [G_i, G_x]`,
    :math:`\\tilde I = [1, 0, 0, 0]^T`.

    Args:
        dt: Control period [s].
        com_height_m: CoM height :math:`z_c` [m].
        g: Gravity [m/s^2].
        n_preview: Number of preview samples :math:`N_L`.
        qe: ZMP error weight :math:`Q_e`.
        qx: State-increment weight :math:`Q_x` (times identity).
        r: Input-increment weight :math:`R`.

    Returns:
        The read-only :class:`PreviewGains`.
    """
    a, b, c = _cart_table(dt, com_height_m, g)
    at = np.zeros((4, 4))
    at[0, 0] = 1.0
    at[0, 1:] = c @ a
    at[1:, 1:] = a
    bt = np.concatenate(([c @ b], b))[:, None]
    qt = np.diag([qe, qx, qx, qx])
    rm = np.array([[r]])
    p = solve_dare(at, bt, qt, rm)
    s = float(r + (bt.T @ p @ bt)[0, 0])
    k = (bt.T @ p @ at)[0] / s
    gi, gx = float(k[0]), k[1:].copy()
    ac = at - bt @ k[None, :]
    gp = np.empty(n_preview)
    xj = -ac.T @ p @ np.array([1.0, 0.0, 0.0, 0.0])
    gp[0] = -gi
    for j in range(1, n_preview):
        gp[j] = float(bt[:, 0] @ xj) / s
        xj = ac.T @ xj
    for arr in (a, b, c, gx, gp, p):
        arr.setflags(write=False)
    return PreviewGains(a=a, b=b, c=c, gi=gi, gx=gx, gp=gp, p=p)


class PreviewController:
    """Offline preview-control pattern generator (paper eq. 1–4).

    Example:
        >>> pc = PreviewController(dt=0.001, com_height_m=0.685)
        >>> pos, vel, acc, zmp = pc.run(np.zeros(100), x0=np.zeros(3))

    Args:
        dt: Control period [s].
        com_height_m: Constant CoM height :math:`z_c` [m].
        g: Gravity [m/s^2].
        preview_time_s: Preview window [s]; :math:`N_L = \\mathrm{round}(t/dt)`.
        Qe: ZMP error weight.
        Qx: State-increment weight.
        R: Input (jerk increment) weight.

    Raises:
        ValueError: For non-positive ``dt``, ``com_height_m``, ``g``,
            ``preview_time_s`` < ``dt``, negative ``Qe``/``Qx`` or non-positive ``R``.
    """

    def __init__(
        self,
        dt: float,
        com_height_m: float,
        g: float = 9.81,
        preview_time_s: float = 1.6,
        Qe: float = 1.0,  # noqa: N803 (paper's symbol)
        Qx: float = 0.0,  # noqa: N803
        R: float = 1e-8,  # noqa: N803
    ) -> None:
        for name, val in (("dt", dt), ("com_height_m", com_height_m), ("g", g), ("R", R)):
            if not np.isfinite(val) or val <= 0.0:
                raise ValueError(f"PreviewController: {name}={val!r} must be finite and > 0")
        for name, val in (("Qe", Qe), ("Qx", Qx)):
            if not np.isfinite(val) or val < 0.0:
                raise ValueError(f"PreviewController: {name}={val!r} must be finite and >= 0")
        if not np.isfinite(preview_time_s) or preview_time_s < dt:
            raise ValueError(
                f"PreviewController: preview_time_s={preview_time_s!r} must be >= dt={dt}"
            )
        self.dt = float(dt)
        self.com_height_m = float(com_height_m)
        self.g = float(g)
        self.n_preview = int(round(preview_time_s / dt))
        self.gains = preview_gains(
            self.dt, self.com_height_m, self.g, self.n_preview, float(Qe), float(Qx), float(R)
        )

    def run(
        self, zmp_ref: np.ndarray, x0: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Compute the CoM trajectory that tracks a ZMP reference.

        The feed-forward sum :math:`\\sum_j G_p(j) p^{ref}_{k+j}` is computed for
        all k at once by correlating the reference (padded at the end with its
        last value for :math:`N_L` samples) with :math:`G_p`; only the 3-state
        feedback loop runs sample by sample (both axes together, compiled:
        :func:`_servo`). Cost: O(n N_L) for the correlation, O(n) for the loop.

        Args:
            zmp_ref: ZMP reference [m] sampled every ``dt``, shape (n,) or (n, d)
                (d independent axes, e.g. x and y).
            x0: Initial CoM state ``[x, xd, xdd]`` [m, m/s, m/s^2], shape (3,) or
                (3, d); default: at rest at ``zmp_ref[0]``.

        Returns:
            ``(pos, vel, acc, zmp)``: CoM position [m], velocity [m/s],
            acceleration [m/s^2] and the cart-table ZMP ``x - z_c/g xdd`` [m],
            each with the shape of ``zmp_ref``.
        """
        ref = np.asarray(zmp_ref, dtype=float)
        one_d = ref.ndim == 1
        ref2 = ref[:, None] if one_d else ref
        n, d = ref2.shape
        if n == 0:
            raise ValueError("PreviewController.run: zmp_ref must have at least one sample")
        gn = self.gains
        if x0 is None:
            x = np.zeros((3, d))
            x[0] = ref2[0]
        else:
            x = np.array(x0, dtype=float).reshape(3, -1) * np.ones((1, d))
        nl = self.n_preview
        padded = np.concatenate((ref2[1:], np.repeat(ref2[-1:], nl, axis=0)), axis=0)
        # ff[k] = sum_{j=1..NL} gp[j-1] * ref[k+j] = sum_m gp[m] * padded[k+m]
        ff = np.empty((n, d))
        for ax in range(d):
            ff[:, ax] = np.correlate(padded[:, ax], gn.gp, mode="valid")[:n]
        # Incremental (velocity) form: the law acts on increments from the initial
        # rest state, u_k = -G_i sum e - G_x (X_k - X_0) - sum_j G_p(j)
        # (p_{k+j} - p_{j-1}), which makes it invariant to where the robot stands
        # (the positional form of eq. 4 assumes an integrator state consistent
        # with X_0; with X_0 != 0 and a zero integrator it kicks hard at k = 0).
        del padded
        ff0 = gn.gp @ np.concatenate((ref2, np.repeat(ref2[-1:], nl, axis=0)), axis=0)[:nl]
        ff -= ff0
        x = np.ascontiguousarray(x)
        pos, vel, acc = np.empty((n, d)), np.empty((n, d)), np.empty((n, d))
        _servo(ref2, ff, x, gn.a, gn.b, gn.c, gn.gi, gn.gx, pos, vel, acc)
        zmp = pos - (self.com_height_m / self.g) * acc
        if one_d:
            return pos[:, 0], vel[:, 0], acc[:, 0], zmp[:, 0]
        return pos, vel, acc, zmp


@njit(cache=True, nogil=True)
def _servo(
    ref: np.ndarray,
    ff: np.ndarray,
    x: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    gi: float,
    gx: np.ndarray,
    pos: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
) -> None:
    """The servo's sample loop (eq. 4, incremental form) from the state ``x`` (3, d): writes
    ``X_k`` into ``pos``, ``vel``, ``acc`` (n, d). Each product rounds as the numpy loop it
    replaces did (OpenBLAS): the dot products ``c X`` and ``G_x dX`` term by term, ``A X``
    by fused multiply-adds, so the plan is bit for bit the same."""
    n, d = ref.shape
    for ax in range(d):
        x0, x1, x2 = x[0, ax], x[1, ax], x[2, ax]
        i0, i1, i2 = x0, x1, x2
        err = 0.0
        for k in range(n):
            pos[k, ax], vel[k, ax], acc[k, ax] = x0, x1, x2
            err += ((c[0] * x0 + c[1] * x1) + c[2] * x2) - ref[k, ax]
            fb = (gx[0] * (x0 - i0) + gx[1] * (x1 - i1)) + gx[2] * (x2 - i2)
            u = -gi * err - fb - ff[k, ax]
            y0 = fma(a[0, 2], x2, fma(a[0, 1], x1, a[0, 0] * x0)) + b[0] * u
            y1 = fma(a[1, 2], x2, fma(a[1, 1], x1, a[1, 0] * x0)) + b[1] * u
            y2 = fma(a[2, 2], x2, fma(a[2, 1], x1, a[2, 0] * x0)) + b[2] * u
            x0, x1, x2 = y0, y1, y2
