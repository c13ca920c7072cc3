"""The safety contract with the whole controller in the loop (docs/safety.md rules 4, 7, 9, 10).

On the kinematic station (fast); the LCM station's start-up is checked through
MakeLcmSimulation. Each test looks at what the station RECEIVES.
"""

import concurrent.futures
import math
import multiprocessing
import os
import re

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from agriq_drake.builders import MakeController, MakeLcmSimulation, MakeSimulation
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, KINOVA_JACO_COMMAND, lcmt_agriq_base_command, lcmt_agriq_target
from agriq_drake.scenario import initial_coordinates, load_scenario
from agriq_drake.stations.contract import ESTOP_REQUEST
from agriq_drake.stations.lcm import TargetReceiver
from agriq_drake.stations.perception import grasp_pose
from agriq_drake.systems import base_motion_controller
from agriq_drake.systems.pick_supervisor import Phase
from agriq_drake.systems.safety_limiter import ESTOP_RESET, ESTOP_STOP
from helpers.safety_report import report

KIN = default_kinematics()
SCENARIO = load_scenario(scenario_name="Kinematic", scenario_text="{controller: {placement: {c_mod_min: 0.3}}}")
TARGET = grasp_pose([0.5, -0.6, 0.8])
COMMANDS = ("base.wheel_velocity_commanded", "base.pitch_rate_commanded", "arm.velocity_commanded")
# Randomized bad-target trials: a CI size; the full campaign sets AGRIQ_SAFETY_TRIALS=1000.
TRIALS = int(os.environ.get("AGRIQ_SAFETY_TRIALS", "12"))


def received(built, context):
    """What the controller of ``built`` (a Simulation or an LcmSimulation) hands the station now
    (its exported DRIVES)."""
    controller = built.controller.diagram
    controller_context = controller.GetMyContextFromRoot(context)
    return {name: np.array(controller.GetOutputPort(name).Eval(controller_context)) for name in COMMANDS}


def moving(commands):
    return any(np.any(value != 0.0) for value in commands.values())


# The base motion controller's update, and its law, which its command outputs also evaluate (direct
# feedthrough): a fault in an output computed for this tick's command must stop this tick's command.
# The update that fails first runs at 2.01 and its stop is in the command of 2.02; the law fails first
# when the command of 2.01 is evaluated, and that command is the stop.
@pytest.mark.parametrize("method, stop_time", [("_update", 2.02), ("_law", 2.01)])
def test_an_exception_in_a_controller_system_is_a_safe_stop_and_a_report_not_a_dead_loop(monkeypatch, method,
                                                                                        stop_time):
    original = getattr(base_motion_controller.BaseMotionController, method)

    def failing(self, context, *args):
        if context.get_time() > 2.0:
            raise RuntimeError("injected fault")
        return original(self, context, *args)

    monkeypatch.setattr(base_motion_controller.BaseMotionController, method, failing)
    simulation = MakeSimulation(SCENARIO, [TARGET])
    diagram = simulation.diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(1.5)
    assert moving(received(simulation, context))  # the base is on its way
    simulator.AdvanceTo(stop_time)  # the fault has happened: no exception comes out of AdvanceTo
    assert diagram.GetOutputPort("safety.stopped").Eval(context)[0] == 1.0
    assert not moving(received(simulation, context))
    q = np.array(diagram.GetOutputPort("state.q").Eval(context))
    simulator.AdvanceTo(4.0)  # still alive, still stopped, the robot still
    np.testing.assert_allclose(diagram.GetOutputPort("state.q").Eval(context), q, atol=1e-9)
    reasons = diagram.GetOutputPort("safety.reasons").Eval(context)
    assert any("controller fault: base_motion." in r and "RuntimeError: injected fault" in r
               for r in reasons)
    assert simulation.controller.fault_log.faults()[0].count > 100  # recorded every tick, reported once


