"""ZMP model predictive control (paper §2.2, eq. 6–9) as a constrained QP.

Per horizontal axis the error state is
:math:`\\Delta X_c = [\\Delta p_{rel}, \\Delta x, \\Delta \\dot x]^T` (measured-minus-desired
ZMP seen through the force sensor's first-order lag, CoM position and velocity
offsets added to the planned trajectory) and the input is the CoM acceleration
offset :math:`u_c = \\Delta \\ddot x`. With the calculated ZMP shift of the LIP
model (eq. 6) :math:`\\Delta p_{cal} = \\Delta x - (z_c/g) \\Delta \\ddot x` and the
sensor lag :math:`\\Delta p_{rel} = \\Delta p_{cal} / (1 + T s)` (eq. 7):

.. math::

    \\frac{d}{dt} \\Delta X_c =
    \\begin{bmatrix} -1/T & 1/T & 0 \\\\ 0 & 0 & 1 \\\\ 0 & 0 & 0 \\end{bmatrix} \\Delta X_c +
    \\begin{bmatrix} -z_c/(g T) \\\\ 0 \\\\ 1 \\end{bmatrix} u_c \\qquad (8)

It is discretised exactly (zero-order hold, matrix exponential by scaling and
squaring of a Taylor series) at the knot spacing ``h`` and the MPC (eq. 9)

.. math::

    \\min_{u_0..u_{N-1}} \\sum_{k=1}^{N} \\Delta X_k^T Q_c \\Delta X_k + R u_{k-1}^2,
    \\quad \\Delta X_{k+1} = A_c \\Delta X_k + B_c u_k

is condensed into a dense QP in the N inputs of each axis; the two axes form
one block-diagonal QP in 2N variables. Constraints (not in the paper; DESIGN
§4: without them, small R asks for ZMP shifts far outside the foot):

* :math:`|u_k| \\le` ``acc_bound`` (variable bounds);
* :math:`lo \\le p_{ref} + \\Delta p_{cal,k} \\le hi` for k = 0..N-1, with
  :math:`\\Delta p_{cal,k} = \\Delta x_k - (z_c/g) u_k`, i.e. the ZMP that the
  shifted CoM demands stays in the support region (bounds given per tick,
  assumed constant over the 48 ms horizon).

Hessian and constraint matrix are built once in ``__init__``; each tick only
the linear term and the constraint bounds are written in place and the one
persistent PIQP dense solver is updated (PIQP 0.7.0 has no warm start, and
``update()`` costs about as much as ``setup()``). ``solver="daqp"`` solves the
same QP with DAQP instead.

Each tick :math:`\\Delta p_{rel}` is the measurement; :math:`\\Delta x, \\Delta \\dot x`
start at 0 and are integrated over ``dt`` from the first input applied
(paper: "At time zero, given Δx = 0 and Δẋ = 0, and it is calculated by
integration of the control input").
"""

from __future__ import annotations

import math
import time

import numpy as np

from biped_gym import robot
from biped_gym.controllers.preview import solve_dare
from biped_gym._jit import bind
from biped_gym.controllers.zmp_mpc_kernels import (
    MpcConst,
    MpcIn,
    MpcOut,
    MpcQp,
    MpcState,
    mpc_apply,
    mpc_prepare,
)

__all__ = ["ZmpMpc", "expm", "discretize", "error_model", "benchmark", "simulate_error_response"]

