# The reduced push map of docs/push_map.md (issue 18 §1, run on this 2-core VM): 8 directions
# x 2 phases, the paper's walk (1.44 km/h, right foot swinging), bisected to 5 N·s, both
# controller modes. The full map is `--grid fine`.
directions: 8
phases: [0.25, 0.75]
swing_feet: [right]
speeds_kmh: [1.44]
resolution_ns: 5
impulse_max_ns: 80
modes: [paper-faithful, footstep adjustment]
