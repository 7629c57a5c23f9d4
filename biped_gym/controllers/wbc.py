"""Whole-body dynamics QP of the paper (§3, eq. 10–24).

Decision variables ``x = [q̈ (18), w_R (6), w_L (6)]`` (30): joint-space
accelerations and one 6-D ground-reaction wrench per foot, expressed in the
sole frame at the sole centre (``[Fx, Fy, Fz, Mx, My, Mz]``).

The actuated torques are eliminated exactly: with the dynamics (eq. 10)
``M q̈ + h = Sᵀτ + Σ J_iᵀ w_i`` the six floating-base rows are the equality
constraint and the twelve actuated rows *define* ``τ = M_a q̈ + h_a − Σ J_{a,i}ᵀ w_i``;
torque limits become the two-sided inequality rows ``−τ_max ≤ τ ≤ τ_max``.
This is the paper's 48-variable problem with τ substituted (the same optimum),
30 variables instead of 42.

Cost (eq. 22): ``½ Σ_k w_k² ‖A_k x − b_k‖²`` over the tasks
* COM→foot relative position, both feet (eq. 13/14, Table 2 gains),
* base orientation (roll, pitch, yaw),
* swing-foot orientation,
* stance-foot zero acceleration as a *soft* task (eq. 15),
* arm joints,
* ZMP per stance foot (eq. 19): ``p*_x F_z + M_y`` and ``p*_y F_z − M_x``,
* force reference ``w − w_ref`` with ``w_ref = [0, 0, F_z^ref, 0, 0, 0]`` (eq. 5),
plus a small regularisation on q̈ and the wrenches.

Constraints (eq. 20–22): friction pyramid ``|Fx|, |Fy| ≤ μ Fz``; CoP inside
the sole rectangle; ``|Mz| ≤ M_max``; torque limits; acceleration bounds.
The problem size never changes: a swing foot's wrench is switched off by its
bounds (scaled by a contact ramp in [0, 1]), a task by a zero weight. The
stacked task matrix is preallocated; each tick only numbers are written.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from biped_gym import robot
from biped_gym._jit import bind
from biped_gym.controllers.config import WbcGains, WbcLimits
from biped_gym.controllers.dynamics import NA, NV, RobotDynamics
from biped_gym.controllers.qp_solvers import INF, QpResult, make_solver
from biped_gym.controllers.wbc_kernels import (
    BASE_GAINS,
    QpArrays,
    QpParams,
    QpRef,
    QpScratch,
    build_wbc_qp,
    wbc_torques,
)

NX = NV + 12  # q̈, two wrenches
N_EQ = 6
N_FOOT_INEQ = 10
N_INEQ = NA + 2 * N_FOOT_INEQ


@dataclass(kw_only=True, frozen=True)
class WbcReference:
    """Per-tick references for the QP (world frame, SI units). Preallocated; fill in place
    (frozen: the compiled build keeps views of these arrays)."""

    com_pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    com_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    com_acc: np.ndarray = field(default_factory=lambda: np.zeros(3))
    foot_pos: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    foot_vel: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    foot_acc: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    foot_rot: np.ndarray = field(default_factory=lambda: np.tile(np.eye(3), (2, 1, 1)))
    base_rot: np.ndarray = field(default_factory=lambda: np.eye(3))
    arm_pos: np.ndarray = field(default_factory=lambda: np.zeros(2))
    arm_vel: np.ndarray = field(default_factory=lambda: np.zeros(2))  #: [rad/s]
    arm_acc: np.ndarray = field(default_factory=lambda: np.zeros(2))  #: [rad/s^2]
    #: Contact ramp per foot in [0, 1]: scales the wrench bounds and the stance tasks.
    contact: np.ndarray = field(default_factory=lambda: np.zeros(2))
    #: Desired CoP in each sole frame [m] (x, y).
    cop: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    force_z: np.ndarray = field(default_factory=lambda: np.zeros(2))


class WholeBodyQP:
    """Builds and solves the paper's whole-body QP once per tick.

    Args:
        dynamics: The robot model; :meth:`RobotDynamics.update` must have been
            called for the current state before :meth:`solve`.
        gains: Task weights and gains.
        limits: Constraint parameters.
        solver: ``"daqp"`` (default, measured fastest) or ``"piqp"``.
    """

    def __init__(
        self,
        dynamics: RobotDynamics,
        *,
        gains: WbcGains | None = None,
        limits: WbcLimits | None = None,
        solver: str = "daqp",
        tau_max: np.ndarray | None = None,
    ) -> None:
        self.dyn = dynamics
        self.gains = gains or WbcGains()
        self.limits = limits or WbcLimits()
        self.solver_name = solver
        self.solver = make_solver(solver, NX, N_EQ, N_INEQ)
        self.tau_max = (
            np.asarray(tau_max, float)
            if tau_max is not None
            else robot.torque_limits(robot.load_model())
        )
        # Torque bounds the QP uses [N*m]: ``tau_max`` unless lowered by set_torque_limits.
        self._tau_lim = self.tau_max.copy()
        self.H = np.zeros((NX, NX))
        self.g = np.zeros(NX)
        views = self.solver.bind_buffers() if hasattr(self.solver, "bind_buffers") else None
        if views is not None:
            # The solver's own packed arrays: the build writes straight into them.
            self.A_eq, self.b_eq, self.G, self.h_l, self.h_u, self.x_l, self.x_u = views
        else:
            self.A_eq = np.zeros((N_EQ, NX))
            self.b_eq = np.zeros(N_EQ)
            self.G = np.zeros((N_INEQ, NX))
            self.h_l = np.zeros(N_INEQ)
            self.h_u = np.zeros(N_INEQ)
            self.x_l = np.zeros(NX)
            self.x_u = np.zeros(NX)
        self.h_l[:] = -INF
        self._reg = np.zeros(NX)
        self._reg[:NV] = self.gains.reg_qdd
        self._reg[NV:] = self.gains.reg_wrench
        self._wrench_ub = np.zeros(6)
        self._build_constant_rows()
        self._gains = self._pack_gains()
        # The compiled build's bundles (views of the arrays above, built once).
        self._par = QpParams(self._gains, self._reg, self._tau_lim, self._wrench_ub)
        self._scr = QpScratch(
            np.zeros((27, NV)), np.zeros(27), np.zeros(27), np.zeros(3), np.zeros((3, 3))
        )
        self._out = QpArrays(
            self.H, self.g, self.A_eq, self.b_eq, self.G, self.h_l, self.h_u, self.x_l, self.x_u
        )
        self._arm = np.zeros((2, 2))  # this tick's shoulder angles and velocities
        self._ref_src: WbcReference | None = None
        # build_wbc_qp bound to the bundles' types at the first build
        self._build: Callable[..., None] = build_wbc_qp
        self.x = np.zeros(NX)
        self.tau = np.zeros(NA)
        self.last: QpResult | None = None
        self.n_failures = 0
        # wbc_torques bound at the first solve
        self._torques: Callable[..., bool] | None = None

    # ---------------------------------------------------------------- structure
    def _build_constant_rows(self) -> None:
        lim = self.limits
        mu = lim.mu
        xmin, xmax = self.cop_x_range()
        ymax = robot.SOLE_Y_HALF - lim.cop_margin
        ymin = -ymax
        base = NA
        for i in range(2):
            c = NV + 6 * i  # Fx Fy Fz Mx My Mz
            r = base + N_FOOT_INEQ * i
            G = self.G
            G[r + 0, [c, c + 2]] = [1.0, -mu]  # Fx - mu Fz <= 0
            G[r + 1, [c, c + 2]] = [-1.0, -mu]
            G[r + 2, [c + 1, c + 2]] = [1.0, -mu]
            G[r + 3, [c + 1, c + 2]] = [-1.0, -mu]
            G[r + 4, c + 4] = -1.0  # -My - xmax Fz <= 0  (cop_x <= xmax; set_foot_cop_x)
            G[r + 5, c + 4] = 1.0  # My + xmin Fz <= 0   (cop_x >= xmin)
            self.set_foot_cop_x(i, xmin, xmax)
            G[r + 6, [c + 3, c + 2]] = [1.0, -ymax]  # Mx - ymax Fz <= 0   (cop_y <= ymax)
            G[r + 7, [c + 3, c + 2]] = [-1.0, ymin]  # -Mx + ymin Fz <= 0  (cop_y >= ymin)
            # |Mz| <= mu * r_yaw * Fz: torsional friction of the corner contacts
            r_yaw = lim.yaw_friction_radius
            G[r + 8, [c + 5, c + 2]] = [1.0, -mu * r_yaw]
            G[r + 9, [c + 5, c + 2]] = [-1.0, -mu * r_yaw]
        self.h_u[base:] = 0.0
        self.h_l[base:] = -INF
        ub = (lim.f_xy_max, lim.f_xy_max, lim.fz_max, lim.m_max, lim.m_max, lim.mz_max)
        self._wrench_ub[:] = ub

    def _pack_gains(self) -> np.ndarray:
        """Gains as one flat array, in the order of ``wbc_kernels``' offsets (W_COM_FOOT...)."""
        gn = self.gains
        return np.concatenate(
            [
                [gn.w_com_foot], gn.kp_com_foot, gn.kd_com_foot,
                [gn.w_base], gn.kp_base, gn.kd_base,
                [gn.w_foot_rot], gn.kp_foot_rot, gn.kd_foot_rot,
                [gn.w_arm], gn.kp_arm, gn.kd_arm,
                [gn.w_zmp, gn.w_force, gn.w_contact],
                gn.w_base_axis,
            ]
        ).astype(float)  # fmt: skip

    def refresh(self) -> None:
        """Re-read ``gains`` and ``limits`` after changing them in place.

        The compiled build reads packed copies taken at construction (and here).
        """
        self._gains[:] = self._pack_gains()
        self._reg[:NV] = self.gains.reg_qdd
        self._reg[NV:] = self.gains.reg_wrench
        self._build_constant_rows()

    def cop_x_range(self) -> tuple[float, float]:
        """The CoP's x bounds in the sole frame that ``limits`` give [m]: the sole less
        ``cop_margin``, narrowed by ``cop_x_min`` / ``cop_x_max`` where set."""
        lim = self.limits
        xmin = robot.SOLE_X_MIN + lim.cop_margin
        xmax = robot.SOLE_X_MAX - lim.cop_margin
        if lim.cop_x_max is not None:
            xmax = min(xmax, lim.cop_x_max)
        if lim.cop_x_min is not None:
            xmin = max(xmin, lim.cop_x_min)
        if not xmin < xmax:
            raise ValueError(
                f"CoP x range is empty: [{xmin}, {xmax}] m from cop_margin {lim.cop_margin}, "
                f"cop_x_min {lim.cop_x_min}, cop_x_max {lim.cop_x_max}; allowed: any bounds "
                f"leaving x_min < x_max inside the sole ({robot.SOLE_X_MIN}, {robot.SOLE_X_MAX})"
            )
        return xmin, xmax

    def set_cop_x(self, xmin: float, xmax: float) -> None:
        """Set the CoP's x bounds in both sole frames [m] for the next solves (in place,
        no allocation; ``xmin < xmax`` inside the sole). :meth:`refresh` restores the
        bounds of ``limits``."""
        for i in range(2):
            self.set_foot_cop_x(i, xmin, xmax)

    def set_foot_cop_x(self, foot: int, xmin: float, xmax: float) -> None:
        """:meth:`set_cop_x` for one foot (0 right, 1 left)."""
        G = self.G  # noqa: N806
        c = NV + 6 * foot + 2  # Fz column
        r = NA + N_FOOT_INEQ * foot
        G[r + 4, c] = -xmax  # -My - xmax Fz <= 0
        G[r + 5, c] = xmin  # My + xmin Fz <= 0

    def foot_cop_x(self, foot: int) -> tuple[float, float]:
        """The CoP x bounds [m] the next solve applies to one sole (0 right, 1 left)."""
        c = NV + 6 * foot + 2
        r = NA + N_FOOT_INEQ * foot
        return float(self.G[r + 5, c]), float(-self.G[r + 4, c])

    def base_gains(self) -> np.ndarray:
        """Copy (7,) of the base task's gains the next build uses: weight, kp (roll, pitch,
        yaw) [1/s^2], kd [1/s]."""
        return self._gains[BASE_GAINS].copy()

    def set_base_gains(self, values: np.ndarray) -> None:
        """Set the base task's (weight, kp (3), kd (3)) for the next builds (copied, no
        allocation). :meth:`refresh` restores the values of ``gains``."""
        self._gains[BASE_GAINS] = values

    @property
    def torque_limits(self) -> np.ndarray:
        """Read-only view (12,) of the torque bounds the next solve applies [N*m]."""
        v = self._tau_lim.view()
        v.flags.writeable = False
        return v

    def set_torque_limits(self, values: np.ndarray) -> None:
        """Set the torque bounds [N*m] (12,) for the next solves (copied, no allocation);
        each must lie in [0, ``tau_max``]."""
        self._tau_lim[:] = values

    def set_friction(self, mu: float) -> None:
        """Change the friction coefficient the constraints assume [-]."""
        if not (0.0 < mu <= 2.0):
            raise ValueError(f"mu must be in (0, 2], got {mu}")
        self.limits.mu = float(mu)
        self._build_constant_rows()

    # ---------------------------------------------------------------- per tick
    def solve(
        self, ref: WbcReference, q_arm: np.ndarray, v_arm: np.ndarray
    ) -> tuple[np.ndarray, QpResult]:
        """Build and solve the QP for the current dynamics state.

        Args:
            ref: References for this tick.
            q_arm: Shoulder joint angles [rad] (right, left).
            v_arm: Shoulder joint velocities [rad/s].

        Returns:
            Joint torques (12,) [N*m] in :data:`biped_gym.robot.JOINT_NAMES` order,
            and the solver result. On a solver failure the previous solution's
            torques are returned (clipped to the limits) and ``n_failures`` grows.
        """
        self.build(ref, q_arm, v_arm)
        res = self.solver.solve(
            self.H, self.g, self.A_eq, self.b_eq, self.G, self.h_l, self.h_u, self.x_l, self.x_u
        )
        self.last = res
        # a finite solution sets x and the torques; otherwise fall back
        d = self.dyn
        if self._torques is None:  # bound once; the solution taken in any layout ("A")
            x_any = np.zeros((NX, 2))[:, 0]
            self._torques = bind(
                wbc_torques, x_any, d.M, d.h, d.J_sole_local, self.x, self.tau_max, self.tau
            )
        if not (
            res.ok
            and self._torques(res.x, d.M, d.h, d.J_sole_local, self.x, self.tau_max, self.tau)
        ):
            # Fallback: the previous tick's torques (clipped), counted in n_failures.
            self.n_failures += 1
            np.clip(self.tau, -self.tau_max, self.tau_max, out=self.tau)
        return self.tau, res

    def build(self, ref: WbcReference, q_arm: np.ndarray, v_arm: np.ndarray) -> None:
        """Write this tick's QP (H, g, A_eq, b_eq, G, h_l, h_u, x_l, x_u) in place.

        Compiled (:func:`biped_gym.controllers.wbc_kernels.build_wbc_qp`).
        """
        self._arm[0] = q_arm
        self._arm[1] = v_arm
        qdd_max = float(self.limits.qdd_max)
        if ref is not self._ref_src:  # views of a new reference object, once
            self._ref_src = ref
            self._ref = QpRef(**{k: getattr(ref, k) for k in QpRef._fields})
            self._args = (self.dyn.terms, self._ref, self._arm, self._par)
            self._build = bind(build_wbc_qp, *self._args, qdd_max, self._scr, self._out)
        self._build(*self._args, qdd_max, self._scr, self._out)

    def snapshot(self) -> dict[str, np.ndarray]:
        """Copy of the last QP's numbers (H, g, A, b, G, h_l, h_u, x_l, x_u)."""
        return {
            "H": self.H.copy(),
            "g": self.g.copy(),
            "A": self.A_eq.copy(),
            "b": self.b_eq.copy(),
            "G": self.G.copy(),
            "h_l": self.h_l.copy(),
            "h_u": self.h_u.copy(),
            "x_l": self.x_l.copy(),
            "x_u": self.x_u.copy(),
        }
