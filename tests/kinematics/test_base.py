"""Tests of agriq_drake.kinematics.base: G (eq. 11), integration, inverse map."""

import math

import numpy as np
import pytest

from agriq_drake.kinematics import base as mut
from agriq_drake.params import load_robot_parameters

PARAMS = load_robot_parameters()
BASE = mut.default_base()
R, I, B = PARAMS.base.wheel_radius, PARAMS.base.track_width, PARAMS.base.module_distance
DELTA_MAX = PARAMS.base.articulation_limit
GAMMA_LO, GAMMA_HI = PARAMS.pitch.limits


def random_platform(n, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(-np.pi, np.pi, n),
                            rng.uniform(-DELTA_MAX, DELTA_MAX, n), rng.uniform(GAMMA_LO, GAMMA_HI, n)])


def test_G_is_eq_11():
    for q_P in random_platform(20, 0):
        phi1, delta = q_P[2], q_P[3]
        expected = np.array([
            [R * math.cos(phi1) / 2, R * math.cos(phi1) / 2, 0],
            [R * math.sin(phi1) / 2, R * math.sin(phi1) / 2, 0],
            [-R / I, R / I, 0],
            [-R / I - R * math.sin(delta) / (2 * B), R / I - R * math.sin(delta) / (2 * B), 0],
            [0, 0, 1]])
        np.testing.assert_allclose(BASE.G(q_P), expected, atol=1e-15)
    assert BASE.G(random_platform(6, 1).reshape(2, 3, 5)).shape == (2, 3, 5, 3)


def test_front_module_is_a_differential_drive():
    q_P = np.array([1.0, 2.0, 0.3, 0.1, 0.0])
    # equal wheel speeds: straight ahead, no turn
    result = BASE.step(q_P, [2.0, 2.0, 0.0], 1.0)
    np.testing.assert_allclose(result.q_P[:3], [1 + 2 * R * math.cos(0.3), 2 + 2 * R * math.sin(0.3), 0.3], atol=1e-14)
    # opposite wheel speeds: turn on the spot about the origin of {F}
    result = BASE.step(q_P, [-1.0, 1.0, 0.0], 0.5)
    np.testing.assert_allclose(result.q_P[:2], [1.0, 2.0], atol=1e-14)
    assert result.q_P[2] == pytest.approx(0.3 + 2 * R / I * 0.5)


def test_step_follows_the_exact_arc_about_the_instant_centre():
    q_P = np.array([0.5, -0.2, 1.1, 0.0, 0.1])
    u = np.array([2.0, 3.0, 0.05])
    v, w = BASE.front_motion(u)
    centre = q_P[:2] + v / w * np.array([-math.sin(q_P[2]), math.cos(q_P[2])])
    state = q_P
    for _ in range(200):
        state = BASE.step(state, u, 0.01).q_P
        assert np.linalg.norm(state[:2] - centre) == pytest.approx(abs(v / w), abs=1e-12)
    assert state[2] == pytest.approx(q_P[2] + w * 2.0, abs=1e-12)
    assert state[4] == pytest.approx(q_P[4] + 0.05 * 2.0, abs=1e-12)


def _drive(seed, seconds=10.0, dt=0.01):
    rng = np.random.default_rng(seed)
    steps = int(round(seconds / dt))
    # smooth-ish commands within the limits: the articulation stays within range
    u = np.column_stack([rng.uniform(1.0, 4.0, steps), rng.uniform(1.0, 4.0, steps), np.zeros(steps)])
    states, saturated, at_limit = BASE.integrate([0.0, 0.0, 0.0, 0.0, 0.0], u, dt)
    return u, states, saturated, at_limit


def test_integration_keeps_the_towing_constraint_eq_6_over_10_s():
    u, states, saturated, at_limit = _drive(seed=3)
    assert not saturated.any() and not at_limit.any()
    dt, h = 0.01, 1e-3
    worst = 0.0
    for k in range(0, len(u), 25):
        # the back module's lateral velocity, by a 5-point central difference in time
        # inside step k (constant u), must vanish: v2 . j_B = 0 (eq. 6)
        t = 0.5 * dt
        poses = [BASE.back_module_pose(BASE.step(states[k], u[k], t + m * h).q_P) for m in (-2, -1, 1, 2)]
        velocity = (poses[0] - 8 * poses[1] + 8 * poses[2] - poses[3]) / (12 * h)
        phi2 = BASE.back_module_pose(BASE.step(states[k], u[k], t).q_P)[2]
        lateral = -velocity[0] * math.sin(phi2) + velocity[1] * math.cos(phi2)
        worst = max(worst, abs(lateral))
    assert worst < 1e-9


