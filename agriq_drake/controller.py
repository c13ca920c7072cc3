"""MakeController: the controller Diagram, and MakeSimulation: it wired to a station.

The controller exports the station's outputs as its inputs and the station's
inputs as its outputs, with the same names, so the same Diagram can be wired to
any station of :func:`agriq_drake.stations.station.MakeStation`.
"""

from pydrake.systems.framework import DiagramBuilder

from agriq_drake.collision import RobotCollisionChecker
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.params import load_robot_parameters
from agriq_drake.planning.pick import plan_place
from agriq_drake.poses import base_state_from_degrees
from agriq_drake.systems.arm_trajectory import ArmTrajectory
from agriq_drake.systems.base_motion_controller import BaseMotionController
from agriq_drake.systems.base_odometry import BaseOdometry
from agriq_drake.systems.base_placement_planner import BasePlacementPlanner
from agriq_drake.systems.faults import FaultLog, GuardedLeafSystem
from agriq_drake.systems.pick_supervisor import PickSupervisor
from agriq_drake.systems.planning_worker import make_planning
from agriq_drake.systems.safety_limiter import SafetyLimiter
from agriq_drake.systems.swivel_ik_system import SwivelIkSystem

# s between two frames of a Meshcat recording (the replay).
REPLAY_PERIOD = 0.1
# 1/s: the arm's velocity commands close on the planned path (ArmTrajectory).
ARM_POSITION_GAIN = 5.0

# Station outputs the controller reads, and station inputs it drives.
READS = ("base.wheel_velocity_measured", "base.articulation_measured", "base.pitch_measured",
         "arm.position_measured", "perception.X_RT", "perception.target_id", "arm.status_valid",
         "base.status_valid", "safety.estop")
DRIVES = ("base.wheel_velocity_commanded", "base.pitch_rate_commanded", "arm.position_commanded",
          "arm.velocity_commanded", "perception.request", "base.goal")


