# The paper's controller configuration: the defaults of biped_gym.controllers.config
# (tests/test_policy.py checks the two are equal). Units, ranges and meaning of every key:
# the field comments of the sections in biped_gym/controllers/config.py; layout there too.
# Load with biped_gym.controllers.config.load_controller_config("paper") or a path to a copy.
dt: 0.001
qp_solver: daqp
footstep_adjustment: false
estimator:
  joint_vel_cutoff_hz: 150.0
  base_vel_cutoff_hz: 5.0
  contact_force_lo: 15.0
  contact_force_hi: 60.0
  zmp_min_force: 20.0
  sole_rest_sigma_mps: 0.05
  imu_vel_walk_mps: 0.05
gait:
  preview_time_s: 1.6
  swing_height_m: 0.07
  swing_height_window: null
  com_lowering_m: 0.07
  step_width_m: 0.16
  swing_xy_window: null
  swing_acc_budget_mps2: 60.0
  zmp_sweep_m: null
  zmp_sweep_acc_mps2: [3.0, 4.0]
  zmp_sweep_margin_m: 0.03
  swing_zmp_mass_kg: 8.0
  ramp_steps: null
  max_speed_change_per_step_mps: 0.4
  contact_ramp_s: 0.01
mpc:
  enabled: true
  R: 0.01
  horizon: 12
  knot_dt_s: 0.004
  acc_bound_mps2: 1.0
  sensor_lag_s: 0.05
qp:
  gains:
    w_com_foot: 1.0
    kp_com_foot: [1000.0, 1000.0, 700.0]
    kd_com_foot: [40.0, 40.0, 65.0]
    w_base: 0.6
    kp_base: [10.0, 50.0, 50.0]
    kd_base: [3.2, 5.5, 5.5]
    w_foot_rot: 1.0
    kp_foot_rot: [150.0, 150.0, 90.0]
    kd_foot_rot: [33.9, 33.9, 24.0]
    w_arm: 0.5
    kp_arm: [50.0, 50.0]
    kd_arm: [5.5, 5.5]
    w_zmp: 0.003
    w_force: 0.001
    w_contact: 10.0
    w_base_axis: [1.0, 1.0, 1.0]
    reg_qdd: 0.01
    reg_wrench: 0.0001
  limits:
    mu: 0.7
    mz_max: 10.0
    fz_max: 2000.0
    m_max: 200.0
    f_xy_max: 1000.0
    qdd_max: 500.0
    cop_margin: 0.01
    cop_x_max: null
    cop_x_min: null
    yaw_friction_radius: 0.1
  slow_base_gains: [1.5, [10.0, 50.0, 50.0], [6.32, 14.14, 14.14]]
  base_gain_schedule_mps: [0.6, 1.2]
touchdown:
  force_n: 60.0
  early_swing_frac: 0.7
  late_speed_mps: 0.3
  late_wait_s: 0.3
  late_force_frac: 0.3
adaptations:
  base_relax:
    tilt_deg: 1.0
    rate_dps: 8.0
    keep_factor: 3.0
    hold_s: 1.0
    attack_s: 0.01
    return_s: 0.5
  uneven_cop:
    cop_x_m: [-0.05, 0.05]
    tilt_deg: 8.0
    step_m: 0.025
    hold_s: 1.5
    blend_s: 0.02
    calm_only: true
  ankle_settle:
    free_s: 0.06
    torque_frac: 0.05
  ground_follow:
    tau_s: 0.1
  slope_follow:
    deadband_deg: [3.0, 5.0]
  arm_swing:
    gain: 1.5
footstep:
  reach_x_m: [-0.3, 0.5]
  width_m: [0.12, 0.4]
  leg_reach_m: 0.3
  min_swing_s: 0.2
  max_swing_s: 0.8
  min_remaining_s: 0.1
  trigger_m: [0.1, 0.07, 0.04]
  cop_margin_m: 0.03
  dcm_filter_s: 0.02
  gait_error_rate: 0.5
  error_share: 0.7
  w_step: 1.0
  w_next: 1.0
  w_time: 0.002
  w_capture: 1.0
  w_capture_stand: 1000.0
  w_cop: 0.1
  replan_tol: [0.01, 0.01]
  return_per_step_m: 0.0
  relaxed_roll_gains: null
  obstacle_lift: true
  offsets_when_disturbed: false