def test_the_estop_stops_every_velocity_within_one_tick_and_latches_until_reset():
    simulation = MakeSimulation(SCENARIO, [TARGET])
    diagram = simulation.diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.GetInputPort(ESTOP_REQUEST).FixValue(context, [0.0])
    simulator.AdvanceTo(1.5)
    assert moving(received(simulation, context))
    diagram.GetInputPort(ESTOP_REQUEST).FixValue(context, [float(ESTOP_STOP)])
    simulator.AdvanceTo(1.5 + 0.01)  # one tick
    assert not moving(received(simulation, context))
    q = np.array(diagram.GetOutputPort("state.q").Eval(context))
    diagram.GetInputPort(ESTOP_REQUEST).FixValue(context, [0.0])  # the button released: still latched
    simulator.AdvanceTo(4.0)
    assert not moving(received(simulation, context))
    np.testing.assert_allclose(diagram.GetOutputPort("state.q").Eval(context), q, atol=1e-6)
    assert diagram.GetOutputPort("safety.reasons").Eval(context)[0].startswith("e-stop latched")
    diagram.GetInputPort(ESTOP_REQUEST).FixValue(context, [float(ESTOP_RESET)])
    while context.get_time() < 80.0 and diagram.GetOutputPort("phase").Eval(context)[0] != Phase.DONE:
        simulator.AdvanceTo(context.get_time() + 0.5)
    assert diagram.GetOutputPort("report").Eval(context)[0].placed  # the task resumes and completes


def test_over_lcm_no_motion_is_published_before_the_first_valid_status():
    lcm = DrakeLcm("memq://")
    published = []
    lcm.Subscribe(AGRIQ_BASE_COMMAND, lambda data: published.append(("base", lcmt_agriq_base_command.decode(data))))
    from drake import lcmt_jaco_command

    lcm.Subscribe(KINOVA_JACO_COMMAND, lambda data: published.append(("arm", lcmt_jaco_command.decode(data))))
    built = MakeLcmSimulation(SCENARIO, [TARGET], lcm=lcm)
    controller = built.controller.diagram
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    controller_context = controller.GetMyContextFromRoot(context)
    first_valid = None
    while context.get_time() < 1.0:
        simulator.AdvanceTo(context.get_time() + 0.01)
        lcm.HandleSubscriptions(0)
        valid = controller.GetInputPort("arm.status_valid").Eval(controller_context)[0]
        if valid and first_valid is None:
            first_valid = context.get_time()
            before = list(published)
    assert first_valid is not None and before
    for kind, message in before:  # every command before the first valid status is a zero velocity
        velocities = (message.joint_velocity if kind == "arm"
                      else [message.left_wheel_velocity, message.right_wheel_velocity, message.pitch_rate])
        assert not any(velocities), (kind, message.utime)


_BENCH = []  # the bench's controller, built once (~0.3 s): each run has a fresh default Context of it


def bench_controller():
    """The controller alone, its station inputs fixed: the robot stowed and still, all valid.

    Every call returns a fresh default Context (all the controller's state is in it) of one
    shared controller Diagram. The Diagram's one piece of state outside any Context is its
    FaultLog: run_bench asserts it stays empty, and a controller that has logged a fault is
    never reused."""
    if not _BENCH or len(_BENCH[0].fault_log):
        _BENCH[:] = [MakeController(SCENARIO, 1)]
    controller = _BENCH[0].diagram
    context = controller.CreateDefaultContext()
    q0 = initial_coordinates(SCENARIO)
    fixed = {"base.wheel_velocity_measured": np.zeros(2), "base.articulation_measured": [q0[3]],
             "base.pitch_measured": [q0[4]], "arm.position_measured": q0[5:], "perception.target_id": [-1.0],
             "hand.finger_position_measured": np.zeros(3), "arm.status_valid": [1.0], "base.status_valid": [1.0],
             "safety.estop": [0.0]}
    for name, value in fixed.items():
        controller.GetInputPort(name).FixValue(context, value)
    controller.GetInputPort("perception.X_RT").FixValue(context, RigidTransform())
    return controller, context


# The planner's reason, behind "infeasible: ", per kind of bad target.
OUT_OF_WORKSPACE = ("infeasible: no (s, gamma) within the travel and pitch ranges reaches the target: out of the "
                    "arm's workspace: ")
REFUSAL = {
    # a coordinate out of its range, or (every coordinate within range) the wrist centre out of reach
    "out of the workspace": (OUT_OF_WORKSPACE + "target ",
                             OUT_OF_WORKSPACE + "distance from the arm's shoulder to the target's wrist centre: "),
    "IK-infeasible": OUT_OF_WORKSPACE + "distance from the arm's shoulder to the target's wrist centre: expected at "
                                        f"most {KIN.arm.reach_max:.3f} m (the arm's reach) from some placement, "
                                        "received ",
}


def bad_target(rng):
    """A perceived X_RT that must be refused: out of the workspace, or IK-infeasible."""
    if rng.integers(2) == 0:
        X = np.eye(4)
        X[:3, 3] = rng.normal(0.0, 1.0, 3) * 5.0 + [0.0, 0.0, 4.0]  # far out of reach
        return "out of the workspace", X
    # in reach for some orientation, but not across the row at 1.5 m (grape_5): each coordinate is within
    # the reach, the wrist centre is not
    X = np.linalg.inv(KIN.X_OR(initial_coordinates(SCENARIO)[:5])) @ grasp_pose([0.5, rng.uniform(-1, 1), 1.5])
    return "IK-infeasible", X


