"""JointMove: limits, synchronization, endpoints, the short way round, validation."""

import numpy as np
import pytest

from agriq_drake.params import load_robot_parameters
from agriq_drake.planning import trajectories as mut

ARM = load_robot_parameters().arm
SPEED = np.array(ARM.speed_limits_rad_per_s())
ACCELERATION = np.full(7, 1.0)
CONTINUOUS = ~np.isfinite(np.array(ARM.position_limits_rad()[0]))
DEG = np.pi / 180.0
Q_START = np.array([0.0, 180.0, 0.0, 180.0, 0.0, 180.0, 0.0]) * DEG
Q_GOAL = np.array([40.0, 150.0, -90.0, 100.0, 20.0, 200.0, 5.0]) * DEG


def dense(move, count=20001):
    return np.linspace(0.0, move.duration, count)


@pytest.mark.parametrize("q_goal", [Q_GOAL, Q_START + 1e-3 * np.arange(7)], ids=["trapezoid", "triangle"])
def test_limits_hold_on_a_dense_sample(q_goal):
    move = mut.JointMove(Q_START, q_goal, SPEED, ACCELERATION, CONTINUOUS)
    t = dense(move)
    assert np.all(np.abs(move.velocity(t)) <= SPEED + 1e-12)
    assert np.all(np.abs(move.acceleration(t)) <= ACCELERATION + 1e-9)
    # some joint reaches a limit: the move is not needlessly slow
    peak_v = np.max(np.abs(move.velocity(t)) / SPEED)
    peak_a = np.max(np.abs(move.acceleration(t)) / ACCELERATION)
    assert max(peak_v, peak_a) == pytest.approx(1.0)


def test_position_is_continuous_and_consistent_with_velocity():
    move = mut.JointMove(Q_START, Q_GOAL, SPEED, ACCELERATION, CONTINUOUS)
    t = dense(move)
    q, v = move.position(t), move.velocity(t)
    dt = t[1] - t[0]
    steps = np.abs(np.diff(q, axis=0))
    assert np.all(steps <= SPEED * dt + 1e-12)
    # trapezoid rule of the velocity reproduces the position
    integrated = q[0] + np.concatenate([np.zeros((1, 7)), np.cumsum(0.5 * (v[1:] + v[:-1]) * dt, axis=0)])
    np.testing.assert_allclose(integrated, q, atol=1e-6)


def test_endpoints_are_exact_and_at_rest_and_times_are_clamped():
    move = mut.JointMove(Q_START, Q_GOAL, SPEED, ACCELERATION, CONTINUOUS)
    np.testing.assert_array_equal(move.position(0.0), Q_START)
    np.testing.assert_array_equal(move.position(move.duration), Q_GOAL)
    np.testing.assert_array_equal(move.position(move.duration + 5.0), Q_GOAL)
    np.testing.assert_array_equal(move.position(-1.0), Q_START)
    np.testing.assert_array_equal(move.velocity([-1.0, 0.0, move.duration, 1e3]), np.zeros((4, 7)))
    assert move.position(np.zeros((3, 2))).shape == (3, 2, 7)


def test_all_joints_start_and_end_together():
    move = mut.JointMove(Q_START, Q_GOAL, SPEED, ACCELERATION, CONTINUOUS)
    t = dense(move)
    moving = np.abs(move.velocity(t)) > 0.0
    # every joint that moves is moving at every interior instant
    assert np.all(moving[1:-1])
    # slowest joint alone sets the duration: no joint's own optimal time exceeds it
    distance = np.abs(Q_GOAL - Q_START)
    own = np.where(distance >= SPEED**2 / ACCELERATION, distance / SPEED + SPEED / ACCELERATION,
                   2.0 * np.sqrt(distance / ACCELERATION))
    assert move.duration >= own.max() - 1e-12
    # ... and joint-space path is a straight line
    s = (move.position(t) - Q_START) / (Q_GOAL - Q_START)
    np.testing.assert_allclose(s, s[:, :1].repeat(7, axis=1), atol=1e-12)


def test_single_joint_time_optimal_duration():
    assert mut.JointMove([0.0], [1.0], [0.5], [1.0]).duration == pytest.approx(2.5)
    assert mut.JointMove([0.0], [-0.25], [0.5], [1.0]).duration == pytest.approx(1.0)  # triangle


