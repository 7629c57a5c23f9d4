# Standing still on flat ground for 10 s (no steps, no disturbance, ideal sensors).
description: Stand still on flat ground (mu 0.7) for 10 s.
duration_s: 10.0
command: {speed_kmh: 0.0, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 0}
terrain: {kind: flat}
friction: 0.7
