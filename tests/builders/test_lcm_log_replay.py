"""A recorded LCM log replayed through the controller yields the same command stream twice.

Recording: the controller, the hardware station and the hardware emulator (the
kinematic station behind the drivers' LCM behaviour) on one ``memq://`` bus, one
Simulator (``MakeLcmSimulation``), single target ``grape_0``, the first
``RECORD_DURATION`` s. A listener on the same bus writes every message it hands
out to an LCM log file (``lcm.EventLog``, the file format lcm-logger writes),
stamped with the simulated time at which the bus delivered it.

Replay: only the controller and the hardware station (no emulator), on a fresh
``memq://`` bus. The log's status channels are published in timestamp order,
lock-stepped with the Simulator (every message stamped t is published before the
step that starts at t, exactly when the recording's bus delivered it), and the
controller's commands are captured.

pydrake (1.51) offers no lock-stepped log playback: Drake's C++ ``DrakeLcmLog``
and ``LcmLogPlaybackSystem`` have no Python bindings. ``DrakeLcm`` does accept
LCM's own ``file://PATH?mode=r|w`` provider URL, but that stamps with the wall
clock on writing and plays back from a timer thread on reading, not with the
Simulator's clock, so it cannot make a replay reproducible; the test therefore
reads the log with ``lcm.EventLog`` and publishes each message itself.
"""

import collections
import math

import lcm
import pytest
from drake import lcmt_jaco_command
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from agriq_drake.builders import MakeHardwareControl, MakeLcmSimulation
from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, AGRIQ_PERCEPTION_REQUEST, AGRIQ_TARGET,
                                  KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS, lcmt_agriq_base_command)
from agriq_drake.scenario import load_scenario
from agriq_drake.stations.perception import vineyard_grasp_poses
from agriq_drake.systems.pick_supervisor import Phase

# s of the task recorded and replayed: the base motion, the arm's motion, the
# approach, the grasp and the start of the retreat (the whole single-target task
# takes about 27 s; this keeps the module near 15 s of wall time).
RECORD_DURATION = 15.0
STATUS_CHANNELS = (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS, AGRIQ_TARGET)
COMMAND_CHANNELS = (KINOVA_JACO_COMMAND, AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST)
TARGETS = ["grape_0"]

pytestmark = pytest.mark.slow


def scenario():
    return load_scenario(scenario_name="Kinematic", scenario_text=f"{{task: {{targets: [{', '.join(TARGETS)}]}}}}")


def target_poses():
    names, poses = vineyard_grasp_poses()
    return list(poses[[names.index(n) for n in TARGETS]])


def steps(period):
    """Number of control periods in RECORD_DURATION."""
    return int(round(RECORD_DURATION / period))


def phase_of(system, context):
    return Phase(int(system.GetOutputPort("phase").Eval(system.GetMyContextFromRoot(context))[0]))


def record(path):
    """Run controller + emulator on memq for RECORD_DURATION s, writing every message
    to the LCM log ``path``; returns the supervisor's phase at the end."""
    the_scenario = scenario()
    bus = DrakeLcm("memq://")
    built = MakeLcmSimulation(the_scenario, target_poses(), lcm=bus)
    diagram, controller = built.diagram, built.controller.diagram
    simulator = Simulator(diagram)
    context = simulator.get_context()
    log = lcm.EventLog(str(path), "w", overwrite=True)
    # Called from LcmInterfaceSystem's HandleSubscriptions, during the step that
    # starts at the time the bus delivers the message.
    bus.SubscribeAllChannels(lambda channel, data: log.write_event(
        int(round(context.get_time() * 1e6)), channel, data))
    simulator.Initialize()
    period = the_scenario.controller.control_period
    # AdvanceTo(k * period): the same floating-point times as the periodic events.
    for k in range(1, steps(period) + 1):
        simulator.AdvanceTo(k * period)
    log.close()
    return phase_of(controller, simulator.get_context())


def read_log(path):
    """[(timestamp µs, channel, data)] of an LCM log, in file order."""
    log = lcm.EventLog(str(path), "r")
    try:
        return [(event.timestamp, event.channel, bytes(event.data)) for event in log]
    finally:
        log.close()


