"""Configuration of the controller: one nested tree, each value defined once.

Plain data (dataclasses), no behaviour besides validation: every section checks its own
values when made and names a bad one by its dotted key (``qp.gains.kp_base``) in a
:class:`~biped_gym.errors.ConfigError`. The controller never changes a config.

Layout (``biped_gym/configs/controller/paper.yaml`` holds the defaults)::

    dt, qp_solver, footstep_adjustment
    estimator               EstimatorConfig
    gait                    GaitConfig        (the planner's rules)
    mpc                     MpcConfig
    qp.gains, qp.limits     WbcGains, WbcLimits (+ qp.slow_base_gains, qp.base_gain_schedule_mps)
    touchdown               TouchdownConfig
    adaptations.{base_relax, uneven_cop, ankle_settle, ground_follow, slope_follow, arm_swing}
    footstep                FootstepConfig    (used with footstep_adjustment)

:func:`load_controller_config` reads a YAML file or a nested mapping; the flat keys of
the earlier flat ``ControllerConfig`` (``mpc_R``, ``mu``, ...) are accepted through
:data:`FLAT_ALIASES` with a ``DeprecationWarning`` naming the dotted key.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from biped_gym import robot
from biped_gym.controllers.config_stepping import FootstepConfig
from biped_gym.controllers.config_aliases import FLAT_ALIASES
from biped_gym.safe_yaml import load_yaml
from biped_gym.controllers.config_base import (
    Pair,
    Section,
    Vec3,
    as_vec,
    build_section,
    check_array,
    check_bool,
    check_int,
    check_num,
    check_pair,
    config_error,
    get_path,
    is_number,
    merge,
    plain,
    section_fields,
)
from biped_gym.errors import ConfigError

#: The controller configs shipped as package data (``biped_gym/configs/controller``).
CONTROLLER_CONFIG_DIR: Path = Path(str(resources.files("biped_gym") / "configs" / "controller"))


# ---------------------------------------------------------------- sections
@dataclass(kw_only=True)
class EstimatorConfig(Section):
    """Estimator parameters (``estimator``)."""

    KEY: ClassVar[str] = "estimator"
    DERIVED: ClassVar[tuple[str, ...]] = ("dt",)

    dt: float = 0.001  #: control period [s]; set from ControllerConfig.dt, not a config key
    joint_vel_cutoff_hz: float = 150.0  #: encoder-velocity low-pass cut-off [Hz] (<= 0: none)
    #: Bandwidth of the odometry's correction of the IMU-predicted base velocity and
    #: position [Hz] (<= 0: odometry alone, no IMU prediction).
    base_vel_cutoff_hz: float = 5.0
    contact_force_lo: float = 15.0  #: F/T normal force at which contact weight starts [N], >= 0
    contact_force_hi: float = 60.0  #: F/T normal force of full contact weight [N], > lo
    zmp_min_force: float = 20.0  #: below this total normal force there is no ZMP [N], >= 0
    #: Spread of a resting sole's odometry velocity about the IMU prediction [m/s]; a sole
    #: outside the gate it sets is moving and no anchor. <= 0: every loaded sole counts.
    sole_rest_sigma_mps: float = 0.05
    #: Velocity random walk of the IMU prediction [m/s/sqrt(s)], >= 0: widens the gate
    #: while no sole is accepted.
    imu_vel_walk_mps: float = 0.05

    def validate(self) -> None:
        k = self._k
        check_num(self.dt, k("dt"), 0.0, 0.1, lo_open=True)
        check_num(self.joint_vel_cutoff_hz, k("joint_vel_cutoff_hz"))
        check_num(self.base_vel_cutoff_hz, k("base_vel_cutoff_hz"))
        check_num(self.contact_force_lo, k("contact_force_lo"), 0.0)
        check_num(self.contact_force_hi, k("contact_force_hi"), float(self.contact_force_lo),
             lo_open=True)  # fmt: skip
        check_num(self.zmp_min_force, k("zmp_min_force"), 0.0)
        check_num(self.sole_rest_sigma_mps, k("sole_rest_sigma_mps"))
        check_num(self.imu_vel_walk_mps, k("imu_vel_walk_mps"), 0.0)


@dataclass(kw_only=True)
class WbcGains(Section):
    """Task weights and PD gains (``qp.gains``; paper Table 2 unless marked).

    Table 2 lists two "Kp" columns; the second is the derivative gain Kd
    (eq. 14 as printed repeats k_p). Weights [-] >= 0, gains >= 0.
    """

    KEY: ClassVar[str] = "qp.gains"

    w_com_foot: float = 1.0  #: weight of each COM->foot task [-]
    kp_com_foot: np.ndarray = field(default_factory=lambda: as_vec([1000, 1000, 700]))  # 1/s^2
    kd_com_foot: np.ndarray = field(default_factory=lambda: as_vec([40, 40, 65]))  # 1/s
    w_base: float = 0.6  #: weight of the base (torso) orientation task [-]
    kp_base: np.ndarray = field(default_factory=lambda: as_vec([10, 50, 50]))  # roll, pitch, yaw
    kd_base: np.ndarray = field(default_factory=lambda: as_vec([3.2, 5.5, 5.5]))  # 1/s
    w_foot_rot: float = 1.0  #: weight of each foot orientation task [-]
    kp_foot_rot: np.ndarray = field(default_factory=lambda: as_vec([150, 150, 90]))  # 1/s^2
    kd_foot_rot: np.ndarray = field(default_factory=lambda: as_vec([33.9, 33.9, 24]))  # 1/s
    w_arm: float = 0.5  #: weight of the arm joint task [-]
    kp_arm: np.ndarray = field(default_factory=lambda: as_vec([50, 50]))  # 1/s^2
    kd_arm: np.ndarray = field(default_factory=lambda: as_vec([5.5, 5.5]))  # 1/s
    w_zmp: float = 0.003  #: weight of the desired-CoP task [-]
    w_force: float = 0.001  #: weight of the reference-force task [-]
    #: Not in Table 2: weight of the soft stance-foot zero-acceleration task (eq. 15) [-].
    w_contact: float = 10.0
    #: Not in Table 2: per-axis factors (roll, pitch, yaw; world frame) on ``w_base`` [-].
    w_base_axis: np.ndarray = field(default_factory=lambda: as_vec([1.0, 1.0, 1.0]))
    #: Not in Table 2: regularisation weights (squared into the Hessian) [-].
    reg_qdd: float = 1e-2
    reg_wrench: float = 1e-4

    def validate(self) -> None:
        k = self._k
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (np.ndarray, list, tuple)):
                check_array(v, k(f.name), 2 if f.name.endswith("_arm") else 3)
                setattr(self, f.name, as_vec(v))
            else:
                check_num(v, k(f.name), 0.0)


@dataclass(kw_only=True)
class WbcLimits(Section):
    """Constraint parameters (``qp.limits``; eq. 20-21)."""

    KEY: ClassVar[str] = "qp.limits"

    mu: float = 0.7  #: friction coefficient assumed by the QP [-], (0, 2] (paper: 0.7)
    mz_max: float = 10.0  #: |Mz| limit per foot [N*m], >= 0 (paper: yaw torque <= 10 N*m)
    fz_max: float = 2000.0  #: normal force bound per foot [N], > 0
    m_max: float = 200.0  #: |Mx|, |My| bounds [N*m], > 0 (the CoP rows are the real limit)
    f_xy_max: float = 1000.0  #: |Fx|, |Fy| bounds [N], > 0 (the pyramid rows are the real limit)
    qdd_max: float = 500.0  #: |q''| bound [m/s^2, rad/s^2], > 0
    cop_margin: float = 0.01  #: CoP kept this far inside the sole rectangle [m], [0, 0.05]
    #: Forward CoP bound, sole-frame x [m] in the sole; None: the toe edge less cop_margin.
    cop_x_max: float | None = None
    #: Backward CoP bound, sole-frame x [m] in the sole; None: the heel edge plus cop_margin.
    cop_x_min: float | None = None
    #: Lever of the torsional friction |Mz| <= mu r Fz [m], >= 0 (corner spheres 0.12-0.16
    #: m from the sole centre: 0.1 is a conservative effective radius).
    yaw_friction_radius: float = 0.1

    def validate(self) -> None:
        k = self._k
        check_num(self.mu, k("mu"), 0.0, 2.0, lo_open=True)
        check_num(self.mz_max, k("mz_max"), 0.0)
        for name in ("fz_max", "m_max", "f_xy_max", "qdd_max"):
            check_num(getattr(self, name), k(name), 0.0, lo_open=True)
        check_num(self.cop_margin, k("cop_margin"), 0.0, 0.05)
        lo, hi = robot.SOLE_X_MIN, robot.SOLE_X_MAX
        for name in ("cop_x_min", "cop_x_max"):
            check_num(getattr(self, name), k(name), lo, hi, lo_open=True, hi_open=True, none=True)
        if self.cop_x_min is not None and self.cop_x_max is not None:
            if self.cop_x_min >= self.cop_x_max:
                raise config_error(
                    k("cop_x_min"), f"cop_x_min < cop_x_max = {self.cop_x_max!r}", self.cop_x_min
                )
        check_num(self.yaw_friction_radius, k("yaw_friction_radius"), 0.0)


#: Stiff base task for ``qp.slow_base_gains``: weight 1.5, kp 10/50/50 [1/s^2], damping
#: ratio 1 (kd [1/s]).
STIFF_SLOW_BASE: tuple[float, Vec3, Vec3] = (1.5, (10.0, 50.0, 50.0), (6.32, 14.14, 14.14))


@dataclass(kw_only=True)
class QpConfig(Section):
    """The whole-body QP (``qp``): gains, limits and the speed schedule of the base task."""

    KEY: ClassVar[str] = "qp"

    gains: WbcGains = field(default_factory=WbcGains)
    limits: WbcLimits = field(default_factory=WbcLimits)
    #: Base task of slow gaits and stands: (weight, kp (roll, pitch, yaw) [1/s^2], kd [1/s]),
    #: all >= 0; None: ``gains``'s base task at every speed.
    slow_base_gains: tuple[float, Vec3, Vec3] | None = STIFF_SLOW_BASE
    #: Commanded speeds (lo, hi) [m/s], 0 <= lo < hi: the base task blends from
    #: ``slow_base_gains`` to ``gains`` over them.
    base_gain_schedule_mps: Pair = (0.6, 1.2)

    def validate(self) -> None:
        k = self._k
        sb = self.slow_base_gains
        if sb is not None:
            try:
                w, kp, kd = sb
                check_num(w, k("slow_base_gains"), 0.0)
                check_array(kp, k("slow_base_gains"), 3)
                check_array(kd, k("slow_base_gains"), 3)
            except (TypeError, ValueError):
                raise config_error(
                    k("slow_base_gains"),
                    "None or (weight >= 0, three kp >= 0 [1/s^2], three kd >= 0 [1/s])",
                    sb,
                ) from None
        check_pair(self.base_gain_schedule_mps, k("base_gain_schedule_mps"), 0.0, math.inf)


def valid_swing_height_window(window: Any) -> bool:
    """Whether ``window`` is a valid ``swing_height_window``: ``None`` or (a, b) with
    0.1 <= a <= b <= 0.9."""
    if window is None:
        return True
    try:
        a, b = (float(x) for x in window)
    except (TypeError, ValueError):
        return False
    return 0.1 <= a <= b <= 0.9


@dataclass(kw_only=True)
class GaitConfig(Section):
    """The planner's gait rules (``gait``): from the command to the walk plan."""

    KEY: ClassVar[str] = "gait"

    preview_time_s: float = 1.6  #: preview window [s], (0, 10] (N_L = 1600 at 1 ms)
    swing_height_m: float = 0.07  #: swing apex [m], [0, 0.3] (clears unknown 4 cm stairs)
    #: Swing height profile: None, the symmetric sixth-order one; (a, b), 0.1 <= a <= b <= 0.9:
    #: apex held over [a, b] of the swing.
    swing_height_window: Pair | None = None
    com_lowering_m: float = 0.07  #: CoM lowered this much during the stand [m], [0, 0.3]
    step_width_m: float = 0.16  #: lateral distance between the feet [m], (0, 0.5] (W_hip)
    #: Normalised swing-time window (a, b), 0 <= a < b <= 1, of the horizontal foot motion;
    #: None: (a, 1 - a), a in [0.02, 0.1] chosen by ``swing_acc_budget_mps2``.
    swing_xy_window: Pair | None = None
    swing_acc_budget_mps2: float = 60.0  #: peak horizontal swing-foot acceleration [m/s^2], > 0
    #: Single-support ZMP sweep (heel, toe) along the sole [m, sole frame];
    #: None: the rule of ``zmp_sweep_acc_mps2``.
    zmp_sweep_m: Pair | None = None
    #: (lo, hi) [m/s^2], 0 <= lo < hi: plan CoM acceleration at a support switch below
    #: which the ZMP stays fixed and above which it sweeps the whole sole.
    zmp_sweep_acc_mps2: Pair = (3.0, 4.0)
    zmp_sweep_margin_m: float = 0.03  #: sole length kept free at heel and toe [m], [0, 0.1]
    swing_zmp_mass_kg: float = 8.0  #: swing-leg mass of the plan's ZMP correction [kg], >= 0
    #: Acceleration and deceleration steps, >= 0; None: the fewest that keep the speed
    #: change per step within ``max_speed_change_per_step_mps``.
    ramp_steps: int | None = None
    #: [m/s], > 0; bounds the LIPM's force demand while speeding up and stopping (0.4: 4 ramp
    #: steps at 6 km/h; 1.44 km/h walks need none).
    max_speed_change_per_step_mps: float = 0.4
    contact_ramp_s: float = 0.01  #: wrench bounds ramp at lift-off / touch-down [s], (0, 0.5]

    def validate(self) -> None:
        k = self._k
        check_num(self.preview_time_s, k("preview_time_s"), 0.0, 10.0, lo_open=True)
        check_num(self.swing_height_m, k("swing_height_m"), 0.0, 0.3)
        if not valid_swing_height_window(self.swing_height_window):
            raise config_error(
                k("swing_height_window"),
                "None or (a, b) with 0.1 <= a <= b <= 0.9",
                self.swing_height_window,
            )
        check_num(self.com_lowering_m, k("com_lowering_m"), 0.0, 0.3)
        check_num(self.step_width_m, k("step_width_m"), 0.0, 0.5, lo_open=True)
        check_pair(self.swing_xy_window, k("swing_xy_window"), 0.0, 1.0, none=True)
        check_num(self.swing_acc_budget_mps2, k("swing_acc_budget_mps2"), 0.0, lo_open=True)
        lo, hi = robot.SOLE_X_MIN, robot.SOLE_X_MAX
        check_pair(self.zmp_sweep_m, k("zmp_sweep_m"), lo, hi, strict=False, none=True)
        check_pair(self.zmp_sweep_acc_mps2, k("zmp_sweep_acc_mps2"), 0.0, math.inf)
        check_num(self.zmp_sweep_margin_m, k("zmp_sweep_margin_m"), 0.0, 0.1)
        check_num(self.swing_zmp_mass_kg, k("swing_zmp_mass_kg"), 0.0)
        check_int(self.ramp_steps, k("ramp_steps"), 0, none=True)
        check_num(self.max_speed_change_per_step_mps, k("max_speed_change_per_step_mps"), 0.0,
             lo_open=True)  # fmt: skip
        check_num(self.contact_ramp_s, k("contact_ramp_s"), 0.0, 0.5, lo_open=True)


