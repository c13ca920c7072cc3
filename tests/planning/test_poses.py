"""agriq_drake.poses: poses and base states from metres and degrees, and the shared example target."""

import argparse
import math

import numpy as np

from agriq_drake import cli, poses as mut


def test_pose_has_the_rotation_and_the_position():
    X = mut.pose_from_position_rpy([0.1, -0.2, 0.3], [10.0, 20.0, 30.0])
    np.testing.assert_allclose(X[:3, :3], mut.rotation_from_xyz_deg(10.0, 20.0, 30.0), atol=0.0)
    np.testing.assert_allclose(X[:3, 3], [0.1, -0.2, 0.3], atol=0.0)
    np.testing.assert_allclose(X[3], [0.0, 0.0, 0.0, 1.0], atol=0.0)
    np.testing.assert_allclose(X[:3, :3].T @ X[:3, :3], np.eye(3), atol=1e-15)


def test_rotation_is_intrinsic_x_then_y_then_z():
    # Rx(90) Ry(90): y_E = Rx(90) j = k, and z_E = Rx(90) Ry(90) k = Rx(90) i = i.
    R = mut.rotation_from_xyz_deg(90.0, 90.0, 0.0)
    np.testing.assert_allclose(R[:, 1], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(R[:, 2], [1.0, 0.0, 0.0], atol=1e-15)


def test_base_state_degrees_round_trip():
    q_P = mut.base_state_from_degrees([0.5, -1.0, 90.0, -10.0, 5.73])
    np.testing.assert_allclose(q_P, [0.5, -1.0, math.pi / 2, -math.radians(10.0), math.radians(5.73)], atol=0.0)
    back = mut.base_state_to_degrees(q_P)
    assert all(type(v) is float for v in back)
    np.testing.assert_allclose(back, [0.5, -1.0, 90.0, -10.0, 5.73], atol=1e-12)


def test_cli_uses_the_shared_example():
    assert cli.PLAN_POSITION == mut.PLAN_POSITION and cli.PLAN_BASE == mut.PLAN_BASE


def test_target_arguments_default_to_the_example_target():
    parser = argparse.ArgumentParser()
    mut.add_target_arguments(parser)
    args = parser.parse_args([])
    assert (tuple(args.position), tuple(args.rpy), args.c_mod_min) == (
        mut.PLAN_POSITION, mut.PLAN_RPY_DEG, mut.PLAN_C_MOD_MIN)
    args = parser.parse_args(["--position", "1", "2", "3", "--rpy", "0", "90", "0", "--c-mod-min", "0.3"])
    assert (args.position, args.rpy, args.c_mod_min) == ([1.0, 2.0, 3.0], [0.0, 90.0, 0.0], 0.3)
