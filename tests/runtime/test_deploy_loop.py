"""``agriq deploy``'s status-driven loop (agriq_drake.runtime.status_loop.StatusDrivenLoop).

What the latency target of benchmarks/lcm.py rests on:

- the command computed from a status goes out right after the status is taken
  in, stamped with the tick that took it in, for the arm and for the base
  (pipeline depth 0), measured by perturbing one status in a run driven exactly
  as deploy drives it (benchmarks/lcm.py (1b));
- the loop publishes each tick's commands once, before the tick's updates, and
  the SafetyLimiter commits the very command that went out (its step and
  acceleration limits are relative to it);
- the perception's target, which no command reads, is taken in after the publish,
  before the tick's updates;
- the loop refuses a station that would also publish on its own;
- only a status, or the deadline, ends the loop's wait (on udpm every
  process's datagrams reach it, its own commands included); deploy's deadline is the
  next tick's wall-clock instant plus ``TICK_GRACE``, so with no status it still ticks
  every period, and a wait past its deadline still takes in what is on the bus;
- ``agriq deploy`` with no robot on the bus ticks on, says once why the robot is
  stopped, and stops the robot at the end, under both ``--loop`` options.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from drake import lcmt_jaco_command
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from agriq_drake.builders import ARM_POSITION_GAIN, MakeHardwareControl
from agriq_drake.deploy_command import hardware_scenario_file
from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS
from agriq_drake.params import load_robot_parameters
from agriq_drake.runtime.status_loop import StatusDrivenLoop
from agriq_drake.scenario import load_scenario
from agriq_drake.stations.hardware_station import MakeHardwareStation
from helpers.messages import base_status, jaco_status

ROOT = Path(__file__).resolve().parents[2]
# The hardware scenario on an in-process bus, planning in the control tick.
MEMQ_INLINE = '{lcm_buses: {default: {lcm_url: "memq://"}}, controller: {planning: !Inline {}}}'


def load_lcm_benchmark():
    # benchmarks/lcm.py by path: as a module named ``lcm`` it would shadow the LCM package.
    spec = importlib.util.spec_from_file_location("agriq_lcm_benchmark", ROOT / "benchmarks" / "lcm.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_a_status_reaches_the_command_of_the_tick_that_took_it_in():
    bench = load_lcm_benchmark()
    depth = bench.bench_depth(dict(bench.QUICK))
    probes = {p["device"]: p for p in depth["probes"]}
    # The first command that differs is stamped with the controller's time at the take-in: the one
    # published right after it, before that tick's updates.
    assert depth["arm"] == 0, depth
    assert depth["base"] == 0, depth
    assert probes["arm"]["first_change_ticks"] == 0 and probes["base"]["first_change_ticks"] == 0, depth


PERIOD = 0.01


def deploy_rig(publish_commands="forced"):
    """The controller and the hardware station on one memq bus, as ``agriq deploy`` builds them."""
    scenario = load_scenario(hardware_scenario_file(), scenario_text=MEMQ_INLINE)
    lcm = DrakeLcm("memq://")
    control = MakeHardwareControl(scenario, lcm, target_count=2, publish_commands=publish_commands, pump=False)
    return scenario, lcm, control.station, control.controller, Simulator(control.diagram)


def test_each_tick_publishes_once_right_after_the_take_in_and_the_limiter_keeps_what_went_out():
    scenario, lcm, station, controller, simulator = deploy_rig()
    loop = StatusDrivenLoop(simulator, lcm, station, scenario.controller.control_period)
    limiter = controller.safety
    limiter_context = limiter.GetMyContextFromRoot(simulator.get_mutable_context())
    sent = {KINOVA_JACO_COMMAND: [], AGRIQ_BASE_COMMAND: []}
    for channel, log in sent.items():
        lcm.Subscribe(channel, log.append)
    simulator.Initialize()
    lower, upper = (np.array(x) for x in load_robot_parameters().arm.position_limits_rad())
    finite = np.isfinite(lower)
    q0 = np.ones(7)
    q0[finite] = 0.5 * (lower[finite] + upper[finite])  # inside every limit
    jitter = np.random.default_rng(0).uniform(-1e-3, 1e-3, size=(40, 7))
    measured, committed = [], []
    for k in range(40):
        # A robot that jitters about a pose: the arm holds its first valid measurement, so the
        # velocity command is the position gain's pull back to it from the measurement.
        q = q0 + jitter[k]
        lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=k * 10_000, position=q, velocity=np.zeros(7)).encode())
        lcm.Publish(AGRIQ_BASE_STATUS, base_status(utime=k * 10_000, left_wheel_velocity=0.0,
                                                   right_wheel_velocity=0.0).encode())
        assert loop.wait()
        before = len(sent[KINOVA_JACO_COMMAND])
        loop.tick((k + 1) * PERIOD)
        lcm.HandleSubscriptions(0)
        assert len(sent[KINOVA_JACO_COMMAND]) == before + 1  # one command per tick, from the loop only
        measured.append(q)
        committed.append(limiter.committed(limiter_context).arm_velocity.copy())
    commands = [lcmt_jaco_command.decode(data) for data in sent[KINOVA_JACO_COMMAND]]
    assert [c.utime for c in commands] == [k * 10_000 for k in range(40)]  # stamped with the take-in's tick
    assert len(sent[AGRIQ_BASE_COMMAND]) == 40
    velocity = np.array([c.joint_velocity for c in commands])
    for k, (v, memory) in enumerate(zip(velocity, committed)):
        np.testing.assert_array_equal(v, memory)  # the limiter committed what went out
    moving = [k for k in range(40) if np.any(velocity[k])]
    assert len(moving) >= 30, moving  # the stop of the start-up ended
    # The status of tick k is in the command stamped k: velocity_k = K (held - q_k) with one held
    # pose for every k, which with a jitter that differs at every tick holds for q_k and no other.
    held = velocity[moving] / ARM_POSITION_GAIN + np.array(measured)[moving]
    np.testing.assert_allclose(held, np.broadcast_to(held[0], held.shape), rtol=0, atol=1e-12)
    assert any(np.allclose(held[0], q, rtol=0, atol=1e-12) for q in measured[:moving[0]])  # a pose measured
    one_late = velocity[moving[1:]] / ARM_POSITION_GAIN + np.array(measured)[[k - 1 for k in moving[1:]]]
    assert np.ptp(one_late, axis=0).max() > 1e-4  # a command built from the previous status would show


@pytest.mark.parametrize("clock", ["grid", "deploy"])
def test_each_tick_examines_each_status_once_and_evaluates_the_base_law_and_the_limiter_once(clock, monkeypatch):
    """What a status costs: its examination, the base law and the limiter's decision each happen once in
    the tick that takes it in, not again in the tick's updates that commit them. ``deploy``: each
    tick's end from :func:`next_tick`, as deploy's loop computes it (a sum of periods would drift off
    the instants of Drake's periodic events, and the updates would then run at another time than the
    publish, deciding again)."""
    from agriq_drake.runtime.status_loop import next_tick
    from agriq_drake.stations.lcm.receiver import ValidatingReceiver
    from agriq_drake.systems.base_motion_controller import BaseMotionController
    from agriq_drake.systems.safety_limiter import SafetyLimiter

    scenario, lcm, station, controller, simulator = deploy_rig()
    loop = StatusDrivenLoop(simulator, lcm, station, scenario.controller.control_period)
    context = simulator.get_mutable_context()
    calls = []  # (what, whose, tick)

    def counting(cls, name, what):
        method = getattr(cls, name)

        def counted(self, *args, **kwargs):
            now = args[2] if what == "examination" else args[0].get_time()  # _examine(memory, message, now, ...)
            calls.append((what, self.get_name(), round(now / PERIOD)))
            return method(self, *args, **kwargs)
        monkeypatch.setattr(cls, name, counted)

    counting(ValidatingReceiver, "_examine", "examination")
    counting(BaseMotionController, "_law", "law")
    counting(SafetyLimiter, "_decide", "decision")
    simulator.Initialize()
    q = np.radians([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])
    for k in range(30):
        lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=k * 10_000, position=q, velocity=np.zeros(7)).encode())
        lcm.Publish(AGRIQ_BASE_STATUS, base_status(utime=k * 10_000).encode())
        assert loop.wait()
        now = context.get_time()
        loop.tick((k + 1) * PERIOD if clock == "grid" else next_tick(now=now, time_=now, period=PERIOD))
        assert context.get_time() == (k + 1) * PERIOD  # exactly an instant of the periodic events
        # The take-in wrote each status into its receiver's memory, and the tick's commit kept it.
        for channel in (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS):
            receiver = station.receivers[channel]
            assert receiver.committed(receiver.GetMyContextFromRoot(context)).utime == k * 10_000, (k, channel)
    counts = {}
    for call in calls:
        if call[2] >= 1:  # after the initialization's own evaluations
            counts[call] = counts.get(call, 0) + 1
    for whose in ("jaco_status_receiver", "base_status_receiver"):
        assert [counts.get(("examination", whose, k)) for k in range(1, 30)] == [1] * 29, whose
    assert [counts.get(("law", "base_motion", k)) for k in range(1, 30)] == [1] * 29
    assert [counts.get(("decision", "safety", k)) for k in range(1, 30)] == [1] * 29


def test_a_target_is_taken_in_after_the_publish_and_before_the_tick_s_updates():
    """No command of a tick reads the perception's target (the planners do, in the updates), so its
    take-in is off the status -> command path; the updates of the same tick still see it."""
    from agriq_drake.lcmtypes import AGRIQ_TARGET, lcmt_agriq_target
    from agriq_drake.runtime.status_loop import LoopObserver

    scenario, lcm, station, controller, simulator = deploy_rig()
    context = simulator.get_mutable_context()
    receiver = station.receivers[AGRIQ_TARGET]
    receiver_context = receiver.GetMyContextFromRoot(context)
    at_publish = []

    class Observer(LoopObserver):
        def published(self, time):
            at_publish.append(receiver.accepted(receiver_context))

    loop = StatusDrivenLoop(simulator, lcm, station, scenario.controller.control_period, observer=Observer())
    simulator.Initialize()
    target = lcmt_agriq_target()
    target.utime, target.target_id, target.frame_name = 10_000, 0, "arm_base"
    target.position, target.quaternion = [0.5, -0.3, 0.3], [1.0, 0.0, 0.0, 0.0]
    lcm.Publish(AGRIQ_TARGET, target.encode())
    lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=10_000).encode())
    lcm.Publish(AGRIQ_BASE_STATUS, base_status(utime=10_000).encode())
    assert loop.wait()
    loop.tick(PERIOD)
    assert at_publish == [0]  # not yet taken in when the commands went out
    assert receiver.committed(receiver_context).accepted == 1  # committed by the tick's updates
    # What makes the order safe: no command depends on the target within a tick, so taking it in
    # after the publish leaves the limiter's decision (cached at the publish) as it was.
    diagram = controller.diagram
    for name in ("perception.X_RT", "perception.target_id"):
        index = diagram.GetInputPort(name).get_index()
        assert not any(diagram.HasDirectFeedthrough(index, k) for k in range(diagram.num_output_ports())), name
    assert station.receivers[KINOVA_JACO_STATUS].committed(
        station.receivers[KINOVA_JACO_STATUS].GetMyContextFromRoot(context)).accepted == 1


def test_the_loop_refuses_a_station_that_publishes_on_its_own():
    scenario, lcm, station, controller, simulator = deploy_rig("periodic")
    with pytest.raises(ValueError, match=r"station: expected a HardwareStation built with "
                                         r"publish_commands='forced'.*received publish_commands='periodic'"):
        StatusDrivenLoop(simulator, lcm, station, scenario.controller.control_period)
    with pytest.raises(ValueError, match=r"publish_commands: expected one of \('periodic', 'forced'\), "
                                         r"received 'sometimes'"):
        MakeHardwareStation(scenario, lcm, publish_commands="sometimes")


def test_only_a_status_or_the_deadline_ends_the_wait():
    import time

    from agriq_drake.lcmtypes import AGRIQ_TARGET, lcmt_agriq_target

    scenario, lcm, station, controller, simulator = deploy_rig()
    loop = StatusDrivenLoop(simulator, lcm, station, scenario.controller.control_period)
    # Another channel's datagram (on udpm, even this loop's own commands come back): the wait goes on
    # to its deadline, two periods, and says no status came.
    lcm.Publish(AGRIQ_TARGET, lcmt_agriq_target().encode())
    lcm.Publish(KINOVA_JACO_COMMAND, lcmt_jaco_command().encode())
    start = time.monotonic()
    assert loop.wait() is False
    assert time.monotonic() - start >= 2 * scenario.controller.control_period - 1e-3
    # A status ends it; the other status of the period is drained with it.
    lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=10_000).encode())
    lcm.Publish(AGRIQ_BASE_STATUS, base_status(utime=10_000).encode())
    assert loop.wait() is True
    assert loop._arrived == {KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS}


@pytest.mark.parametrize("loop", ["status", "clock"])
def test_deploy_with_no_robot_on_the_bus_keeps_ticking_and_stops_the_robot_at_the_end(loop, capsys):
    from agriq_drake import cli

    # Both loops: the status loop ticks on its deadline, the clock loop on Drake's pacing (its
    # station publishes the commands itself); neither moves anything without a valid status.
    code = cli.main(["deploy", "--scenario_text", MEMQ_INLINE, "--duration", "0.3",
                     "--loop", loop])
    err = capsys.readouterr().err
    assert code == 1, err  # the task was not done
    assert "(waiting for the first valid arm and base status)" in err
    # Why the robot does not move, said once (not every tick), with the named reasons.
    assert err.count("safety stop:") == 1 and "arm status not valid" in err and "base status not valid" in err, err
    assert "published zero velocities to the arm and the base" in err
    assert "Error" not in err


def test_with_no_status_deploy_waits_for_each_tick_until_its_own_instant_not_two_periods(monkeypatch):
    import time

    from agriq_drake.runtime.deploy import run_on_robot
    from agriq_drake.runtime.status_loop import TICK_GRACE

    calls = []
    wait = StatusDrivenLoop.wait

    def recording_wait(self, deadline=None):
        calls.append((deadline, time.monotonic(), self._simulator.get_context().get_time()))
        return wait(self, deadline)

    monkeypatch.setattr(StatusDrivenLoop, "wait", recording_wait)
    scenario = load_scenario(hardware_scenario_file(), scenario_text=MEMQ_INLINE)
    assert run_on_robot(scenario, DrakeLcm("memq://"), duration=0.2) == 1
    deadlines, called, times = (np.array(column) for column in zip(*calls))
    # Each deadline is the instant of the tick after the context's time, on one wall clock ...
    np.testing.assert_allclose(np.diff(deadlines), np.diff(times), atol=1e-9)
    # ... plus the grace: never more than a period and the grace after the wait began.
    assert np.all(deadlines - called <= PERIOD + TICK_GRACE + 1e-9), (deadlines - called).max()


def test_a_wait_past_its_deadline_still_takes_in_the_status_on_the_bus():
    import time

    scenario, lcm, station, controller, simulator = deploy_rig()
    loop = StatusDrivenLoop(simulator, lcm, station, scenario.controller.control_period)
    lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=10_000).encode())
    assert loop.wait(time.monotonic() - 1.0) is True  # a late tick: the status is not left on the bus
    assert loop.wait(time.monotonic() - 1.0) is False


def test_the_controller_clock_follows_the_statuses_within_the_lead_limit_and_catches_up():
    from agriq_drake.runtime.status_loop import LEAD_LIMIT, next_tick

    h = PERIOD
    # Steady state: one tick per status, up to a tick and the statuses' jitter ahead of the wall clock.
    assert next_tick(now=0.503, time_=0.51, period=h) == pytest.approx(0.52)
    assert next_tick(now=0.50, time_=0.50 + LEAD_LIMIT * h, period=h) == pytest.approx(0.53)
    # Further ahead (a burst of statuses): no tick; what came waits for its tick.
    assert next_tick(now=0.50, time_=0.50 + (LEAD_LIMIT + 1) * h, period=h) is None
    # Behind (a stall): straight to the last tick time not after the wall clock.
    assert next_tick(now=0.567, time_=0.50, period=h) == pytest.approx(0.56)


def test_every_tick_lands_exactly_on_an_instant_of_drake_s_periodic_events():
    from agriq_drake.runtime.status_loop import next_tick, on_grid

    h = PERIOD
    time_ = 0.0
    for k in range(1, 20_001):  # 200 s of ticks, each from the last, as deploy's loop goes
        time_ = next_tick(now=time_, time_=time_, period=h)
        assert time_ == k * h, k  # not approximately: the float Drake schedules the k-th event at
    assert next_tick(now=0.567, time_=0.50, period=h) == 56 * h
    assert on_grid(57 * h - h, h) == 56 * h and on_grid(0.1 + 0.2, 0.1) == 3 * 0.1


def test_the_stop_path_sends_zero_velocities_packed_by_the_senders_each_newer_than_the_last():
    from agriq_drake.lcmtypes import lcmt_agriq_base_command
    from agriq_drake.runtime.stop import publish_stop
    from agriq_drake.timing import TIMING

    lcm = DrakeLcm("memq://")
    arm, base = [], []
    lcm.Subscribe(KINOVA_JACO_COMMAND, lambda data: arm.append(lcmt_jaco_command.decode(data)))
    lcm.Subscribe(AGRIQ_BASE_COMMAND, lambda data: base.append(lcmt_agriq_base_command.decode(data)))
    q = np.linspace(0.5, 3.5, 7)
    publish_stop(lcm, q, start_time=12.34, period=0.001)
    while lcm.HandleSubscriptions(0) > 0:
        pass
    assert len(arm) == len(base) == TIMING.stop_repeats
    assert [m.utime for m in arm] == [m.utime for m in base] == [round((12.34 + (k + 1) * 0.001) * 1e6)
                                                                for k in range(TIMING.stop_repeats)]
    for m in arm:
        assert (m.num_joints, m.num_fingers) == (7, 3)
        np.testing.assert_array_equal(m.joint_position, q)
        assert list(m.joint_velocity) == [0.0] * 7 and list(m.finger_velocity) == [0.0] * 3
    for m in base:
        assert (m.left_wheel_velocity, m.right_wheel_velocity, m.pitch_rate) == (0.0, 0.0, 0.0)
    arm.clear()
    publish_stop(lcm, [float("nan")] * 7, start_time=0.0, repeats=1, period=0.001)
    while lcm.HandleSubscriptions(0) > 0:
        pass
    assert list(arm[0].joint_position) == [0.0] * 7  # never a non-finite reference
    arm.clear()
    base.clear()
    # Stamped in each status's clock (drake-jaco-driver stamps statuses with the Unix epoch).
    publish_stop(lcm, q, start_time=12.34, arm_time=1.7e9, base_time=float("nan"), repeats=2, period=0.001)
    while lcm.HandleSubscriptions(0) > 0:
        pass
    assert [m.utime for m in arm] == [round((1.7e9 + (k + 1) * 0.001) * 1e6) for k in range(2)]
    assert [m.utime for m in base] == [round((12.34 + (k + 1) * 0.001) * 1e6) for k in range(2)]  # none came


def test_a_run_on_the_robot_refuses_an_unknown_loop_before_it_builds_anything():
    from agriq_drake.runtime.deploy import run_on_robot

    scenario = load_scenario(hardware_scenario_file(), scenario_text='{lcm_buses: {default: {lcm_url: "memq://"}}}')
    with pytest.raises(ValueError, match=r"^loop: expected one of \('status', 'clock'\), received 'sometimes'$"):
        run_on_robot(scenario, DrakeLcm("memq://"), loop="sometimes")