@dataclass(kw_only=True)
class MpcConfig(Section):
    """The paper's ZMP MPC (``mpc``)."""

    KEY: ClassVar[str] = "mpc"

    enabled: bool = True  #: run the MPC (false: the plan's CoM only)
    R: float = 1e-2  #: input weight [-], > 0 (the paper tests 1e-2 ... 1e-8; docs/controller.md)
    horizon: int = 12  #: N knots, >= 1
    knot_dt_s: float = 0.004  #: knot spacing h [s], > 0
    acc_bound_mps2: float = 1.0  #: bound on the MPC's extra COM acceleration [m/s^2], >= 0
    sensor_lag_s: float = 0.05  #: F/T lag assumed by the MPC [s], [0, 1] (paper: 50 ms)

    def validate(self) -> None:
        k = self._k
        check_bool(self.enabled, k("enabled"))
        check_num(self.R, k("R"), 0.0, lo_open=True)
        check_int(self.horizon, k("horizon"), 1)
        check_num(self.knot_dt_s, k("knot_dt_s"), 0.0, lo_open=True)
        check_num(self.acc_bound_mps2, k("acc_bound_mps2"), 0.0)
        check_num(self.sensor_lag_s, k("sensor_lag_s"), 0.0, 1.0)


@dataclass(kw_only=True)
class TouchdownConfig(Section):
    """Touch-down rules of the reference stage (``touchdown``)."""

    KEY: ClassVar[str] = "touchdown"

    force_n: float = 60.0  #: F/T normal force of a loaded sole / confirmed touch-down [N], > 0
    early_swing_frac: float = 0.7  #: early contact accepted after this swing fraction, [0, 1]
    late_speed_mps: float = 0.3  #: descent speed of a foot that has not touched down [m/s], >= 0
    late_wait_s: float = 0.3  #: a late foot descends at most this long [s], >= 0
    #: A planned contact is late while its normal force is below this x force_n [-], [0, 1].
    late_force_frac: float = 0.3

    def validate(self) -> None:
        k = self._k
        check_num(self.force_n, k("force_n"), 0.0, lo_open=True)
        check_num(self.early_swing_frac, k("early_swing_frac"), 0.0, 1.0)
        check_num(self.late_speed_mps, k("late_speed_mps"), 0.0)
        check_num(self.late_wait_s, k("late_wait_s"), 0.0)
        check_num(self.late_force_frac, k("late_force_frac"), 0.0, 1.0)