def test_integration_of_delta_is_converged_to_1e_9_over_10_s():
    u, states, _, _ = _drive(seed=4)
    reference = np.array(states[0])
    fine = 10
    for command in u:
        for _ in range(fine):
            reference = BASE.step(reference, command, 0.01 / fine).q_P
    assert abs(reference[3] - states[-1][3]) < 1e-9
    np.testing.assert_allclose(reference[:3], states[-1][:3], atol=1e-9)


def test_out_of_limit_commands_are_clipped_and_reported():
    q_P = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    result = BASE.step(q_P, [10.0, -1.0, 0.5], 0.01)
    np.testing.assert_array_equal(result.saturated, [True, False, True])
    np.testing.assert_allclose(result.u_applied, [PARAMS.base.wheel_speed_limit, -1.0, PARAMS.pitch.rate_limit])
    # the pitch stops at its range and says so
    result = BASE.step([0.0, 0.0, 0.0, 0.0, GAMMA_HI - 1e-4], [0.0, 0.0, 0.1], 0.01)
    assert result.at_limit[1] and result.q_P[4] == GAMMA_HI
    # the articulation stops at its range and says so
    result = BASE.step([0.0, 0.0, 0.0, DELTA_MAX - 1e-4, 0.0], [-6.0, 6.0, 0.0], 0.1)
    assert result.at_limit[0] and result.q_P[3] == DELTA_MAX


def test_wheel_speeds_invert_the_differential_drive():
    speeds = BASE.wheel_speeds([0.5, -0.3, 0.0], [0.2, -0.4, 0.9])
    assert np.all(speeds.scale == 1.0) and list(speeds.limited_by) == ["", "", ""]
    v, w = BASE.front_motion(np.stack([speeds.omega_L, speeds.omega_R, np.zeros(3)], axis=-1))
    np.testing.assert_allclose(v, [0.5, -0.3, 0.0], atol=1e-15)
    np.testing.assert_allclose(w, [0.2, -0.4, 0.9], atol=1e-15)


def test_wheel_speeds_beyond_the_limits_are_scaled_keeping_the_curvature():
    speeds = BASE.wheel_speeds([2.0, 0.1], [0.5, 2.0])
    assert list(speeds.limited_by) == ["wheel speed", "yaw rate"]
    assert np.all(speeds.scale < 1.0)
    wheels = np.stack([speeds.omega_L, speeds.omega_R, np.zeros(2)], axis=-1)
    assert np.abs(wheels[:, :2]).max() <= PARAMS.base.wheel_speed_limit + 1e-12
    v, w = BASE.front_motion(wheels)
    assert abs(w[1]) == pytest.approx(PARAMS.base.yaw_rate_limit)
    np.testing.assert_allclose(w / v, [0.5 / 2.0, 2.0 / 0.1])  # same path curvature


def test_one_request_on_floats_gives_the_array_path_s_numbers_bit_for_bit():
    rng = np.random.default_rng(7)
    speed, yaw_rate = rng.normal(0.0, 2.0, 5000), rng.normal(0.0, 3.0, 5000)  # most beyond a limit
    arrays = BASE.wheel_speeds(speed, yaw_rate)
    pairs = np.array([BASE.wheel_speed_pair(v, w) for v, w in zip(speed, yaw_rate)])
    np.testing.assert_array_equal(pairs, np.column_stack([arrays.omega_L, arrays.omega_R, arrays.scale]))
    assert (arrays.scale < 1.0).sum() > 1000 and (arrays.scale == 1.0).sum() > 100
    with pytest.raises(ValueError, match=r"yaw_rate: expected finite values, received inf"):
        BASE.wheel_speed_pair(0.1, math.inf)


def test_back_module_pose_is_eq_4_and_5():
    q_P = np.array([1.0, 2.0, 0.7, 0.2, 0.0])
    x2, y2, phi2 = BASE.back_module_pose(q_P)
    assert phi2 == pytest.approx(0.5)
    assert (x2, y2) == pytest.approx((1 - B * math.cos(0.5), 2 - B * math.sin(0.5)))


