"""The paper's two-level controller for one robot, as a pipeline of stages.

Each 1 ms tick runs, in this order (each stage documents what it reads and writes):

1. :class:`StateEstimator`: observation -> base/joint state, sole poses, wrenches, ZMP;
2. :class:`~biped_gym.controllers.planner.GaitPlanner`: the walk plan (made once per
   episode from the command; optional footstep adjustment per tick);
3. :class:`~biped_gym.controllers.reference.ReferenceStage`: plan sample -> the QP's
   references (ground and slope following, touch-down rules, arm swing);
4. :mod:`~biped_gym.controllers.adaptations`: the QP's parameters adapted to the sensors
   (yielding base task, ankle settle, uneven-ground CoP range);
5. :class:`~biped_gym.controllers.zmp_stage.ZmpStage`: ZMP MPC CoM offsets, desired CoP;
6. :class:`WholeBodyQP`: the whole-body QP -> joint torques;
7. :func:`~biped_gym.controllers.diagnostics.finish_tick`: normalised torques, diagnostics.

The plan assumes flat ground (Kajita preview control, offline as in the paper).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from biped_gym import robot
from biped_gym.controllers.adaptations import AnkleSettle, BaseRelax, UnevenCop, scheduled_gains
from biped_gym.controllers.diagnostics import TIMING_KEYS, finish_tick, new_diagnostics
from biped_gym.controllers.dynamics import RobotDynamics
from biped_gym.controllers.estimator import EstimatorConfig, StateEstimator
from biped_gym.controllers.gait import WalkPlan, valid_swing_height_window
from biped_gym.controllers.planner import GaitPlanner
from biped_gym.controllers.reference import ReferenceStage
from biped_gym.controllers.wbc import WbcGains, WbcLimits, WbcReference, WholeBodyQP
from biped_gym.controllers.zmp_mpc import ZmpMpc
from biped_gym.controllers.zmp_stage import ZmpStage

__all__ = ["STIFF_SLOW_BASE", "TIMING_KEYS", "ControllerConfig", "WBCController"]


#: Stiff base task for ``ControllerConfig.slow_base_gains``: weight 1.5, kp 10/50/50 [1/s^2],
#: damping ratio 1 (kd [1/s]).
STIFF_SLOW_BASE: tuple[float, tuple[float, float, float], tuple[float, float, float]] = (
    1.5,
    (10.0, 50.0, 50.0),
    (6.32, 14.14, 14.14),
)


@dataclass(kw_only=True)
class ControllerConfig:
    """Configuration of :class:`WBCController` (units in the field comments)."""

    dt: float = 0.001  #: control period [s]
    qp_solver: str = "daqp"  #: "daqp" or "piqp"
    mpc_enabled: bool = True
    #: MPC input weight R [-] (the paper tests 1e-2 … 1e-8); see docs/controller.md.
    mpc_R: float = 1e-2
    mpc_horizon: int = 12  #: N knots
    mpc_knot_dt: float = 0.004  #: h [s]
    mpc_acc_bound: float = 1.0  #: bound on the MPC's extra COM acceleration [m/s^2]
    sensor_lag_s: float = 0.05  #: F/T lag assumed by the MPC [s] (paper: 50 ms)
    preview_time_s: float = 1.6  #: preview window [s] (N_L = 1600 at 1 ms, see preview.py)
    swing_height_m: float = 0.07  #: swing apex [m] (clears unknown 4 cm stairs)
    #: Swing height profile (``GaitParams.swing_height_window``): ``None``, the symmetric
    #: sixth-order profile; ``(a, b)`` with 0.1 <= a <= b <= 0.9: apex held over [a, b].
    swing_height_window: tuple[float, float] | None = None
    #: The walk's CoM height is the initial one minus this [m], reached during the stand.
    com_lowering_m: float = 0.07
    step_width_m: float = 0.16  #: lateral distance between the feet [m] (W_hip)
    #: Normalised swing-time window (a, b) of the horizontal foot motion; ``None``:
    #: ``(a, 1 - a)``, a in [0.02, 0.1] chosen by ``swing_acc_budget_mps2``.
    swing_xy_window: tuple[float, float] | None = None
    swing_acc_budget_mps2: float = 60.0  #: peak horizontal swing-foot acceleration [m/s^2]
    #: Single-support ZMP sweep (heel, toe) along the sole [m, sole frame];
    #: ``None``: the rule of ``zmp_sweep_acc_mps2``.
    zmp_sweep_m: tuple[float, float] | None = None
    #: (lo, hi) [m/s^2], 0 <= lo < hi: plan CoM acceleration at a support switch below
    #: which the ZMP stays fixed and above which it sweeps the whole sole.
    zmp_sweep_acc_mps2: tuple[float, float] = (3.0, 4.0)
    zmp_sweep_margin_m: float = 0.03  #: sole length kept free at heel and toe [m]
    #: Effective swing-leg mass of the plan's ZMP correction [kg] (0: point-mass plan).
    swing_zmp_mass_kg: float = 8.0
    #: Acceleration and deceleration steps of the plan; ``None``: the fewest that keep
    #: the speed change per step within ``max_speed_change_per_step_mps``.
    ramp_steps: int | None = None
    #: [m/s]; bounds the LIPM's horizontal force demand while speeding up and stopping
    #: (0.4: 4 ramp steps at 6 km/h; 1.44 km/h = 0.4 m/s walks need none).
    max_speed_change_per_step_mps: float = 0.4
    contact_ramp_s: float = 0.01  #: wrench bounds ramp at lift-off / touch-down [s]
    touchdown_force_n: float = 60.0  #: F/T normal force that confirms a touch-down [N]
    #: Time after a foot's touch-down during which its ankle torques are bounded [s], >= 0
    #: (0: off).
    touchdown_ankle_free_s: float = 0.06
    #: The bound, as a fraction of the ankle torque limits, in [0, 1].
    touchdown_ankle_torque_frac: float = 0.05
    early_touchdown_swing_s: float = 0.7  #: early contact accepted after this swing fraction
    late_touchdown_speed: float = 0.3  #: descent speed of a foot that has not touched down [m/s]
    mu: float = 0.7  #: friction coefficient assumed by the QP (paper: 0.7)
    #: Time constant [s] with which the vertical references follow the height of the
    #: loaded stance soles (0: keep the initial ground).
    ground_follow_tau_s: float = 0.1
    #: Slope following: (a, b) [deg], 0 <= a < b <= 45; the sensed slope is 0 below a and
    #: fades in up to b. ``None``: off.
    slope_deadband_deg: tuple[float, float] | None = (3.0, 5.0)
    #: Arm swing [rad per m of planned foot separation x_R - x_L] (0: arms hold still).
    arm_swing_gain: float = 1.5
    #: Footstep adjustment on a DCM error (not in the paper; off for its experiments).
    footstep_adjustment: bool = False
    step_adjust_threshold_m: float = 0.06  #: DCM error that triggers a re-plan [m]
    step_adjust_max_m: tuple[float, float] = (0.3, 0.15)  #: largest |dx|, |dy| of a shift [m]
    step_adjust_min_width_m: float = 0.1  #: smallest lateral gap kept between the feet [m]
    step_adjust_min_time_s: float = 0.12  #: a step is moved only this long before touch-down [s]
    step_adjust_min_shift_m: float = 0.02  #: smaller shifts are not made [m]
    #: Fraction of the predicted DCM error a shift takes [-].
    step_adjust_gain: float = 0.5
    gains: WbcGains = field(default_factory=WbcGains)
    #: Base task of slow gaits and stands: ``(weight, kp (roll, pitch, yaw) [1/s^2],
    #: kd [1/s])``, all >= 0; ``None``: Table 2's base task (``gains``) at every speed.
    slow_base_gains: tuple[float, tuple[float, float, float], tuple[float, float, float]] | None = (
        STIFF_SLOW_BASE
    )
    #: Commanded speeds (lo, hi) [m/s], 0 <= lo < hi, over which the base task blends
    #: from ``slow_base_gains`` to ``gains``.
    base_gain_schedule_mps: tuple[float, float] = (0.6, 1.2)
    #: Yielding base task: IMU body tilt [deg] in (0, 90) above which the stiff base task
    #: relaxes to ``gains``'s; ``None``: never relaxes.
    base_relax_tilt_deg: float | None = 1.0
    base_relax_rate_dps: float = 8.0  #: roll/pitch rate that also relaxes it [deg/s], > 0
    base_relax_keep_factor: float = 3.0  #: thresholds x this extend a relaxation [-], >= 1
    base_relax_hold_s: float = 1.0  #: relaxed this long after the last reading [s], > 0
    base_relax_attack_s: float = 0.01  #: blend time to the relaxed task [s], >= 0
    base_relax_return_s: float = 0.5  #: blend time back to the stiff task [s], >= 0
    #: Forward CoP bound of the QP in the sole frame [m] (``WbcLimits.cop_x_max``);
    #: ``None``: the toe edge less ``limits.cop_margin``.
    cop_x_max: float | None = None
    #: Backward CoP bound of the QP in the sole frame [m] (``WbcLimits.cop_x_min``).
    cop_x_min: float | None = None
    #: Uneven-ground CoP range: the QP's CoP x range (min, max) [m, sole frame] while the
    #: loaded soles disagree (slow gaits only); ``None``: off.
    uneven_cop_x_m: tuple[float, float] | None = (-0.05, 0.05)
    uneven_tilt_deg: float = 8.0  #: sole-to-sole tilt that counts as uneven [deg], (0, 90)
    uneven_step_m: float = 0.025  #: sole-to-sole height that counts as uneven [m], >= 0
    uneven_hold_s: float = 1.5  #: the range stays this long after the last reading [s], >= 0
    uneven_blend_s: float = 0.02  #: blend time of the range [s], >= 0
    #: Switch the range on only while the base task is stiff (no IMU-sensed disturbance).
    uneven_calm_only: bool = True
    limits: WbcLimits = field(default_factory=WbcLimits)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)

    def __post_init__(self) -> None:
        lo_hi = self.zmp_sweep_acc_mps2
        if not (len(lo_hi) == 2 and 0.0 <= lo_hi[0] < lo_hi[1]):
            raise ValueError(
                f"zmp_sweep_acc_mps2: expected (lo, hi) with 0 <= lo < hi [m/s^2], got {lo_hi!r}"
            )
        for name in ("touchdown_ankle_free_s", "touchdown_ankle_torque_frac"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        if self.touchdown_ankle_torque_frac > 1.0:
            raise ValueError(
                "touchdown_ankle_torque_frac: expected a fraction in [0, 1], "
                f"got {self.touchdown_ankle_torque_frac!r}"
            )
        lo_hi = self.base_gain_schedule_mps
        if not (len(lo_hi) == 2 and 0.0 <= lo_hi[0] < lo_hi[1]):
            raise ValueError(
                f"base_gain_schedule_mps: expected (lo, hi) with 0 <= lo < hi [m/s], got {lo_hi!r}"
            )
        sb = self.slow_base_gains
        if sb is not None:
            try:
                w, kp, kd = float(sb[0]), np.asarray(sb[1], float), np.asarray(sb[2], float)
            except (TypeError, ValueError, IndexError):
                w, kp, kd = math.nan, np.zeros(0), np.zeros(0)
            if not (
                math.isfinite(w) and w >= 0.0 and kp.shape == (3,) and kd.shape == (3,)
                and np.all(np.isfinite(kp)) and np.all(np.isfinite(kd))
                and np.all(kp >= 0.0) and np.all(kd >= 0.0)
            ):  # fmt: skip
                raise ValueError(
                    "slow_base_gains: expected None or (weight >= 0, three kp >= 0 [1/s^2], "
                    f"three kd >= 0 [1/s]), got {sb!r}"
                )
        lo, hi = robot.SOLE_X_MIN, robot.SOLE_X_MAX
        for name in ("cop_x_min", "cop_x_max"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and lo < v < hi):
                raise ValueError(
                    f"{name}: expected None or a sole-frame x in ({lo}, {hi}) m, got {v!r}"
                )
        if (
            self.cop_x_min is not None
            and self.cop_x_max is not None
            and self.cop_x_min >= self.cop_x_max
        ):
            raise ValueError(
                f"cop_x_min, cop_x_max: expected min < max, got {self.cop_x_min!r}, "
                f"{self.cop_x_max!r}"
            )
        u = self.uneven_cop_x_m
        if u is not None:
            try:
                ok = len(u) == 2 and lo < float(u[0]) < float(u[1]) < hi
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(
                    f"uneven_cop_x_m: expected None or (x_min, x_max) with {lo} < x_min < "
                    f"x_max < {hi} [m, sole frame], got {u!r}"
                )
        tilt: float | None = self.uneven_tilt_deg
        if not (isinstance(tilt, (int, float)) and 0.0 < tilt < 90.0):
            raise ValueError(f"uneven_tilt_deg: expected a tilt in (0, 90) deg, got {tilt!r}")
        for name in ("uneven_step_m", "uneven_hold_s", "uneven_blend_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        if not valid_swing_height_window(self.swing_height_window):
            raise ValueError(
                "swing_height_window: expected None or (a, b) with 0.1 <= a <= b <= 0.9, "
                f"got {self.swing_height_window!r}"
            )
        tilt = self.base_relax_tilt_deg
        if tilt is not None and not (isinstance(tilt, (int, float)) and 0.0 < tilt < 90.0):
            raise ValueError(
                f"base_relax_tilt_deg: expected None or an angle in (0, 90) [deg], got {tilt!r}"
            )
        if not (
            isinstance(self.base_relax_keep_factor, (int, float))
            and 1.0 <= self.base_relax_keep_factor < 1e6
        ):
            raise ValueError(
                "base_relax_keep_factor: expected a number >= 1, "
                f"got {self.base_relax_keep_factor!r}"
            )
        for name in ("base_relax_rate_dps", "base_relax_hold_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0.0 and not math.isnan(v)):
                raise ValueError(f"{name}: expected a number > 0, got {v!r}")
        for name in ("base_relax_attack_s", "base_relax_return_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: expected a finite number >= 0 [s], got {v!r}")
        band = self.slope_deadband_deg
        if band is not None:
            ok = len(band) == 2 and all(isinstance(x, (int, float)) for x in band)
            if not (ok and 0.0 <= band[0] < band[1] <= 45.0):
                raise ValueError(
                    f"slope_deadband_deg: expected None or two angles 0 <= a < b <= 45 [deg], "
                    f"got {band!r}"
                )


class WBCController:
    """Stateful controller for one robot (one environment index): the stages in order."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        self.cfg = config or ControllerConfig()
        cfg = self.cfg
        self.dyn = RobotDynamics()
        self.est = StateEstimator(self.dyn, cfg.estimator)
        limits = copy.copy(cfg.limits)  # the QP's own copy: the config is not changed
        limits.mu = cfg.mu
        if cfg.cop_x_max is not None:
            limits.cop_x_max = cfg.cop_x_max
        if cfg.cop_x_min is not None:
            limits.cop_x_min = cfg.cop_x_min
        self.qp = WholeBodyQP(self.dyn, gains=cfg.gains, limits=limits, solver=cfg.qp_solver)
        self.tau_max = self.qp.tau_max
        self.ref = WbcReference()
        self.planner = GaitPlanner(cfg)
        self.reference = ReferenceStage(cfg, self.ref)
        self.base_relax = BaseRelax(cfg, self.qp, cfg.dt)
        self.ankle_settle = AnkleSettle(cfg, self.qp)
        self.uneven_cop = UnevenCop(cfg, self.qp, cfg.dt)
        self.zmp = ZmpStage(cfg, self.ref)
        self.action = np.zeros(robot.N_JOINTS, dtype=np.float32)
        self.n_ticks = 0
        self.n_qp_failures = 0
        self._timing_sum = np.zeros(len(TIMING_KEYS))
        self._stamps = np.zeros(5)
        self._diag_f = np.zeros((0, 0))
        self.diag: dict[str, np.ndarray] = {}

    # ------------------------------------------------- stage state, by name
    @property
    def plan(self) -> WalkPlan | None:
        """The walk plan being followed (``None``: reset at the next observation)."""
        return self.planner.plan

    @plan.setter
    def plan(self, plan: WalkPlan | None) -> None:
        self.planner.plan = plan

    @property
    def mpc(self) -> ZmpMpc | None:
        """The ZMP MPC (``None`` with ``mpc_enabled`` false or before the first reset)."""
        return self.zmp.mpc

    @property
    def n_mpc_failures(self) -> int:
        """MPC solves that did not return "ok" this episode."""
        return self.zmp.n_failures

    @property
    def n_step_adjustments(self) -> int:
        """Footstep adjustments this episode."""
        return self.planner.n_step_adjustments

    @property
    def step_adjustments(self) -> list[tuple[float, int, float, float]]:
        """(t [s], step index, dx [m], dy [m]) of each footstep adjustment this episode."""
        return self.planner.step_adjustments

    @property
    def n_base_relax(self) -> int:
        """Times the base task yielded to a disturbance this episode."""
        return self.base_relax.n_events

    @property
    def n_uneven(self) -> int:
        """Times the uneven-ground CoP range was switched on this episode."""
        return self.uneven_cop.n_events

    @property
    def timing(self) -> dict[str, float]:
        """Summed wall time [s] of each stage since the episode began (keys TIMING_KEYS)."""
        return {k: float(v) for k, v in zip(TIMING_KEYS, self._timing_sum, strict=True)}

    # ------------------------------------------------------------------ reset
    def reset(self, obs: dict[str, np.ndarray]) -> None:
        """Start a new episode from its first observation (every stage's ``reset``)."""
        cfg, est = self.cfg, self.est
        est.reset(obs)
        self.dyn.update(est.q, est.v)
        speed = float(obs["command"][0])
        self.qp.gains = scheduled_gains(
            cfg.gains, cfg.slow_base_gains, cfg.base_gain_schedule_mps, speed
        )
        self.qp.refresh()
        self.base_relax.reset(cfg.gains)
        self.uneven_cop.reset(speed)
        plan = self.planner.reset(obs["command"], est, self.dyn)
        self.reference.reset(plan, self.planner.contact_ramp, est, obs["joint_pos"][10:12])
        self.zmp.reset(plan)
        self.ankle_settle.reset()
        self.n_ticks = 0
        self.n_qp_failures = 0
        self._timing_sum[:] = 0.0
        # Float diagnostics share one packed (n, DIAG_WIDTH) array written by a kernel;
        # the dict holds views of its columns.
        self._diag_f, self.diag = new_diagnostics(plan.n)
        self._dx_log = self.diag["mpc_dx"]

    # ------------------------------------------------------------------- step
    def step(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """One control tick: returns normalised torques (12,) in [-1, 1]."""
        plan, ref, est = self.plan, self.ref, self.est
        assert plan is not None
        st = self._stamps
        st[0] = time.perf_counter()
        est.update(obs)
        self.dyn.update(est.q, est.v)
        st[1] = time.perf_counter()
        t = float(obs["clock"][0])
        k = plan.index(t)
        plan = self.planner.step(k, t, self.dyn, self.zmp.mpc)
        self.reference.step(k, t, plan, est)
        if self.base_relax.enabled:
            self.base_relax.step(t, est)
        if self.ankle_settle.enabled:
            self.ankle_settle.step(t, ref.contact)
        if self.uneven_cop.enabled:
            self.uneven_cop.step(t, est, self.base_relax.s)
        st[2] = time.perf_counter()
        zr = self.zmp.step(k, plan, est, self.uneven_cop.cop_box, self._dx_log)
        st[3] = time.perf_counter()
        tau, res = self.qp.solve(ref, est.q[-2:], est.v[-2:])
        st[4] = time.perf_counter()
        if not res.ok:
            self.n_qp_failures += 1
        j = min(k, plan.n - 1)
        finish_tick(
            j, tau, self.tau_max, self.action, st, res.solve_time_s, self._timing_sum,
            self._diag_f, t, ref.com_pos, self.dyn.com, zr, est.zmp, self.reference.contact,
        )  # fmt: skip
        self.diag["qp_ok"][j] = res.ok
        self.diag["qp_iter"][j] = res.iterations
        self.n_ticks += 1
        return self.action
