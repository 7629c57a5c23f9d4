# Residual-RL training distribution (biped_gym/configs/rl/*.yaml): the paper's walk (10 steps, 1.44 km/h,
# 0.5 s steps) with one 0.1 s push on the waist, drawn at each reset. The forward component spans
# 150-400 N, up to the paper's 400 N. WBCPolicy alone (commit daa5d89, forward-only push,
# seed 0) survives 200 N and falls at 250 N at t = 1.4 s, falls at 250 N at t = 1.9 s,
# survives 300 N at t = 1.65 s, and falls on the paper's 400/-20/300 N at t = 1.4 s. Lateral/vertical parts as in the paper's push (20 / 300 N)
# scaled and randomized; the push time spans two gait cycles so every support phase is hit.
# The episode is truncated 1.1 s after the latest push (falls come within ~0.5 s of a push).
description: Paper walk with a random 150-400 N forward push (0.1 s) on the waist at t = 1.2-2.4 s; 3.5 s episodes.
duration_s: 3.5
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
push:
  - t_s: {uniform: [1.2, 2.4]}
    duration_s: 0.1
    force_n: [{uniform: [150.0, 400.0]}, {uniform: [-30.0, 30.0]}, {uniform: [0.0, 300.0]}]
    body: waist
terrain: {kind: flat}
friction: 0.7
sensors: paper
