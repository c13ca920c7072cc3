"""The link faults between the controller and a simulated station wired directly (docs/safety.md rule 8).

The PortFaultInjector alone first: the faults it draws (loss, bursts, delay with
jitter, duplicates, reordering, outages) against what was configured, and what
each receiving side does when messages stop (the arm's command expires after
50 ms, the base's after 100 ms, a status is not valid 50 ms after the last one).
Then the task on the kinematic station through it, with FIELD_FAULTS (the
same figures and the same path error as tests/builders/test_fault_injection.py over LCM),
and with the link down beyond the watchdogs.
"""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from agriq_drake.builders import MakeSimulation
from agriq_drake.kinematics import jaco2
from agriq_drake.scenario import load_scenario
from agriq_drake.testing import port_fault_injector as mut
from agriq_drake.stations.contract import DRIVES, READS, STATION_INPUTS, STATION_OUTPUTS
from agriq_drake.testing.link_faults import LinkFaults
from agriq_drake.stations.perception import NO_TARGET, vineyard_grasp_poses
from agriq_drake.systems.pick_supervisor import ARM_MOVES, Phase
from helpers.field_faults import FIELD_FAULTS, TARGETS, path_error

PERIOD = 0.01
PORTS = [name for ports in mut.CHANNELS.values() for name in ports]
STATUS_VALID = ("arm.status_valid", "base.status_valid")


class Clock(LeafSystem):
    """Every input of the injector, each element 1 + the time (so 0 reads "nothing"); the
    statuses' validity flags 1; perception.X_RT a translation of 1 + the time along x."""

    def __init__(self):
        super().__init__()
        for name in PORTS:
            size = STATION_INPUTS.get(name, STATION_OUTPUTS.get(name))
            if size == 0:
                self.DeclareAbstractOutputPort(name, lambda: AbstractValue.Make(RigidTransform()),
                                               lambda c, o: o.set_value(RigidTransform([1.0 + c.get_time(), 0, 0])))
            else:
                self.DeclareVectorOutputPort(name, size, self._calc(name in STATUS_VALID, size))

    @staticmethod
    def _calc(constant, size):
        return lambda c, o: o.SetFromVector(np.full(size, 1.0 if constant else 1.0 + c.get_time()))


def link(faults):
    """(simulator, injector, its context): the injector fed by a Clock."""
    builder = DiagramBuilder()
    clock = builder.AddNamedSystem("clock", Clock())
    dut = builder.AddNamedSystem("fault_injector", mut.PortFaultInjector(faults, period=PERIOD))
    for name in PORTS:
        builder.Connect(clock.GetOutputPort(name), dut.GetInputPort(name))
    simulator = Simulator(builder.Build())
    return simulator, dut, dut.GetMyContextFromRoot(simulator.get_context())


def received(faults, ticks, port="perception.request"):
    """The send time held on ``port`` at each of ``ticks`` ticks (nan: nothing), and the statistics."""
    simulator, dut, context = link(faults)
    sent = []
    for k in range(ticks):
        simulator.AdvanceTo(k * PERIOD)
        sent.append(dut.GetOutputPort(port).Eval(context)[0] - 1.0)
    return np.where(np.array(sent) < 0.0, np.nan, np.array(sent)), dut.statistics(simulator.get_context())


def ticks_of(times):
    return np.round(np.asarray(times) / PERIOD).astype(int)


def test_the_injector_carries_every_port_the_controller_reads_or_drives_with_the_contracts_sizes():
    dut = mut.PortFaultInjector(LinkFaults())
    assert sorted(PORTS) == sorted(READS + DRIVES)
    for name in PORTS:
        size = STATION_INPUTS.get(name, STATION_OUTPUTS.get(name))
        assert dut.GetInputPort(name).size() == size and dut.GetOutputPort(name).size() == size
    assert not dut.HasAnyDirectFeedthrough()


def test_before_the_first_message_each_port_gives_what_its_receiver_gives_before_one():
    dut = mut.PortFaultInjector(LinkFaults())
    context = dut.CreateDefaultContext()
    assert dut.GetOutputPort("perception.target_id").Eval(context)[0] == NO_TARGET
    assert np.all(np.isnan(dut.GetOutputPort("base.goal").Eval(context)))
    assert dut.GetOutputPort("perception.X_RT").Eval(context).IsExactlyIdentity()
    for name in STATUS_VALID + ("arm.velocity_commanded", "base.wheel_velocity_commanded", "arm.position_measured"):
        assert not np.any(dut.GetOutputPort(name).Eval(context))


