"""HardwareStation: the station contract over LCM, for the real Agri.Q (or its emulator).

The controller Diagram of :func:`agriq_drake.builders.MakeController` is wired
to this station exactly as to a simulated one: it exports the same ports
(:mod:`agriq_drake.stations.contract`) and no sim-only ones. Inside, each port
is one channel of docs/lcm_contract.md:

==============================  =========================  ============================
station port                    channel                    systems
==============================  =========================  ============================
arm.position/velocity_commanded KINOVA_JACO_COMMAND        JacoCommandSender, publisher
hand.finger_velocity_commanded  KINOVA_JACO_COMMAND        (the same message's fingers)
base.*_commanded                AGRIQ_BASE_COMMAND         BaseCommandSender, publisher
perception.request              AGRIQ_PERCEPTION_REQUEST   PerceptionRequestSender, publisher
arm.*_measured, arm.status_valid KINOVA_JACO_STATUS        queue, JacoStatusReceiver
hand.finger_*_measured          KINOVA_JACO_STATUS         (the same message's fingers)
arm.torque_measured             KINOVA_JACO_STATUS         (the same message's joint_torque)
base.*_measured, base.status_valid AGRIQ_BASE_STATUS       queue, BaseStatusReceiver
perception.X_RT, .target_id     AGRIQ_TARGET               queue, TargetReceiver
safety.estop                    AGRIQ_ESTOP                queue, EstopReceiver
==============================  =========================  ============================

Each channel taken in has a :class:`~agriq_drake.stations.lcm.messages.DatagramQueue`
subscribed on the bus (it keeps every datagram, decodes and verifies it: as it arrives, or
for the target, which no command reads, when it is taken in) and a
validating receiver that takes its batches itself, at each step's commit or when a loop
calls its ``take_in`` (no subscriber system in between: one Python system per channel).
With ``publish_commands="forced"`` the receivers have no per-step commit: the loop that
forces the publishes takes every channel in at each tick, and that take-in is the commit.

The arm's and the base's commands are stamped in their status's clock (the receiver's
``sender_time``: the stamp of the last status plus the time since, as Drake's own Jaco
controller runs on the status clock), and are not sent at all before the first status
of their channel is accepted: there is nothing to answer, and no measured position to
send as the reference. Commands are published every ``scenario.controller.control_period`` (100 Hz), or, with
``publish_commands="forced"``, only when the loop running the Diagram forces it
(``HardwareStation.command_publishers``; ``agriq deploy``'s status-driven loop publishes
each tick's commands as soon as the tick's statuses are taken in). A status is
valid once one has been accepted and while it is younger than
``STATUS_TIMEOUT``; the controller latches nothing and moves nothing before both
are valid. ``base.goal`` is not used.

With a :class:`~agriq_drake.scenario.BaseSetpointDriver` the base is driven through the
firmware's AUTO mode instead (``agriq base-bridge``): :class:`SetpointBase`
publishes each new placement goal on ``AGRIQ_BASE_SETPOINT`` as an advance along
the row and a pitch, and, since that interface sends no status back, the base's
measured ports are a model of a base that does what it is told (the commanded
wheel speeds, articulation 0, the pitch integrated from the commanded rate),
always "valid". The controller's odometry then tracks its own commands, not the
robot: what the set-point interface cannot do is said in docs/lcm_contract.md.
"""

import dataclasses
import math

import numpy as np
from drake import lcmt_jaco_command, lcmt_jaco_status
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import PassThrough

from agriq_drake.checks import check_time
from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_SETPOINT, AGRIQ_BASE_STATUS, AGRIQ_ESTOP,
                                  AGRIQ_PERCEPTION_REQUEST, AGRIQ_TARGET, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS,
                                  lcmt_agriq_base_command, lcmt_agriq_base_setpoint, lcmt_agriq_base_status,
                                  lcmt_agriq_estop, lcmt_agriq_perception_request, lcmt_agriq_target)
from agriq_drake.poses import base_state_from_degrees
from agriq_drake.stations.lcm.base import BaseCommandSender, BaseStatusReceiver
from agriq_drake.stations.lcm.drivers import PerceptionRequestSender
from agriq_drake.stations.lcm.estop import EstopReceiver
from agriq_drake.stations.lcm.jaco import JacoCommandSender, JacoStatusReceiver
from agriq_drake.stations.lcm.messages import DatagramQueue, finite_or_zero, utime_from_seconds
from agriq_drake.stations.lcm.ranges import status_ranges
from agriq_drake.stations.lcm.target import TargetReceiver
from agriq_drake.stations.lcm.wiring import publish
from agriq_drake.timing import TIMING

