# Held-out evaluation for residual RL on the stepping controller: push_train_strong's push
# distribution over the whole 10-step walk (6.9 s), on seeds training never resets with.
description: Paper walk (full 10 steps) with a random 0.1 s waist push at t = 1.2-2.4 s, -300-500 N forward, +-250 N sideways.
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
push:
  - t_s: {uniform: [1.2, 2.4]}
    duration_s: 0.1
    force_n: [{uniform: [-300.0, 500.0]}, {uniform: [-250.0, 250.0]}, {uniform: [0.0, 300.0]}]
    body: waist
terrain: {kind: flat}
friction: 0.7
sensors: paper