def test_a_zero_delay_link_adds_one_tick_and_a_delay_of_two_ticks_adds_two():
    sent, _ = received(LinkFaults(), 50)
    assert np.allclose(np.arange(1, 50) * PERIOD - sent[1:], PERIOD)
    sent, _ = received(LinkFaults(delay=0.02), 50)
    assert np.isnan(sent[:2]).all() and np.allclose(np.arange(2, 50) * PERIOD - sent[2:], 0.02)


def test_with_field_faults_the_rates_are_those_configured_and_time_never_goes_back():
    faults = LinkFaults(**FIELD_FAULTS, seed=3)
    sent, statistics = received(faults, 2000)
    assert set(statistics) == set(mut.CHANNELS)
    for channel, counts in statistics.items():
        assert counts["sent"] == 1999  # the reads at ticks 0..1999 come before the tick at 1999
        assert 0.08 < counts["lost"] / counts["sent"] < 0.12, (channel, counts)
        assert 0.035 < counts["duplicated"] / counts["sent"] < 0.065, (channel, counts)
        assert 0.035 < counts["reordered"] / counts["sent"] < 0.065, (channel, counts)
    held = sent[~np.isnan(sent)]
    # A receiver keeps the newest message: an older one arriving late, or a duplicate, changes nothing.
    assert np.all(np.diff(held) >= 0.0)
    # Messages seen at the tick they first arrive: 20 +- 10 ms late, rounded up to a tick.
    now = np.arange(sent.size) * PERIOD
    first = np.concatenate([[True], np.diff(sent) > 0])[~np.isnan(sent)]
    lag = (now[~np.isnan(sent)] - held)[first]
    assert lag.min() >= 0.02 - 1e-9 and lag.max() <= 0.04 + 1e-9  # 0.04: a reordered message (+10 ms)
    assert 0.023 < lag.mean() < 0.028, lag.mean()


def lost_ticks(faults, ticks=2000):
    """The ticks whose message never reached the receiver (no delay: each one that does is held a tick later)."""
    sent, statistics = received(faults, ticks)
    lost = np.array(sorted(set(range(ticks - 1)) - set(ticks_of(sent[~np.isnan(sent)]))))
    assert lost.size == statistics["AGRIQ_PERCEPTION_REQUEST"]["lost"]  # the statistics count what happened
    return lost


def test_random_loss_and_bursts_drop_what_was_configured_in_runs_of_up_to_three():
    lost = lost_ticks(LinkFaults(loss=0.1, seed=4))
    assert 0.085 < lost.size / 1999 < 0.115
    runs = np.array([len(run) for run in np.split(lost, np.flatnonzero(np.diff(lost) > 1) + 1)])
    assert np.mean(runs == 1) > 0.85  # independent losses: mostly one at a time
    lost = lost_ticks(LinkFaults(burst=0.05, burst_ticks=3, seed=4))
    runs = np.array([len(run) for run in np.split(lost, np.flatnonzero(np.diff(lost) > 1) + 1)])
    assert {1, 2, 3} <= set(runs.tolist()) and np.mean(runs <= 3) > 0.95  # longer: a burst right after one
    assert 1.8 < runs.mean() < 2.3, runs.mean()


def test_a_reordered_message_is_overtaken_and_discarded_and_a_duplicate_is_never_taken_twice():
    # No jitter (which reorders too): a reordered message is 15 ms late, the next one (if on time) overtakes it.
    faults = LinkFaults(delay=0.02, reorder=0.2, reorder_lag=0.015, duplicate=0.2, seed=5)
    sent, statistics = received(faults, 2000)
    counts = statistics["AGRIQ_PERCEPTION_REQUEST"]
    assert counts["lost"] == 0 and counts["reordered"] > 300 and counts["duplicated"] > 300
    overtaken = set(range(1995)) - set(ticks_of(sent[~np.isnan(sent)]))  # the last few may be in flight
    assert 0.7 * counts["reordered"] < len(overtaken) <= counts["reordered"]  # never held: a newer one came first
    assert np.all(np.diff(sent[~np.isnan(sent)]) >= 0.0)