def bad_message(rng):
    """An lcmt_agriq_target whose pose is NaN or whose rotation is not one (a non-unit quaternion)."""
    message = lcmt_agriq_target()
    message.utime, message.target_id, message.frame_name = 1 + int(rng.integers(10**6)), 0, "arm_base"
    message.position, message.quaternion = [0.5, -0.3, 0.3], [1.0, 0.0, 0.0, 0.0]
    if rng.integers(2) == 0:
        field = "position" if rng.integers(2) == 0 else "quaternion"
        values = list(getattr(message, field))
        values[int(rng.integers(len(values)))] = float(rng.choice([np.nan, np.inf, -np.inf]))
        setattr(message, field, values)
        return f"{field}[", message
    message.quaternion = list(rng.normal(0.0, 1.0, 4) * rng.choice([0.2, 3.0]))
    return "quaternion: expected a unit quaternion", message


def run_bench(X_RT, seconds=3.0):
    """The controller alone, answering its perception requests with X_RT (target 0) or, when
    X_RT is None, with nothing (what a rejected message leaves); asserts no motion at any tick
    (and no controller fault: a fault's safe stop would hide a motion)."""
    controller, context = bench_controller()
    simulator = Simulator(controller, context)
    simulator.Initialize()
    moved, ticks = [], 0
    for _ in range(int(seconds / 0.01)):
        simulator.AdvanceTo(context.get_time() + 0.01)
        ticks += 1
        seen = X_RT is not None and controller.GetOutputPort("perception.request").Eval(context)[0] == 1.0
        controller.GetInputPort("perception.target_id").FixValue(context, [0.0 if seen else -1.0])
        controller.GetInputPort("perception.X_RT").FixValue(context, RigidTransform(X_RT) if seen
                                                             else RigidTransform())
        commands = {name: np.array(controller.GetOutputPort(name).Eval(context)) for name in COMMANDS}
        if moving(commands):
            moved.append(context.get_time())
        if controller.GetOutputPort("phase").Eval(context)[0] == Phase.DONE:
            break
    outcome = controller.GetOutputPort("report").Eval(context)[0]
    faults = _BENCH[0].fault_log.describe()
    test = os.environ.get("PYTEST_CURRENT_TEST", "run_bench").split("::")[-1].split("[")[0]
    report(f"{test} (run_bench)", trials=1, ticks=ticks, ticks_moving=len(moved), controller_faults=len(faults),
           max_simulated_s=context.get_time(),
           counts={("reached: " if outcome.reached else "not reached: ")
                   + (re.split(r"received|\d", outcome.reason)[0].strip() or "(no reason given)"): 1})
    assert not moved, moved[:5]
    assert not faults, faults
    return outcome


@pytest.mark.parametrize("trial", range(TRIALS))
def test_a_bad_target_is_refused_before_any_motion(trial):
    rng = np.random.default_rng(trial)
    kind, X_RT = bad_target(rng)
    outcome = run_bench(X_RT)
    assert not outcome.reached and outcome.reason.startswith("infeasible: "), (kind, outcome.reason)
    assert outcome.reason.startswith(REFUSAL[kind]), (kind, outcome.reason)
    assert re.search(r"received -?\d+\.\d{3} m", outcome.reason) and "nan" not in outcome.reason, outcome.reason


@pytest.mark.parametrize("position, z_E, expected", [
    ([5.0, -0.6, 0.8], (1, 0, 0), "target lateral position (x in {O}, across the row): expected -0.457 to 0.985 m, "
                                  "received 5.000 m"),
    ([0.5, -0.6, 3.0], (1, 0, 0), "target height (z in {O}): expected 0.029 to 1.527 m, received 3.000 m"),
    ([0.5, -6.0, 0.8], (1, 0, 0), "target position along the row (y in {O}): expected -3.152 to 1.512 m, "
                                  "received -6.000 m"),
    ([0.3, -0.9, 0.5], (-1, 0, 0), "no IK solution within the joint limits: the target's wrist centre is within the "
                                   "arm's reach at "),
])
def test_a_refused_target_says_why_with_the_quantity_its_range_and_its_value(position, z_E, expected):
    """Through the whole controller: far out across the row, too high, beyond the row travel, and in reach
    but with an orientation the joint limits forbid (z_E = -i_O, pointing back at the robot)."""
    z = np.array(z_E, dtype=float)
    R_OT = np.column_stack([[0.0, 0.0, -1.0], np.cross(z, [0.0, 0.0, -1.0]), z])
    X_OT = np.eye(4)
    X_OT[:3, :3], X_OT[:3, 3] = R_OT, position
    X_RT = np.linalg.inv(KIN.X_OR(initial_coordinates(SCENARIO)[:5])) @ X_OT
    outcome = run_bench(X_RT, seconds=1.0)
    assert not outcome.reached and outcome.reason.startswith("infeasible: no (s, gamma)"), outcome.reason
    assert expected in outcome.reason, outcome.reason


