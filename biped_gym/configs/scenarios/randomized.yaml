# Domain randomization: every value below is drawn at each reset from env.np_random.
# {uniform: [lo, hi]} draws uniformly (integers for integer keys), {choice: [...]} picks one.
description: Randomized walk - pushes, terrain kind and parameters, friction, model error, sensor noise.
command:
  speed_kmh: {uniform: [0.0, 2.0]}
  step_period_s: {uniform: [0.4, 0.6]}
  double_support_ratio: {uniform: [0.0, 0.2]}
  n_steps: {uniform: [4, 12]}
push:
  choice:
    - []
    - - t_s: {uniform: [0.8, 4.0]}
        duration_s: {uniform: [0.05, 0.2]}
        force_n: [{uniform: [-250.0, 250.0]}, {uniform: [-150.0, 150.0]}, {uniform: [-150.0, 150.0]}]
    - - t_s: {uniform: [0.8, 2.0]}
        duration_s: {uniform: [0.05, 0.15]}
        force_n: [{uniform: [-200.0, 200.0]}, {uniform: [-100.0, 100.0]}, {uniform: [-100.0, 100.0]}]
      - t_s: {uniform: [2.5, 4.0]}
        duration_s: {uniform: [0.05, 0.15]}
        force_n: [{uniform: [-200.0, 200.0]}, {uniform: [-100.0, 100.0]}, {uniform: [-100.0, 100.0]}]
terrain:
  choice:
    - {kind: flat}
    - kind: stairs
      step_height_m: {uniform: [0.01, 0.05]}
      tread_m: {uniform: [0.3, 0.6]}
      n_up: {uniform: [1, 3]}
      n_down: {uniform: [0, 1]}
      start_x_m: {uniform: [0.4, 1.0]}
    - kind: slope
      angle_deg: {uniform: [-10.0, 10.0]}
      start_x_m: {uniform: [0.4, 1.0]}
      length_m: 3.0
    - kind: rocking
      amplitude_deg: {uniform: [0.0, 5.0]}
      period_s: {uniform: [1.5, 4.0]}
      axis: {choice: [pitch, roll]}
      center_x_m: {uniform: [0.0, 1.5]}
friction: {uniform: [0.3, 1.0]}
model_error:
  mass_pct: {uniform: [0.0, 15.0]}
  inertia_pct: {uniform: [0.0, 15.0]}
sensors:
  choice:
    - ideal
    - paper
    - {preset: paper, ft_force_std_n: 3.0, ft_torque_std_nm: 0.3, gyro_std_rad_s: 0.01}
