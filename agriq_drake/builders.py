"""Every Diagram of the project, built from a Scenario: the stations, the controller and their wirings.

- :func:`MakeStation`: the station a scenario names (dynamic, kinematic or hardware),
  behind the station contract (:mod:`agriq_drake.stations.contract`);
- :func:`MakeController`: the controller Diagram, whose inputs are the contract's
  ``READS`` and whose outputs its ``DRIVES``, so it is wired to any station unchanged;
- :func:`MakeSimulation`: the controller on a simulated station (``agriq sim``);
- :func:`MakeEmulator`: a simulated station behind drivers that behave on LCM like the
  robot's (``agriq emulate``);
- :func:`MakeLcmSimulation`: the controller on the hardware station and the emulator on
  one bus, in one Diagram (tests and benchmarks of the LCM path);
- :func:`MakeHardwareControl`: the controller on the hardware station alone (``agriq
  deploy``, and a log replay).

Each returns a small typed value: the Diagram and handles to what its callers use of it
(the fault log, the planning executor, the fault injector, the station's publishers), so
no caller finds a subsystem by its name.
"""

import dataclasses
import typing

from pydrake.systems.framework import Diagram, DiagramBuilder

from agriq_drake.stations.contract import DRIVES, ESTOP_REQUEST, READS, SIM_ONLY_OUTPUTS, connect_controller

__all__ = ["MakeStation", "MakeController", "MakeSimulation", "MakeEmulator", "MakeLcmSimulation",
           "MakeHardwareControl", "Controller", "Simulation", "Emulator", "LcmSimulation", "HardwareControl",
           "REPLAY_PERIOD", "LOCKSTEP_CLOCK_ORIGIN", "ARM_POSITION_GAIN", "CONTROLLER_SIGNALS", "CONTROLLER_OUTPUTS"]

# s between two frames of a Meshcat recording (the replay).
REPLAY_PERIOD = 0.1
# 1/s: the arm's velocity commands close on the planned path (ArmTrajectory).
ARM_POSITION_GAIN = 5.0
# The signals between the controller's systems, each the name of one output and of the inputs it feeds.
CONTROLLER_SIGNALS = (
    "q_P_estimated", "X_OR_estimated",  # BaseOdometry
    "target.X_OT", "base.goal", "target.X_RT", "arm.goal", "arm.goal_valid",  # PickSupervisor
    "placement", "placement.ready",  # BasePlacementPlanner
    "base.arrived", "base.wheel_velocity_requested", "base.pitch_rate_requested",  # BaseMotionController
    "grasp.q_goal", "grasp.q_approach", "grasp.feasible", "grasp.c_mod", "grasp.ready",  # SwivelIkSystem
    "arm.arrived", "arm.position_requested", "arm.velocity_requested",  # ArmTrajectory
    "hand.command", "place.released",  # PickSupervisor
    "hand.finger_velocity_requested", "hand.verdict",  # HandController
    "safety.stopped_last_tick",  # SafetyLimiter
)
# The controller's outputs besides the station contract's DRIVES.
CONTROLLER_OUTPUTS = ("safety.stopped", "safety.reasons", "report", "phase", "target")


@dataclasses.dataclass(frozen=True)
class Controller:
    """What :func:`MakeController` builds."""

    # The controller Diagram: inputs READS, outputs DRIVES, report, phase, target, safety.*.
    diagram: Diagram
    # The controller systems' exceptions (FaultLog); any fault stops the robot for good.
    fault_log: typing.Any
    # Where placement and IK are solved (agriq_drake.systems.planning_worker); close() stops a worker.
    planning: typing.Any
    # The leaf systems, in the order they were added.
    odometry: typing.Any
    planner: typing.Any
    base_motion: typing.Any
    swivel_ik: typing.Any
    arm_trajectory: typing.Any
    supervisor: typing.Any
    hand: typing.Any
    safety: typing.Any

    @property
    def systems(self):
        """Every leaf system of the controller, in the order they were added."""
        return (self.odometry, self.planner, self.base_motion, self.swivel_ik, self.arm_trajectory,
                self.supervisor, self.hand, self.safety)


@dataclasses.dataclass(frozen=True)
class Simulation:
    """What :func:`MakeSimulation` builds."""

    # Exports report, phase, target, safety.stopped, safety.reasons, state.q, samples.position; takes safety.estop_request.
    diagram: Diagram
    # The simulated station's Diagram.
    station: Diagram
    controller: Controller
    # The MeshcatVisualizer of the station's geometry, or None without a meshcat.
    visualizer: typing.Any = None
    # The PortFaultInjector between station and controller, or None without faults.
    fault_injector: typing.Any = None


