# Held-out evaluation of residual RL: the push distribution of push_train.yaml over the whole
# 10-step walk (default duration, 6.9 s), evaluated on seeds that training never resets with
# (training envs are reset with seeds >= 10000, see biped_gym/train.py).
description: Paper walk (full 10 steps) with a random 150-400 N forward push (0.1 s) on the waist at t = 1.2-2.4 s.
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
push:
  - t_s: {uniform: [1.2, 2.4]}
    duration_s: 0.1
    force_n: [{uniform: [150.0, 400.0]}, {uniform: [-30.0, 30.0]}, {uniform: [0.0, 300.0]}]
    body: waist
terrain: {kind: flat}
friction: 0.7
sensors: paper