@pytest.mark.parametrize("trial", range(TRIALS))
def test_a_malformed_target_message_is_rejected_with_its_field_named_and_nothing_moves(trial):
    rng = np.random.default_rng(10_000 + trial)
    expected, message = bad_message(rng)
    receiver = TargetReceiver()
    context = receiver.CreateDefaultContext()
    receiver.get_input_port(0).FixValue(context, message)
    assert receiver.rejections(context) == 1 and receiver.last_rejection(context).startswith(expected)
    assert receiver.GetOutputPort("perception.target_id").Eval(context)[0] == -1.0
    outcome = run_bench(None, seconds=1.0)  # the controller sees no target: it waits, still
    assert not outcome.reached


# Each MakeHardwareStation leaks its DrakeLcm (2 file descriptors of the memq:// pipe): pydrake
# never frees a Python LeafSystem with bound-method callbacks (its receivers), nor so the Diagram
# and the DrakeLcm it holds. Past FD_SETSIZE (1,024) LCM's select() aborts the process. Beyond
# this many trials (the full campaign), they run in fresh worker processes ("spawn": no fork of
# a process that holds Drake's threads), this many in each, which take the leak with them.
STATION_TRIALS_PER_PROCESS = 200


def status_trials(channel, rng, first, count):
    """Trials first .. first + count - 1 of the status watchdog test, each on a new LCM station;
    (misses, per trial the oldest age still valid and the first age not, the rng after them)."""
    from drake import lcmt_jaco_status
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.lcmtypes import AGRIQ_BASE_STATUS, KINOVA_JACO_STATUS, lcmt_agriq_base_status
    from agriq_drake.stations.hardware_station import STATUS_TIMEOUT, MakeHardwareStation

    misses = []
    valid_ages, invalid_ages = [], []  # per trial, once the status stopped: the oldest still valid, the first not
    for trial in range(first, first + count):
        lcm = DrakeLcm("memq://")
        builder = DiagramBuilder()
        builder.AddSystem(LcmInterfaceSystem(lcm))
        station = builder.AddSystem(MakeHardwareStation(SCENARIO, lcm).diagram)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        station_context = station.GetMyContextFromRoot(context)
        valid = station.GetOutputPort(f"{channel}.status_valid")
        for i in range(station.num_input_ports()):  # the controller's commands: at rest
            port = station.get_input_port(i)
            port.FixValue(station_context, np.zeros(port.size()))
        simulator.Initialize()
        stop_tick = int(rng.integers(5, 60))
        last_sent = None
        ages_valid, ages_invalid = [], []
        for tick in range(stop_tick + 12):
            if tick < stop_tick:
                if channel == "arm":
                    message = lcmt_jaco_status()
                    message.num_joints, message.num_fingers = 7, 3
                    for field in ("joint_position", "joint_velocity", "joint_torque", "joint_torque_external",
                                  "joint_current"):
                        setattr(message, field, [0.1] * 7)
                    for field in ("finger_position", "finger_velocity", "finger_torque",
                                  "finger_torque_external", "finger_current"):
                        setattr(message, field, [0.0] * 3)
                    message.joint_position = [np.pi] * 7  # inside every joint's range (raw Kinova angles)
                    name = KINOVA_JACO_STATUS
                else:
                    message = lcmt_agriq_base_status()
                    name = AGRIQ_BASE_STATUS
                message.utime = tick * 10_000 + 1
                lcm.Publish(name, message.encode())
                last_sent = context.get_time()
            simulator.AdvanceTo((tick + 1) * 0.01)
            age = context.get_time() - last_sent
            is_valid = valid.Eval(station_context)[0] == 1.0
            if tick >= 1 and age <= STATUS_TIMEOUT - 0.01 - 1e-9 and not is_valid:
                misses.append((trial, tick, "invalid too early"))
            if age > STATUS_TIMEOUT + 0.01 + 1e-9 and is_valid:
                misses.append((trial, tick, "still valid"))
            if tick >= stop_tick:
                (ages_valid if is_valid else ages_invalid).append(age)
        valid_ages.append(max(ages_valid, default=0.0))
        invalid_ages.append(min(ages_invalid, default=math.inf))
    return misses, valid_ages, invalid_ages, rng


