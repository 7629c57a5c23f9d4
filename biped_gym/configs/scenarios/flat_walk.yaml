# Paper §4.1 gait without the push: 10 steps at 1.44 km/h, 0.5 s steps (0.2 m), 5 % double support.
description: Walk 10 steps at 1.44 km/h on flat ground (paper's sensor model).
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
terrain: {kind: flat}
friction: 0.7
sensors: paper