@dataclass(kw_only=True)
class BaseRelaxConfig(Section):
    """Yielding base task (``adaptations.base_relax``): the stiff base task relaxes to
    ``qp.gains``'s while the IMU reads a disturbance."""

    KEY: ClassVar[str] = "adaptations.base_relax"

    tilt_deg: float | None = 1.0  #: IMU body tilt that relaxes it [deg], (0, 90); None: off
    rate_dps: float = 8.0  #: roll/pitch rate that also relaxes it [deg/s], > 0
    keep_factor: float = 3.0  #: thresholds x this extend a relaxation [-], [1, 1e6)
    hold_s: float = 1.0  #: relaxed this long after the last reading [s], > 0
    attack_s: float = 0.01  #: blend time to the relaxed task [s], >= 0
    return_s: float = 0.5  #: blend time back to the stiff task [s], >= 0

    def validate(self) -> None:
        k = self._k
        check_num(self.tilt_deg, k("tilt_deg"), 0.0, 90.0, lo_open=True, hi_open=True, none=True)
        check_num(self.rate_dps, k("rate_dps"), 0.0, lo_open=True)
        check_num(self.keep_factor, k("keep_factor"), 1.0, 1e6, hi_open=True)
        check_num(self.hold_s, k("hold_s"), 0.0, lo_open=True)
        check_num(self.attack_s, k("attack_s"), 0.0)
        check_num(self.return_s, k("return_s"), 0.0)


