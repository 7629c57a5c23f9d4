# Paper §4.3: 1.44 km/h walk up a 10 degree slope starting 0.5 m ahead (unknown to the controller).
description: 1.44 km/h walk onto a 10 deg uphill slope.
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
terrain: {kind: slope, angle_deg: 10.0, start_x_m: 0.5, length_m: 3.0}
friction: 0.7
sensors: paper
