"""Tests of agriq_drake.kinematics.whole_body: X_OE (eq. 14) and the Jacobians (eq. 15-20).

The comparison with a MultibodyPlant of the whole robot is in test_robot_description.py.
"""

import math

import numpy as np
import pytest

from agriq_drake.kinematics import jaco2
from agriq_drake.kinematics import whole_body as mut
from agriq_drake.kinematics.base import default_base
from agriq_drake.params import load_robot_parameters

PARAMS = load_robot_parameters()
KIN = mut.default_kinematics()
ARM = jaco2.default_model()
DELTA_MAX = PARAMS.base.articulation_limit
GAMMA_LO, GAMMA_HI = PARAMS.pitch.limits


def random_q(n, seed):
    rng = np.random.default_rng(seed)
    platform = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n),
                                rng.uniform(-DELTA_MAX, DELTA_MAX, n), rng.uniform(GAMMA_LO, GAMMA_HI, n)])
    arm = rng.uniform(np.where(ARM.limited, ARM.lower, 0), np.where(ARM.limited, ARM.upper, 2 * np.pi), (n, 7))
    return np.hstack([platform, arm])


def twist_by_central_differences(q, qdot, h=1e-6):
    Xp, Xm, X = mut.X_OE(q + h * qdot), mut.X_OE(q - h * qdot), mut.X_OE(q)
    v = (Xp[:3, 3] - Xm[:3, 3]) / (2 * h)
    S = (Xp[:3, :3] - Xm[:3, :3]) / (2 * h) @ X[:3, :3].T  # eq. 18
    return np.concatenate([v, [S[2, 1], S[0, 2], S[1, 0]]])  # eq. 16-17


def test_arm_base_sits_0_53_m_above_the_ground_at_zero_pitch():
    X = KIN.X_OR(np.zeros(5))
    np.testing.assert_allclose(X[:3, 3], [-PARAMS.base.module_distance, 0.0, 0.53], atol=1e-15)
    np.testing.assert_allclose(X[:3, :3], np.eye(3), atol=1e-15)


def test_X_OE_is_the_product_of_eq_14():
    for q in random_q(20, 0):
        expected = mut.X_OF(*q[:3]) @ mut.X_FR(q[3], q[4]) @ jaco2.forward_kinematics(q[5:])
        np.testing.assert_allclose(mut.X_OE(q), expected, atol=1e-14)
        np.testing.assert_allclose(mut.X_FR(q[3], q[4]), KIN.X_FB(q[3]) @ mut.X_BR(q[4]), atol=1e-15)
    q = random_q(6, 1).reshape(2, 3, 12)
    assert mut.X_OE(q).shape == (2, 3, 4, 4)


def test_pitch_turns_the_arm_base_about_the_hinge():
    hinge = np.array(PARAMS.pitch.hinge_position)
    for gamma in (GAMMA_LO, 0.2, GAMMA_HI):
        X = mut.X_BR(gamma)
        assert np.linalg.norm(X[:3, 3] - hinge) == pytest.approx(np.linalg.norm(PARAMS.mount.offset))
        assert X[1, 3] == pytest.approx(hinge[1] + PARAMS.mount.offset[1])  # stays in the (i_B, k_B) plane
        np.testing.assert_allclose(X[:3, 1], [0, 1, 0], atol=1e-15)


def test_jacobian_matches_central_differences_of_X_OE():
    for q in random_q(25, 2):
        J = mut.jacobian(q)
        for j in range(12):
            e = np.zeros(12)
            e[j] = 1.0
            np.testing.assert_allclose(J[:, j], twist_by_central_differences(q, e), atol=1e-7)


def test_split_and_command_form_of_eq_20():
    rng = np.random.default_rng(3)
    for q in random_q(15, 4):
        J_P, J_R = mut.jacobian_split(q)
        assert J_P.shape == (6, 5) and J_R.shape == (6, 7)
        np.testing.assert_allclose(np.hstack([J_P, J_R]), mut.jacobian(q))
        # the arm part is the arm's own Jacobian turned into {O}
        R_OR = KIN.X_OR(q[:5])[:3, :3]
        J_arm = jaco2.geometric_jacobian(q[5:])
        np.testing.assert_allclose(J_R[:3], R_OR @ J_arm[:3], atol=1e-14)
        np.testing.assert_allclose(J_R[3:], R_OR @ J_arm[3:], atol=1e-14)
        # [J_P G, J_R] u is the twist of {E} when the base moves by q_P_dot = G u_P
        u = rng.uniform(-1, 1, 10)
        qdot = np.concatenate([default_base().G(q[:5]) @ u[:3], u[3:]])
        np.testing.assert_allclose(mut.command_jacobian(q) @ u, twist_by_central_differences(q, qdot), atol=1e-7)


def test_jacobian_is_batched():
    q = random_q(12, 5)
    np.testing.assert_allclose(mut.jacobian(q.reshape(3, 4, 12))[2, 1], mut.jacobian(q[9]), atol=1e-15)
    assert mut.command_jacobian(q).shape == (12, 6, 10)


def test_turning_the_front_module_moves_the_end_effector_about_F():
    q = random_q(1, 6)[0]
    J = mut.jacobian(q)
    r = mut.X_OE(q)[:3, 3] - np.array([q[0], q[1], 0.0])
    np.testing.assert_allclose(J[:3, 2], np.cross([0, 0, 1], r), atol=1e-14)
    np.testing.assert_allclose(J[:, 3], -J[:, 2], atol=1e-14)  # delta turns the back module the other way


@pytest.mark.parametrize("call, message", [
    (lambda: mut.X_OE(np.zeros(11)), r"q: expected shape \(\.\.\., 12\), received shape \(11,\)"),
    (lambda: mut.jacobian(np.full(12, np.nan)), r"q: expected finite coordinates, received nan at index \(0,\)"),
    (lambda: mut.jacobian(np.r_[0, 0, 0, 0.75, 0, np.zeros(7)]), r"q\[3\] \(delta\): expected within \[-0.698132, 0.698132\] rad, received 0.75"),
    (lambda: mut.X_OE(np.r_[0, 0, 0, 0, 0.7, np.zeros(7)]), r"q\[4\] \(gamma\): expected within \[-0.0949459, 0.575959\] rad, received 0.7"),
    (lambda: mut.X_FR(0.0, math.inf), r"gamma: expected finite angles, received inf"),
    (lambda: mut.X_FR(-0.9, 0.0), r"delta: expected within \[-0.698132, 0.698132\] rad, received -0.9"),
    (lambda: mut.X_OF(0.0, np.nan, 0.0), r"y1: expected finite values, received nan"),
    (lambda: KIN.X_OR([0, 0, 0, 0]), r"q_P: expected shape \(\.\.\., 5\), received shape \(4,\)"),
])
def test_bad_input_is_named(call, message):
    with pytest.raises(ValueError, match=message):
        call()