OUTAGE = (0.1, 1.0)  # no message sent in it; the last one before is sent (and, no delay, received) at 0.09


@pytest.mark.parametrize("duplicate", [0.0, 1.0])
def test_when_messages_stop_each_side_does_what_the_real_receivers_do(duplicate):
    simulator, dut, context = link(LinkFaults(outages=(OUTAGE,), duplicate=duplicate))

    def at(t, name):  # what the receiving side holds at t (before the injector's tick at t)
        if simulator.get_context().get_time() < t:
            simulator.AdvanceTo(t)
        value = dut.GetOutputPort(name).Eval(context)
        return value.translation()[0] if name == "perception.X_RT" else value[0]

    # The Kinova stops 50 ms after the last command (a duplicate of it, 10 ms later, refreshes nothing) ...
    assert at(0.14, "arm.velocity_commanded") == pytest.approx(1.09)
    assert at(0.14, "arm.status_valid") == 1.0 and at(0.14, "base.status_valid") == 1.0
    assert at(0.15, "arm.velocity_commanded") == 0.0
    # ... and the controller's statuses are stale then.
    assert at(0.15, "arm.status_valid") == 0.0 and at(0.15, "base.status_valid") == 0.0
    # The base firmware stops wheels and pitch 100 ms after the last command.
    assert at(0.19, "base.wheel_velocity_commanded") == pytest.approx(1.09)
    assert at(0.19, "base.pitch_rate_commanded") == pytest.approx(1.09)
    assert at(0.20, "base.wheel_velocity_commanded") == 0.0 and at(0.20, "base.pitch_rate_commanded") == 0.0
    # Everything else holds the last message, as its receiver does.
    for name in ("arm.position_commanded", "arm.position_measured", "base.pitch_measured", "perception.request",
                 "perception.target_id", "perception.X_RT", "safety.estop", "base.goal"):
        assert at(0.9, name) == pytest.approx(1.09), name
    # The link back: the first message after the outage is there one tick later.
    assert at(1.01, "arm.velocity_commanded") == pytest.approx(2.0)
    assert at(1.01, "arm.status_valid") == 1.0 and at(1.01, "base.wheel_velocity_commanded") == pytest.approx(2.0)


def test_one_seed_gives_one_sequence_of_faults():
    faults = LinkFaults(**FIELD_FAULTS, seed=7)
    first, statistics = received(faults, 500, "arm.position_measured")
    again, statistics_again = received(faults, 500, "arm.position_measured")
    other, statistics_other = received(LinkFaults(**FIELD_FAULTS, seed=8), 500, "arm.position_measured")
    assert np.array_equal(first, again, equal_nan=True) and statistics == statistics_again
    assert not np.array_equal(first, other, equal_nan=True) and statistics != statistics_other


@pytest.mark.parametrize("kwargs, message", [
    (dict(faults={"loss": 0.1}), r"faults: expected a LinkFaults, received \{'loss': 0.1\}"),
    (dict(period=0.0), r"period: expected a finite time > 0 s, received 0.0"),
    (dict(period=float("nan")), r"period: expected a finite time > 0 s, received nan"),
    (dict(period="0.01"), r"period: expected a finite time > 0 s, received '0.01'"),
    (dict(period=True), r"period: expected a finite time > 0 s, received True"),
])
def test_bad_arguments_are_refused_with_what_was_expected_and_received(kwargs, message):
    with pytest.raises(ValueError, match=message):
        mut.PortFaultInjector(**{"faults": LinkFaults(), **kwargs})


