# Paper §4.3: 1.44 km/h walk (assumed flat by the planner) over 2 steps up and 2 down of 4 cm.
# Treads of 0.4 m equal one stride, so every edge meets the feet the same way: with
# footholds at x = 0.2*k (right foot first) the right foot lands fully on each tread
# and the left foot straddles each riser (heel below, toe above).
description: 1.44 km/h walk over 2 steps up and 2 steps down of 4 cm (unknown to the controller).
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
terrain: {kind: stairs, step_height_m: 0.04, tread_m: 0.4, n_up: 2, n_down: 2, start_x_m: 0.47}
friction: 0.7
sensors: paper
