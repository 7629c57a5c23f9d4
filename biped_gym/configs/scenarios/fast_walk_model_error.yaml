# Paper §4.2: the 6 km/h walk with every link's mass and inertia off by up to +-15 %
# (factors drawn uniformly per link at each reset; the controller keeps the nominal model).
description: 6 km/h walk with +-15 % mass and inertia error per link.
# 7 s: the walk with its speed ramps ends by 4.9 s, then >= 2 s of standing still.
duration_s: 7.0
command: {speed_kmh: 6.0, step_period_s: 0.3, double_support_ratio: 0.0, n_steps: 10}
terrain: {kind: flat}
friction: 0.7
model_error: {mass_pct: 15.0, inertia_pct: 15.0}
sensors: paper