@dataclasses.dataclass(frozen=True)
class Emulator:
    """What :func:`MakeEmulator` builds."""

    # The drivers around the simulated station; exports the station's sim-only outputs (state.q, ...).
    diagram: Diagram
    # channel -> the driver's ValidatingReceiver of every message the emulator takes in (the commands,
    # the perception request): its accepted and rejected counts, its memory of the last message.
    receivers: dict
    # channel -> the DatagramQueue of that channel's subscriber (its TolerantSerializer's: the
    # decode-failure counts), as the hardware station's queues.
    queues: dict


@dataclasses.dataclass(frozen=True)
class LcmSimulation:
    """What :func:`MakeLcmSimulation` builds."""

    # Exports report, phase, target, safety.stopped, safety.reasons and the emulator's state.q and samples.position.
    diagram: Diagram
    # The hardware station (agriq_drake.stations.hardware_station.HardwareStation).
    station: typing.Any
    controller: Controller
    # The emulator (an Emulator: its Diagram, receivers and queues).
    emulator: Emulator
    # The LcmFaultInjector between the two buses, or None without faults.
    fault_injector: typing.Any = None


@dataclasses.dataclass(frozen=True)
class HardwareControl:
    """What :func:`MakeHardwareControl` builds."""

    diagram: Diagram
    # The hardware station (HardwareStation: its Diagram, publishers, receivers and queues).
    station: typing.Any
    controller: Controller


def _files(scenario, files):
    from agriq_drake.scenario import load_scenario_files

    return files if files is not None else load_scenario_files(scenario)


def MakeStation(scenario, hardware=False, *, target_poses=None, target_names=None, with_geometry=False, lcm=None,
                files=None):
    """The station Diagram of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        ``scenario.station`` picks the station: :class:`~agriq_drake.scenario.Dynamic`
        (a discrete MultibodyPlant), :class:`~agriq_drake.scenario.Kinematic`
        (integrated kinematics) or :class:`~agriq_drake.scenario.Hardware`.
    hardware : bool
        True (or a Hardware station): the LCM station of the real robot, on ``lcm``
        or else the scenario's bus (the Diagram of
        :func:`~agriq_drake.stations.hardware_station.MakeHardwareStation`).
    target_poses : array-like (N, 4, 4), optional
        The grasp poses X_OT the simulated perception observes; by default the
        scenario's targets.
    target_names : list of str, optional
        The dynamic station's bunch each target pose is of (see
        :func:`~agriq_drake.stations.dynamic_station.MakeDynamicStation`); by default the
        scenario's targets when ``target_poses`` is not given, else the bunch at each pose.
    with_geometry : bool
        Give the kinematic station a SceneGraph (for a viewer); the dynamic one
        always has its plant's.
    files : ScenarioFiles, optional
        The scenario's files, read by the caller; read here when not given.
    """
    from agriq_drake.scenario import Dynamic, Hardware, Kinematic, initial_coordinates

    config = scenario.station
    if hardware or isinstance(config, Hardware):
        from agriq_drake.stations.hardware_station import MakeHardwareStation

        return MakeHardwareStation(scenario, lcm, parameters=None if files is None else files.parameters).diagram
    files = _files(scenario, files)
    if target_poses is None:
        target_poses, target_names = files.target_poses, files.target_names
    q0 = initial_coordinates(scenario)
    period = scenario.controller.control_period
    if isinstance(config, Kinematic):
        from agriq_drake.stations.kinematic_station import MakeKinematicStation

        return MakeKinematicStation(q0, perception_noise=config.perception_noise, seed=scenario.random_seed,
                                    period=period, with_geometry=with_geometry, target_poses=target_poses,
                                    kinematics=files.kinematics, parameters=files.parameters,
                                    sample_radius=files.vineyard.grapes.radius)
    if isinstance(config, Dynamic):
        from agriq_drake.stations.dynamic_station import MakeDynamicStation

        return MakeDynamicStation(q0, plant_config=config.plant_config, perception_noise=config.perception_noise,
                                  seed=scenario.random_seed, period=period, target_poses=target_poses,
                                  target_names=target_names, kinematics=files.kinematics,
                                  parameters=files.parameters, vineyard=files.vineyard)
    raise ValueError(f"scenario.station: expected Dynamic, Kinematic or Hardware, received {config!r}")