@pytest.mark.parametrize("channel", ["arm", "base"])
def test_status_watchdog_randomized_trials_on_the_lcm_station(channel):
    """docs/safety.md rule 3: a status that stops arriving is invalid within STATUS_TIMEOUT plus one tick
    (measured on the station's status_valid, which the limiter turns into a stop the same tick)."""
    from agriq_drake.stations.hardware_station import STATUS_TIMEOUT

    rng = np.random.default_rng(3 if channel == "arm" else 4)
    misses, valid_ages, invalid_ages = [], [], []
    workers = None if TRIALS <= STATION_TRIALS_PER_PROCESS else concurrent.futures.ProcessPoolExecutor(
        max_workers=1, mp_context=multiprocessing.get_context("spawn"), max_tasks_per_child=1)
    try:
        for first in range(0, TRIALS, STATION_TRIALS_PER_PROCESS):  # the same trials, here or in the workers
            count = min(STATION_TRIALS_PER_PROCESS, TRIALS - first)
            chunk = (status_trials(channel, rng, first, count) if workers is None
                     else workers.submit(status_trials, channel, rng, first, count).result())
            misses += chunk[0]
            valid_ages += chunk[1]
            invalid_ages += chunk[2]
            rng = chunk[3]
    finally:
        if workers is not None:
            workers.shutdown()
    assert len(valid_ages) == len(invalid_ages) == TRIALS
    report(f"{channel} status watchdog ({STATUS_TIMEOUT * 1e3:.0f} ms) on the LCM station", trials=TRIALS,
           misses=len(misses), max_valid_age_ms=1e3 * max(valid_ages), min_invalid_age_ms=1e3 * min(invalid_ages),
           max_invalid_age_ms=1e3 * max(invalid_ages))
    assert misses == [], misses[:5]


def test_over_lcm_the_estop_message_stops_within_one_tick_and_latches_until_reset():
    from agriq_drake.lcmtypes import AGRIQ_ESTOP
    from agriq_drake.stations.lcm.estop import make_estop

    lcm = DrakeLcm("memq://")
    built = MakeLcmSimulation(SCENARIO, [TARGET], lcm=lcm)
    diagram = built.diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(1.5)
    assert moving(received(built, context))
    lcm.Publish(AGRIQ_ESTOP, make_estop(10**12).encode())
    simulator.AdvanceTo(1.5 + 0.01)  # one tick
    assert not moving(received(built, context))
    simulator.AdvanceTo(3.0)
    assert not moving(received(built, context))
    assert diagram.GetOutputPort("safety.reasons").Eval(context)[0].startswith("e-stop latched")
    lcm.Publish(AGRIQ_ESTOP, make_estop(10**12 + 1, reset=True).encode())
    simulator.AdvanceTo(3.5)
    assert moving(received(built, context))


def test_agriq_estop_refuses_a_url_that_is_not_lcm_and_sends_nothing():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "agriq_drake.cli", "estop", "--lcm_url", "bogus"],
                          capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    assert "agriq estop: --lcm_url: expected an LCM URL" in done.stderr and "nothing sent" in done.stderr
    assert "sent STOP" not in done.stderr


def test_agriq_estop_publishes_a_stop_then_a_reset_that_the_receiver_accepts():
    from agriq_drake.deploy_command import publish_estop
    from agriq_drake.lcmtypes import AGRIQ_ESTOP, lcmt_agriq_estop
    from agriq_drake.stations.lcm.estop import EstopReceiver

    lcm = DrakeLcm("memq://")
    sent = []
    lcm.Subscribe(AGRIQ_ESTOP, lambda data: sent.append(lcmt_agriq_estop.decode(data)))
    publish_estop(lcm, repeats=2, period=0.0)
    publish_estop(lcm, reset=True, repeats=1, period=0.0)
    lcm.HandleSubscriptions(0)
    assert [m.command for m in sent] == [1, 1, 2]
    assert sent[0].utime < sent[1].utime < sent[2].utime
    receiver = EstopReceiver()
    context = receiver.CreateDefaultContext()
    for message, expected in zip(sent, (1.0, 1.0, 2.0)):
        receiver.get_input_port(0).FixValue(context, message)
        assert receiver.GetOutputPort("safety.estop").Eval(context)[0] == expected
        receiver.ExecuteForcedEvents(context)
    assert receiver.rejections(context) == 0
