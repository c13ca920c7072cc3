# Campaigns: many randomized rows of one scenario (agriq campaign; agriq_drake/campaign/config.py
# documents every field). Each run draws its row, its perception noise and, with a mismatch, the
# simulated robot's estimated dimensions, from a generator seeded with [seed, run index].
# Every range is [estimated]: a plausible vertical-shoot-positioned row, not a survey.

# 40 rows of 3 bunches on the kinematic station, the perception exact, the robot nominal.
Default:
  runs: 40
  seed: 0
  scenario_name: Default
  scenario_text: "{station: !Kinematic {}}"
  run_timeout: 900.0
  row:
    bunches: [3, 3]
    along: [-2.0, 2.0]
    height: [0.55, 0.95]
    distance: [0.45, 0.58]
    approach_yaw_deg: [-15.0, 15.0]
    min_spacing: 0.3
  perception_noise: [0.0, 0.0]
  mismatch: {module_distance: 0.0, hinge_position: 0.0, mount_offset: 0.0, wheel_radius: 0.0}

# The field's question: 500 rows with perception noise (0-10 mm RMS) and a robot whose
# estimated dimensions are off by about a centimetre (models/agriq_parameters.yaml marks them
# [estimated]; the wheel radius changes with the tyre's load and pressure).
Field:
  runs: 500
  seed: 1
  scenario_name: Default
  scenario_text: "{station: !Kinematic {}}"
  run_timeout: 900.0
  row:
    bunches: [2, 3]
    along: [-2.0, 2.0]
    height: [0.50, 1.00]
    distance: [0.45, 0.58]
    approach_yaw_deg: [-20.0, 20.0]
    min_spacing: 0.3
  perception_noise: [0.0, 0.01]
  mismatch: {module_distance: 0.01, hinge_position: 0.005, mount_offset: 0.005, wheel_radius: 0.002}

# The dynamic station (SAP contact, the hand's grasp by friction): 50 rows, noise, no mismatch
# (its plant is the shipped robot model).
Dynamic:
  runs: 50
  seed: 2
  scenario_name: Default
  scenario_text: "{station: !Dynamic {}}"
  run_timeout: 1800.0
  row:
    bunches: [2, 2]
    along: [-1.5, 1.5]
    height: [0.55, 0.90]
    distance: [0.45, 0.55]
    approach_yaw_deg: [-10.0, 10.0]
    min_spacing: 0.4
  perception_noise: [0.0, 0.005]
  mismatch: {module_distance: 0.0, hinge_position: 0.0, mount_offset: 0.0, wheel_radius: 0.0}

# Four rows of one bunch: what the test suite and a first try run.
Smoke:
  runs: 4
  seed: 0
  scenario_name: Default
  scenario_text: "{station: !Kinematic {}}"
  run_timeout: 600.0
  row:
    bunches: [1, 1]
    along: [-0.5, 0.5]
    height: [0.60, 0.85]
    distance: [0.48, 0.55]
    approach_yaw_deg: [-10.0, 10.0]
    min_spacing: 0.3
  perception_noise: [0.0, 0.005]
  mismatch: {module_distance: 0.005, hinge_position: 0.0, mount_offset: 0.0, wheel_radius: 0.0}
