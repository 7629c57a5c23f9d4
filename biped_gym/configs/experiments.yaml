# The paper's experiment table (Sun et al., Sensors 2020, §2.2 and §4): one entry per row,
# in the order of the paper's table. biped_gym.tools.experiments.load_experiments reads and
# validates it (an error names the entry and the key).
#
# seed_sets: named lists of reset seeds (the seed draws the sensor noise). One seed is not
#   enough for a walking experiment: the stairs walk, for one, succeeded on 8 of seeds 0-29
#   and seed 0 was one.
# experiments: each with
#   name:         short identifier (the table's first column)
#   claim:        the paper's claim, in its words and units
#   criterion:    the pass/fail rule applied to our measurement; {WALK_FRACTION:.0%},
#                 {SEED_FRACTION:.0%} and {ZMP_SETTLE_FRACTION:.0%} are the constants of
#                 biped_gym.tools.experiment_measures (str.format fields)
#   runs:         the scenario episodes it needs, [{scenario: NAME, seeds: SET}]; seeds is
#                 a seed set's name or a list of integers (default: single)
#   measure:      the function that turns the rows into the measured figure and the verdict,
#                 a key of biped_gym.tools.experiment_measures.MEASURES
#   measure_args: its keyword arguments (optional)
#   figure:       the paper figure it reproduces (optional)

seed_sets:
  single: [0]
  walking: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]

experiments:
  - name: zmp_mpc (Fig. 3)
    claim: 0.15 m ZMP error removed within ≈0.1 s; larger R slower (R=1e-2…1e-8)
    criterion: error < {ZMP_SETTLE_FRACTION:.0%} for R ≤ 1e-4 within 0.12 s; slower as R grows
    runs: []
    measure: fig3
    figure: fig3

  - name: standing
    claim: (sanity) stands 10 s
    criterion: survived, CoM drift < 1 cm
    runs:
      - {scenario: standing}
    measure: standing

  - name: flat_walk
    claim: 10 steps of 0.2 m at 1.44 km/h
    criterion: survived, 2.0 ± 0.1 m, zero QP failures, on ≥ {SEED_FRACTION:.0%} of seeds
    runs:
      - {scenario: flat_walk, seeds: walking}
    measure: flat_walk

  - name: push (Fig. 8, 9)
    claim: >-
      400/-20/+300 N × 0.1 s: recovers, footsteps unchanged; posture err ≈0.08 rad;
      CoM err ≤ 0.03/0.025/0.09 m
    criterion: survived and finished the walk (≥ 90 % of planned distance)
    runs:
      - {scenario: push_walk}
      - {scenario: flat_walk}
    measure: push
    measure_args: {scenario: push_walk}
    figure: fig8

  - name: push, vertical down
    claim: same push with Fz = -300 N (sign not given in the paper)
    criterion: survived and finished the walk (≥ 90 % of planned distance)
    runs:
      - {scenario: push_walk_down}
      - {scenario: flat_walk}
    measure: push
    measure_args: {scenario: push_walk_down}

  - name: fast walk ±15 % (Fig. 10)
    claim: "6 km/h with ±15 % mass/inertia error: peak 6.2 km/h; yaw torque ≤ 10 N·m"
    criterion: >-
      survives, peak ≥ 5.5 km/h and yaw torque ≤ 10 N·m, on ≥ {SEED_FRACTION:.0%} of seeds
    runs:
      - {scenario: fast_walk_model_error, seeds: walking}
    measure: fast_walk
    figure: fig10

  - name: friction sweep
    claim: 6 km/h walks down to μ = 0.25 (tested 0.7, 0.4, 0.3, 0.27, 0.25)
    criterion: >-
      walks (survived, ≥ {WALK_FRACTION:.0%} of planned distance) at μ = 0.25 on
      ≥ {SEED_FRACTION:.0%} of seeds
    runs:
      - {scenario: friction_0p7, seeds: walking}
      - {scenario: friction_0p4, seeds: walking}
      - {scenario: friction_0p3, seeds: walking}
      - {scenario: friction_0p27, seeds: walking}
      - {scenario: friction_0p25, seeds: walking}
    measure: friction

  - name: stairs
    claim: "2 up, 2 down, 4 cm, unknown to the planner: walks"
    criterion: &walk >-
      survived, ≥ {WALK_FRACTION:.0%} of planned distance, on ≥ {SEED_FRACTION:.0%} of seeds
    runs:
      - {scenario: stairs, seeds: walking}
    measure: walk
    measure_args: {scenario: stairs}

  - name: slope up
    claim: "10° up, unknown to the planner: walks"
    criterion: *walk
    runs:
      - {scenario: slope_up, seeds: walking}
    measure: walk
    measure_args: {scenario: slope_up}

  - name: slope down
    claim: "10° down, unknown to the planner: walks"
    criterion: *walk
    runs:
      - {scenario: slope_down, seeds: walking}
    measure: walk
    measure_args: {scenario: slope_down}

  - name: rocking (Fig. 12)
    claim: "5°, 2.5 s sine ground: body roll and pitch < 0.5°"
    criterion: survived, max |roll| and |pitch| < 0.5°, on ≥ {SEED_FRACTION:.0%} of seeds
    runs:
      - {scenario: rocking, seeds: walking}
    measure: rocking
    figure: fig12