@pytest.mark.parametrize("kwargs, message", [
    (dict(loss=1.5), r"loss: expected a probability in \[0, 1\], received 1.5"),
    (dict(delay=0.01, jitter=0.02), r"jitter: expected at most delay \(0.01 s\), received 0.02"),
    (dict(delay=-0.01), r"delay: expected a finite time >= 0 s, received -0.01"),
    (dict(outages=((2.0, 1.0),)), r"outages: expected \(start, end\) windows with start < end, received \(2.0, 1.0\)"),
    (dict(burst_ticks=0), r"burst_ticks: expected an integer >= 1, received 0"),
])
def test_bad_link_faults_are_refused_with_what_was_expected_and_received(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LinkFaults(**kwargs)


def test_make_simulation_refuses_faults_that_are_not_link_faults():
    with pytest.raises(ValueError, match=r"faults: expected a LinkFaults, received 0.1"):
        MakeSimulation(load_scenario(scenario_name="Kinematic"), [], faults=0.1)


def run(faults, targets, seconds):
    """The task on the kinematic station through a PortFaultInjector, sampled every 50 ms."""
    scenario = load_scenario(scenario_name="Kinematic", scenario_text=f"{{task: {{targets: [{', '.join(targets)}]}}}}")
    names, poses = vineyard_grasp_poses()
    built = MakeSimulation(scenario, [poses[names.index(t)] for t in targets], faults=faults)
    diagram = built.diagram
    assert built.fault_injector is not None
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    arm = built.controller.arm_trajectory
    arm_context = arm.GetMyContextFromRoot(context)
    samples = []
    while context.get_time() < seconds:
        simulator.AdvanceTo(context.get_time() + 0.05)
        q = np.array(diagram.GetOutputPort("state.q").Eval(context))
        phase = Phase(int(diagram.GetOutputPort("phase").Eval(context)[0]))
        samples.append(dict(time=context.get_time(), phase=phase, q=q,
                            path=path_error(arm.move(arm_context), q[5:], jaco2.forward_kinematics(q[5:])[:3, 3]),
                            stopped=diagram.GetOutputPort("safety.stopped").Eval(context)[0],
                            reasons=diagram.GetOutputPort("safety.reasons").Eval(context)))
        if phase == Phase.DONE:
            break
    return built, context, samples


@pytest.mark.slow
def test_with_field_faults_on_the_direct_wiring_the_task_completes_within_1_cm_rms():
    built, context, samples = run(LinkFaults(**FIELD_FAULTS, seed=11), TARGETS, 60.0 * len(TARGETS))
    diagram = built.diagram
    assert samples[-1]["phase"] == Phase.DONE
    for name, outcome in zip(TARGETS, diagram.GetOutputPort("report").Eval(context)):
        assert outcome.placed or (name == "grape_5" and outcome.reason.startswith("infeasible:")), outcome.reason
    path = np.array([s["path"] for s in samples if s["phase"] in ARM_MOVES])
    rms = float(np.sqrt(np.mean(path ** 2)))
    assert path.size > 100
    assert rms <= 0.01, f"arm path error {1e3 * rms:.2f} mm RMS over {path.size} samples (max {1e3 * path.max():.1f})"
    print(f"direct wiring, {len(TARGETS)} targets: arm path error {1e3 * rms:.2f} mm RMS over {path.size} samples")
    jaco = built.fault_injector.statistics(context)["KINOVA_JACO_COMMAND"]
    assert 0.07 < jaco["lost"] / jaco["sent"] < 0.13 and jaco["duplicated"] > 0 and jaco["reordered"] > 0


@pytest.mark.slow
def test_with_the_link_down_beyond_the_watchdogs_the_robot_stops_says_why_and_then_completes():
    outages = {(2.0, 3.0): (Phase.MOVE_BASE,), (9.0, 10.0): ARM_MOVES}  # while the base, then the arm, moves
    built, context, samples = run(LinkFaults(outages=tuple(outages), seed=12), ["grape_0"], 60.0)
    diagram = built.diagram
    for (start, end), phases in outages.items():
        during = [s for s in samples if start + 0.15 <= s["time"] <= end]
        assert during and all(s["phase"] in phases for s in during)
        # The station stops on its own (the Kinova 50 ms, the base 100 ms after the last command): nothing moves.
        q = np.array([s["q"] for s in during])
        assert np.max(np.abs(q - q[0])) < 1e-9
        # The controller saw both statuses go stale, stopped, and says so.
        for s in during:
            assert s["stopped"] == 1.0
            assert "arm status not valid (none yet, or stale)" in s["reasons"], s["reasons"]
            assert "base status not valid (none yet, or stale)" in s["reasons"], s["reasons"]
        # Before the outage both moved.
        before = [s["q"] for s in samples if start - 0.5 <= s["time"] <= start]
        assert np.max(np.abs(np.diff(before, axis=0))) > 1e-4
    # The link back, the moves resume from where they were held, and the task completes.
    assert samples[-1]["phase"] == Phase.DONE and diagram.GetOutputPort("report").Eval(context)[0].placed