@dataclass(kw_only=True)
class UnevenCopConfig(Section):
    """Uneven-ground CoP range (``adaptations.uneven_cop``): the QP's CoP x range narrows
    while the loaded soles disagree (slow gaits only)."""

    KEY: ClassVar[str] = "adaptations.uneven_cop"

    #: The narrowed range (min, max) [m, sole frame], inside the sole; None: off.
    cop_x_m: Pair | None = (-0.05, 0.05)
    tilt_deg: float = 8.0  #: sole-to-sole tilt that counts as uneven [deg], (0, 90)
    step_m: float = 0.025  #: sole-to-sole height that counts as uneven [m], >= 0
    hold_s: float = 1.5  #: the range stays this long after the last reading [s], >= 0
    blend_s: float = 0.02  #: blend time of the range [s], >= 0
    calm_only: bool = True  #: switch on only while the base task is stiff (no push sensed)

    def validate(self) -> None:
        k = self._k
        lo, hi = robot.SOLE_X_MIN, robot.SOLE_X_MAX
        u = self.cop_x_m
        if u is not None:
            try:
                ok = len(u) == 2 and all(is_number(x) for x in u) and lo < u[0] < u[1] < hi
            except TypeError:
                ok = False
            if not ok:
                raise config_error(
                    k("cop_x_m"),
                    f"None or (x_min, x_max) with {lo} < x_min < x_max < {hi} [m, sole frame]",
                    u,
                )
        check_num(self.tilt_deg, k("tilt_deg"), 0.0, 90.0, lo_open=True, hi_open=True)
        check_num(self.step_m, k("step_m"), 0.0)
        check_num(self.hold_s, k("hold_s"), 0.0)
        check_num(self.blend_s, k("blend_s"), 0.0)
        check_bool(self.calm_only, k("calm_only"))


