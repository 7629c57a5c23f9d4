"""Dense QP solvers behind one small interface.

Every solver solves

    minimize    ½ xᵀ H x + gᵀ x
    subject to  A x = b
                h_l ≤ G x ≤ h_u
                x_l ≤ x ≤ x_u

and returns a :class:`QpResult`; none of them raises on a failed solve (the
caller decides the fallback from ``result.ok``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

INF = 1e30

#: DAQP's status texts of the common exit flags, made once.
_EXITFLAG: dict[int, str] = {f: f"exitflag {f}" for f in range(-8, 3)}


@dataclass(kw_only=True)
class QpResult:
    """Outcome of one QP solve.

    Attributes:
        x: Primal solution (a copy), or NaNs when no solution was found.
        ok: True if the solver reported an optimal solution.
        status: Solver-specific status text.
        iterations: Solver iterations.
        solve_time_s: Wall time of the solve call [s].
    """

    x: np.ndarray
    ok: bool
    status: str
    iterations: int
    solve_time_s: float


class QpSolver:
    """Base class: a dense QP solver for problems of fixed size."""

    name: str = "base"

    def __init__(self, n: int, n_eq: int, n_ineq: int) -> None:
        self.n, self.n_eq, self.n_ineq = n, n_eq, n_ineq

    def solve(
        self,
        H: np.ndarray,
        g: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
        G: np.ndarray,
        h_l: np.ndarray,
        h_u: np.ndarray,
        x_l: np.ndarray,
        x_u: np.ndarray,
    ) -> QpResult:
        """Solve the QP; see the module docstring for the form."""
        raise NotImplementedError


class PiqpSolver(QpSolver):
    """PIQP's dense interior-point solver.

    PIQP 0.7 has no warm start and ``update`` costs the same as ``setup``, so
    each call sets the problem up afresh, single-threaded.

    Settings (measured on recorded WBC QPs of flat, fast, stairs and push walks,
    1,265 QPs, against DAQP's solutions):

    - ``preconditioner_iter=1`` (PIQP's default 10) and iterative refinement only
      when PIQP asks for it (``iterative_refinement_always=False``): median solve
      140–150 µs instead of 226–240 µs, 12–13 iterations, largest relative
      difference to DAQP 4.4e-7, no failures. PIQP's defaults plus always-on
      refinement (the earlier setting) reported 6 of those feasible QPs primal
      infeasible; 0 preconditioner iterations reported 2 of them.
    - Primal-infeasibility tolerance 1e-8 (PIQP's default 1e-4): a swing foot's
      wrench is switched off by equal bounds (``x_l = x_u = 0``), and with the
      default PIQP declared 12 such QPs of closed-loop fast, stairs and slope walks
      primal infeasible after 8–9 iterations; DAQP solves all 12 (equality
      residual ≤ 2e-13) and with 1e-8 PIQP does too, in 11–13 iterations.
    - Duality-gap tolerance 1e-10 (PIQP's default 1e-8): with the default, PIQP
      stopped 6e-10 inside a nearly active CoP row and a weakly determined ankle
      moment differed from DAQP's by 4.7e-6 relative.
    """

    name = "piqp"

    def __init__(
        self,
        n: int,
        n_eq: int,
        n_ineq: int,
        *,
        max_iter: int = 100,
        duality_gap_abs: float = 1e-10,
        preconditioner_iter: int = 1,
        iterative_refinement_always: bool = False,
        primal_infeasibility_eps: float = 1e-8,
    ) -> None:
        super().__init__(n, n_eq, n_ineq)
        import piqp

        self._piqp = piqp
        s = self._solver = piqp.DenseSolver()
        s.settings.iterative_refinement_always_enabled = bool(iterative_refinement_always)
        s.settings.preconditioner_iter = int(preconditioner_iter)
        s.settings.max_iter = int(max_iter)
        s.settings.num_threads = 1
        s.settings.verbose = False
        s.settings.eps_duality_gap_abs = float(duality_gap_abs)
        s.settings.eps_duality_gap_rel = 0.1 * float(duality_gap_abs)
        s.settings.eps_primal_inf = float(primal_infeasibility_eps)
        # setup's arguments, filled in place each call: column-major matrices (what
        # PIQP's dense interface takes) and the inequality bounds with INF as +-inf
        self._H = np.zeros((n, n), order="F")
        self._A = np.zeros((n_eq, n), order="F")
        self._G = np.zeros((n_ineq, n), order="F")
        self._hl = np.zeros(n_ineq)
        self._hu = np.zeros(n_ineq)
        self._inf = np.zeros(n_ineq, dtype=bool)

    def solve(self, H, g, A, b, G, h_l, h_u, x_l, x_u) -> QpResult:
        t0 = time.perf_counter()
        s = self._solver
        hl, hu, inf = self._hl, self._hu, self._inf
        np.copyto(hl, h_l)
        np.less_equal(h_l, -INF, out=inf)
        np.copyto(hl, -np.inf, where=inf)
        np.copyto(hu, h_u)
        np.greater_equal(h_u, INF, out=inf)
        np.copyto(hu, np.inf, where=inf)
        np.copyto(self._H, H)
        np.copyto(self._A, A)
        np.copyto(self._G, G)
        s.setup(self._H, g, self._A, b, self._G, hl, hu, x_l, x_u)
        status = s.solve()
        dt = time.perf_counter() - t0
        ok = status == self._piqp.PIQP_SOLVED
        x = s.result.x.copy() if ok else np.full(self.n, np.nan)
        return QpResult(
            x=x, ok=ok, status=str(status), iterations=int(s.result.info.iter), solve_time_s=dt
        )


class DaqpSolver(QpSolver):
    """DAQP's dual active-set solver (dense), through a persistent ``daqp.Model``.

    Bounds are passed as DAQP's simple bounds, equalities with ``sense = 5``. The
    workspace is allocated once (first call) and each tick only updates the numbers.
    The constraint senses are passed on every update, which makes each solve a cold
    start: the result never depends on earlier ticks or episodes.
    """

    name = "daqp"

    def __init__(self, n: int, n_eq: int, n_ineq: int, *, iter_limit: int = 1000) -> None:
        super().__init__(n, n_eq, n_ineq)
        import daqp

        self._daqp = daqp
        self._iter_limit = iter_limit
        m = n_eq + n_ineq
        self._C = np.zeros((m, n))
        self._bu = np.zeros(n + m)
        self._bl = np.zeros(n + m)
        self._sense = np.zeros(n + m, dtype=np.int32)
        self._sense[n : n + n_eq] = 5
        self._model = None
        self._views: tuple[np.ndarray, ...] | None = None

    def bind_buffers(self) -> tuple[np.ndarray, ...]:
        """Views ``(A, b, G, h_l, h_u, x_l, x_u)`` of the solver's packed arrays.

        A caller that writes its problem into these views saves the packing copies:
        :meth:`solve` recognises them and copies only ``b`` into the lower bounds.
        """
        n, ne = self.n, self.n_eq
        self._views = (
            self._C[:ne],
            self._bu[n : n + ne],
            self._C[ne:],
            self._bl[n + ne :],
            self._bu[n + ne :],
            self._bl[:n],
            self._bu[:n],
        )
        return self._views

    def solve(self, H, g, A, b, G, h_l, h_u, x_l, x_u) -> QpResult:
        t0 = time.perf_counter()
        n, ne = self.n, self.n_eq
        v = self._views
        if (
            v is not None
            and A is v[0]
            and b is v[1]
            and G is v[2]
            and h_l is v[3]
            and h_u is v[4]
            and x_l is v[5]
            and x_u is v[6]
        ):
            self._bl[n : n + ne] = b  # already packed, but equalities need both bounds
        else:
            self._C[:ne] = A
            self._C[ne:] = G
            self._bu[:n] = x_u
            self._bl[:n] = x_l
            self._bu[n : n + ne] = b
            self._bl[n : n + ne] = b
            self._bu[n + ne :] = h_u
            self._bl[n + ne :] = h_l
        try:
            if self._model is None:
                model = self._daqp.Model()
                flag = model.setup(H, g, self._C, self._bu, self._bl, self._sense)
                flag = flag[0] if isinstance(flag, tuple) else flag
                if flag < 0:
                    raise RuntimeError(f"daqp setup exitflag {flag}")
                model.settings = {"iter_limit": self._iter_limit}
                self._model = model
            else:
                model = self._model
                flag = model.update(
                    H=H, f=g, A=self._C, bupper=self._bu, blower=self._bl, sense=self._sense
                )
                if flag < 0:
                    raise RuntimeError(f"daqp update exitflag {flag}")
            x, _fval, flag, info = model.solve()
        except Exception as exc:  # noqa: BLE001 (never raise mid-episode)
            self._model = None  # set up afresh next time
            return QpResult(
                x=np.full(n, np.nan),
                ok=False,
                status=f"exception: {exc!r}",
                iterations=0,
                solve_time_s=time.perf_counter() - t0,
            )
        dt = time.perf_counter() - t0
        ok = flag == 1
        return QpResult(
            x=x if ok else np.full(n, np.nan),  # DAQP returns a fresh array
            ok=ok,
            status=_EXITFLAG.get(flag) or f"exitflag {flag}",
            iterations=int(info["iterations"]),
            solve_time_s=dt,
        )


SOLVERS: dict[str, type[QpSolver]] = {"piqp": PiqpSolver, "daqp": DaqpSolver}


def make_solver(name: str, n: int, n_eq: int, n_ineq: int) -> QpSolver:
    """Create a solver by name (``"piqp"`` or ``"daqp"``)."""
    if name not in SOLVERS:
        raise ValueError(f"unknown QP solver {name!r}; allowed: {sorted(SOLVERS)}")
    return SOLVERS[name](n, n_eq, n_ineq)
