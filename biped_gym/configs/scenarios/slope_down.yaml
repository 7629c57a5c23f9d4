# Paper §4.3: the robot starts on a flat top and walks down a 10 degree slope.
description: 1.44 km/h walk from a flat top down a 10 deg slope.
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
terrain: {kind: slope, angle_deg: -10.0, start_x_m: 0.5, length_m: 3.0}
friction: 0.7
sensors: paper