def MakeController(scenario, target_count=None, *, planning=None, files=None):
    """The controller for ``scenario`` over ``target_count`` targets (a :class:`Controller`).

    ``target_count`` defaults to the number of the scenario's targets; ``files`` (the
    scenario's :class:`~agriq_drake.scenario.ScenarioFiles`) are read here when not
    given. Its collision checks run on a plant of its own, built here from ``models/``
    (the robot, its container and the vineyard row), never on a station's. The
    placement planner and the IK system solve on ``planning`` (an executor of
    :mod:`agriq_drake.systems.planning_worker`), by default where
    ``scenario.controller.planning`` says; ``Controller.planning.close()`` stops a
    background worker.
    """
    from agriq_drake.collision import RobotCollisionChecker
    from agriq_drake.planning.pick import plan_place
    from agriq_drake.poses import base_state_from_degrees
    from agriq_drake.scenario import initial_coordinates
    from agriq_drake.systems.arm_trajectory import ArmTrajectory
    from agriq_drake.systems.base_motion_controller import BaseMotionController
    from agriq_drake.systems.base_odometry import BaseOdometry
    from agriq_drake.systems.base_placement_planner import BasePlacementPlanner
    from agriq_drake.systems.faults import FaultLog, GuardedLeafSystem
    from agriq_drake.systems.hand import HandController
    from agriq_drake.systems.pick_supervisor import PickSupervisor
    from agriq_drake.systems.planning_worker import make_planning
    from agriq_drake.systems.safety_limiter import SafetyLimiter
    from agriq_drake.systems.swivel_ik_system import SwivelIkSystem

    files = _files(scenario, files)
    if target_count is None:
        target_count = len(files.target_names)
    kinematics, config = files.kinematics, scenario.controller
    period, placement = config.control_period, config.placement
    # Inline() -> "inline", Background() -> "background": the executors of planning_worker.
    planning = planning if planning is not None else make_planning(type(config.planning).__name__.lower())
    builder = DiagramBuilder()
    q_P0 = base_state_from_degrees(scenario.task.initial_base)
    checker = RobotCollisionChecker()
    q_place, _ = plan_place(kinematics.arm, files.parameters, is_free=checker.arm_checks(q_P0)[0],
                            near=initial_coordinates(scenario)[5:])
    odometry = builder.AddNamedSystem("odometry", BaseOdometry(initial_pose=q_P0[:3], kinematics=kinematics))
    planner = builder.AddNamedSystem("planner", BasePlacementPlanner(
        mode=placement.mode, c_mod_min=placement.c_mod_min, travel=placement.travel, kinematics=kinematics,
        planning=planning))
    motion = builder.AddNamedSystem("base_motion", BaseMotionController(kinematics=kinematics))
    ik = builder.AddNamedSystem("swivel_ik", SwivelIkSystem(arm=kinematics.arm, checker=checker, q_place=q_place,
                                                            planning=planning))
    arm = builder.AddNamedSystem("arm_trajectory", ArmTrajectory(period=period, position_gain=ARM_POSITION_GAIN,
                                                                  parameters=files.parameters))
    supervisor = builder.AddNamedSystem("supervisor", PickSupervisor(
        target_count, period=period, arm=kinematics.arm, q_place=q_place, samples=config.perception_samples))
    hand = builder.AddNamedSystem("hand", HandController(parameters=files.parameters, period=period))

    # The last stage: every command to the station passes the SafetyLimiter.
    faults = FaultLog()
    limiter = builder.AddNamedSystem("safety", SafetyLimiter(period=period, fault_log=faults,
                                                             parameters=files.parameters))
    leaves = (odometry, planner, motion, ik, arm, supervisor, hand, limiter)
    # Inside, a connection joins two ports of one name: the system with that output feeds every system
    # with that input.
    for name in CONTROLLER_SIGNALS:
        (source,) = (system for system in leaves if system.HasOutputPort(name))
        for sink in leaves:
            if sink.HasInputPort(name):
                builder.Connect(source.GetOutputPort(name), sink.GetInputPort(name))
    # The station's outputs come in under their own names: one exported input may feed several systems.
    for name in READS:
        sinks = [system.GetInputPort(name) for system in leaves if system.HasInputPort(name)]
        exported = builder.ExportInput(sinks[0], name)
        for sink in sinks[1:]:
            builder.ConnectInput(exported, sink)
    # Every command to the station comes from the limiter (base.goal and perception.request from the supervisor).
    for name in DRIVES + CONTROLLER_OUTPUTS:
        (source,) = (system for system in leaves if system.HasOutputPort(name))
        builder.ExportOutput(source.GetOutputPort(name), name)
    for system in (odometry, planner, motion, ik, arm, supervisor, hand):
        assert isinstance(system, GuardedLeafSystem)
        system.set_fault_log(faults)
    diagram = builder.Build()
    diagram.set_name("controller")
    return Controller(diagram, faults, planning, odometry, planner, motion, ik, arm, supervisor, hand, limiter)