def MakeController(scenario, target_count, kinematics=None):
    """The controller Diagram for ``scenario`` over ``target_count`` targets.

    Its collision checks run on a plant of its own, built here from ``models/``
    (the robot, its container and the vineyard row), never on a station's. The
    placement planner and the IK system solve where ``scenario.planning`` says
    (:mod:`agriq_drake.systems.planning_worker`); the executor is
    ``diagram.planning``, whose ``close()`` stops a background worker.
    """
    kinematics = kinematics or default_kinematics()
    planning = make_planning(scenario.planning)
    builder = DiagramBuilder()
    q_P0 = base_state_from_degrees(scenario.initial_base)
    checker = RobotCollisionChecker()
    q_place, _ = plan_place(kinematics.arm, load_robot_parameters(), is_free=checker.arm_checks(q_P0)[0])
    odometry = builder.AddNamedSystem("odometry", BaseOdometry(initial_pose=q_P0[:3], kinematics=kinematics))
    planner = builder.AddNamedSystem("planner", BasePlacementPlanner(
        mode=scenario.placement_mode, c_mod_min=scenario.c_mod_min, travel=scenario.travel, kinematics=kinematics,
        planning=planning))
    motion = builder.AddNamedSystem("base_motion", BaseMotionController(kinematics=kinematics))
    ik = builder.AddNamedSystem("swivel_ik", SwivelIkSystem(arm=kinematics.arm, checker=checker, q_place=q_place,
                                                            planning=planning))
    arm = builder.AddNamedSystem("arm_trajectory", ArmTrajectory(period=scenario.control_period,
                                                                  position_gain=ARM_POSITION_GAIN))
    supervisor = builder.AddNamedSystem("supervisor", PickSupervisor(
        target_count, period=scenario.control_period, arm=kinematics.arm, q_place=q_place,
        samples=scenario.perception_samples))

    def connect(source, output, sink, input_):
        builder.Connect(source.GetOutputPort(output), sink.GetInputPort(input_))

    connect(odometry, "q_P_estimated", planner, "q_P")
    connect(odometry, "q_P_estimated", motion, "q_P_estimated")
    connect(odometry, "q_P_estimated", supervisor, "q_P_estimated")
    connect(odometry, "q_P_estimated", ik, "q_P")
    connect(odometry, "X_OR_estimated", supervisor, "X_OR_estimated")
    connect(supervisor, "planner.X_OT", planner, "X_OT")
    connect(planner, "placement", supervisor, "placement")
    connect(supervisor, "base.goal", motion, "base.goal")
    connect(motion, "done", supervisor, "base.done")
    connect(planner, "ready", supervisor, "planner.ready")
    connect(ik, "ready", supervisor, "ik.ready")
    connect(supervisor, "ik.X_RT", ik, "X_RT")
    for name in ("q_goal", "q_approach", "feasible", "c_mod"):
        connect(ik, name, supervisor, f"ik.{name}")
    connect(supervisor, "arm.goal", arm, "arm.goal")
    connect(supervisor, "arm.go", arm, "go")
    connect(arm, "done", supervisor, "arm.done")
    # The last stage: every command to the station passes the SafetyLimiter.
    faults = FaultLog()
    limiter = builder.AddNamedSystem("safety", SafetyLimiter(period=scenario.control_period, fault_log=faults))
    connect(motion, "base.wheel_velocity_commanded", limiter, "base.wheel_velocity_requested")
    connect(motion, "base.pitch_rate_commanded", limiter, "base.pitch_rate_requested")
    connect(arm, "arm.position_commanded", limiter, "arm.position_requested")
    connect(arm, "arm.velocity_commanded", limiter, "arm.velocity_requested")
    # Station outputs in: one exported input may feed several systems.
    for name in ("base.wheel_velocity_measured", "base.articulation_measured"):
        builder.ExportInput(odometry.GetInputPort(name), name)
    pitch = builder.ExportInput(odometry.GetInputPort("base.pitch_measured"), "base.pitch_measured")
    builder.ConnectInput(pitch, limiter.GetInputPort("base.pitch_measured"))
    measured = builder.ExportInput(arm.GetInputPort("arm.position_measured"), "arm.position_measured")
    builder.ConnectInput(measured, supervisor.GetInputPort("arm.position_measured"))
    builder.ConnectInput(measured, ik.GetInputPort("arm.position_measured"))
    builder.ConnectInput(measured, limiter.GetInputPort("arm.position_measured"))
    builder.ExportInput(limiter.GetInputPort("safety.estop"), "safety.estop")
    builder.ExportInput(supervisor.GetInputPort("perception.X_RT"), "perception.X_RT")
    builder.ExportInput(supervisor.GetInputPort("perception.target_id"), "perception.target_id")
    arm_valid = builder.ExportInput(arm.GetInputPort("arm.status_valid"), "arm.status_valid")
    builder.ConnectInput(arm_valid, supervisor.GetInputPort("arm.status_valid"))
    builder.ConnectInput(arm_valid, limiter.GetInputPort("arm.status_valid"))
    base_valid = builder.ExportInput(supervisor.GetInputPort("base.status_valid"), "base.status_valid")
    builder.ConnectInput(base_valid, limiter.GetInputPort("base.status_valid"))
    # Station inputs out, through the limiter.
    for name in ("base.wheel_velocity_commanded", "base.pitch_rate_commanded", "arm.position_commanded",
                 "arm.velocity_commanded"):
        builder.ExportOutput(limiter.GetOutputPort(name), name)
    # The arm's move reads whether the command handed over last tick was a stop (the limiter's state, not a
    # second decision per tick).
    connect(limiter, "safety.stopped_last_tick", arm, "safety.stopped")
    builder.ExportOutput(limiter.GetOutputPort("safety.stopped"), "safety.stopped")
    builder.ExportOutput(limiter.GetOutputPort("safety.reasons"), "safety.reasons")
    builder.ExportOutput(supervisor.GetOutputPort("perception.request"), "perception.request")
    builder.ExportOutput(supervisor.GetOutputPort("base.goal"), "base.goal")
    builder.ExportOutput(supervisor.GetOutputPort("report"), "report")
    builder.ExportOutput(supervisor.GetOutputPort("phase"), "phase")
    builder.ExportOutput(supervisor.GetOutputPort("target"), "target")
    for system in (odometry, planner, motion, ik, arm, supervisor):
        assert isinstance(system, GuardedLeafSystem)
        system.set_fault_log(faults)
    diagram = builder.Build()
    diagram.set_name("controller")
    diagram.fault_log = faults  # for reports and tests
    diagram.planning = planning
    return diagram


def connect_controller(builder, station, controller):
    """Wire ``controller`` to ``station`` (both added to ``builder``): every port of
    READS from the station, every port of DRIVES to it, by name."""
    for name in READS:
        builder.Connect(station.GetOutputPort(name), controller.GetInputPort(name))
    for name in DRIVES:
        builder.Connect(controller.GetOutputPort(name), station.GetInputPort(name))


