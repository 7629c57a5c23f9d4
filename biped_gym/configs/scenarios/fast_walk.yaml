# Paper §4.2 gait: 6 km/h, 0.3 s steps of 0.5 m, no double support, 10 steps.
description: Walk 10 steps at 6 km/h (0.5 m, 0.3 s, no double support) on flat ground.
# 7 s: the walk with its speed ramps ends by 4.9 s, then >= 2 s of standing still.
duration_s: 7.0
command: {speed_kmh: 6.0, step_period_s: 0.3, double_support_ratio: 0.0, n_steps: 10}
terrain: {kind: flat}
friction: 0.7
sensors: paper