def MakeSimulation(scenario, target_poses=None, *, target_names=None, with_geometry=False, meshcat=None, faults=None,
                   planning=None, files=None, station_files=None):
    """The controller wired to the scenario's simulated station (a :class:`Simulation`).

    The station's perception observes ``target_poses`` (X_OT, (N, 4, 4)), by default
    the scenario's targets; ``target_names`` as for :func:`MakeStation`. The scenario's
    files are read once, here, unless ``files`` gives them. ``station_files`` (a
    ScenarioFiles, ``files`` by default) is the simulated robot's and world's, when they
    are not what the controller knows: a robot whose dimensions differ from the
    parameters the controller plans with (a campaign's model mismatch).

    With a ``meshcat``, a MeshcatVisualizer of the station's geometry is added
    (``Simulation.visualizer``), publishing every REPLAY_PERIOD seconds. With
    ``faults`` (a :class:`~agriq_drake.testing.link_faults.LinkFaults`)
    every port of READS and DRIVES passes a
    :class:`~agriq_drake.testing.port_fault_injector.PortFaultInjector`
    (``Simulation.fault_injector``), which treats each channel's values at each
    control tick as one message of a faulty link. ``planning`` goes to :func:`MakeController`.
    """
    from agriq_drake.testing.port_fault_injector import PortFaultInjector

    builder = DiagramBuilder()
    injector = None
    if faults is not None:  # first: a bad ``faults`` is refused before anything is built
        injector = PortFaultInjector(faults, period=scenario.controller.control_period)
    files = _files(scenario, files)
    station = MakeStation(scenario, target_poses=target_poses, target_names=target_names,
                          with_geometry=with_geometry or meshcat is not None,
                          files=files if station_files is None else station_files)
    station = builder.AddNamedSystem("station", station)
    count = len(files.target_poses if target_poses is None else target_poses)
    controller = MakeController(scenario, count, planning=planning, files=files)
    builder.AddNamedSystem("controller", controller.diagram)
    if injector is None:
        connect_controller(builder, station, controller.diagram)
    else:  # the injector is a station to the controller and a controller to the station
        builder.AddNamedSystem("fault_injector", injector)
        connect_controller(builder, station, injector)
        connect_controller(builder, injector, controller.diagram)
    builder.ExportInput(station.GetInputPort(ESTOP_REQUEST), ESTOP_REQUEST)
    for name in ("safety.stopped", "safety.reasons", "report", "phase", "target"):
        builder.ExportOutput(controller.diagram.GetOutputPort(name), name)
    for name in ("state.q", "samples.position"):
        builder.ExportOutput(station.GetOutputPort(name), name)
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

        params = MeshcatVisualizerParams()
        params.publish_period = REPLAY_PERIOD
        visualizer = MeshcatVisualizer.AddToBuilder(builder, station.GetOutputPort("query_object"), meshcat, params)
    return Simulation(builder.Build(), station, controller, visualizer, injector)


