# Paper §4.3: 1.44 km/h walk on ground pitching as 5 deg * sin(2*pi*t / 2.5 s) about a
# hinge at x = 1 m (the middle of the 2 m walk), a real moving platform.
description: 1.44 km/h walk on a platform rocking 5 deg in pitch with a 2.5 s period.
command: {speed_kmh: 1.44, step_period_s: 0.5, double_support_ratio: 0.05, n_steps: 10}
terrain: {kind: rocking, amplitude_deg: 5.0, period_s: 2.5, axis: pitch, center_x_m: 1.0}
friction: 0.7
sensors: paper
