"""The arm's moves tick by tick (agriq_drake.planning.arm_moves) on plain values, with no Diagram."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from agriq_drake.params import load_robot_parameters
from agriq_drake.planning import arm_moves as mut
from agriq_drake.planning.arm_moves import Activity, ArmInputs, ArmLimits, Reference

_ARM = load_robot_parameters().arm
_LOWER, _UPPER = (np.asarray(x, dtype=float) for x in _ARM.position_limits_rad())
SPEED = np.asarray(_ARM.speed_limits_rad_per_s(), dtype=float)
Q_HOME = np.radians([0.0, 180.0, 180.0, 90.0, 0.0, 180.0, 0.0])
Q_GOAL = Q_HOME + np.radians([10.0, -10.0, 5.0, 10.0, -20.0, 15.0, 30.0])
PERIOD = 0.01


def limits(gain=0.0):
    return ArmLimits(SPEED, np.ones(7), _LOWER, _UPPER, ~np.isfinite(_LOWER), gain)


def inputs(measured=Q_HOME, goal=Q_GOAL, goal_valid=True, status_valid=True, stopped=False):
    return ArmInputs(np.asarray(measured, dtype=float), np.asarray(goal, dtype=float), goal_valid, status_valid,
                     stopped)


def held(position=Q_HOME):
    return Reference(np.asarray(position, dtype=float), np.zeros(7), True, False)


def test_the_hold_is_latched_only_from_a_valid_finite_measurement():
    reference, activity = mut.latch(held(np.zeros(7)), Activity(), inputs(status_valid=False))
    np.testing.assert_array_equal(reference.position, np.zeros(7))
    assert not activity.latched and reference.done
    reference, activity = mut.update(limits(), reference, activity, inputs(measured=np.full(7, np.nan)), 0.01)
    assert not activity.latched
    reference, activity = mut.update(limits(), reference, activity, inputs(goal_valid=False), 0.02)
    assert activity.latched and activity.move is None
    np.testing.assert_array_equal(reference.position, Q_HOME)


def test_a_goal_is_followed_to_its_end_and_arrives_only_once_measured_there():
    lim = limits(gain=5.0)
    reference, activity = held(), Activity(latched=True)
    reference, activity = mut.update(lim, reference, activity, inputs(), 1.0)
    move = activity.move
    assert activity.start_time == 1.0 and not reference.done and reference.closing
    np.testing.assert_array_equal(reference.position, move.position(0.0))
    t = 1.0 + move.duration / 2
    reference, activity = mut.update(lim, reference, activity, inputs(), t)
    np.testing.assert_array_equal(reference.velocity, move.velocity(t - 1.0))
    assert np.any(reference.velocity)
    end = 1.0 + move.duration
    reference, _ = mut.update(lim, reference, activity, inputs(), end)  # the arm still at home
    assert not reference.done and not np.any(reference.velocity)
    np.testing.assert_array_equal(reference.position, move.q_end)
    near = move.q_end + mut.ARRIVAL_TOLERANCE / 2
    reference, _ = mut.update(lim, reference, activity, inputs(measured=near), end + PERIOD)
    assert reference.done


def test_a_goal_outside_the_limits_is_refused_once_and_the_hold_goes_on():
    bad = Q_GOAL.copy()
    bad[1] = _UPPER[1] + 0.1
    reference, activity = mut.update(limits(), held(), Activity(latched=True), inputs(goal=bad), 0.01)
    assert activity.move is None and "joint 2" in activity.refusal
    np.testing.assert_array_equal(activity.refused, bad)
    again, still = mut.update(limits(), reference, activity, inputs(goal=bad), 0.02)
    assert still is activity  # the same refused goal is not tried again
    np.testing.assert_array_equal(again.position, Q_HOME)


def test_a_stop_interrupts_the_move_and_the_move_restarts_from_rest_at_the_measured_position():
    reference, activity = mut.update(limits(), held(), Activity(latched=True), inputs(), 0.0)
    q_end = activity.move.q_end
    reference, activity = mut.update(limits(), reference, activity, inputs(), 0.5)
    stopped, activity = mut.update(limits(), reference, activity, inputs(stopped=True), 0.51)
    assert activity.interrupted and not np.any(stopped.velocity) and not stopped.closing
    np.testing.assert_array_equal(stopped.position, reference.position)
    measured = reference.position + 0.001
    resumed, activity = mut.update(limits(), stopped, activity, inputs(measured=measured), 2.0)
    assert not activity.interrupted and activity.start_time == 2.0
    np.testing.assert_array_equal(activity.move.q_start, measured)
    np.testing.assert_array_equal(activity.move.q_end, q_end)
    np.testing.assert_array_equal(resumed.velocity, np.zeros(7))  # from rest


def test_the_velocity_command_closes_on_the_reference_within_the_speed_limits():
    reference = Reference(Q_HOME, np.full(7, 0.1), False, True)
    np.testing.assert_array_equal(mut.velocity_command(limits(), reference, Q_HOME + 1.0), reference.velocity)
    np.testing.assert_allclose(mut.velocity_command(limits(5.0), reference, Q_HOME + 0.01), 0.1 - 0.05)
    np.testing.assert_array_equal(mut.velocity_command(limits(5.0), reference, Q_HOME - 10.0), SPEED)
    np.testing.assert_array_equal(mut.velocity_command(limits(5.0), reference._replace(closing=False), Q_HOME - 10.0),
                                  reference.velocity)
    np.testing.assert_array_equal(mut.velocity_command(limits(5.0), reference, np.full(7, np.nan)),
                                  reference.velocity)


ANGLES = st.lists(st.floats(-0.5, 0.5), min_size=7, max_size=7).map(np.array)


@settings(max_examples=100)
@given(goals=st.lists(st.tuples(ANGLES, st.booleans(), st.booleans(), ANGLES), min_size=1, max_size=40),
       gain=st.sampled_from([0.0, 5.0]))
def test_any_sequence_of_goals_keeps_the_reference_within_the_limits(goals, gain):
    lim = limits(gain)
    reference, activity = held(), Activity(latched=True)
    time = 0.0
    for offset, goal_valid, stopped, noise in goals:
        time += 0.25
        measured = reference.position + 0.01 * noise
        reference, activity = mut.update(lim, reference, activity,
                                         inputs(measured, Q_HOME + offset, goal_valid, True, stopped), time)
        assert np.all(np.abs(reference.velocity) <= SPEED + 1e-12)
        assert np.all(np.abs(mut.velocity_command(lim, reference, measured)) <= SPEED + 1e-12)
        assert np.all((reference.position >= _LOWER - 1e-12) & (reference.position <= _UPPER + 1e-12))
        assert not (reference.done and activity.move is not None and time - activity.start_time
                    < activity.move.duration)  # never arrived before the move's end