@dataclass(kw_only=True)
class AnkleSettleConfig(Section):
    """Ankle settle (``adaptations.ankle_settle``): bounded ankle torques after a touch-down."""

    KEY: ClassVar[str] = "adaptations.ankle_settle"

    free_s: float = 0.06  #: time after a touch-down with bounded ankle torques [s], >= 0 (0: off)
    torque_frac: float = 0.05  #: the bound, as a fraction of the ankle torque limits, [0, 1]

    def validate(self) -> None:
        check_num(self.free_s, self._k("free_s"), 0.0)
        check_num(self.torque_frac, self._k("torque_frac"), 0.0, 1.0)


@dataclass(kw_only=True)
class GroundFollowConfig(Section):
    """Ground following (``adaptations.ground_follow``): vertical references follow the
    loaded stance soles' height."""

    KEY: ClassVar[str] = "adaptations.ground_follow"

    tau_s: float = 0.1  #: filter time constant [s], >= 0 (0: keep the initial ground)

    def validate(self) -> None:
        check_num(self.tau_s, self._k("tau_s"), 0.0)


@dataclass(kw_only=True)
class SlopeFollowConfig(Section):
    """Slope following (``adaptations.slope_follow``): heights on the sensed ground plane."""

    KEY: ClassVar[str] = "adaptations.slope_follow"

    #: (a, b) [deg], 0 <= a < b <= 45: no effect below a, fades in up to b. None: off.
    deadband_deg: Pair | None = (3.0, 5.0)

    def validate(self) -> None:
        check_pair(self.deadband_deg, self._k("deadband_deg"), 0.0, 45.0, none=True)


