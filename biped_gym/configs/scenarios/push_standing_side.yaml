# Standing still, pushed sideways on the waist: 200 N x 0.1 s (20 N*s) to the left or the
# right at a random time. The paper's controller falls (its ankle and hip recover about
# 15 N*s standing); with footstep_adjustment the stepping planner steps and stands again.
description: Stand still (mu 0.7, the paper's sensor noise) with a 200 N x 0.1 s sideways push (left or right) on the waist at t in [1, 3] s.
duration_s: 5.0
command: {speed_kmh: 0.0, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 0}
push:
  - {t_s: {uniform: [1.0, 3.0]}, duration_s: 0.1, force_n: [0.0, {choice: [-200.0, 200.0]}, 0.0], body: waist}
terrain: {kind: flat}
friction: 0.7
sensors: paper
