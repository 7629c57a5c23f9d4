# Paper §4.2 friction sweep: the 6 km/h walk with ground friction mu = 0.3.
description: 6 km/h walk on flat ground with friction mu = 0.3.
# 7 s: the walk with its speed ramps ends by 4.9 s, then >= 2 s of standing still.
duration_s: 7.0
command: {speed_kmh: 6.0, step_period_s: 0.3, double_support_ratio: 0.0, n_steps: 10}
terrain: {kind: flat}
friction: 0.3
sensors: paper
