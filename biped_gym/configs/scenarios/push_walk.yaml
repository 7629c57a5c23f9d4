# Paper §4.1: while walking 10 steps at 1.44 km/h, 400 N forward, 20 N to the right and
# 300 N upward on the waist from t = 1.4 s to 1.5 s (impulse 40 / 2 / 30 N*s).
# World frame: x forward, y left, z up, so "right" is -y. At t = 1.4 s the left leg
# supports and the right leg swings (step 2 of the plan, right foot first).
description: Flat walk at 1.44 km/h with a 400/20/300 N (fwd/right/up) x 0.1 s push on the waist at t = 1.4 s.
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
push:
  - {t_s: 1.4, duration_s: 0.1, force_n: [400.0, -20.0, 300.0], body: waist}
terrain: {kind: flat}
friction: 0.7
sensors: paper