__all__ = ["MakeHardwareStation", "PUBLISH_COMMANDS", "STATUS_TIMEOUT", "SetpointBase", "HardwareStation"]

# s: a status older than this is not valid (docs/safety.md rule 3; agriq_drake.timing).
STATUS_TIMEOUT = TIMING.status_timeout
# MakeHardwareStation's publish_commands: when the arm's and the base's commands go out.
PUBLISH_COMMANDS = ("periodic", "forced")


class SetpointBase(LeafSystem):
    """The base on the set-point interface: new goals out as set-points, a model of the base in.

    .. pydrake_system::

        name: SetpointBase
        input_ports:
        - base.goal
        - base.wheel_velocity_commanded
        - base.pitch_rate_commanded
        output_ports:
        - base.wheel_velocity_measured
        - base.articulation_measured
        - base.pitch_measured
        - base.status_valid

    Every ``period`` a periodic unrestricted update decides: when ``base.goal``
    (x_row, y1, gamma) is finite and differs from the last one seen, and a last
    one exists (the first is where the base stands), it records a set-point:
    advance = ``forward`` (y1 - y1_last), m along the heading (``forward`` = +1
    for a base facing +j_O), pitch_ref = gamma, roll_ref = 0, utime = the tick.
    A periodic publish event (same period), as Drake's ``LcmPublisherSystem``
    publishes, sends on ``lcm`` the ``lcmt_agriq_base_setpoint`` the last update
    recorded: publish events at a tick run before that tick's updates, so a
    set-point decided at t leaves at the end of the step that reaches t +
    ``period``, with the utime of t. The publish changes no state; each update
    is seen by one publish. The measured outputs are the commanded wheel
    speeds, articulation 0 and the commanded pitch rate integrated from
    ``initial_pitch``; ``base.status_valid`` is 1.
    """

    def __init__(self, lcm, *, initial_pitch, forward=1.0, period=TIMING.control_period):
        super().__init__()
        self._lcm, self._forward, self._period = lcm, float(forward), check_time("period", period)
        self._goal = self.DeclareVectorInputPort("base.goal", 3)
        self._wheels = self.DeclareVectorInputPort("base.wheel_velocity_commanded", 2)
        self._pitch_rate = self.DeclareVectorInputPort("base.pitch_rate_commanded", 1)
        # state: last goal seen (3), pitch (1), set-points decided (1), and the set-point the last
        # update decided: 1 if it decided one (1), advance_ref (1), pitch_ref (1), its time (1)
        self._state = self.DeclareDiscreteState(
            np.array([np.nan, np.nan, np.nan, float(initial_pitch), 0.0, 0.0, 0.0, 0.0, 0.0]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclarePeriodicPublishEvent(self._period, 0.0, self._publish)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("base.wheel_velocity_measured", 2,
                                     lambda c, o: o.SetFromVector(finite_or_zero(self._wheels.Eval(c))))
        self.DeclareVectorOutputPort("base.articulation_measured", 1, lambda c, o: o.SetAtIndex(0, 0.0))
        self.DeclareVectorOutputPort("base.pitch_measured", 1, lambda c, o: o.SetFromVector(self._x(c)[3:4]),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("base.status_valid", 1, lambda c, o: o.SetAtIndex(0, 1.0))

    def _x(self, context):
        return context.get_discrete_state(self._state).value()

    def sent(self, context):
        """How many set-points this context has decided (each is published at the next tick)."""
        return int(self._x(context)[4])

    def _update(self, context, state):
        x = self._x(context).copy()
        x[3] += self._period * float(finite_or_zero(self._pitch_rate.Eval(context))[0])
        x[5] = 0.0
        goal = np.asarray(self._goal.Eval(context), dtype=float)
        if np.all(np.isfinite(goal)) and not np.array_equal(goal, x[:3]):
            if np.all(np.isfinite(x[:3])):
                x[5:9] = 1.0, self._forward * float(goal[1] - x[1]), float(goal[2]), context.get_time()
                x[4] += 1.0
            x[:3] = goal
        state.get_mutable_discrete_state().set_value(x)

    def _publish(self, context):
        x = self._x(context)
        if x[5] != 1.0:
            return
        message = lcmt_agriq_base_setpoint()
        message.utime = utime_from_seconds(float(x[8]), 0.0)
        message.advance_ref = float(x[6])
        message.pitch_ref = float(x[7])
        message.roll_ref = 0.0
        self._lcm.Publish(AGRIQ_BASE_SETPOINT, message.encode())


@dataclasses.dataclass(frozen=True)
class HardwareStation:
    """What :func:`MakeHardwareStation` builds: the station Diagram and what a real-time loop needs of it."""

    # The station Diagram: the ports of the station contract, over LCM.
    diagram: Diagram
    # "periodic" or "forced" (MakeHardwareStation's argument).
    publish_commands: str
    # The publishers of the arm's and (velocity interface) the base's commands: a loop forces their publish.
    command_publishers: tuple
    # channel -> the ValidatingReceiver of every message the station takes in (its accepted and
    # rejected counts, its memory of the last message; a loop takes them in with take_in).
    receivers: dict
    # channel -> the DatagramQueue each receiver takes in from (its decode-failure counts).
    queues: dict


def MakeHardwareStation(scenario, lcm=None, *, publish_commands="periodic", parameters=None):
    """The LCM station: its Diagram and the handles of a real-time loop (a :class:`HardwareStation`).

    Parameters
    ----------
    scenario : Scenario
        ``controller.control_period`` (s) is the commands' publish period;
        ``station`` (a :class:`~agriq_drake.scenario.Hardware`, or its defaults for
        another kind) names the base's driver and the bus used when ``lcm`` is not given.
    lcm : DrakeLcmInterface, optional
        The bus to use. When given, the caller pumps it (an ``LcmInterfaceSystem``
        in the enclosing Diagram, or ``HandleSubscriptions``); when not, a
        ``DrakeLcm(scenario.lcm_url())`` is made and the station holds its own
        ``LcmInterfaceSystem``.
    publish_commands : str
        "periodic" (default): the arm's and the base's commands are published every
        control period, at the end of each Simulator step that reaches a tick.
        "forced": only on ``ForcedPublish`` of ``command_publishers``, so the
        loop chooses the moment (the perception request still goes out periodically),
        and the receivers commit only when the loop takes them in (``take_in``, each tick).
    parameters : RobotParameters, optional
        The robot's parameters (the scenario's ``robot_parameters``, read here when not
        given): the status receivers reject a status outside its physical ranges
        (:func:`~agriq_drake.stations.lcm.ranges.status_ranges`).

    Returns
    -------
    HardwareStation
    """
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.scenario import BaseSetpointDriver, Hardware

    config = scenario.station if isinstance(scenario.station, Hardware) else Hardware()
    setpoint = isinstance(config.base_driver, BaseSetpointDriver)
    if publish_commands not in PUBLISH_COMMANDS:
        raise ValueError(f"publish_commands: expected one of {PUBLISH_COMMANDS}, received {publish_commands!r}")
    forced = publish_commands == "forced"
    builder = DiagramBuilder()
    if lcm is None:
        lcm = DrakeLcm(scenario.lcm_url())
        builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    period = scenario.controller.control_period
    if parameters is None:
        from agriq_drake.params import load_robot_parameters
        from agriq_drake.scenario import resolve_file

        parameters = load_robot_parameters(resolve_file("robot_parameters", scenario.robot_parameters))
    ranges = status_ranges(parameters)
    receivers, queues = {}, {}

    def take_in(channel, lcm_type, make_receiver, name, deferred=False):
        queue = DatagramQueue(lcm_type, deferred=deferred)
        queue.subscription = lcm.Subscribe(channel, queue.hear)
        receiver = builder.AddNamedSystem(f"{name}_receiver", make_receiver(queue))
        receivers[channel], queues[channel] = receiver, queue
        return receiver

    # The statuses first: each command is stamped in its status's clock and sent only once
    # there is a status to answer.
    arm = take_in(KINOVA_JACO_STATUS, lcmt_jaco_status, lambda queue: JacoStatusReceiver(
        ranges=ranges, status_timeout=STATUS_TIMEOUT, queue=queue, commit_each_step=not forced), "jaco_status")
    base_status = None if setpoint else take_in(
        AGRIQ_BASE_STATUS, lcmt_agriq_base_status,
        lambda queue: BaseStatusReceiver(ranges, status_timeout=STATUS_TIMEOUT, queue=queue,
                                         commit_each_step=not forced), "base_status")
    jaco, jaco_publisher = publish(builder, lcm, KINOVA_JACO_COMMAND, lcmt_jaco_command, JacoCommandSender(),
                                   name="jaco_command", period=period, forced_only=forced,
                                   gate=arm.GetOutputPort("valid"), stream=arm.GetOutputPort("restarts"))
    builder.Connect(arm.GetOutputPort("sender_time"), jaco.GetInputPort("time"))
    command_publishers = [jaco_publisher]
    builder.ExportInput(jaco.GetInputPort("position"), "arm.position_commanded")
    builder.ExportInput(jaco.GetInputPort("velocity"), "arm.velocity_commanded")
    builder.ExportInput(jaco.GetInputPort("finger_velocity"), "hand.finger_velocity_commanded")
    if setpoint:
        initial = base_state_from_degrees(scenario.task.initial_base)
        base = builder.AddNamedSystem("setpoint_base", SetpointBase(
            lcm, initial_pitch=initial[4], forward=1.0 if math.sin(initial[2]) >= 0.0 else -1.0, period=period))
        for port in ("base.goal", "base.wheel_velocity_commanded", "base.pitch_rate_commanded"):
            builder.ExportInput(base.GetInputPort(port), port)
    else:
        base, base_publisher = publish(builder, lcm, AGRIQ_BASE_COMMAND, lcmt_agriq_base_command, BaseCommandSender(),
                                       name="base_command", period=period, forced_only=forced,
                                       gate=base_status.GetOutputPort("valid"),
                                       stream=base_status.GetOutputPort("restarts"))
        builder.Connect(base_status.GetOutputPort("sender_time"), base.GetInputPort("time"))
        command_publishers.append(base_publisher)
        for port in ("base.wheel_velocity_commanded", "base.pitch_rate_commanded"):
            builder.ExportInput(base.GetInputPort(port), port)
        unused = builder.AddNamedSystem("base_goal_unused", PassThrough(3))
        builder.ExportInput(unused.get_input_port(), "base.goal")
    request = publish(builder, lcm, AGRIQ_PERCEPTION_REQUEST, lcmt_agriq_perception_request,
                      PerceptionRequestSender(), name="perception_request", period=period).sender
    builder.ExportInput(request.GetInputPort("perception.request"), "perception.request")

    builder.ExportOutput(arm.GetOutputPort("position_measured"), "arm.position_measured")
    builder.ExportOutput(arm.GetOutputPort("velocity_measured"), "arm.velocity_measured")
    builder.ExportOutput(arm.GetOutputPort("finger_position_measured"), "hand.finger_position_measured")
    builder.ExportOutput(arm.GetOutputPort("finger_velocity_measured"), "hand.finger_velocity_measured")
    builder.ExportOutput(arm.GetOutputPort("torque_measured"), "arm.torque_measured")
    # The fingers' position reference is where they are: a driver that servoes positions holds them.
    builder.Connect(arm.GetOutputPort("finger_position_measured"), jaco.GetInputPort("finger_position"))
    builder.ExportOutput(arm.GetOutputPort("status_valid"), "arm.status_valid")
    if setpoint:
        for port in ("base.wheel_velocity_measured", "base.articulation_measured", "base.pitch_measured",
                     "base.status_valid"):
            builder.ExportOutput(base.GetOutputPort(port), port)
    else:
        for port in ("base.wheel_velocity_measured", "base.articulation_measured", "base.pitch_measured"):
            builder.ExportOutput(base_status.GetOutputPort(port), port)
        builder.ExportOutput(base_status.GetOutputPort("status_valid"), "base.status_valid")
    estop = take_in(AGRIQ_ESTOP, lcmt_agriq_estop,
                    lambda queue: EstopReceiver(queue=queue, commit_each_step=not forced), "estop")
    builder.ExportOutput(estop.GetOutputPort("safety.estop"), "safety.estop")
    # No command reads the target (the planners do, in the updates): its datagrams are examined
    # when taken in, after the tick's commands are out, not in the handler before them.
    target = take_in(AGRIQ_TARGET, lcmt_agriq_target,
                     lambda queue: TargetReceiver(queue=queue, commit_each_step=not forced), "target", deferred=True)
    builder.ExportOutput(target.GetOutputPort("perception.X_RT"), "perception.X_RT")
    builder.ExportOutput(target.GetOutputPort("perception.target_id"), "perception.target_id")
    diagram = builder.Build()
    diagram.set_name("hardware_station")
    return HardwareStation(diagram, publish_commands, tuple(command_publishers), receivers, queues)