def test_continuous_joints_go_the_short_way_round():
    q_start = Q_START.copy()
    q_goal = Q_START.copy()
    q_start[0], q_goal[0] = 350.0 * DEG, 10.0 * DEG  # joint 1 continuous: +20 deg, not -340
    q_start[2], q_goal[2] = -170.0 * DEG, 170.0 * DEG  # joint 3 continuous: -20 deg
    move = mut.JointMove(q_start, q_goal, SPEED, ACCELERATION, CONTINUOUS)
    np.testing.assert_allclose(move.delta[[0, 2]], [20.0 * DEG, -20.0 * DEG], atol=1e-12)
    np.testing.assert_allclose(np.mod(move.q_end - q_goal + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-12)
    np.testing.assert_array_equal(move.position(move.duration), move.q_end)
    literal = mut.JointMove(q_start, q_goal, SPEED, ACCELERATION, CONTINUOUS, short_way_round=False)
    np.testing.assert_array_equal(literal.q_end, q_goal)
    assert literal.duration > move.duration


def test_limited_joints_never_wrap_and_stay_inside_their_limits():
    lower, upper = (np.array(x) for x in ARM.position_limits_rad())
    q_start, q_goal = Q_START.copy(), Q_START.copy()
    q_start[1], q_goal[1] = 50.0 * DEG, 310.0 * DEG  # 260 deg the long way: the only way
    move = mut.JointMove(q_start, q_goal, SPEED, ACCELERATION, CONTINUOUS)
    assert move.delta[1] == pytest.approx(260.0 * DEG)
    q = move.position(dense(move))
    assert np.all((q >= lower) & (q <= upper))


def test_zero_length_move():
    move = mut.JointMove(Q_START, Q_START, SPEED, ACCELERATION, CONTINUOUS)
    assert move.duration == 0.0
    np.testing.assert_array_equal(move.position([0.0, 1.0]), [Q_START, Q_START])
    np.testing.assert_array_equal(move.velocity(1.0), np.zeros(7))
    times, positions, velocities = move.sample(0.01)
    np.testing.assert_array_equal(times, [0.0])
    np.testing.assert_array_equal(positions, [Q_START])


def test_sample_is_periodic_and_ends_on_the_goal():
    move = mut.JointMove(Q_START, Q_GOAL, SPEED, ACCELERATION, CONTINUOUS)
    times, positions, velocities = move.sample(0.01)
    np.testing.assert_allclose(np.diff(times[:-1]), 0.01)
    assert 0.0 < times[-1] - times[-2] <= 0.01 + 1e-12
    assert times[-1] == move.duration
    np.testing.assert_array_equal(positions[-1], Q_GOAL)
    np.testing.assert_array_equal(velocities[[0, -1]], np.zeros((2, 7)))
    assert positions.shape == velocities.shape == (times.size, 7)


@pytest.mark.parametrize("kwargs, match", [
    (dict(q_start=np.zeros(6)), r"q_goal: expected shape \(6,\)"),
    (dict(q_start=np.zeros((2, 7))), r"q_start: expected shape \(n,\)"),
    (dict(q_goal=np.zeros(6)), r"q_goal: expected shape \(7,\)"),
    (dict(q_goal=[0, 0, np.nan, 0, 0, 0, 0]), r"q_goal: expected finite values, received nan at index 2"),
    (dict(q_start="abc"), r"q_start: expected a numeric array"),
    (dict(speed_limits=np.ones(3)), r"speed_limits: expected shape \(7,\)"),
    (dict(speed_limits=[1, 1, 1, 0, 1, 1, 1]), r"speed_limits: expected limits > 0, received 0.0 at index 3"),
    (dict(acceleration_limits=-np.ones(7)), r"acceleration_limits: expected limits > 0"),
    (dict(acceleration_limits=[1, 1, 1, 1, 1, 1, np.inf]), r"acceleration_limits: expected finite"),
    (dict(continuous_mask=np.ones(7)), r"continuous_mask: expected booleans of shape \(7,\)"),
    (dict(continuous_mask=np.ones(6, dtype=bool)), r"continuous_mask: expected booleans"),
])
def test_validation_names_the_argument(kwargs, match):
    arguments = dict(q_start=Q_START, q_goal=Q_GOAL, speed_limits=SPEED, acceleration_limits=ACCELERATION,
                     continuous_mask=CONTINUOUS)
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=match):
        mut.JointMove(**arguments)


def test_sample_and_time_validation():
    move = mut.JointMove(Q_START, Q_GOAL, SPEED, ACCELERATION, CONTINUOUS)
    for period in (0.0, -0.01, np.nan, "0.01"):
        with pytest.raises(ValueError, match="period: expected a finite number of seconds > 0"):
            move.sample(period)
    with pytest.raises(ValueError, match="t: expected times"):
        move.position(np.nan)


def test_one_instant_gives_the_same_bits_as_the_array_path():
    """position(t) and velocity(t) of a float t take a path of their own: it must agree with
    the array path bit for bit, in every piece of the profile and at its switching instants."""
    rng = np.random.default_rng(7)
    for k in range(200):
        q0 = rng.uniform(-3.0, 3.0, 7)
        q1 = q0 if k % 50 == 0 else q0 + rng.uniform(-2.0, 2.0, 7) * (rng.random(7) < 0.8)
        move = mut.JointMove(q0, q1, rng.uniform(0.3, 1.0, 7), rng.uniform(0.5, 2.0, 7), rng.random(7) < 0.3)
        ramp = move._t_accelerate
        times = [*rng.uniform(-0.5, move.duration + 0.5, 30), 0.0, -0.0, ramp, move.duration - ramp, move.duration]
        for t in map(float, times):
            assert move.position(t).tobytes() == move.position(np.array(t)).tobytes()
            assert move.velocity(t).tobytes() == move.velocity(np.array(t)).tobytes()
    with pytest.raises(ValueError, match="NaN"):
        move.position(float("nan"))


def test_a_displacement_too_small_to_bind_a_limit_is_a_zero_length_move_without_overflow():
    import warnings

    q_goal = Q_START.copy()
    q_goal[1] += 1e-310  # subnormal: a limit over it overflows
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        move = mut.JointMove(Q_START, q_goal, SPEED, ACCELERATION, CONTINUOUS)
        assert move.duration == 0.0
        np.testing.assert_array_equal(move.position(np.array([0.0, 1.0]))[-1], move.q_end)
    # Below the threshold on one joint, the others still set the timing.
    q_goal = Q_GOAL.copy()
    q_goal[1] = Q_START[1] + 1e-310
    assert mut.JointMove(Q_START, q_goal, SPEED, ACCELERATION, CONTINUOUS).duration > 0.5