def MakeEmulator(scenario, lcm=None, *, target_poses=None, with_geometry=False, files=None, clock_origin=None,
                 driver="kinova"):
    """The hardware emulator: the scenario's simulated station behind the robot's LCM drivers
    (an :class:`Emulator`: its Diagram and the receivers of what it takes in).

    The station :func:`MakeStation` names (dynamic or kinematic) is wrapped in systems
    that behave on LCM like the real drivers (docs/lcm_contract.md,
    :mod:`agriq_drake.stations.lcm.drivers`): the Kinova driver (``driver="kinova"``,
    drake-jaco-driver as it is) executes every valid command as it arrives and sends
    nothing when commands stop, the arm then stopping ``KINOVA_BUFFER`` s after the last
    (``driver="contract"``: newer commands only and a stop ``ARM_COMMAND_EXPIRY`` after
    they stop, docs/lcm_contract.md A4), and it publishes ``KINOVA_JACO_STATUS`` at 100 Hz; the base firmware's
    wheel-speed loop and pitch motor follow ``AGRIQ_BASE_COMMAND``, stop after
    ``BASE_COMMAND_EXPIRY`` without one, and publish ``AGRIQ_BASE_STATUS`` at 100 Hz;
    the perception node answers ``AGRIQ_PERCEPTION_REQUEST`` with the simulated
    observation on ``AGRIQ_TARGET`` at 100 Hz. So ``agriq deploy`` can be tried with no
    robot (``agriq emulate`` in another terminal), and tests run the whole task through
    LCM. The emulator also exports the station's sim-only ground truth (``state.q``
    and, for a viewer, ``query_object``), which the controller never sees.

    ``lcm`` as for :func:`~agriq_drake.stations.hardware_station.MakeHardwareStation`
    (not given: a ``DrakeLcm`` of the scenario's ``DEFAULT_LCM_BUS``, pumped by an
    ``LcmInterfaceSystem`` inside). ``target_poses``, ``with_geometry`` and ``files`` go
    to the simulated station. The statuses and observations are stamped ``clock_origin``
    (s) plus the emulator's time: by default the Unix time when it is built, as the real
    drivers stamp with the wall clock; a lock-stepped simulation gives a fixed one.
    """
    import time

    from agriq_drake.stations.lcm.drivers import ARM_COMMAND_EXPIRY

    if driver not in ("kinova", "contract"):
        raise ValueError(f"driver: expected 'kinova' (drake-jaco-driver as it is) or 'contract' (rule A4), "
                         f"received {driver!r}")
    origin = time.time() if clock_origin is None else clock_origin
    from drake import lcmt_jaco_command, lcmt_jaco_status
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, AGRIQ_PERCEPTION_REQUEST,
                                      AGRIQ_TARGET, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS,
                                      lcmt_agriq_base_command, lcmt_agriq_base_status,
                                      lcmt_agriq_perception_request, lcmt_agriq_target)
    from agriq_drake.stations.lcm.drivers import (BaseCommandReceiver, BaseStatusSender, JacoCommandReceiver,
                                                  JacoStatusSender, PerceptionRequestReceiver, TargetSender)
    from agriq_drake.stations.lcm.wiring import publish, subscribe

    from agriq_drake.scenario import DEFAULT_LCM_BUS, SIMULATED_STATIONS

    if not isinstance(scenario.station, SIMULATED_STATIONS):
        raise ValueError("scenario.station: expected the simulated station to emulate (Dynamic or Kinematic), "
                         f"received {scenario.station!r}")
    builder = DiagramBuilder()
    if lcm is None:
        lcm = DrakeLcm(scenario.lcm_url(DEFAULT_LCM_BUS))
        builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    station = builder.AddNamedSystem("station", MakeStation(scenario, target_poses=target_poses,
                                                            with_geometry=with_geometry, files=files))
    period = scenario.controller.control_period

    receivers, queues = {}, {}

    def to_station(channel, lcm_type, receiver, name, *ports):
        subscription = subscribe(builder, lcm, channel, lcm_type, receiver, name=name)
        receivers[channel], queues[channel] = subscription.receiver, subscription.serializer.queue
        for port in ports:
            builder.Connect(subscription.receiver.GetOutputPort(port), station.GetInputPort(port))

    def from_station(publication, *ports):
        for port in ports:
            builder.Connect(station.GetOutputPort(port), publication.sender.GetInputPort(port))

    arm_driver = JacoCommandReceiver() if driver == "kinova" else JacoCommandReceiver(expiry=ARM_COMMAND_EXPIRY,
                                                                                       ordered=True)
    to_station(KINOVA_JACO_COMMAND, lcmt_jaco_command, arm_driver, "jaco_command",
               "arm.position_commanded", "arm.velocity_commanded", "hand.finger_velocity_commanded")
    to_station(AGRIQ_BASE_COMMAND, lcmt_agriq_base_command, BaseCommandReceiver(), "base_command",
               "base.wheel_velocity_commanded", "base.pitch_rate_commanded")
    to_station(AGRIQ_PERCEPTION_REQUEST, lcmt_agriq_perception_request, PerceptionRequestReceiver(),
               "perception_request", "perception.request")
    from_station(publish(builder, lcm, KINOVA_JACO_STATUS, lcmt_jaco_status, JacoStatusSender(clock_origin=origin),
                         name="jaco_status", period=period), "arm.position_measured", "arm.velocity_measured",
                 "hand.finger_position_measured", "arm.torque_measured", "hand.finger_velocity_measured")
    from_station(publish(builder, lcm, AGRIQ_BASE_STATUS, lcmt_agriq_base_status,
                         BaseStatusSender(period=period, clock_origin=origin),
                         name="base_status", period=period),
                 "base.wheel_velocity_measured", "base.articulation_measured", "base.pitch_measured")
    from_station(publish(builder, lcm, AGRIQ_TARGET, lcmt_agriq_target, TargetSender(clock_origin=origin),
                         name="target",
                         period=period), "perception.X_RT", "perception.target_id")
    for name in SIM_ONLY_OUTPUTS:
        if station.HasOutputPort(name):
            builder.ExportOutput(station.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("emulator")
    return Emulator(diagram, receivers, queues)


# s: the lock-stepped emulator's clock at t = 0 (2025-12-21 00:00 UTC): stamps like a real
# driver's, from the Unix epoch, and the same in every run, so a run replays bit for bit.
LOCKSTEP_CLOCK_ORIGIN = 1_766_275_200.0


def MakeLcmSimulation(scenario, target_poses=None, *, lcm=None, faults=None, files=None):
    """The controller on the LCM station and the emulator of ``scenario.station`` on the
    same bus, in one Diagram, so one Simulator steps both in lock-step (a :class:`LcmSimulation`).

    ``lcm`` defaults to an in-process ``DrakeLcm("memq://")``; one
    ``LcmInterfaceSystem`` pumps it. With ``faults`` (a
    :class:`~agriq_drake.testing.link_faults.LinkFaults`) the station and
    the emulator are on two buses joined by an ``LcmFaultInjector``
    (``LcmSimulation.fault_injector``). The diagram exports ``report``, ``phase``,
    ``target``, the safety outputs and the emulator's ground truth ``state.q``, as
    ``MakeSimulation``'s does. ``target_poses`` and ``files`` as for :func:`MakeSimulation`.
    """
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.stations.hardware_station import MakeHardwareStation
    from agriq_drake.testing.lcm_fault_injector import LcmFaultInjector

    lcm = lcm if lcm is not None else DrakeLcm("memq://")
    robot_lcm = lcm if faults is None else DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    injector = None
    if faults is not None:
        builder.AddNamedSystem("robot_lcm_interface", LcmInterfaceSystem(robot_lcm))
        injector = builder.AddNamedSystem("fault_injector", LcmFaultInjector(lcm, robot_lcm, faults))
    files = _files(scenario, files)
    station = MakeHardwareStation(scenario, lcm, parameters=files.parameters)
    builder.AddNamedSystem("station", station.diagram)
    controller = MakeController(scenario, len(files.target_poses if target_poses is None else target_poses),
                                files=files)
    builder.AddNamedSystem("controller", controller.diagram)
    emulator = MakeEmulator(scenario, robot_lcm, target_poses=target_poses, files=files,
                            clock_origin=LOCKSTEP_CLOCK_ORIGIN)
    builder.AddNamedSystem("emulator", emulator.diagram)
    connect_controller(builder, station.diagram, controller.diagram)
    for name in ("report", "phase", "target", "safety.stopped", "safety.reasons"):
        builder.ExportOutput(controller.diagram.GetOutputPort(name), name)
    for name in ("state.q", "samples.position"):
        builder.ExportOutput(emulator.diagram.GetOutputPort(name), name)
    return LcmSimulation(builder.Build(), station, controller, emulator, injector)


def MakeHardwareControl(scenario, lcm, *, target_count=None, publish_commands="periodic", pump=True, files=None):
    """The controller on the hardware station, on the bus ``lcm`` (a :class:`HardwareControl`).

    With ``pump`` an ``LcmInterfaceSystem`` in the Diagram pumps the bus (the Simulator
    takes the messages in); without, the loop running the Diagram does
    (``agriq deploy``'s status-driven loop). ``publish_commands`` as for
    :func:`~agriq_drake.stations.hardware_station.MakeHardwareStation`; ``target_count``
    and ``files`` as for :func:`MakeController`.
    """
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.stations.hardware_station import MakeHardwareStation

    builder = DiagramBuilder()
    if pump:
        builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    station = MakeHardwareStation(scenario, lcm, publish_commands=publish_commands,
                                  parameters=None if files is None else files.parameters)
    builder.AddNamedSystem("station", station.diagram)
    controller = MakeController(scenario, target_count, files=files)
    builder.AddNamedSystem("controller", controller.diagram)
    connect_controller(builder, station.diagram, controller.diagram)
    return HardwareControl(builder.Build(), station, controller)
