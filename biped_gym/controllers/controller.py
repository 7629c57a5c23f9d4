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
    #: MPC input weight R (paper tests 1e-2 … 1e-8). 1e-2 and a 1 m/s^2 bound: with
    #: R = 1e-6 and 5 m/s^2 the MPC's extra COM acceleration chattered between its
    #: bounds while standing (CoP swinging ±0.15 m, 1.2 cm CoM drift in 10 s).
    mpc_R: float = 1e-2
    mpc_horizon: int = 12  #: N knots
    mpc_knot_dt: float = 0.004  #: h [s]
    mpc_acc_bound: float = 1.0  #: bound on the MPC's extra COM acceleration [m/s^2]
    sensor_lag_s: float = 0.05  #: F/T lag assumed by the MPC [s] (paper: 50 ms)
    preview_time_s: float = 1.6  #: preview window [s] (N_L = 1600 at 1 ms, see preview.py)
    swing_height_m: float = 0.07  #: swing apex [m] (clears unknown 4 cm stairs)
    #: Swing height profile (``GaitParams.swing_height_window``): ``None``, the symmetric
    #: sixth-order profile; ``(a, b)``: rise over [0, a], apex held over [a, b], descent
    #: over [b, 1] of the swing time.
    swing_height_window: tuple[float, float] | None = None
    #: The walk's CoM height is the initial one minus this [m]; the CoM lowers to it with a
    #: smooth (quintic) profile during the initial stand. A lower CoM keeps the trailing
    #: knee off its straight-leg limit at lift-off on long steps.
    #: 0.07 m: on 0.5 m steps the trailing knee hit its straight limit at the initial height.
    com_lowering_m: float = 0.07
    step_width_m: float = 0.16  #: lateral distance between the feet [m] (W_hip)
    #: Normalised part of the swing time in which the swing foot moves horizontally.
    #: Normalised swing-time window of the horizontal foot motion (``GaitParams``). ``None``:
    #: ``(a, 1 - a)`` with the widest margin ``a`` in [0.02, 0.1] whose min-jerk peak
    #: horizontal foot acceleration 5.77 (2L) / ((1 - 2a) T_swing)^2 stays within
    #: ``swing_acc_budget_mps2``. The paper's gait gets (0.1, 0.9) (peak 16 m/s^2, less
    #: slip at touch-down); the 6 km/h gait (1 m per 0.3 s swing) gets (0.02, 0.98):
    #: with (0.1, 0.9) its 100 m/s^2 peak was not tracked and it fell.
    swing_xy_window: tuple[float, float] | None = None
    swing_acc_budget_mps2: float = 60.0  #: [m/s^2]
    #: Single-support ZMP sweep along the sole (``GaitParams.zmp_sweep_m``) [m].
    #: ``None``: the rule of ``zmp_sweep_acc_mps2`` (``_zmp_sweep``).
    zmp_sweep_m: tuple[float, float] | None = None
    #: Heel-to-toe ZMP sweep rule (used when ``zmp_sweep_m`` is ``None``). With the ZMP
    #: fixed at the sole centre the LIPM plan needs a peak horizontal CoM acceleration
    #: a0 = omega^2 L / 2 at each support switch (L = speed x period, omega^2 = g / z_com),
    #: which the ground must supply by friction. Sweeping the single-support ZMP from
    #: the heel to the toe by d [m] lowers it to omega^2 (L - d) / 2. The sweep is the
    #: fraction s = clip((a0 - lo) / (hi - lo), 0, 1) of the sole's length less
    #: ``zmp_sweep_margin_m`` at each end (s = 1: -0.089 -> +0.12 m in the sole frame).
    #: Measured (seed 0, friction scenarios 0.7/0.4/0.3/0.27/0.25; the controller keeps
    #: assuming mu = 0.7): the 6 km/h gait (L = 0.5 m, z = 0.583 m: a0 = 0.43 g, with the
    #: full sweep 0.25 g) walked 0.7 and 0.4 only without the sweep; with the full sweep it
    #: walks all five (also 0.3/0.27/0.25 on seeds 1 and 2), the measured horizontal
    #: ground force then peaks (99th pct.) at 0.57/0.45/0.38/0.32/0.31 m g instead of
    #: 0.54/0.52/0.78 (fall) at 0.7/0.4/0.3. Partial sweeps (-0.08, 0.10) or
    #: (-0.094, 0.115) still fell at 0.3 (+-0.04: fell at 0.3, 0.27, 0.25); (-0.08, 0.11)
    #: and (-0.079, 0.125) walked all five: the margin is small.
    #: (lo, hi) = (3, 4) m/s^2: every 1.44 km/h scenario (a0 = 1.7) and the randomized
    #: walks (<= 2 km/h, <= 0.6 s steps: a0 <= 2.8) keep the fixed ZMP (the full sweep on
    #: the 1.44 km/h gait raised the flat walk's foot slip from 0.92 to 1.24-1.37 cm, its
    #: true ZMP margin from 0 to -8..-17 mm, and lost stairs seeds 0 and 1),
    #: and the 6 km/h gait (a0 = 4.2) gets the full sweep.
    zmp_sweep_acc_mps2: tuple[float, float] = (3.0, 4.0)
    zmp_sweep_margin_m: float = 0.03  #: sole length kept free at heel and toe [m]
    #: Effective swing-leg mass [kg] of the multi-body ZMP correction of the CoM plan
    #: (``GaitParams.swing_zmp_mass_kg``; 0: the plain point-mass plan). The point-mass
    #: plan ignores the swing leg's angular momentum: on the paper's flat walk its rate
    #: moved the true CoP from the toe (swing foot accelerating) to the heel
    #: (decelerating) in every single support, within 1 cm of the sole's ends, with the
    #: ZMP reference at the sole centre; the unloaded corner spheres then slid at the
    #: friction limit and the foot rocked (measured foot slip 1.17/1.22 cm per foot).
    #: The plan now moves the CoM against the swing foot's planned motion. The leg's
    #: links weighted by their share of the foot's motion give about 3 kg; measured
    #: (flat walk, seed 0) slip per foot 1.17/1.22 cm at 0, 1.08 at 3.2 kg, 0.96 at 6,
    #: 0.92/0.93 at 8, 1.07/1.04 at 10 kg. 8 kg also kept the 6 km/h walk upright
    #: (max tilt 6° instead of 20–45°, seed 2 no longer falls) at a 6.3 km/h peak.
    swing_zmp_mass_kg: float = 8.0
    #: Acceleration and deceleration steps of the plan (``GaitParams.ramp_steps``);
    #: ``None``: the fewest that keep the speed change per step within
    #: ``max_speed_change_per_step_mps``, i.e. ``ceil(v / dv_max) - 1``.
    ramp_steps: int | None = None
    max_speed_change_per_step_mps: float = 0.6  #: [m/s] (0.4 m/s walks need no ramp)
    contact_ramp_s: float = 0.01  #: wrench bounds ramp at lift-off / touch-down [s]
    touchdown_force_n: float = 60.0  #: F/T normal force that confirms a touch-down [N]
    #: For this long after a foot's contact begins [s] its ankle torques are bounded to
    #: ``touchdown_ankle_torque_frac`` of their limits, so that the sole settles onto the
    #: ground it found (0: off). On the stairs the foot that straddles a riser landed
    #: heel first and stayed pitched toe-up by 12-26 deg on its heel spheres alone (the
    #: riser's geometry is 8.5 deg), while the QP assumed the whole sole: the walk
    #: succeeded on 10 of seeds 0-29. Measured (seeds 0-29, fraction 0.05): 0.03 s: 11,
    #: 0.04: 13, 0.05: 21, 0.06: 22, 0.075: 20, 0.1: 14, 0.15: 19 of 30; 0.05 s with
    #: fraction 0: 18, 0.15: 9; at 0.06 s, fraction 0.01/0.02/0.03: 20/26/22 (0.02 on
    #: held-out seeds 30-59: 22, as 0.05). 0.06 s on seeds 30-59: 22 of 30 (off: 9). Cost:
    #: flat-walk foot slip 0.92/0.93 -> 0.94/0.96 cm, push_eval 22 -> 20 of 50.
    touchdown_ankle_free_s: float = 0.06
    touchdown_ankle_torque_frac: float = 0.05
    early_touchdown_swing_s: float = 0.7  #: early contact accepted after this swing fraction
    late_touchdown_speed: float = 0.3  #: descent speed of a foot that has not touched down [m/s]
    mu: float = 0.7  #: friction coefficient assumed by the QP (paper: 0.7)
    #: Time constant [s] with which the vertical references (CoM and feet, planned on flat
    #: ground at the initial sole height) follow the force-weighted height of the soles in
    #: planned contact whose F/T normal force exceeds ``touchdown_force_n`` (first-order
    #: filter; 0: keep the initial ground).
    #: 0.1 s: the 10° slope up is walked (fell at 6.1 s with 0); flat, fast and
    #: rocking-ground walks unchanged.
    ground_follow_tau_s: float = 0.1
    #: Slope following: the ground's slope along x is read from the loaded stance soles'
    #: pitch (the soles follow the ground) and low-passed with ``ground_follow_tau_s``;
    #: the CoM's and the feet's height references then lie on that sloped ground (they
    #: rise by slope x (x - the stance x)), so that a swing foot lands where planned
    #: instead of hitting a rising slope early. Between the two angles of
    #: ``slope_deadband_deg`` the slope fades in; below the first it is 0 (on flat ground
    #: the stance soles pitched up to 1.6 deg). ``None``: off.
    slope_deadband_deg: tuple[float, float] | None = (3.0, 5.0)
    #: Arm swing [rad per m of planned foot separation x_R - x_L]: the right arm goes
    #: back (+pitch) as the right foot goes forward, the left arm the other way, which
    #: cancels the legs' yaw angular momentum (0: arms hold their initial angles).
    arm_swing_gain: float = 1.5
    #: Footstep adjustment (not in the paper; off for its experiments): when the measured
    #: DCM leaves the plan's by more than ``step_adjust_threshold_m``, the next foothold
    #: and all later ones move by the DCM error predicted at its touch-down
    #: (:mod:`biped_gym.controllers.footstep`), at most once per step. (Moving a step again
    #: as the error grew chattered: the QP holds the CoP at the toe during a push, so
    #: the DCM grows slower than the free LIPM predicts and the next step over-corrected.)
    footstep_adjustment: bool = False
    #: DCM error that triggers a re-plan [m] (the paper gait's normal tracking error
    #: reaches 0.03 m; 0.03 moved every step of an undisturbed walk by -0.15 m).
    step_adjust_threshold_m: float = 0.06
    step_adjust_max_m: tuple[float, float] = (0.3, 0.15)  #: largest |dx|, |dy| of a shift [m]
    step_adjust_min_width_m: float = 0.1  #: smallest lateral gap kept between the feet [m]
    step_adjust_min_time_s: float = 0.12  #: a step is moved only this long before touch-down [s]
    step_adjust_min_shift_m: float = 0.02  #: smaller shifts are not made [m]
    #: Fraction of the predicted DCM error the shift takes (< 1: the whole-body QP keeps
    #: pulling the CoM back to the plan, so the free-LIPM prediction overshoots).
    step_adjust_gain: float = 0.5
    gains: WbcGains = field(default_factory=WbcGains)
    #: Base-orientation task of slow gaits and stands: ``(weight, kp (roll, pitch, yaw)
    #: [1/s^2], kd [1/s])``; ``gains`` keeps Table 2's base task for fast gaits. The paper
    #: tunes its gains by speed ("at high speed ... the feedback gain is reduced to improve
    #: the flexibility"); this schedule does it by the commanded speed (below). ``None``:
    #: Table 2's base task at every speed. Default :data:`STIFF_SLOW_BASE`, which yields to
    #: disturbances (``base_relax_tilt_deg``).
    #: Measured: Table 2's base task leaves the body swinging +-0.6 deg in roll and
    #: +-1.0 deg in pitch at every step of the flat walk (seed 0) and 1.35-1.50 / 1.32-1.35
    #: deg on the rocking ground (seeds 0-9), against the paper's < 0.5 deg; weight 1.5,
    #: kp 10/50/50, damping ratio 1 gives 0.12/0.16 deg and 0.27-0.37 / 0.21-0.22 deg.
    #: Without the relaxation it costs push robustness (push_eval, seeds 0-49: 13 of 50
    #: walked against 22 with Table 2's). The same stiff base task at 6 km/h lost the
    #: mu = 0.25 walk on 9 of 10 seeds (Table 2's: 0 of 10); the stiff roll axis is what
    #: costs it (roll factor 0.4: 10 of 10, rocking roll 0.96 deg).
    slow_base_gains: tuple[float, tuple[float, float, float], tuple[float, float, float]] | None = (
        STIFF_SLOW_BASE
    )
    #: Commanded speeds [m/s] between which the base task blends linearly from
    #: ``slow_base_gains`` (at and below the first) to ``gains`` (at and above the second).
    #: The paper's gaits: 1.44 km/h = 0.4 m/s (slow), 6 km/h = 1.67 m/s (fast).
    base_gain_schedule_mps: tuple[float, float] = (0.6, 1.2)
    #: Yielding base task (not in the paper): while the IMU's body tilt exceeds
    #: ``base_relax_tilt_deg`` [deg] or its roll/pitch rate exceeds ``base_relax_rate_dps``
    #: [deg/s], and for ``base_relax_hold_s`` [s] after, the base task is ``gains``'s
    #: (Table 2's) instead of ``slow_base_gains``; it blends over ``base_relax_attack_s``
    #: and back over ``base_relax_return_s`` [s]. While relaxed or returning, only
    #: ``base_relax_keep_factor`` times both thresholds extend the hold: Table 2's base
    #: task itself swings the body up to 1.56 deg and 16.5 deg/s on the flat walk (2.35
    #: deg on the slope up), and with the entry thresholds a 15 N*s push kept it relaxed
    #: to the end of the walk. ``None``: never relaxes. A stiff trunk
    #: holds the rocking ground's tilt but fights the hip motion that recovers from a push.
    #: Measured with the stiff base (sensors "paper", after 1 s): flat walk tilt <= 0.34
    #: deg, rate <= 2.5 deg/s; rocking ground <= 0.53 deg, <= 2.7 deg/s; after a
    #: push_eval push 4-45 deg, 36-644 deg/s. push_eval walked, seeds 0-49: 19 of 50
    #: (Table 2's base task: 20, stiff without relaxing: 13); held-out seeds 50-99: 16 and
    #: 16 (the same seeds). Hold 2 s or 10 s, return 1 s, or thresholds 0.8 deg / 6 deg/s
    #: gave the same 19 of seeds 0-49 (measured with keep factor 1).
    base_relax_tilt_deg: float | None = 1.0
    base_relax_rate_dps: float = 8.0
    base_relax_keep_factor: float = 3.0
    base_relax_hold_s: float = 1.0
    base_relax_attack_s: float = 0.01
    base_relax_return_s: float = 0.5
    #: Forward CoP bound of the QP in the sole frame [m] (``WbcLimits.cop_x_max``);
    #: ``None``: the toe edge less ``limits.cop_margin``.
    cop_x_max: float | None = None
    #: Backward CoP bound of the QP in the sole frame [m] (``WbcLimits.cop_x_min``).
    cop_x_min: float | None = None
    #: Uneven-ground CoP range (not in the paper): while both soles carry more than
    #: ``touchdown_force_n`` and are tilted more than ``uneven_tilt_deg`` [deg] against
    #: each other or stand more than ``uneven_step_m`` [m] apart in height, and for
    #: ``uneven_hold_s`` [s] after, the QP's CoP x range in each sole frame is
    #: ``uneven_cop_x_m`` [m] (blending over ``uneven_blend_s`` [s]); ``None``: off. Slow
    #: gaits only: it blends out between the two speeds of ``base_gain_schedule_mps``.
    #: Counted in ``diagnostics()["n_uneven"]``.
    #:
    #: Why: a blind foothold on stairs leaves part of the sole unsupported (a foot
    #: straddling an edge rests on its heel and the edge; one on a tread may overhang it),
    #: and a CoP commanded there tips the foot about the edge. Kept within 5 cm of the
    #: ankle, the stairs walk 60/60 seeds (6/10 with the whole sole) and 73/80 over eight
    #: placements of the stairs (19/80); held out, eight other placements and seeds 10-19:
    #: 57/80 (25/80). The whole-sole range is what a push needs: the same +-5 cm at every
    #: tick walked 1/50 push_eval episodes (19/50) and fell standing; this switch: 19/50.
    uneven_cop_x_m: tuple[float, float] | None = (-0.05, 0.05)
    uneven_tilt_deg: float = 8.0
    uneven_step_m: float = 0.025
    uneven_hold_s: float = 1.5
    uneven_blend_s: float = 0.02
    #: Switch the range on only while the base task is stiff (``base_relax_*`` has not
    #: sensed a disturbance); once on, any disagreement extends it. A push tips the feet:
    #: without this, backward pushes survived 2.5 N*s less in 3 of 4 phases of the push
    #: map and ``push_eval`` walked 18/50 instead of 19/50.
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
        # Yielding base task: the packed base gains (w, kp[3], kd[3]) the QP reads, and the
        # stiff and relaxed values they blend between.
        self._base_view = self.qp.base_gains_view()
        self._base_stiff = self._base_view.copy()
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
        self.qp.tau_lim[:] = self.qp.tau_max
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
            view = self._base_view
            np.multiply(self._base_delta, s, out=view)
            view += self._base_stiff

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
        ``touchdown_ankle_free_s`` ago (``WholeBodyQP.tau_lim``, in place)."""
        cfg, c = self.cfg, self.ref.contact
        lim, tmax = self.qp.tau_lim, self.qp.tau_max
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