def replay(events):
    """The controller and the hardware station (no emulator) fed the status channels
    of ``events`` in lock-step; returns ([(µs, channel, data)] of the commands the
    controller published, its phase at the end)."""
    the_scenario = scenario()
    period = the_scenario.controller.control_period
    bus = DrakeLcm("memq://")
    # As MakeLcmSimulation, without the emulator: the same systems in the same order.
    control = MakeHardwareControl(the_scenario, bus)
    controller = control.controller.diagram
    simulator = Simulator(control.diagram)
    context = simulator.get_context()
    commands = []
    bus.SubscribeAllChannels(lambda channel, data: commands.append(
        (int(round(context.get_time() * 1e6)), channel, bytes(data))) if channel in COMMAND_CHANNELS else None)
    by_step = collections.defaultdict(list)
    for utime, channel, data in events:
        if channel in STATUS_CHANNELS:
            by_step[utime // int(round(period * 1e6))].append((channel, data))
    simulator.Initialize()
    for k in range(steps(period)):
        # The recording's bus delivered these in the step starting at k * period.
        for channel, data in by_step.pop(k, ()):
            bus.Publish(channel, data)
        simulator.AdvanceTo((k + 1) * period)
    assert not by_step, f"logged status beyond the replayed steps: {sorted(by_step)[:5]}"
    return commands, phase_of(controller, simulator.get_context())


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("lcm_log") / "task.lcmlog"
    phase = record(path)
    return path, read_log(path), phase


@pytest.fixture(scope="module")
def replays(recording):
    _, events, _ = recording
    return replay(events), replay(events)


def velocities(commands):
    """(arm joint velocities, base wheel speeds and pitch rate) of every command."""
    arm = [list(lcmt_jaco_command.decode(d).joint_velocity) for _, c, d in commands if c == KINOVA_JACO_COMMAND]
    base = [(m.left_wheel_velocity, m.right_wheel_velocity, m.pitch_rate)
            for m in (lcmt_agriq_base_command.decode(d) for _, c, d in commands if c == AGRIQ_BASE_COMMAND)]
    return arm, base


def command_counts(n, also=()):
    """Messages expected in ``n`` control periods on the command channels (and on ``also``, every
    period): the arm's and the base's commands wait for their first status, one period in."""
    counts = dict.fromkeys(also + COMMAND_CHANNELS, n)
    counts[KINOVA_JACO_COMMAND] = counts[AGRIQ_BASE_COMMAND] = n - 1
    return counts


def test_the_log_holds_every_channel_at_100_hz_on_the_control_grid(recording):
    _, events, phase = recording
    period_us = int(round(scenario().controller.control_period * 1e6))
    n = steps(scenario().controller.control_period)
    counts = collections.Counter(channel for _, channel, _ in events)
    # every channel once per control period: commands and status at 100 Hz, the
    # perception node answering at 100 Hz too; the arm's and the base's commands from
    # the first status on (none at t = 0, before one arrived)
    assert {c: counts[c] for c in STATUS_CHANNELS + COMMAND_CHANNELS} == command_counts(n, STATUS_CHANNELS), counts
    stamps = [t for t, _, _ in events]
    assert stamps == sorted(stamps)
    assert all(t % period_us == 0 for t in stamps)  # delivered on the 10 ms grid
    # the recording got well into the task: past the base motion and the arm's
    assert phase in (Phase.GRASP, Phase.RETREAT, Phase.PLACE), phase


def test_two_replays_of_the_log_yield_the_same_command_stream(replays):
    (first, first_phase), (second, second_phase) = replays
    assert len(first) == len(second)
    for k, (a, b) in enumerate(zip(first, second)):
        assert a == b, f"command {k} differs: {a[:2]} vs {b[:2]}"  # channel, utime and every byte
    assert first_phase == second_phase
    counts = collections.Counter(channel for _, channel, _ in first)
    n = steps(scenario().controller.control_period)
    assert counts == command_counts(n)
    # not a stream of stops: the replayed controller drove the base and the arm
    arm, base = velocities(first)
    assert max(abs(v) for row in arm for v in row) > 0.05  # rad/s
    assert max(abs(w) for row in base for w in row[:2]) > 0.5  # rad/s of the wheels
    assert all(math.isfinite(v) for row in arm + base for v in row)


def test_the_replays_reproduce_the_commands_of_the_recorded_run(recording, replays):
    _, events, phase = recording
    (first, first_phase), _ = replays
    recorded = [(t, c, d) for t, c, d in events if c in COMMAND_CHANNELS]
    # The controller saw the same status at the same simulated times as in the
    # recording, so it published the same commands, byte for byte, at the same times.
    assert len(recorded) == len(first)
    for k, (a, b) in enumerate(zip(recorded, first)):
        assert a == b, f"command {k} differs: recorded {a[:2]}, replayed {b[:2]}"
    assert first_phase == phase
