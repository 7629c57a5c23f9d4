"""Configuration of the controller's parts: estimator, whole-body QP gains and limits.

Plain data (dataclasses), no behaviour: the modules that use a section import it from
here, so each value has one definition.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _vec(values) -> np.ndarray:
    return np.asarray(values, dtype=float)


@dataclass(kw_only=True)
class WbcGains:
    """Task weights and PD gains (paper Table 2 unless marked).

    Table 2 lists two "Kp" columns; the second is the derivative gain Kd
    (eq. 14 as printed repeats k_p).
    """

    w_com_foot: float = 1.0  #: weight of each COM→foot task
    kp_com_foot: np.ndarray = field(default_factory=lambda: _vec([1000, 1000, 700]))  # 1/s^2
    kd_com_foot: np.ndarray = field(default_factory=lambda: _vec([40, 40, 65]))  # 1/s
    w_base: float = 0.6
    kp_base: np.ndarray = field(default_factory=lambda: _vec([10, 50, 50]))  # roll, pitch, yaw
    kd_base: np.ndarray = field(default_factory=lambda: _vec([3.2, 5.5, 5.5]))
    w_foot_rot: float = 1.0
    kp_foot_rot: np.ndarray = field(default_factory=lambda: _vec([150, 150, 90]))
    kd_foot_rot: np.ndarray = field(default_factory=lambda: _vec([33.9, 33.9, 24]))
    w_arm: float = 0.5
    kp_arm: np.ndarray = field(default_factory=lambda: _vec([50, 50]))
    kd_arm: np.ndarray = field(default_factory=lambda: _vec([5.5, 5.5]))
    w_zmp: float = 0.003
    w_force: float = 0.001
    #: Not in Table 2: weight of the soft stance-foot zero-acceleration task (eq. 15).
    w_contact: float = 10.0
    #: Not in Table 2: per-axis factors (roll, pitch, yaw; world frame) on ``w_base``.
    w_base_axis: np.ndarray = field(default_factory=lambda: _vec([1.0, 1.0, 1.0]))
    #: Not in Table 2: regularisation weights (squared into the Hessian).
    reg_qdd: float = 1e-2
    reg_wrench: float = 1e-4


@dataclass(kw_only=True)
class WbcLimits:
    """Constraint parameters (eq. 20–21)."""

    mu: float = 0.7  #: friction coefficient assumed by the controller [-]
    mz_max: float = 10.0  #: |Mz| limit per foot [N*m] (paper: yaw torque kept ≤ 10 N*m)
    fz_max: float = 2000.0  #: normal force bound per foot [N]
    m_max: float = 200.0  #: |Mx|, |My| bounds [N*m] (the CoP rows are the real limit)
    f_xy_max: float = 1000.0  #: |Fx|, |Fy| bounds [N] (the pyramid rows are the real limit)
    qdd_max: float = 500.0  #: |q̈| bound [m/s^2, rad/s^2]
    cop_margin: float = 0.01  #: CoP kept this far inside the sole rectangle [m]
    #: Forward CoP bound in the sole frame [m] (x from the ankle's vertical), ``None``:
    #: the sole's toe edge less ``cop_margin``.
    cop_x_max: float | None = None
    #: Backward CoP bound in the sole frame [m], ``None``: the heel edge plus ``cop_margin``.
    cop_x_min: float | None = None
    #: Lever of the torsional friction |Mz| <= mu * r * Fz [m]; the corner spheres sit
    #: 0.12-0.16 m from the sole centre, 0.1 is a conservative effective radius.
    yaw_friction_radius: float = 0.1


@dataclass(kw_only=True)
class EstimatorConfig:
    """Estimator parameters."""

    dt: float = 0.001  #: control period [s]
    joint_vel_cutoff_hz: float = 150.0  #: low-pass cut-off on encoder velocities [Hz] (<= 0: none)
    base_vel_cutoff_hz: float = 100.0  #: low-pass cut-off on the odometry velocity [Hz]
    contact_force_lo: float = 15.0  #: F/T normal force at which contact weight starts [N]
    contact_force_hi: float = 60.0  #: F/T normal force of full contact weight [N]
    zmp_min_force: float = 20.0  #: below this total normal force there is no ZMP [N]
