"""The paper's two-level controller for one robot: plan → ZMP MPC → whole-body QP.

Data flows one way each 1 ms tick: observation → :class:`StateEstimator` →
:class:`~biped_gym.controllers.gait.WalkPlan` lookup + :class:`ZmpMpc` →
:class:`WholeBodyQP` → normalised torques. The plan is computed once per
episode (Kajita preview control, offline as in the paper) from the command in
the observation and the measured initial state; it assumes flat ground.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from biped_gym import robot
from biped_gym.controllers._kernels import (
    DIAG_COLUMNS,
    DIAG_WIDTH,
    add_com_offsets,
    cop_reference,
    finish_tick,
    ground_follow,
    plan_reference,
    slope_follow,
    soles_disagree,
    touchdown_logic,
    zmp_error,
)
from biped_gym.controllers.dynamics import RobotDynamics
from biped_gym.controllers.estimator import EstimatorConfig, StateEstimator
from biped_gym.controllers.footstep import adjust_plan, clamp_shift, next_step
from biped_gym.controllers.gait import (
    GaitParams,
    WalkPlan,
    plan_walk,
    valid_swing_height_window,
)
from biped_gym.controllers.wbc import WbcGains, WbcLimits, WbcReference, WholeBodyQP
from biped_gym.controllers.zmp_mpc import ZmpMpc


def _ramp(s: float, up: bool, rise_s: float, fall_s: float, dt: float) -> float:
    """One tick of a blend weight in [0, 1]: toward 1 over ``rise_s`` while ``up``, else
    toward 0 over ``fall_s`` [s] (at least one tick each)."""
    if up:
        return min(1.0, s + dt / max(rise_s, dt))
    return max(0.0, s - dt / max(fall_s, dt))


TIMING_KEYS = ("estimation", "planner", "mpc", "qp_build", "qp_solve")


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
    """Stateful controller for one robot (one environment index)."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        self.cfg = config or ControllerConfig()
        cfg = self.cfg
        self.dyn = RobotDynamics()
        self.est = StateEstimator(self.dyn, cfg.estimator)
        limits = cfg.limits
        limits.mu = cfg.mu
        if cfg.cop_x_max is not None:
            limits.cop_x_max = cfg.cop_x_max
        if cfg.cop_x_min is not None:
            limits.cop_x_min = cfg.cop_x_min
        self.qp = WholeBodyQP(self.dyn, gains=cfg.gains, limits=limits, solver=cfg.qp_solver)
        self.tau_max = self.qp.tau_max
        self.ref = WbcReference()
        self.plan: WalkPlan | None = None
        self.mpc: ZmpMpc | None = None
        self._zmp_ref_lag = np.zeros(2)
        self._zmp_err = np.zeros(2)
        lag = self.cfg.sensor_lag_s
        self._lag_alpha = self.cfg.dt / (self.cfg.dt + lag) if lag > 0 else 1.0
        self._contact = np.zeros(2)
        #: Desired-CoP box in the sole frame [m]: 2 cm inside the sole, within the QP's
        #: CoP range (``_set_cop_x``, from ``reset`` on).
        self._cop_box = np.array(
            [
                robot.SOLE_X_MIN + 0.02,
                robot.SOLE_X_MAX - 0.02,
                -robot.SOLE_Y_HALF + 0.02,
                robot.SOLE_Y_HALF - 0.02,
            ]
        )
        self._early = np.zeros(2, dtype=bool)
        self._hold = np.zeros((2, 3))
        self._td_time = np.zeros(2)
        self._td_par = np.array(
            [
                cfg.early_touchdown_swing_s,
                cfg.touchdown_force_n,
                cfg.contact_ramp_s,
                cfg.late_touchdown_speed,
            ]
        )
        self._command: tuple[float, ...] | None = None
        self.action = np.zeros(robot.N_JOINTS, dtype=np.float32)
        self.n_ticks = 0
        self.n_qp_failures = 0
        self.n_mpc_failures = 0
        self.n_step_adjustments = 0
        #: Times the base task yielded to a disturbance this episode (``base_relax_tilt_deg``).
        self.n_base_relax = 0
        #: Times the uneven-ground CoP range was switched on this episode (``uneven_cop_x_m``).
        self.n_uneven = 0
        #: (t [s], step index, dx [m], dy [m]) of each footstep adjustment this episode.
        self.step_adjustments: list[tuple[float, int, float, float]] = []
        self._step_shift: dict[int, np.ndarray] = {}  # total shift of each moved step [m]
        self._timing_sum = np.zeros(len(TIMING_KEYS))
        self._stamps = np.zeros(5)
        self.diag: dict[str, np.ndarray] = {}

    @property
    def timing(self) -> dict[str, float]:
        """Summed wall time [s] of each stage since the episode began (keys TIMING_KEYS)."""
        return {k: float(v) for k, v in zip(TIMING_KEYS, self._timing_sum, strict=True)}

    # ------------------------------------------------------------------ reset
    def reset(self, obs: dict[str, np.ndarray]) -> None:
        """Start a new episode from its first observation."""
        cfg = self.cfg
        self.est.reset(obs)
        est = self.est
        self.dyn.update(est.q, est.v)
        speed, period, ds, n_steps = (float(x) for x in obs["command"])
        ramp = cfg.ramp_steps
        if ramp is None:
            ramp = max(0, math.ceil(speed / cfg.max_speed_change_per_step_mps - 1e-9) - 1)
        self._window = self._swing_window(speed, period, ds)
        self.qp.gains = self._scheduled_gains(speed)
        self.qp.refresh()
        # Yielding base task: the base gains (w, kp[3], kd[3]) the QP reads, and the
        # stiff and relaxed values they blend between.
        self._base_stiff = self.qp.base_gains()
        self._base_now = self._base_stiff.copy()
        gains = cfg.gains
        self._base_delta = (
            np.concatenate([[gains.w_base], gains.kp_base, gains.kd_base]) - self._base_stiff
        )
        # Uneven-ground CoP range: the whole sole's (limits) and the narrowed one.
        full = self.qp.cop_x_range()
        self._cop_full = np.array(full)
        self._cop_uneven = self._cop_full.copy()
        if cfg.uneven_cop_x_m is not None:
            sp = self._schedule_fraction(speed)  # slow gaits only, like slow_base_gains
            narrow = (max(full[0], cfg.uneven_cop_x_m[0]), min(full[1], cfg.uneven_cop_x_m[1]))
            self._cop_uneven[:] = (1.0 - sp) * np.array(narrow) + sp * self._cop_full
        self._uneven = bool(np.any(self._cop_uneven != self._cop_full))
        self._uneven_cos = math.cos(math.radians(cfg.uneven_tilt_deg))
        self._uneven_s = 0.0
        self._uneven_until = -math.inf
        self.n_uneven = 0
        self._set_cop_x(full[0], full[1])
        self._relax = cfg.base_relax_tilt_deg is not None and bool(np.any(self._base_delta))
        f = cfg.base_relax_keep_factor
        tilt0 = cfg.base_relax_tilt_deg or 0.0
        self._relax_cos = (math.cos(math.radians(tilt0)), math.cos(math.radians(f * tilt0)))
        rate0 = math.radians(cfg.base_relax_rate_dps)
        self._relax_rate2 = (rate0 * rate0, (f * rate0) ** 2)
        self._relax_s = 0.0
        self._relax_until = -math.inf
        self.n_base_relax = 0
        ground = est.sole_pos[:, 2].mean()
        com = self.dyn.com
        params = GaitParams(
            speed_mps=speed,
            step_period_s=period if period > 0 else 0.5,
            double_support_ratio=ds,
            n_steps=int(round(n_steps)) if speed > 0 else 0,
            step_width_m=cfg.step_width_m,
            swing_height_m=cfg.swing_height_m,
            swing_height_window=(
                None
                if cfg.swing_height_window is None
                else cast("tuple[float, float]", tuple(cfg.swing_height_window))  # a valid pair
            ),
            swing_xy_window=self._window,
            ramp_steps=int(ramp),
            zmp_sweep_m=self._zmp_sweep(speed * period, float(com[2] - ground)),
            swing_zmp_mass_kg=cfg.swing_zmp_mass_kg,
        )
        feet_xy = est.sole_pos[:, :2].copy()
        self.plan = plan_walk(
            params,
            init_feet_xy=feet_xy,
            com_height_m=float(com[2] - ground) - cfg.com_lowering_m,
            total_mass_kg=self.dyn.total_mass,
            dt=cfg.dt,
            preview_time_s=cfg.preview_time_s,
            init_com_xy=com[:2].copy(),
        )
        self._ground = ground
        self._ground_alpha = cfg.dt / (cfg.dt + cfg.ground_follow_tau_s)
        band = cfg.slope_deadband_deg
        self._slope_band = None if band is None else np.radians(np.asarray(band, dtype=float))
        self._slope = np.array([0.0, float(np.mean(est.sole_pos[:, 0]))])
        if cfg.com_lowering_m != 0.0:
            self._lower_com(float(com[2] - ground))
        self._contact_ramp = self._ramps(self.plan.contact)
        self.mpc = (
            ZmpMpc(
                dt=cfg.dt,
                horizon=cfg.mpc_horizon,
                knot_dt=cfg.mpc_knot_dt,
                sensor_lag_s=cfg.sensor_lag_s,
                com_height_m=self.plan.com_height_m,
                R=cfg.mpc_R,
                acc_bound=cfg.mpc_acc_bound,
            )
            if cfg.mpc_enabled
            else None
        )
        ref = self.ref
        ref.base_rot[:] = np.eye(3)
        ref.arm_pos[:] = obs["joint_pos"][10:12]
        self._arm0 = ref.arm_pos.copy()
        # Arm swing reference (position, velocity, acceleration) from the planned feet.
        g = cfg.arm_swing_gain
        fp, fv, fa = self.plan.foot_pos, self.plan.foot_vel, self.plan.foot_acc
        sep = fp[:, 0, 0] - fp[:, 1, 0]
        sep = sep - sep[0]
        sgn = np.array([1.0, -1.0])
        self._arm_ref = np.stack(
            [
                self._arm0 + g * sep[:, None] * sgn,
                g * (fv[:, 0, 0] - fv[:, 1, 0])[:, None] * sgn,
                g * (fa[:, 0, 0] - fa[:, 1, 0])[:, None] * sgn,
            ],
            axis=1,
        )  # (n, 3, 2)
        for i in range(2):
            ref.foot_rot[i] = np.eye(3)
        self._zmp_ref_lag[:] = self.plan.zmp_ref[0]
        self._early[:] = False
        self._late_start = np.full(2, np.nan)
        self._was_on = [True, True]  # both feet start on the ground
        self._on_since = [-1e9, -1e9]
        self._tau_lim = self.qp.tau_max.copy()
        self.qp.set_torque_limits(self._tau_lim)
        self.n_ticks = 0
        self.n_qp_failures = 0
        self.n_mpc_failures = 0
        self.n_step_adjustments = 0
        self.step_adjustments = []
        self._step_shift = {}  # total shift of each moved step [m]
        self._timing_sum[:] = 0.0
        n = self.plan.n
        # Float diagnostics share one packed (n, DIAG_WIDTH) array written by a kernel;
        # the dict holds views of its columns.
        self._diag_f = np.zeros((n, DIAG_WIDTH))
        self.diag = {
            name: self._diag_f[:, a] if b - a == 1 else self._diag_f[:, a:b]
            for name, (a, b) in DIAG_COLUMNS.items()
        }
        self.diag["qp_ok"] = np.zeros(n, dtype=bool)
        self.diag["qp_iter"] = np.zeros(n, dtype=np.int32)

    def _adjust_footsteps(self, k: int, t: float) -> None:
        """Move the next footholds when the measured DCM leaves the plan's (see footstep.py)."""
        cfg, plan, dyn = self.cfg, self.plan, self.dyn
        assert plan is not None
        omega = math.sqrt(plan.g / plan.com_height_m)
        # Error against the reference the QP tracks: the plan plus the MPC's offsets.
        dc = dyn.com[:2] - plan.com_pos[k, :2]
        dv = dyn.com_vel[:2] - plan.com_vel[k, :2]
        if self.mpc is not None:
            mdx, mdv = self.mpc.offsets
            dc -= mdx
            dv -= mdv
        err = dc + dv / omega
        if not np.isfinite(err).all() or math.hypot(err[0], err[1]) < cfg.step_adjust_threshold_m:
            return
        step = next_step(plan, t, cfg.step_adjust_min_time_s)
        if step is None:
            return
        t_td = float(plan.step_times[step, 1])
        delta = cfg.step_adjust_gain * err * math.exp(omega * (t_td - t))
        if step in self._step_shift:  # each step moves at most once
            return
        delta = clamp_shift(delta, plan, step, cfg.step_adjust_max_m, cfg.step_adjust_min_width_m)
        if math.hypot(delta[0], delta[1]) < cfg.step_adjust_min_shift_m:
            return
        self._step_shift[step] = delta
        if self.mpc is not None:  # the shifted plan absorbs the measured offset: restart
            self.mpc.reset()
            dc = dyn.com[:2] - plan.com_pos[k, :2]
        self.plan = adjust_plan(plan, k, step, delta, dc, self._window)
        self.n_step_adjustments += 1
        self.step_adjustments.append((t, step, float(delta[0]), float(delta[1])))

    def _base_relax(self, t: float) -> None:
        """Yielding base task: blend the QP's base gains toward ``gains``'s while the IMU
        reads a tilt or roll/pitch rate over the thresholds (``base_relax_tilt_deg``)."""
        cfg, est = self.cfg, self.est
        s0 = s = self._relax_s
        i = 1 if s0 > 0.0 else 0  # relaxed or returning: the keep thresholds
        tilted = est.base_rot[2, 2] < self._relax_cos[i]
        if tilted or est.v[3] * est.v[3] + est.v[4] * est.v[4] > self._relax_rate2[i]:
            if t >= self._relax_until:
                self.n_base_relax += 1
            self._relax_until = t + cfg.base_relax_hold_s
        s = _ramp(
            s, t < self._relax_until, cfg.base_relax_attack_s, cfg.base_relax_return_s, cfg.dt
        )
        if s != s0:
            self._relax_s = s
            now = self._base_now
            np.multiply(self._base_delta, s, out=now)
            now += self._base_stiff
            self.qp.set_base_gains(now)

    def _uneven_ground(self, t: float) -> None:
        """Uneven-ground CoP range (``uneven_cop_x_m``): narrow the QP's CoP range while
        the two loaded soles disagree in tilt or height, and for ``uneven_hold_s`` after."""
        cfg, est = self.cfg, self.est
        # a push tips the feet: while the base task yields, only an active range is held
        pushed = cfg.uneven_calm_only and self._relax_s > 0.0 and self._uneven_s == 0.0
        if not pushed and soles_disagree(
            est.wrench, est.sole_pos, est.sole_rot, cfg.touchdown_force_n, self._uneven_cos,
            cfg.uneven_step_m,
        ):  # fmt: skip
            if t >= self._uneven_until:
                self.n_uneven += 1
            self._uneven_until = t + cfg.uneven_hold_s
        s0 = self._uneven_s
        s = _ramp(s0, t < self._uneven_until, cfg.uneven_blend_s, cfg.uneven_blend_s, cfg.dt)
        if s != s0:
            self._uneven_s = s
            lo, hi = self._cop_full, self._cop_uneven
            self._set_cop_x(lo[0] + s * (hi[0] - lo[0]), lo[1] + s * (hi[1] - lo[1]))

    def _set_cop_x(self, xmin: float, xmax: float) -> None:
        """The QP's CoP x range [m] (both soles) and the desired-CoP box inside it."""
        self.qp.set_cop_x(xmin, xmax)
        box = self._cop_box
        box[0] = max(robot.SOLE_X_MIN + 0.02, xmin)
        box[1] = min(robot.SOLE_X_MAX - 0.02, xmax)

    def _ankle_settle(self, t: float) -> None:
        """Bound the ankle torques of a foot whose contact began less than
        ``touchdown_ankle_free_s`` ago (``WholeBodyQP.set_torque_limits``)."""
        cfg, c = self.cfg, self.ref.contact
        lim, tmax = self._tau_lim, self.qp.tau_max
        for i in range(2):
            on = c[i] > 0.0
            if on and not self._was_on[i]:
                self._on_since[i] = t
            self._was_on[i] = on
            frac = 1.0
            if on and t - self._on_since[i] < cfg.touchdown_ankle_free_s:
                frac = cfg.touchdown_ankle_torque_frac
            j = 5 * i + 3  # ankle pitch, ankle roll of this leg (actuated order)
            lim[j] = frac * tmax[j]
            lim[j + 1] = frac * tmax[j + 1]
        self.qp.set_torque_limits(lim)

    def _schedule_fraction(self, speed: float) -> float:
        """Where a gait of commanded ``speed`` [m/s] lies in ``base_gain_schedule_mps``:
        0 at and below the first speed (slow), 1 at and above the second (fast)."""
        lo, hi = self.cfg.base_gain_schedule_mps
        return min(1.0, max(0.0, (speed - lo) / (hi - lo)))

    def _scheduled_gains(self, speed: float) -> WbcGains:
        """The QP's gains for a gait of commanded ``speed`` [m/s] (``slow_base_gains``)."""
        cfg = self.cfg
        s = self._schedule_fraction(speed)
        if cfg.slow_base_gains is None or s >= 1.0:
            return cfg.gains
        w_s, kp_s, kd_s = cfg.slow_base_gains
        g = cfg.gains
        return dataclasses.replace(
            g,
            w_base=(1.0 - s) * float(w_s) + s * g.w_base,
            kp_base=(1.0 - s) * np.asarray(kp_s, dtype=float) + s * g.kp_base,
            kd_base=(1.0 - s) * np.asarray(kd_s, dtype=float) + s * g.kd_base,
        )

    def _swing_window(self, speed: float, period: float, ds: float) -> tuple[float, float]:
        """The swing's horizontal window: the configured one, or the rule of the config."""
        cfg = self.cfg
        if cfg.swing_xy_window is not None:
            return (float(cfg.swing_xy_window[0]), float(cfg.swing_xy_window[1]))
        t_swing = max(period, 1e-3) * (1.0 - ds)
        travel = 2.0 * speed * period  # a regular swing moves its foot two step lengths
        need = math.sqrt(5.7735 * travel / cfg.swing_acc_budget_mps2) / t_swing  # = 1 - 2a
        a = min(0.1, max(0.02, 0.5 * (1.0 - need)))
        return (a, 1.0 - a)

    def _zmp_sweep(self, step_m: float, com_z0: float) -> tuple[float, float]:
        """The single-support ZMP sweep: the configured one, or the rule of the config."""
        cfg = self.cfg
        if cfg.zmp_sweep_m is not None:
            return (float(cfg.zmp_sweep_m[0]), float(cfg.zmp_sweep_m[1]))
        z = com_z0 - cfg.com_lowering_m
        lo, hi = cfg.zmp_sweep_acc_mps2
        a0 = 9.81 / max(z, 1e-3) * 0.5 * abs(step_m)
        s = min(1.0, max(0.0, (a0 - lo) / max(hi - lo, 1e-9)))
        if s == 0.0:
            return (0.0, 0.0)
        m = cfg.zmp_sweep_margin_m
        return (s * (robot.SOLE_X_MIN + m), s * (robot.SOLE_X_MAX - m))

    def _lower_com(self, z0: float) -> None:
        """Blend the plan's constant CoM height from ``z0`` [m] with a quintic over the stand."""
        plan = self.plan
        assert plan is not None
        z1 = plan.com_height_m
        lift = np.flatnonzero(~plan.contact.all(axis=1))
        t_end = 0.75 * (lift[0] * plan.dt if len(lift) else 0.4)
        t = np.arange(plan.n) * plan.dt
        s = np.clip(t / t_end, 0.0, 1.0)
        dz = z0 - z1
        pos, vel, acc = plan.com_pos.copy(), plan.com_vel.copy(), plan.com_acc.copy()
        pos[:, 2] = z1 + dz * (1 - (10 * s**3 - 15 * s**4 + 6 * s**5))
        in_ramp = t < t_end
        ds = 1.0 / t_end
        vel[:, 2] = np.where(in_ramp, -dz * (30 * s**2 - 60 * s**3 + 30 * s**4) * ds, 0.0)
        acc[:, 2] = np.where(in_ramp, -dz * (60 * s - 180 * s**2 + 120 * s**3) * ds * ds, 0.0)
        for arr in (pos, vel, acc):
            arr.setflags(write=False)
        self.plan = dataclasses.replace(plan, com_pos=pos, com_vel=vel, com_acc=acc)

    def _ramps(self, contact: np.ndarray) -> np.ndarray:
        """Contact ramp in [0, 1] per foot.

        Rises over ``contact_ramp_s`` after a planned touch-down, falls over it after lift-off.
        """
        n_r = max(1, int(round(self.cfg.contact_ramp_s / self.cfg.dt)))
        out = np.zeros(contact.shape)
        for i in range(2):
            c = contact[:, i].astype(float)
            # time since last change, forward pass
            r = np.zeros(len(c))
            level = c[0]
            cnt = n_r
            for k in range(len(c)):
                if c[k] != level:
                    level = c[k]
                    cnt = 0
                cnt = min(cnt + 1, n_r)
                frac = cnt / n_r
                r[k] = frac if level > 0 else 1.0 - frac
            out[:, i] = r
        return out

    # ------------------------------------------------------------------- step
    def step(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """One control tick: returns normalised torques (12,) in [-1, 1]."""
        cfg, plan, ref, est = self.cfg, self.plan, self.ref, self.est
        assert plan is not None
        st = self._stamps
        st[0] = time.perf_counter()
        est.update(obs)
        self.dyn.update(est.q, est.v)
        st[1] = time.perf_counter()
        t = float(obs["clock"][0])
        k = plan.index(t)
        if self._relax:
            self._base_relax(t)
        if cfg.footstep_adjustment:
            self._adjust_footsteps(k, t)
            plan = self.plan
            assert plan is not None
        contact = self._contact
        if cfg.ground_follow_tau_s > 0.0:
            self._ground = ground_follow(
                plan.contact[k], est.wrench, est.sole_pos, cfg.touchdown_force_n,
                self._ground_alpha, self._ground,
            )  # fmt: skip
        plan_reference(
            k, self._ground, plan.com_pos, plan.com_vel, plan.com_acc, plan.foot_pos,
            plan.foot_vel, plan.foot_acc, self._contact_ramp, ref.com_pos, ref.com_vel,
            ref.com_acc, ref.foot_pos, ref.foot_vel, ref.foot_acc, contact, self._arm_ref,
            True, ref.arm_pos, ref.arm_vel, ref.arm_acc,
        )  # fmt: skip
        if self._slope_band is not None:
            slope_follow(
                plan.contact[k], est.wrench, est.sole_pos, est.sole_rot, cfg.touchdown_force_n,
                self._ground_alpha, self._slope_band, self._slope, ref.com_pos, ref.com_vel,
                ref.com_acc, ref.foot_pos, ref.foot_vel, ref.foot_acc,
            )  # fmt: skip
        touchdown_logic(
            k, t, plan.contact, plan.swing_s, est.wrench, est.sole_pos, self._contact_ramp,
            self._td_par, self._early, self._hold, self._td_time, self._late_start, contact,
            ref.foot_pos, ref.foot_vel, ref.foot_acc, ref.contact, plan.force_ref_z, ref.force_z,
        )  # fmt: skip
        if cfg.touchdown_ankle_free_s > 0.0:
            self._ankle_settle(t)
        if self._uneven:
            self._uneven_ground(t)
        st[2] = time.perf_counter()
        # ZMP MPC: measured (lagged) ZMP against the reference passed through the same lag.
        zr = plan.zmp_ref[k]
        err = self._zmp_err
        finite = zmp_error(zr, self._zmp_ref_lag, self._lag_alpha, est.zmp, err)
        if self.mpc is not None and finite:
            dx, dv, da = self.mpc.step(err, zr, plan.support_lo[k], plan.support_hi[k])
            if self.mpc.last_status != "ok":
                self.n_mpc_failures += 1
            add_com_offsets(
                dx, dv, da, ref.com_pos, ref.com_vel, ref.com_acc,
                self.diag["mpc_dx"][min(k, plan.n - 1)],
            )  # fmt: skip
        # Desired CoP per foot: the reference ZMP seen from each sole, clamped to the sole.
        cop_reference(zr, est.sole_pos, est.sole_rot, self._cop_box, ref.cop)
        st[3] = time.perf_counter()
        tau, res = self.qp.solve(ref, est.q[-2:], est.v[-2:])
        st = self._stamps
        st[4] = time.perf_counter()
        if not res.ok:
            self.n_qp_failures += 1
        j = min(k, plan.n - 1)
        finish_tick(
            j, tau, self.tau_max, self.action, st, res.solve_time_s, self._timing_sum,
            self._diag_f, t, ref.com_pos, self.dyn.com, zr, est.zmp, contact,
        )  # fmt: skip
        self.diag["qp_ok"][j] = res.ok
        self.diag["qp_iter"][j] = res.iterations
        self.n_ticks += 1
        return self.action