@dataclass(kw_only=True)
class ArmSwingConfig(Section):
    """Arm swing (``adaptations.arm_swing``) against the planned feet."""

    KEY: ClassVar[str] = "adaptations.arm_swing"

    gain: float = 1.5  #: [rad per m of planned foot separation x_R - x_L], >= 0 (0: still)

    def validate(self) -> None:
        check_num(self.gain, self._k("gain"), 0.0)


@dataclass(kw_only=True)
class AdaptationsConfig(Section):
    """The controller's adaptations to the sensed ground and disturbances (``adaptations``);
    each is switched off by its own value (see the sections)."""

    KEY: ClassVar[str] = "adaptations"

    base_relax: BaseRelaxConfig = field(default_factory=BaseRelaxConfig)
    uneven_cop: UnevenCopConfig = field(default_factory=UnevenCopConfig)
    ankle_settle: AnkleSettleConfig = field(default_factory=AnkleSettleConfig)
    ground_follow: GroundFollowConfig = field(default_factory=GroundFollowConfig)
    slope_follow: SlopeFollowConfig = field(default_factory=SlopeFollowConfig)
    arm_swing: ArmSwingConfig = field(default_factory=ArmSwingConfig)


QP_SOLVERS = ("daqp", "piqp")


@dataclass(kw_only=True, init=False)
class ControllerConfig(Section):
    """Configuration of :class:`~biped_gym.controllers.controller.WBCController`.

    ``ControllerConfig(**overrides)`` takes sections (instances or nested mappings), the
    top-level values and dotted keys (``**{"qp.limits.mu": 0.5}``); the earlier flat keys (:data:`FLAT_ALIASES`) still work, with a
    ``DeprecationWarning`` naming the dotted key. Reading a flat key (``cfg.mpc_R``) works
    the same way.
    """

    dt: float = 0.001  #: control period [s], (0, 0.1]
    qp_solver: str = "daqp"  #: "daqp" or "piqp"
    #: The reactive stepping planner (not in the paper; off for its experiments).
    footstep_adjustment: bool = False
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    mpc: MpcConfig = field(default_factory=MpcConfig)
    qp: QpConfig = field(default_factory=QpConfig)
    touchdown: TouchdownConfig = field(default_factory=TouchdownConfig)
    adaptations: AdaptationsConfig = field(default_factory=AdaptationsConfig)
    footstep: FootstepConfig = field(default_factory=FootstepConfig)

    def __init__(self, **overrides: Any) -> None:
        built = build_section(ControllerConfig, _nest(overrides), "", defaults=True)
        self.__dict__.update(built)
        self.__post_init__()

    def validate(self) -> None:
        check_num(self.dt, "dt", 0.0, 0.1, lo_open=True)
        if self.qp_solver not in QP_SOLVERS:
            raise config_error("qp_solver", f"one of {list(QP_SOLVERS)}", self.qp_solver)
        check_bool(self.footstep_adjustment, "footstep_adjustment")

    def __getattr__(self, name: str) -> Any:
        # only reached for names that are not attributes: the deprecated flat keys
        path = FLAT_ALIASES.get(name)
        if path is None or name.startswith("__"):
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        warnings.warn(
            f"ControllerConfig.{name} is deprecated; use {path!r}", DeprecationWarning, 2
        )
        return get_path(self, path)

    def to_dict(self) -> dict[str, Any]:
        """The nested config as plain data (lists for tuples and arrays), as in the YAML."""
        return plain(self)


