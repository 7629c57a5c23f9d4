"""The one alias table of the controller config: each key of the earlier flat
``ControllerConfig`` (used by README, docs, scenarios, saved agents) -> its dotted key in
the nested :class:`~biped_gym.controllers.config.ControllerConfig`.

``dt``, ``qp_solver`` and ``footstep_adjustment`` are still top-level keys, not aliases.
"""

from __future__ import annotations

#: Each flat key of the earlier flat ``ControllerConfig`` -> its dotted key now.
FLAT_ALIASES: dict[str, str] = {
    "mpc_enabled": "mpc.enabled",
    "mpc_R": "mpc.R",
    "mpc_horizon": "mpc.horizon",
    "mpc_knot_dt": "mpc.knot_dt_s",
    "mpc_acc_bound": "mpc.acc_bound_mps2",
    "sensor_lag_s": "mpc.sensor_lag_s",
    "preview_time_s": "gait.preview_time_s",
    "swing_height_m": "gait.swing_height_m",
    "swing_height_window": "gait.swing_height_window",
    "com_lowering_m": "gait.com_lowering_m",
    "step_width_m": "gait.step_width_m",
    "swing_xy_window": "gait.swing_xy_window",
    "swing_acc_budget_mps2": "gait.swing_acc_budget_mps2",
    "zmp_sweep_m": "gait.zmp_sweep_m",
    "zmp_sweep_acc_mps2": "gait.zmp_sweep_acc_mps2",
    "zmp_sweep_margin_m": "gait.zmp_sweep_margin_m",
    "swing_zmp_mass_kg": "gait.swing_zmp_mass_kg",
    "ramp_steps": "gait.ramp_steps",
    "max_speed_change_per_step_mps": "gait.max_speed_change_per_step_mps",
    "contact_ramp_s": "gait.contact_ramp_s",
    "touchdown_force_n": "touchdown.force_n",
    "early_touchdown_swing_s": "touchdown.early_swing_frac",
    "late_touchdown_speed": "touchdown.late_speed_mps",
    "touchdown_ankle_free_s": "adaptations.ankle_settle.free_s",
    "touchdown_ankle_torque_frac": "adaptations.ankle_settle.torque_frac",
    "mu": "qp.limits.mu",
    "cop_x_max": "qp.limits.cop_x_max",
    "cop_x_min": "qp.limits.cop_x_min",
    "gains": "qp.gains",
    "limits": "qp.limits",
    "slow_base_gains": "qp.slow_base_gains",
    "base_gain_schedule_mps": "qp.base_gain_schedule_mps",
    "ground_follow_tau_s": "adaptations.ground_follow.tau_s",
    "slope_deadband_deg": "adaptations.slope_follow.deadband_deg",
    "arm_swing_gain": "adaptations.arm_swing.gain",
    "base_relax_tilt_deg": "adaptations.base_relax.tilt_deg",
    "base_relax_rate_dps": "adaptations.base_relax.rate_dps",
    "base_relax_keep_factor": "adaptations.base_relax.keep_factor",
    "base_relax_hold_s": "adaptations.base_relax.hold_s",
    "base_relax_attack_s": "adaptations.base_relax.attack_s",
    "base_relax_return_s": "adaptations.base_relax.return_s",
    "uneven_cop_x_m": "adaptations.uneven_cop.cop_x_m",
    "uneven_tilt_deg": "adaptations.uneven_cop.tilt_deg",
    "uneven_step_m": "adaptations.uneven_cop.step_m",
    "uneven_hold_s": "adaptations.uneven_cop.hold_s",
    "uneven_blend_s": "adaptations.uneven_cop.blend_s",
    "uneven_calm_only": "adaptations.uneven_cop.calm_only",
}
