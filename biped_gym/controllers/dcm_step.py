"""Step location and timing from the divergent component of motion (DCM), as a small QP.

The linear inverted pendulum (natural frequency ``omega = sqrt(g / z_c)``) has the DCM
``xi = c + c_dot / omega`` with ``xi_dot = omega (xi - p)``: with the CoP held at ``p0``
for the rest of a swing of ``T`` seconds, ``xi(T) = (xi - p0) tau + p0``, ``tau =
exp(omega T)``. A foothold ``u1`` followed, one step of ``T2`` later, by ``u2`` and then by
a regular gait captures the pendulum when ``xi(T) = (1 - sigma) u1 + sigma (u2 + b2)``,
``sigma = exp(-omega T2)``, ``b2`` the regular gait's DCM offset (Khadiv et al., "Walking
control based on step timing adaptation", T-RO 2020, with the next step added as in
its two-step variant). A closing step, which lands beside the foothold before it, moves
with it (``follow``).

The QP is written as a change to a walk plan that captures its own (planned) DCM: with
``d = xi_plan - p0`` (for a held CoP; what sets how far the touch-down DCM moves per unit
of ``tau``, so a caller whose plan does not hold its CoP passes the value at the plan's
touch-down DCM, ``(xi_plan(T_nom) - p0) / tau_nom``) and the measured error
``e = xi - xi_plan``, the variables
``x = (du1_x, du1_y, du2_x, du2_y, tau, dp_x, dp_y)`` (``dp``: the ankle strategy, a CoP
offset from ``p0`` held to the touch-down, within the sole) satisfy

    (d + e) tau - (tau_nom - 1) dp - (1 - sigma) du1 - sigma du2 = d tau_nom   (per axis)

softly (weight ``w_capture``: what cannot be met is reported as the capture residual;
the CoP term ``(tau - 1) dp`` is taken at the nominal ``tau``, which keeps the QP convex),
while ``w_step |du1|^2 + w_next |du2|^2 + w_time (tau - tau_nom)^2 + w_cop |dp|^2`` is
kept small; ``u1`` stays in the reach box around the stance foot, ``u2 - u1`` in the
next step's box, ``dp`` in the sole and ``T`` within its bounds. Without a next step
(``sigma = 0``) ``du2`` is fixed at 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from biped_gym.controllers.qp_solvers import make_solver

__all__ = ["StepQp", "StepSolution", "capture_time_bounds"]


@dataclass
class StepSolution:
    """One solve of :class:`StepQp`.

    Attributes:
        du1: Change of the current step's foothold (2,) [m].
        du2: Change of the next step's foothold (2,) [m].
        dp: CoP offset held to the touch-down (2,) [m].
        remaining_s: Time left to the touch-down [s].
        residual: Capture residual ``xi(T) - (1 - sigma) u1 - sigma (u2 + b2)`` (2,) [m]
            (0: the plan captures the pendulum; more: the bounds left that much).
        residual_m: Its norm [m].
        ok: The solver returned a solution (if not, the fields hold the plan: zeros and
            the nominal time).
    """

    du1: np.ndarray
    du2: np.ndarray
    dp: np.ndarray
    remaining_s: float
    residual: np.ndarray
    residual_m: float
    ok: bool


def capture_time_bounds(omega: float, lo_s: float, hi_s: float) -> tuple[float, float]:
    """``tau = exp(omega T)`` bounds for ``T`` in ``[lo_s, hi_s]`` (``lo_s`` >= 0)."""
    lo = max(lo_s, 0.0)
    return math.exp(omega * lo), math.exp(omega * max(hi_s, lo))


class StepQp:
    """The step location and timing QP (module docstring); structure built once.

    Args:
        w_step: Weight of ``|du1|^2`` [1/m^2].
        w_next: Weight of ``|du2|^2`` [1/m^2].
        w_time: Weight of ``(tau - tau_nom)^2`` [-].
        w_capture: Weight of the capture residual ``|...|^2`` [1/m^2].
        w_cop: Weight of ``|dp|^2`` [1/m^2].
        solver: ``"daqp"`` or ``"piqp"``.
    """

    N = 7

    def __init__(
        self,
        w_step: float,
        w_next: float,
        w_time: float,
        w_capture: float,
        w_cop: float,
        solver: str = "daqp",
    ) -> None:
        self.w = np.array([w_step, w_step, w_next, w_next, w_time, w_cop, w_cop], dtype=float)
        self.w_capture = float(w_capture)
        self._solver = make_solver(solver, self.N, 0, 2)
        self._H = np.zeros((self.N, self.N))
        self._g = np.zeros(self.N)
        self._A = np.zeros((0, self.N))
        self._b = np.zeros(0)
        # rows: (du2 - du1)_x, (du2 - du1)_y
        self._G = np.zeros((2, self.N))
        self._G[0, [0, 2]] = -1.0, 1.0
        self._G[1, [1, 3]] = -1.0, 1.0
        self._hl = np.zeros(2)
        self._hu = np.zeros(2)
        self._xl = np.zeros(self.N)
        self._xu = np.zeros(self.N)
        self._M = np.zeros((2, self.N))  # the capture rows
        self._r = np.zeros(2)
        self.n_failures = 0

    def solve(
        self,
        d: np.ndarray,
        e: np.ndarray,
        tau_nom: float,
        tau_bounds: tuple[float, float],
        sigma: float,
        du1_box: tuple[np.ndarray, np.ndarray],
        rel2_box: tuple[np.ndarray, np.ndarray] | None,
        omega: float,
        cop_box: tuple[np.ndarray, np.ndarray] | None = None,
        follow: bool = False,
        w_capture: float | None = None,
    ) -> StepSolution:
        """Solve for the step change.

        Args:
            d: Planned DCM minus the CoP held to touch-down (2,) [m] (the touch-down DCM
                moves by ``d + e`` per unit of ``tau``).
            e: DCM error to capture (2,) [m].
            tau_nom: ``exp(omega T_nom)`` of the plan's remaining time.
            tau_bounds: ``(tau_lo, tau_hi)`` (:func:`capture_time_bounds`).
            sigma: ``exp(-omega T2)`` of the next step (0: no next step).
            du1_box: ``(lo, hi)`` (2,) each: the allowed ``du1`` [m].
            rel2_box: ``(lo, hi)`` of ``du2 - du1`` [m] (``None``: no next step).
            omega: LIPM natural frequency [1/s] (for the reported time).
            cop_box: ``(lo, hi)`` of ``dp`` [m] (``None``: the CoP stays at ``p0``).
            follow: The next foothold moves with this one (a closing step landing beside
                it): ``u2`` changes by ``du1 + du2`` and ``rel2_box`` bounds ``du2``.
            w_capture: The capture residual's weight for this solve (``None``: the one
                given at construction).
        """
        M, r = self._M, self._r
        self._G[0, 0] = self._G[1, 1] = 0.0 if follow else -1.0
        for a in range(2):
            M[a, :] = 0.0
            M[a, a] = -1.0 if follow else -(1.0 - sigma)
            M[a, 2 + a] = -sigma
            M[a, 4] = d[a] + e[a]
            M[a, 5 + a] = -(tau_nom - 1.0)
            r[a] = d[a] * tau_nom
        wc = self.w_capture if w_capture is None else w_capture
        H, g = self._H, self._g
        np.matmul(M.T, M, out=H)
        H *= 2.0 * wc
        H[np.diag_indices(self.N)] += 2.0 * self.w
        np.matmul(M.T, r, out=g)
        g *= -2.0 * wc
        g[4] -= 2.0 * self.w[4] * tau_nom
        xl, xu = self._xl, self._xu
        xl[:2], xu[:2] = du1_box
        xl[4], xu[4] = tau_bounds
        if cop_box is None:
            xl[5:7] = 0.0
            xu[5:7] = 0.0
        else:
            xl[5:7], xu[5:7] = cop_box
        if rel2_box is None or sigma <= 0.0:
            xl[2:4] = 0.0
            xu[2:4] = 0.0
            self._hl[:] = -2.0
            self._hu[:] = 2.0
        else:
            xl[2:4] = -2.0
            xu[2:4] = 2.0
            self._hl[:], self._hu[:] = rel2_box
        res = self._solver.solve(H, g, self._A, self._b, self._G, self._hl, self._hu, xl, xu)
        if not res.ok or not np.all(np.isfinite(res.x)):
            self.n_failures += 1
            x = np.zeros(self.N)
            x[4] = min(max(tau_nom, tau_bounds[0]), tau_bounds[1])
            ok = False
        else:
            x = res.x
            ok = True
        resid = M @ x - r
        return StepSolution(
            du1=x[:2].copy(),
            du2=x[2:4].copy(),
            dp=x[5:7].copy(),
            remaining_s=math.log(max(x[4], 1.0)) / omega,
            residual=resid,
            residual_m=float(math.hypot(resid[0], resid[1])),
            ok=ok,
        )