# ------------------------------------------------------------- loading
def _nest(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Top-level ``overrides`` nested: dotted keys (``"qp.limits.mu"``) and the flat
    aliases moved to their places."""
    out: dict[str, Any] = {}
    top = section_fields(ControllerConfig)
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise ConfigError(f"config keys must be strings, got {key!r}", key=str(key))
        if key in top:
            merge(out, [key], value)
        elif "." in key and key.split(".", 1)[0] in top:
            merge(out, key.split("."), value)  # inner keys are checked by the sections
        elif key in FLAT_ALIASES:
            path = FLAT_ALIASES[key]
            warnings.warn(
                f"controller config key {key!r} is deprecated; use {path!r}",
                DeprecationWarning,
                3,
            )
            merge(out, path.split("."), value)
        else:
            raise ConfigError(
                f"{key}: unknown WBCPolicy config keys [{key!r}]; allowed: {sorted(top)} "
                f"(or the deprecated flat keys {sorted(FLAT_ALIASES)})",
                key=key,
            )
    return out


def resolve_controller_config(name: str | os.PathLike[str]) -> Path:
    """A packaged config name (``paper``) or a YAML path -> the YAML file."""
    text = os.fspath(name)
    p = Path(text)
    if p.is_file():
        return p
    fname = text if text.endswith((".yaml", ".yml")) else text + ".yaml"
    if "/" not in text and os.sep not in text and (CONTROLLER_CONFIG_DIR / fname).is_file():
        return CONTROLLER_CONFIG_DIR / fname
    names = sorted(f.stem for f in CONTROLLER_CONFIG_DIR.glob("*.yaml"))
    raise ConfigError(f"controller config {text!r}: not a YAML path nor one of {names}")


def load_controller_config(
    source: str | os.PathLike[str] | Mapping[str, Any] | ControllerConfig = "paper",
) -> ControllerConfig:
    """A :class:`ControllerConfig` from a packaged name (``"paper"``, the default), a YAML
    path, a nested mapping (flat keys as aliases) or a config (returned as is)."""
    if isinstance(source, ControllerConfig):
        return source
    if isinstance(source, Mapping):
        return ControllerConfig(**source)
    if not isinstance(source, (str, os.PathLike)):
        raise ConfigError(
            f"config: expected a mapping, a ControllerConfig, a packaged name or a YAML path, "
            f"got {type(source).__name__} {source!r:.80}"
        )
    path = resolve_controller_config(source)
    data = load_yaml(path) or {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {data!r}")
    return ControllerConfig(**data)
