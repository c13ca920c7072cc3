"""ArmTrajectory: hold before a goal, a limited move at 100 Hz, done 0 -> 1."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from agriq_drake.params import load_robot_parameters
from agriq_drake.systems import arm_trajectory as mut

DEG = np.pi / 180.0
Q_MEASURED = np.array([10.0, 180.0, 5.0, 180.0, 0.0, 180.0, 0.0]) * DEG
Q_GOAL = np.array([40.0, 150.0, -60.0, 120.0, 20.0, 200.0, 15.0]) * DEG
PERIOD = 0.01
PARAMS = load_robot_parameters()


def make(go=0.0, goal=Q_GOAL, **kwargs):
    dut = mut.ArmTrajectory(parameters=PARAMS, **kwargs)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("arm.position_measured").FixValue(context, Q_MEASURED)
    dut.GetInputPort("arm.goal").FixValue(context, goal)
    dut.GetInputPort("arm.goal_valid").FixValue(context, [go])
    simulator = Simulator(dut, context)
    simulator.Initialize()
    return dut, context, simulator


def outputs(dut, context):
    return (dut.GetOutputPort("arm.position_requested").Eval(context),
            dut.GetOutputPort("arm.velocity_requested").Eval(context),
            dut.GetOutputPort("arm.arrived").Eval(context)[0])


def test_ports_and_defaults():
    dut = mut.ArmTrajectory(parameters=PARAMS)
    assert [dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())] == [
        "arm.position_measured", "arm.goal", "arm.goal_valid", "arm.status_valid", "safety.stopped_last_tick"]
    assert [dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())] == [
        "arm.position_requested", "arm.velocity_requested", "arm.arrived"]
    assert all(dut.get_output_port(i).size() == n for i, n in enumerate((7, 7, 1)))
    np.testing.assert_allclose(dut.speed_limits, [36 * DEG] * 4 + [48 * DEG] * 3)
    np.testing.assert_array_equal(dut.acceleration_limits, np.full(7, mut.DEFAULT_ACCELERATION_LIMIT))
    # Only the velocity command reads an input when it is evaluated: the measured position, for the
    # position gain's correction.
    assert [(i, o) for i in range(5) for o in range(3) if dut.HasDirectFeedthrough(i, o)] == [(0, 1)]


def test_hold_before_any_goal_is_the_latched_measurement():
    dut, context, simulator = make(go=0.0)
    q, v, done = outputs(dut, context)
    np.testing.assert_array_equal(q, Q_MEASURED)
    np.testing.assert_array_equal(v, np.zeros(7))
    assert done == 1.0
    # the latch happened once: a later measurement does not move the hold
    dut.GetInputPort("arm.position_measured").FixValue(context, Q_MEASURED + 0.1)
    simulator.AdvanceTo(0.1)
    q, v, done = outputs(dut, context)
    np.testing.assert_array_equal(q, Q_MEASURED)
    assert done == 1.0 and dut.move(context) is None


def test_nothing_is_latched_or_moved_before_the_status_is_valid():
    dut = mut.ArmTrajectory(parameters=PARAMS)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("arm.position_measured").FixValue(context, np.zeros(7))  # a placeholder, not a reading
    dut.GetInputPort("arm.goal").FixValue(context, Q_GOAL)
    dut.GetInputPort("arm.goal_valid").FixValue(context, [1.0])
    dut.GetInputPort("arm.status_valid").FixValue(context, [0.0])
    simulator = Simulator(dut, context)
    simulator.Initialize()
    simulator.AdvanceTo(0.5)
    q, v, done = outputs(dut, context)
    np.testing.assert_array_equal(v, np.zeros(7))
    assert dut.move(context) is None  # the goal waits
    # The first valid status is latched, and only then does the goal start a move.
    dut.GetInputPort("arm.position_measured").FixValue(context, Q_MEASURED)
    dut.GetInputPort("arm.status_valid").FixValue(context, [1.0])
    simulator.AdvanceTo(0.5 + PERIOD)
    np.testing.assert_array_equal(outputs(dut, context)[0], Q_MEASURED)
    simulator.AdvanceTo(0.5 + 3 * PERIOD)
    move = dut.move(context)
    assert move is not None
    np.testing.assert_array_equal(move.q_start, Q_MEASURED)


def test_a_goal_is_reached_within_the_speed_limits_at_every_sample():
    dut, context, simulator = make(go=1.0)
    simulator.AdvanceTo(PERIOD / 2)  # the update at t = 0 accepts the goal
    move = dut.move(context)
    assert move is not None and move.duration > 1.0
    np.testing.assert_array_equal(move.q_start, Q_MEASURED)
    done_trace, q_trace = [], []
    steps = int(np.ceil((move.duration + 0.2) / PERIOD))
    for k in range(steps):
        simulator.AdvanceTo(PERIOD / 2 + k * PERIOD)
        q, v, done = outputs(dut, context)
        assert np.all(np.abs(v) <= dut.speed_limits + 1e-12), f"at t = {context.get_time()}"
        done_trace.append(done)
        q_trace.append(q.copy())
    np.testing.assert_array_equal(q_trace[-1], Q_GOAL)
    np.testing.assert_array_equal(outputs(dut, context)[1], np.zeros(7))
    # done: 0 while moving, then 1 for good
    first_done = done_trace.index(1.0)
    assert first_done > 0 and done_trace[0] == 0.0 and all(done_trace[first_done:])
    assert first_done * PERIOD == pytest.approx(move.duration, abs=2 * PERIOD)
    # the commanded positions step by no more than the speed limits allow
    steps_taken = np.abs(np.diff(q_trace, axis=0))
    assert np.all(steps_taken <= dut.speed_limits * PERIOD + 1e-12)


def test_a_new_goal_restarts_from_the_measured_position():
    dut, context, simulator = make(go=1.0)
    simulator.AdvanceTo(0.5)
    first = dut.move(context)
    q_measured_now = Q_MEASURED + 0.01
    dut.GetInputPort("arm.position_measured").FixValue(context, q_measured_now)
    second_goal = Q_MEASURED.copy()
    dut.GetInputPort("arm.goal").FixValue(context, second_goal)
    simulator.AdvanceTo(0.515)
    second = dut.move(context)
    assert second is not first
    np.testing.assert_array_equal(second.q_start, q_measured_now)
    np.testing.assert_array_equal(second.q_end, second_goal)
    assert outputs(dut, context)[2] == 0.0


def test_a_goal_outside_the_limits_or_not_finite_is_refused_and_the_hold_goes_on():
    goal = Q_GOAL.copy()
    goal[1] = 10.0 * DEG  # joint 2 lives in [47, 313] deg
    dut, context, simulator = make(go=1.0, goal=goal)
    held = outputs(dut, context)[0].copy()
    simulator.AdvanceTo(5 * PERIOD)  # no exception out of the loop
    assert dut.move(context) is None
    assert "arm.goal: joint 2 at 0.174533 rad is outside its limits" in dut.refusal(context)
    position, velocity, done = outputs(dut, context)
    np.testing.assert_array_equal(position, held)
    assert np.all(velocity == 0.0) and done == 1.0
    bad = Q_GOAL.copy()
    bad[3] = np.nan
    dut.GetInputPort("arm.goal").FixValue(context, bad)
    simulator.AdvanceTo(7 * PERIOD)
    assert "arm.goal: expected finite joint angles" in dut.refusal(context) and dut.move(context) is None
    # a valid goal afterwards starts a move
    dut.GetInputPort("arm.goal").FixValue(context, Q_GOAL)
    simulator.AdvanceTo(9 * PERIOD)
    assert dut.move(context) is not None


@pytest.mark.parametrize("kwargs, match", [
    (dict(period=0.0), "period: expected a finite time > 0 s"),
    (dict(acceleration_limits=[1.0] * 6), r"acceleration_limits: expected a scalar or shape \(7,\)"),
    (dict(acceleration_limits=0.0), "acceleration_limits: expected finite limits > 0"),
])
def test_constructor_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        mut.ArmTrajectory(parameters=PARAMS, **kwargs)


def test_a_position_gain_closes_the_velocity_command_on_the_path():
    dut = mut.ArmTrajectory(parameters=PARAMS, position_gain=5.0)
    context = dut.CreateDefaultContext()
    held = Q_GOAL.copy()
    dut.GetInputPort("arm.position_measured").FixValue(context, held)
    dut.GetInputPort("arm.goal").FixValue(context, Q_GOAL)
    dut.GetInputPort("arm.goal_valid").FixValue(context, [0.0])
    simulator = Simulator(dut, context)
    simulator.Initialize()
    lagging = held - 0.01  # the arm slipped 0.01 rad behind on every joint
    dut.GetInputPort("arm.position_measured").FixValue(context, lagging)
    simulator.AdvanceTo(PERIOD)
    velocity = dut.GetOutputPort("arm.velocity_requested").Eval(context)
    np.testing.assert_allclose(velocity, 5.0 * 0.01)
    # The correction reads the measurement of the instant the command is read, not the last update's.
    dut.GetInputPort("arm.position_measured").FixValue(context, held + 0.02)
    np.testing.assert_allclose(dut.GetOutputPort("arm.velocity_requested").Eval(context), -5.0 * 0.02)
    dut.GetInputPort("arm.position_measured").FixValue(context, held - 1.0)  # far behind: speed limits bind
    simulator.AdvanceTo(2 * PERIOD)
    np.testing.assert_allclose(dut.GetOutputPort("arm.velocity_requested").Eval(context), dut.speed_limits)
    dut.GetInputPort("arm.position_measured").FixValue(context, np.full(7, np.nan))  # no usable measurement
    np.testing.assert_array_equal(dut.GetOutputPort("arm.velocity_requested").Eval(context), 0.0)
    with pytest.raises(ValueError, match=r"position_gain: expected a finite gain >= 0 \(1/s\), received -1.0"):
        mut.ArmTrajectory(parameters=PARAMS, position_gain=-1.0)


def test_with_a_position_gain_done_waits_for_the_measured_arm_to_arrive():
    dut, context, simulator = make(go=1.0, position_gain=5.0)
    simulator.AdvanceTo(0.02)
    move = dut.move(context)
    simulator.AdvanceTo(move.duration + 0.2)  # the profile is over, but the arm (measured) has not moved
    assert outputs(dut, context)[2] == 0.0
    dut.GetInputPort("arm.position_measured").FixValue(context, move.q_end + mut.ARRIVAL_TOLERANCE / 2)
    simulator.AdvanceTo(move.duration + 0.3)
    assert outputs(dut, context)[2] == 1.0


def test_a_safety_stop_interrupts_the_move_and_it_restarts_from_rest_where_the_arm_is():
    dut, context, simulator = make(go=1.0)
    dut.GetInputPort("safety.stopped_last_tick").FixValue(context, [0.0])
    simulator.AdvanceTo(0.5)
    first = dut.move(context)
    held = np.array(outputs(dut, context)[0])
    assert np.max(np.abs(outputs(dut, context)[1])) > 0.1  # moving when the stop comes
    dut.GetInputPort("safety.stopped_last_tick").FixValue(context, [1.0])
    simulator.AdvanceTo(1.5)
    q, v, done = outputs(dut, context)
    np.testing.assert_allclose(q, held, atol=1e-12)  # the reference did not run on
    assert not np.any(v) and done == 0.0
    # The arm stood where it was held; the stop ends.
    dut.GetInputPort("arm.position_measured").FixValue(context, held)
    dut.GetInputPort("safety.stopped_last_tick").FixValue(context, [0.0])
    simulator.AdvanceTo(1.6)
    q, v, _ = outputs(dut, context)
    again = dut.move(context)
    np.testing.assert_allclose(again.q_start, held, atol=1e-12)  # from where the arm is ...
    np.testing.assert_allclose(again.q_end, first.q_end, atol=1e-12)  # ... to the same end
    # From rest, within the move's own acceleration (0.1 s of it), not at the old profile's speed.
    assert np.any(v) and np.all(np.abs(v) <= dut.acceleration_limits * 0.1 + 1e-9)
    # Along the straight line from the held pose to the end.
    direction = (first.q_end - held) / np.linalg.norm(first.q_end - held)
    offset = (q - held) - ((q - held) @ direction) * direction
    assert np.linalg.norm(offset) < 1e-9
    assert np.all(np.abs(q - held) <= dut.speed_limits * 0.1 + 1e-9)