def MakeSimulation(scenario, target_poses, *, with_geometry=False, meshcat=None, faults=None):
    """(diagram, station, controller, visualizer): the controller wired to the scenario's station.

    With a ``meshcat``, a MeshcatVisualizer of the station's geometry is added
    (``visualizer``; None otherwise), publishing every REPLAY_PERIOD seconds.
    With ``faults`` (a :class:`~agriq_drake.stations.lcm.fault_injector.LinkFaults`)
    every port of READS and DRIVES passes a
    :class:`~agriq_drake.stations.port_fault_injector.PortFaultInjector` (the
    subsystem "fault_injector", also ``diagram.fault_injector``; None without
    faults), which treats each channel's values at each control tick as one
    message of a faulty link.
    """
    from agriq_drake.stations.kinematic_station import ESTOP_REQUEST
    from agriq_drake.stations.port_fault_injector import PortFaultInjector
    from agriq_drake.stations.station import MakeStation

    builder = DiagramBuilder()
    injector = None
    if faults is not None:  # first: a bad ``faults`` is refused before anything is built
        injector = PortFaultInjector(faults, period=scenario.control_period)
    station = MakeStation(scenario, target_poses=target_poses, with_geometry=with_geometry or meshcat is not None)
    station = builder.AddNamedSystem("station", station)
    controller = builder.AddNamedSystem("controller", MakeController(scenario, len(target_poses)))
    if injector is None:
        connect_controller(builder, station, controller)
    else:  # the injector is a station to the controller and a controller to the station
        builder.AddNamedSystem("fault_injector", injector)
        connect_controller(builder, station, injector)
        connect_controller(builder, injector, controller)
    builder.ExportInput(station.GetInputPort(ESTOP_REQUEST), ESTOP_REQUEST)
    for name in ("safety.stopped", "safety.reasons"):
        builder.ExportOutput(controller.GetOutputPort(name), name)
    builder.ExportOutput(controller.GetOutputPort("report"), "report")
    builder.ExportOutput(controller.GetOutputPort("phase"), "phase")
    builder.ExportOutput(controller.GetOutputPort("target"), "target")
    builder.ExportOutput(station.GetOutputPort("state.q"), "state.q")
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

        params = MeshcatVisualizerParams()
        params.publish_period = REPLAY_PERIOD
        visualizer = MeshcatVisualizer.AddToBuilder(builder, station.GetOutputPort("query_object"), meshcat, params)
    diagram = builder.Build()
    diagram.fault_injector = injector
    return diagram, station, controller, visualizer




def MakeLcmSimulation(scenario, target_poses, *, lcm=None, faults=None):
    """(diagram, hardware_station, controller, emulator): the controller on the LCM
    station, and the hardware emulator of ``scenario.station`` on the same bus, in
    one Diagram, so one Simulator steps both in lock-step.

    ``lcm`` defaults to an in-process ``DrakeLcm("memq://")``; one
    ``LcmInterfaceSystem`` pumps it. With ``faults`` (a
    :class:`~agriq_drake.stations.lcm.fault_injector.LinkFaults`) the station and
    the emulator are on two buses joined by an ``LcmFaultInjector``
    (``diagram.fault_injector``). The diagram exports ``report``, ``phase``,
    ``target``, the safety outputs and the emulator's ground truth ``state.q``, as
    ``MakeSimulation``.
    """
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.stations.emulator import MakeEmulator
    from agriq_drake.stations.hardware_station import MakeHardwareStation
    from agriq_drake.stations.lcm.fault_injector import LcmFaultInjector

    lcm = lcm if lcm is not None else DrakeLcm("memq://")
    robot_lcm = lcm if faults is None else DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    injector = None
    if faults is not None:
        builder.AddNamedSystem("robot_lcm_interface", LcmInterfaceSystem(robot_lcm))
        injector = builder.AddNamedSystem("fault_injector", LcmFaultInjector(lcm, robot_lcm, faults))
    station = builder.AddNamedSystem("station", MakeHardwareStation(scenario, lcm))
    controller = builder.AddNamedSystem("controller", MakeController(scenario, len(target_poses)))
    emulator = builder.AddNamedSystem("emulator", MakeEmulator(scenario, robot_lcm, target_poses=target_poses))
    connect_controller(builder, station, controller)
    for name in ("report", "phase", "target", "safety.stopped", "safety.reasons"):
        builder.ExportOutput(controller.GetOutputPort(name), name)
    builder.ExportOutput(emulator.GetOutputPort("state.q"), "state.q")
    diagram = builder.Build()
    diagram.fault_injector = injector
    return diagram, station, controller, emulator