@pytest.mark.parametrize("call, message", [
    (lambda: BASE.G(np.zeros(4)), r"q_P: expected shape \(\.\.\., 5\), received shape \(4,\)"),
    (lambda: BASE.G([0, 0, np.nan, 0, 0]), r"q_P: expected finite coordinates, received nan at index \(2,\)"),
    (lambda: BASE.G([0, 0, 0, 0.8, 0]), r"q_P\[3\] \(delta\): expected within \[-0.698132, 0.698132\] rad, received 0.8"),
    (lambda: BASE.G([0, 0, 0, 0, -0.2]), r"q_P\[4\] \(gamma\): expected within \[-0.0949459, 0.575959\] rad, received -0.2"),
    (lambda: BASE.step(np.zeros(5), [0, 0], 0.01), r"u_P: expected shape \(\.\.\., 3\), received shape \(2,\)"),
    (lambda: BASE.step(np.zeros(5), [0, np.inf, 0], 0.01), r"u_P: expected finite commands, received inf"),
    (lambda: BASE.step(np.zeros(5), [0, 0, 0], 0.0), r"dt: expected a finite duration > 0 s, received 0.0"),
    (lambda: BASE.wheel_speeds(np.nan, 0.0), r"speed: expected finite values, received nan"),
    (lambda: BASE.integrate(np.zeros(5), np.zeros(3), 0.01), r"u_sequence: expected shape \(N, 3\), received shape \(3,\)"),
])
def test_bad_input_is_named(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_drive_straight_is_the_closed_form_of_the_step_integration():
    q_P = np.array([0.3, -1.0, 1.2, 0.3, 0.1])
    for distance in (1.5, -0.4):
        speed = math.copysign(2.0, distance)  # wheel speed, rad/s
        seconds = abs(distance) / (speed / math.copysign(1, distance) * R)
        steps = int(round(seconds / 0.001))
        state = q_P
        for _ in range(steps):
            state = BASE.step(state, [speed, speed, 0.0], seconds / steps).q_P
        np.testing.assert_allclose(BASE.drive_straight(q_P, distance), state, atol=1e-9)
    with pytest.raises(ValueError, match=r"delta after the drive: expected within"):
        BASE.drive_straight([0, 0, 0, 0.6, 0], -2.0)  # reversing folds the base


def test_q_P_dot_is_G_u_and_drive_straight_checks_its_distance():
    q_P = random_platform(4, 7)
    u = np.random.default_rng(8).uniform(-3, 3, (4, 3))
    np.testing.assert_allclose(BASE.q_P_dot(q_P, u), np.einsum("nij,nj->ni", BASE.G(q_P), u))
    with pytest.raises(ValueError, match=r"distance: expected finite lengths \(m\), received"):
        BASE.drive_straight(np.zeros(5), np.nan)


def test_step_without_saturation_integrates_the_command_as_given():
    result = BASE.step(np.zeros(5), [10.0, 10.0, 0.0], 0.1, saturate=False)
    assert not result.saturated.any()
    assert result.q_P[0] == pytest.approx(10.0 * R * 0.1)


def test_one_state_steps_as_the_batched_path_does_to_the_last_bit():
    """step() takes a Python-float path for one state and one command (the control loop's case);
    it must give exactly what the batched numpy path gives, saturation and limits included."""
    model = BASE
    rng = np.random.default_rng(3)
    for n in range(600):
        q = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-7, 7), rng.uniform(-1, 1) * model.articulation_limit,
                      rng.uniform(model.pitch_lower, model.pitch_upper)])
        u = [rng.uniform(-10, 10, 3), np.array([1.0, 1.0, 0.0]) * rng.uniform(-7, 7), np.zeros(3),
             np.array([6.0, -6.0, rng.choice([-1.0, 1.0])])][n % 4]  # any, straight, still, spinning at a limit
        if n % 5 == 0:
            q[3] = rng.choice([-1.0, 1.0]) * model.articulation_limit
        dt, saturate = (0.01, 0.002, 0.1, 1.0)[n % 4], n % 3 != 0
        one, batch = model.step(q, u, dt, saturate=saturate), model.step(q[None], u[None], dt, saturate=saturate)
        for field in ("q_P", "u_applied", "saturated", "at_limit"):
            expected = getattr(batch, field)[0]
            got = getattr(one, field)
            assert got.dtype == expected.dtype and np.array_equal(got, expected), (field, q, u, dt, saturate)
