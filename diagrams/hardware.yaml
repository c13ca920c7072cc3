# Scenarios of the robot over LCM, loaded by agriq_drake.scenario.load_scenario()
# like diagrams/scenarios.yaml (every field is explained in agriq_drake/scenario.py).
#
#   agriq deploy  --scenario_file diagrams/hardware.yaml                 # Default: the robot
#   agriq emulate --scenario_file diagrams/hardware.yaml --scenario_name Emulator
#
# Both sides must use the same bus. ttl=0 keeps the multicast on this machine; on
# the robot's network use the TTL that reaches the drivers (ttl=1: one subnet).

# The controller on the LCM station, against the real base, arm and perception
# (or an emulator on the same bus).
Default:
  station: !Hardware {}
  lcm_buses:
    default: {lcm_url: "udpm://239.255.76.67:7667?ttl=0"}
  controller:
    # The placement and IK solves (40-300 ms) run in a worker process, so the
    # control loop answers every status within its period meanwhile.
    planning: !Background {}

# The hardware emulator: the dynamic station behind drivers that behave like the
# robot's, on the same bus.
Emulator:
  station: !Dynamic {}
  lcm_buses:
    default: {lcm_url: "udpm://239.255.76.67:7667?ttl=0"}

# The same, with the faster kinematic station.
KinematicEmulator:
  station: !Kinematic {}
  lcm_buses:
    default: {lcm_url: "udpm://239.255.76.67:7667?ttl=0"}