_STATUS_OK = "ok"
# The sole rectangle in its own frame [m]: the default support bounds of the examples.
_SOLE_LO = np.array([robot.SOLE_X_MIN, -robot.SOLE_Y_HALF])
_SOLE_HI = np.array([robot.SOLE_X_MAX, robot.SOLE_Y_HALF])


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series.

    Accurate to machine precision for the small matrices used here: the
    matrix is scaled by :math:`2^{-s}` to norm ≤ 0.5, the series is summed to
    20 terms and the result squared s times.

    Args:
        m: Square matrix, shape (n, n).

    Returns:
        :math:`e^{M}`, shape (n, n).
    """
    m = np.asarray(m, dtype=float)
    nrm = np.linalg.norm(m, ord=np.inf)
    s = max(0, int(math.ceil(math.log2(nrm / 0.5)))) if nrm > 0.5 else 0
    a = m / (2.0**s)
    term = np.eye(m.shape[0])
    out = term.copy()
    for k in range(1, 21):
        term = term @ a / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def error_model(
    sensor_lag_s: float, com_height_m: float, g: float = 9.81
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous error model of eq. (8).

    Args:
        sensor_lag_s: ZMP sensor time constant T [s].
        com_height_m: CoM height z_c [m].
        g: Gravity [m/s^2].

    Returns:
        ``(A, B)``: shapes (3, 3) and (3,), state ``[dp_rel, dx, dxd]``, input ``dxdd``.
    """
    t = sensor_lag_s
    a = np.array([[-1.0 / t, 1.0 / t, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    b = np.array([-com_height_m / (g * t), 0.0, 1.0])
    return a, b


def discretize(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation.

    :math:`\\exp\\left(\\begin{bmatrix} A & B \\\\ 0 & 0 \\end{bmatrix} h\\right) =
    \\begin{bmatrix} A_d & B_d \\\\ 0 & 1 \\end{bmatrix}`.

    Args:
        a: Continuous state matrix, shape (n, n).
        b: Continuous input vector, shape (n,).
        h: Sample time [s].

    Returns:
        ``(A_d, B_d)``, shapes (n, n) and (n,).
    """
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a
    m[:n, n] = b
    e = expm(m * h)
    return e[:n, :n].copy(), e[:n, n].copy()


class ZmpMpc:
    """Constrained ZMP MPC of eq. (9), one persistent QP for both axes.

    Example:
        >>> from biped_gym import robot
        >>> lo = np.array([robot.SOLE_X_MIN, -robot.SOLE_Y_HALF])
        >>> hi = np.array([robot.SOLE_X_MAX, robot.SOLE_Y_HALF])
        >>> mpc = ZmpMpc(com_height_m=0.685)
        >>> dx, dxd, dxdd = mpc.step(np.array([0.02, 0.0]), np.zeros(2), lo, hi)

    Args:
        dt: Control period [s] (the internal state is integrated at it).
        horizon: Number of knots N.
        knot_dt: Knot spacing h [s].
        sensor_lag_s: ZMP (force sensor) time constant T [s].
        com_height_m: CoM height z_c [m].
        g: Gravity [m/s^2].
        Qc: State weights ``(w_dp_rel, w_dx, w_dxd)``.
        R: Input weight.
        acc_bound: Bound on ``|dxdd|`` [m/s^2].
        solver: ``"piqp"`` (dense PIQP) or ``"daqp"``.
        max_iter: Solver iteration limit.
        terminal_cost: Weight the last knot with the DARE solution of the knot
            model instead of ``Qc`` (default True; False is the paper's eq. 9,
            whose closed loop slowly diverges: see the module docstring).

    Attributes:
        last_status: ``"ok"`` or a failure description of the last solve.
        last_iterations: Solver iterations of the last solve.
        last_solve_time_s: Wall time of the last update + solve [s].
        n_failures: Number of solves that failed (fallback used) since ``reset``.
        last_solution: Last input sequence, shape (2, N) [m/s^2] (x row, y row).

    Raises:
        ValueError: Naming the argument and its allowed range.
    """

    def __init__(
        self,
        *,
        dt: float = 0.001,
        horizon: int = 12,
        knot_dt: float = 0.004,
        sensor_lag_s: float = 0.05,
        com_height_m: float,
        g: float = 9.81,
        Qc: tuple[float, float, float] = (1.0, 1.0, 1.0),  # noqa: N803 (paper's symbol)
        R: float = 1e-6,  # noqa: N803
        acc_bound: float = 10.0,
        solver: str = "piqp",
        max_iter: int = 100,
        terminal_cost: bool = True,
    ) -> None:
        def _pos(name: str, val: float) -> None:
            if not isinstance(val, (int, float)) or not math.isfinite(val) or val <= 0.0:
                raise ValueError(f"ZmpMpc: {name}={val!r}: allowed a finite value > 0")

        for name, val in (
            ("dt", dt),
            ("knot_dt", knot_dt),
            ("sensor_lag_s", sensor_lag_s),
            ("com_height_m", com_height_m),
            ("g", g),
            ("R", R),
            ("acc_bound", acc_bound),
        ):
            _pos(name, val)
        if not isinstance(horizon, (int, np.integer)) or not 1 <= horizon <= 200:
            raise ValueError(f"ZmpMpc: horizon={horizon!r}: allowed an integer in [1, 200]")
        if not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise ValueError(f"ZmpMpc: max_iter={max_iter!r}: allowed an integer >= 1")
        qc = np.asarray(Qc, dtype=float)
        if qc.shape != (3,) or not np.all(np.isfinite(qc)) or np.any(qc < 0.0):
            raise ValueError(f"ZmpMpc: Qc={Qc!r}: allowed three finite weights >= 0")
        if solver not in ("piqp", "daqp"):
            raise ValueError(f"ZmpMpc: solver={solver!r}: allowed 'piqp' or 'daqp'")

        self.dt = float(dt)
        self.horizon = n = int(horizon)
        self.knot_dt = float(knot_dt)
        self.sensor_lag_s = float(sensor_lag_s)
        self.com_height_m = float(com_height_m)
        self.g = float(g)
        self.Qc = qc
        self.R = float(R)
        self.acc_bound = float(acc_bound)
        self.solver = solver
        self.max_iter = int(max_iter)
        k_zmp = self.com_height_m / self.g

        ac, bc = error_model(self.sensor_lag_s, self.com_height_m, self.g)
        self.A_knot, self.B_knot = discretize(ac, bc, self.knot_dt)
        self.A_tick, self.B_tick = discretize(ac, bc, self.dt)

        # Condensed prediction X_k = Phi_k x0 + Gamma_k U (k = 1..N), one axis.
        phi = np.zeros((3 * n, 3))
        gam = np.zeros((3 * n, n))
        ak = np.eye(3)
        powers = [np.eye(3)]
        for _ in range(n):
            powers.append(powers[-1] @ self.A_knot)
        for k in range(1, n + 1):
            ak = powers[k]
            phi[3 * (k - 1) : 3 * k] = ak
            for j in range(k):
                gam[3 * (k - 1) : 3 * k, j] = powers[k - 1 - j] @ self.B_knot
        qbar = np.kron(np.eye(n), np.diag(qc))
        self.terminal_cost = bool(terminal_cost)
        if self.terminal_cost:
            # Infinite-horizon tail: the last knot's weight is the DARE solution, so
            # the unconstrained MPC equals the LQR of the knot model (stabilising).
            # The paper's eq. (9) has no terminal cost; its closed loop then has a
            # slowly diverging mode (the LIP's instability: a 48 ms horizon cannot
            # see the payoff of moving the ZMP to bring dx back).
            self.P_terminal = solve_dare(
                self.A_knot, self.B_knot[:, None], np.diag(qc), np.array([[self.R]])
            )
            qbar[-3:, -3:] = self.P_terminal
        else:
            self.P_terminal = np.diag(qc)
        h1 = 2.0 * (gam.T @ qbar @ gam + self.R * np.eye(n))
        f1 = 2.0 * gam.T @ qbar @ phi  # linear term = f1 @ x0
        # Scale the objective to O(1) (same minimiser, better solver tolerances).
        self._scale = 1.0 / float(np.max(np.diag(h1)))
        h1 *= self._scale
        f1 *= self._scale
        # ZMP shift at knots k = 0..N-1: dp_cal_k = dx_k - k_zmp u_k = S x0 + M U.
        s1 = np.zeros((n, 3))
        m1 = -k_zmp * np.eye(n)
        s1[0, 1] = 1.0
        for k in range(1, n):
            s1[k] = phi[3 * (k - 1) + 1]
            m1[k] += gam[3 * (k - 1) + 1]
        self._phi, self._gam = phi, gam

        nv = 2 * n
        self._H = np.asfortranarray(np.kron(np.eye(2), h1))
        self._G = np.asfortranarray(np.kron(np.eye(2), m1))
        self._F = f1  # (n, 3), per axis
        self._S = s1  # (n, 3), per axis
        # Unconstrained first-input gain (fallback): u0 = -K x0.
        # Unconstrained minimiser of one axis: U* = -K x0 (K = H1^-1 F1, (n, 3)).
        self._K = np.linalg.solve(h1, f1)
        self._K0 = self._K[0].copy()
        self._KT = np.ascontiguousarray(-self._K.T)  # (3, n): U*(2, n) = x0 (2, 3) @ _KT
        self._M1T = np.ascontiguousarray(m1.T)  # (n, n): computed ZMP rows, G1 U = U @ M1^T
        for arr in (
            self._H,
            self._G,
            self._F,
            self._S,
            self._K,
            self._K0,
            self._KT,
            self._M1T,
            self.A_knot,
            self.B_knot,
        ):
            arr.setflags(write=False)
        self._uu = np.zeros((2, n))  # unconstrained minimiser, per axis
        #: Ticks whose unconstrained minimiser was feasible (so no solver call was needed).
        self.n_unconstrained = 0

        # Per-tick buffers (written in place).
        self._x0 = np.zeros((2, 3))
        self._c = np.zeros(nv)
        self._hl = np.zeros(nv)
        self._hu = np.zeros(nv)
        self._lo_off = np.zeros(2)
        self._hi_off = np.zeros(2)
        self._xl = np.full(nv, -self.acc_bound)
        self._xu = np.full(nv, self.acc_bound)
        self._c2 = self._c.reshape(2, n)
        self._hl2 = self._hl.reshape(2, n)
        self._hu2 = self._hu.reshape(2, n)
        self._u = np.zeros(2)
        self._dx = np.zeros(2)
        self._dxd = np.zeros(2)
        self._out = (np.zeros(2), np.zeros(2), np.zeros(2))
        self.last_solution = np.zeros((2, n))
        # The kernels' bundles (views of the arrays above, built once).
        self._const = MpcConst(self._F, self._S, self._KT, self._M1T)
        self._state = MpcState(self._dx, self._dxd, self._u, self.last_solution)
        self._qpd = MpcQp(
            self._x0, self._lo_off, self._hi_off, self._c2, self._hl2, self._hu2, self._uu
        )
        self._outs = MpcOut(*self._out)
        self._in = MpcIn(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
        self._bind_kernels()
        if solver == "daqp":
            import daqp

            self._daqp = daqp
            self._bu = np.zeros(2 * nv)
            self._bl = np.zeros(2 * nv)
            self._bu[:nv] = self.acc_bound
            self._bl[:nv] = -self.acc_bound
            self._sense = np.zeros(2 * nv, dtype=np.int32)
            self._Hc = np.ascontiguousarray(self._H)
            self._Gc = np.ascontiguousarray(self._G)
        else:
            import piqp

            self._piqp = piqp
            self._qp = piqp.DenseSolver()
            st = self._qp.settings
            st.iterative_refinement_always_enabled = True
            st.max_iter = self.max_iter
            st.verbose = False
            st.compute_timings = False
            if hasattr(st, "num_threads"):
                st.num_threads = 1
            self._hl[:] = -1.0
            self._hu[:] = 1.0
            self._qp.setup(
                self._H, self._c, None, None, self._G, self._hl, self._hu, self._xl, self._xu
            )
        self.reset()

    def _bind_kernels(self) -> None:
        """The kernels bound to the bundles' types (the bundles are passed at each call)."""
        ab, st = self.acc_bound, self._state
        self._prepare = bind(mpc_prepare, self._in, self._const, ab, st, self._qpd)
        self._apply = bind(mpc_apply, self._uu, True, st, self._outs, self.dt)

    # ------------------------------------------------------------------ state
    def reset(self, *, dx: np.ndarray | None = None, dxd: np.ndarray | None = None) -> None:
        """Reset the integrated offsets and the statistics.

        Args:
            dx: Initial CoM position offset [m], shape (2,); default 0.
            dxd: Initial CoM velocity offset [m/s], shape (2,); default 0.
        """
        self._dx[:] = 0.0 if dx is None else dx
        self._dxd[:] = 0.0 if dxd is None else dxd
        self._u[:] = 0.0
        self.last_solution[:] = 0.0
        self.last_status = _STATUS_OK
        self.last_iterations = 0
        self.last_solve_time_s = 0.0
        self.n_failures = 0
        self.n_unconstrained = 0

    @property
    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ``(dx, dxd)`` [m, m/s] (copies)."""
        return self._dx.copy(), self._dxd.copy()

    # ------------------------------------------------------------------- step
    def step(
        self,
        zmp_error: np.ndarray,
        zmp_ref: np.ndarray,
        zmp_lo: np.ndarray,
        zmp_hi: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control tick: solve the QP, apply the first input, integrate.

        Args:
            zmp_error: Measured minus desired ZMP :math:`\\Delta p_{rel}` [m], shape (2,).
            zmp_ref: Desired (planned) ZMP :math:`p_{ref}` [m], world xy, shape (2,).
            zmp_lo: Lower support bounds [m], world xy, shape (2,).
            zmp_hi: Upper support bounds [m], world xy, shape (2,).

        Returns:
            ``(dx, dxd, dxdd)``, each shape (2,): CoM position [m], velocity
            [m/s] and acceleration [m/s^2] offsets at this tick, to be added to
            the planned CoM reference. ``dxdd`` is the input applied over the
            next ``dt``; the internal ``dx, dxd`` are then integrated with it.
            The returned arrays are reused on the next call (copy to keep).
            Never raises: on solver failure (or non-finite inputs) the
            unconstrained MPC gain saturated to the first-knot constraints is
            used and ``n_failures`` incremented.
        """
        n = self.horizon
        x0 = self._x0
        lo_off, hi_off = self._lo_off, self._hi_off
        t_start = time.perf_counter()
        # Condensed data (c, h_l, h_u) and the unconstrained minimiser U* = -K x0.
        # When U* satisfies every constraint it is the QP's optimum (a convex QP whose
        # unconstrained minimiser is feasible), so the solver runs only when a
        # constraint would be active.
        inp = self._in  # the inputs, copied into the bound kernel's arrays
        inp.zmp_error[:] = zmp_error
        inp.zmp_ref[:] = zmp_ref
        inp.zmp_lo[:] = zmp_lo
        inp.zmp_hi[:] = zmp_hi
        flag = self._prepare(inp, self._const, self.acc_bound, self._state, self._qpd)
        ok_in = flag != 2
        solved = False
        status = "failed"
        sol = self._uu
        if flag == 0:
            solved = True
            status = _STATUS_OK
            self.last_iterations = 0
            self.n_unconstrained += 1
        try:
            if solved:
                pass
            elif self.solver == "piqp":
                self._qp.update(c=self._c, h_l=self._hl, h_u=self._hu)
                st = self._qp.solve()
                res = self._qp.result
                self.last_iterations = int(res.info.iter)
                if st == self._piqp.PIQP_SOLVED:
                    sol = res.x
                    solved = bool(np.isfinite(sol).all())
                status = str(st)
            else:
                self._bu[2 * n :] = self._hu
                self._bl[2 * n :] = self._hl
                sol, _, flag, info = self._daqp.solve(
                    self._Hc,
                    self._c,
                    self._Gc,
                    self._bu,
                    self._bl,
                    self._sense,
                    iter_limit=self.max_iter * 10,
                )
                self.last_iterations = int(info.get("iterations", 0))
                solved = flag == 1 and bool(np.isfinite(sol).all())
                status = f"daqp exitflag {flag}"
        except Exception as exc:  # noqa: BLE001 (never raise mid-episode)
            status = f"exception: {exc!r}"
        self.last_solve_time_s = time.perf_counter() - t_start

        use_sol = solved and ok_in
        if use_sol:
            self.last_status = _STATUS_OK
            if sol is not self._uu:  # the solver's: into the bound kernel's array
                self._uu[:] = np.reshape(sol, (2, n))
        else:
            self.n_failures += 1
            self.last_status = status if not solved else "non-finite input"
            # Fallback: unconstrained first input, saturated to |u| <= acc_bound and
            # to the first-knot ZMP bound  lo <= dx - (z_c/g) u <= hi  (when feasible).
            k_zmp = self.com_height_m / self.g
            for ax in range(2):
                u = -float(self._K0 @ x0[ax])
                u_hi = (x0[ax, 1] - lo_off[ax]) / k_zmp
                u_lo = (x0[ax, 1] - hi_off[ax]) / k_zmp
                if u_lo <= u_hi:
                    u = min(max(u, u_lo), u_hi)
                u = min(max(u, -self.acc_bound), self.acc_bound)
                self._u[ax] = u
            sol = self._uu
        out_dx, out_dxd, out_u = self._out
        # Store the solution, output the offsets, integrate them over one tick with the
        # applied (constant) input.
        self._apply(self._uu, use_sol, self._state, self._outs, self.dt)
        return out_dx, out_dxd, out_u


def simulate_error_response(
    mpc: ZmpMpc | None,
    *,
    t_end_s: float = 2.0,
    t_inject_s: float = 1.0,
    amplitude_m: float = 0.15,
    zmp_ref: np.ndarray | None = None,
    zmp_lo: np.ndarray | None = None,
    zmp_hi: np.ndarray | None = None,
    sensor_lag_s: float = 0.05,
    com_height_m: float = 0.685,
    g: float = 9.81,
    dt: float = 0.001,
) -> dict[str, np.ndarray]:
    """Closed-loop simulation of the paper's Figure 3 experiment (x axis).

    The plant is the error model of eq. (8) discretised exactly at ``dt``,
    starting at 0; at ``t_inject_s`` the amplitude is added to
    :math:`\\Delta p_{rel}` (x axis). Each tick the MPC gets the plant's
    :math:`\\Delta p_{rel}` as the measured ZMP error and its first input is
    applied for one tick (the MPC's own integrated :math:`\\Delta x,
    \\Delta \\dot x` then equal the plant's). With ``mpc=None`` the input is 0:
    the sensor lag alone (time constant T).

    Args:
        mpc: The controller (reset here), or None for the open loop.
        t_end_s: Simulated time [s].
        t_inject_s: Time of the error injection [s].
        amplitude_m: Injected ZMP error [m].
        zmp_ref: Desired ZMP [m] (default 0).
        zmp_lo, zmp_hi: Lower and upper support bounds [m] (default the sole, ``robot.SOLE_*``).
        sensor_lag_s: Plant sensor lag T [s].
        com_height_m: Plant CoM height [m].
        g: Gravity [m/s^2].
        dt: Control period [s].

    Returns:
        Arrays over ticks: ``t`` [s], ``dp_rel``, ``dx``, ``dxd``, ``u``, ``dp_cal``
        (x axis) and ``solve_time_s``.
    """
    ref = np.zeros(2) if zmp_ref is None else np.asarray(zmp_ref, dtype=float)
    lo = _SOLE_LO.copy() if zmp_lo is None else np.asarray(zmp_lo, dtype=float)
    hi = _SOLE_HI.copy() if zmp_hi is None else np.asarray(zmp_hi, dtype=float)
    a1, b1 = discretize(*error_model(sensor_lag_s, com_height_m, g), dt)
    n = int(round(t_end_s / dt)) + 1
    i_inj = int(round(t_inject_s / dt))
    x = np.zeros((3, 2))  # columns: axes
    rec: dict[str, np.ndarray] = {
        k: np.zeros(n) for k in ("dp_rel", "dx", "dxd", "u", "dp_cal", "solve_time_s")
    }
    rec["t"] = np.arange(n) * dt
    if mpc is not None:
        mpc.reset()
    k_zmp = com_height_m / g
    for i in range(n):
        if i == i_inj:
            x[0, 0] += amplitude_m
        if mpc is not None:
            _, _, u = mpc.step(x[0], ref, lo, hi)
            u = u.copy()
            rec["solve_time_s"][i] = mpc.last_solve_time_s
        else:
            u = np.zeros(2)
        rec["dp_rel"][i], rec["dx"][i], rec["dxd"][i] = x[:, 0]
        rec["u"][i] = u[0]
        rec["dp_cal"][i] = x[1, 0] - k_zmp * u[0]
        x = a1 @ x + np.outer(b1, u)
    return rec


def benchmark(
    n_solves: int = 2000,
    *,
    solver: str = "piqp",
    R: float = 1e-6,
    seed: int = 0,  # noqa: N803
) -> float:
    """Median wall time per MPC tick (update + solve) [µs] on random errors.

    Args:
        n_solves: Number of ticks.
        solver: ``"piqp"`` or ``"daqp"``.
        R: Input weight.
        seed: Random seed of the ZMP errors.

    Returns:
        Median ``last_solve_time_s`` in microseconds.
    """
    rng = np.random.default_rng(seed)
    mpc = ZmpMpc(com_height_m=0.685, R=R, solver=solver)
    lo, hi = _SOLE_LO.copy(), _SOLE_HI.copy()
    ref = np.zeros(2)
    times = np.empty(n_solves)
    for i in range(n_solves):
        mpc.step(rng.uniform(-0.05, 0.05, 2), ref, lo, hi)
        times[i] = mpc.last_solve_time_s
    return float(np.median(times) * 1e6)


if __name__ == "__main__":
    for name in ("piqp", "daqp"):
        print(f"ZmpMpc {name}: median {benchmark(solver=name):.1f} us per solve (24 variables)")
