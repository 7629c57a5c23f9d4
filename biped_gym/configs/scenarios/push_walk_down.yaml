# push_walk with the vertical component pointing down (400 N fwd, 20 N right, 300 N down).
description: Flat walk at 1.44 km/h with a 400/20/300 N (fwd/right/down) x 0.1 s push on the waist at t = 1.4 s.
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
push:
  - {t_s: 1.4, duration_s: 0.1, force_n: [400.0, -20.0, -300.0], body: waist}
terrain: {kind: flat}
friction: 0.7
sensors: paper
