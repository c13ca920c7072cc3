# Scenarios of the crop-sampling task, loaded by agriq_drake.scenario.load_scenario()
# into the Scenario dataclass with pydrake.common.yaml.yaml_load_typed: a misspelt
# or unknown key is an error that names it. Every field is explained in
# agriq_drake/scenario.py; a scenario lists only what differs from the defaults.
# A station is one of !Dynamic, !Kinematic or !Hardware (an untagged mapping is
# !Dynamic).

# The default: the dynamic station (a discrete MultibodyPlant of models/agriq.sdf in
# the vineyard row of models/vineyard.yaml), every grape target of the row.
Default:
  station: !Dynamic {}

# The same task on the kinematic station (integrated kinematics, no dynamics):
# much faster, for planning and controller work.
Kinematic:
  station: !Kinematic {}

# The same task with 5 mm of perception noise (RMS length of the position error).
NoisyPerception:
  station: !Dynamic
    perception_noise: 0.005
