# Residual-RL training distribution on the stepping controller (WBCPolicy with
# footstep_adjustment): push_train's walk and timing, the push drawn beyond what that base
# survives, forward and backward (-300-500 N, i.e. -30-50 N·s) and sideways (+-250 N).
# The stepping base walks 23 of 50 push_eval_strong episodes, WBCPolicy 12 (docs/rl.md).
description: Paper walk with a random 0.1 s waist push at t = 1.2-2.4 s, -300-500 N forward, +-250 N sideways; 3.5 s episodes.
duration_s: 3.5
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
push:
  - t_s: {uniform: [1.2, 2.4]}
    duration_s: 0.1
    force_n: [{uniform: [-300.0, 500.0]}, {uniform: [-250.0, 250.0]}, {uniform: [0.0, 300.0]}]
    body: waist
terrain: {kind: flat}
friction: 0.7
sensors: paper
