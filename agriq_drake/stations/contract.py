"""The station contract: the ports every station exports, with the same names and sizes.

Every station (:func:`agriq_drake.builders.MakeStation`: dynamic, kinematic or hardware)
takes ``STATION_INPUTS`` and gives ``STATION_OUTPUTS``; the controller of
:func:`agriq_drake.builders.MakeController` reads ``READS`` and drives ``DRIVES`` of them,
so it is wired to any station unchanged (docs/architecture.md, "The station contract").
Simulated stations also give sim-only ground truth (``SIM_ONLY_OUTPUTS``) and take the
e-stop a user presses (``SIM_ONLY_INPUTS``), which the controller never touches.
"""

import numpy as np
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, PassThrough

from agriq_drake.params import ARM_JOINT_COUNT, HAND_FINGER_COUNT
from agriq_drake.systems.port_reads import value_or

__all__ = ["STATION_INPUTS", "STATION_OUTPUTS", "STATUS_VALID", "ESTOP_REQUEST", "SIM_ONLY_OUTPUTS",
           "SIM_ONLY_INPUTS", "READS", "DRIVES", "OptionalSignal", "export_station_ports", "connect_controller"]

# The station contract: name -> size (perception.X_RT is an abstract RigidTransform).
STATION_INPUTS = {
    "base.wheel_velocity_commanded": 2,
    "base.pitch_rate_commanded": 1,
    "arm.position_commanded": ARM_JOINT_COUNT,
    "arm.velocity_commanded": ARM_JOINT_COUNT,
    # The fingers' velocities (rad/s, Drake's finger convention: positive closes; the
    # Kinova driver executes finger velocities, docs/lcm_contract.md).
    "hand.finger_velocity_commanded": HAND_FINGER_COUNT,
    "perception.request": 1,
    # The base's placement goal (x_row, y1, gamma) of the supervisor: read only by a
    # base on the set-point interface (the hardware station's "setpoint" mode);
    # every other station takes it and ignores it.
    "base.goal": 3,
}
STATION_OUTPUTS = {
    "base.wheel_velocity_measured": 2,
    "base.articulation_measured": 1,
    "base.pitch_measured": 1,
    "arm.position_measured": ARM_JOINT_COUNT,
    "arm.velocity_measured": ARM_JOINT_COUNT,
    # The fingers' angles (rad, 0 open, hand.closed_rad of the parameter file closed on nothing).
    "hand.finger_position_measured": HAND_FINGER_COUNT,
    # Their rates (rad/s, positive closing), and the arm's joint torques (N m, the actuators'
    # efforts: drake-jaco-driver's joint_torque, the SDK's AngularForce). The controller reads
    # neither; they are the status a driver reports (docs/lcm_contract.md).
    "hand.finger_velocity_measured": HAND_FINGER_COUNT,
    "arm.torque_measured": ARM_JOINT_COUNT,
    "perception.X_RT": 0,
    "perception.target_id": 1,
    # 1 once the arm's (the base's) measurements are a valid status, 0 before the
    # first one and while it is stale (the hardware station); always 1 in simulation.
    # The controller latches nothing and moves nothing before both are 1.
    "arm.status_valid": 1,
    "base.status_valid": 1,
    # The last software e-stop message: 0 none yet, 1 stop, 2 reset (docs/safety.md rule 9).
    "safety.estop": 1,
}
# The validity outputs of the contract (constant 1 in the simulated stations).
STATUS_VALID = ("arm.status_valid", "base.status_valid")
# A simulated station's sim-only input: the e-stop a test or a user presses
# (unconnected: none). Its output is the contract's safety.estop.
ESTOP_REQUEST = "safety.estop_request"


class OptionalSignal(LeafSystem):
    """Its input when one is connected or fixed, else ``default``; direct feedthrough.

    .. pydrake_system::

        name: OptionalSignal
        input_ports:
        - u
        output_ports:
        - y
    """

    def __init__(self, size, default):
        super().__init__()
        self._default = np.broadcast_to(np.asarray(default, dtype=float), (size,)).copy()
        self._u = self.DeclareVectorInputPort("u", size)
        self.DeclareVectorOutputPort("y", size, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(value_or(self._u, context, self._default))


def export_station_ports(builder, perception, *, commands, measurements, hand):
    """Export the station contract from ``builder``: the perception ports from
    ``perception``, the ``hand.*`` ports from ``hand``, the other inputs from
    ``commands``, the other outputs from ``measurements`` (each a system holding
    ports of those names). A simulated
    station's measurements are always valid: ``STATUS_VALID`` outputs not on
    ``measurements`` come from a constant 1; a ``base.goal`` that ``commands``
    does not take goes to a PassThrough whose output nothing reads; the
    ``safety.estop`` output is the sim-only input ``safety.estop_request`` (0,
    none, while it is not connected or fixed)."""
    def owner_of(name, other):
        return perception if name.startswith("perception.") else hand if name.startswith("hand.") else other

    for name in STATION_INPUTS:
        owner = owner_of(name, commands)
        if name == "base.goal" and not owner.HasInputPort(name):
            owner = builder.AddNamedSystem("base_goal_unused", PassThrough(STATION_INPUTS[name]))
            builder.ExportInput(owner.get_input_port(), name)
            continue
        builder.ExportInput(owner.GetInputPort(name), name)
    always = None
    for name in STATION_OUTPUTS:
        owner = owner_of(name, measurements)
        if name == "safety.estop" and not owner.HasOutputPort(name):
            estop = builder.AddNamedSystem("estop", OptionalSignal(1, 0.0))
            builder.ExportInput(estop.get_input_port(), ESTOP_REQUEST)
            builder.ExportOutput(estop.get_output_port(), name)
        elif name in STATUS_VALID and not owner.HasOutputPort(name):
            always = always or builder.AddNamedSystem("status_always_valid", ConstantVectorSource([1.0]))
            builder.ExportOutput(always.get_output_port(), name)
        else:
            builder.ExportOutput(owner.GetOutputPort(name), name)


# Ground truth of the simulation: never wired into the controller.
# samples.position: the grape bunches' centres in {O} (3 per bunch, in the order of the targets).
SIM_ONLY_OUTPUTS = ("state.q", "samples.position", "query_object")
SIM_ONLY_INPUTS = (ESTOP_REQUEST,)

# Station outputs the controller reads, and station inputs it drives.
READS = ("base.wheel_velocity_measured", "base.articulation_measured", "base.pitch_measured",
         "arm.position_measured", "hand.finger_position_measured", "perception.X_RT", "perception.target_id",
         "arm.status_valid", "base.status_valid", "safety.estop")
DRIVES = ("base.wheel_velocity_commanded", "base.pitch_rate_commanded", "arm.position_commanded",
          "arm.velocity_commanded", "hand.finger_velocity_commanded", "perception.request", "base.goal")


def connect_controller(builder, station, controller):
    """Wire ``controller`` to ``station`` (both added to ``builder``): every port of
    READS from the station, every port of DRIVES to it, by name."""
    for name in READS:
        builder.Connect(station.GetOutputPort(name), controller.GetInputPort(name))
    for name in DRIVES:
        builder.Connect(controller.GetOutputPort(name), station.GetInputPort(name))
