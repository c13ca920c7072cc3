"""plan_pick and plan_place (agriq_drake.planning.pick), with injected collision checks."""

import math

import numpy as np
import pytest

from agriq_drake.kinematics import jaco2
from agriq_drake.params import load_robot_parameters
from agriq_drake.planning.pick import (DEFAULT_APPROACH_DISTANCE, nearest_equivalent, plan_pick, plan_place,
                                       release_points, release_poses)
from agriq_drake.planning.trajectories import wrap_to_pi

ARM = jaco2.default_model()
STOW = np.radians([0, 180, 0, 90, 0, 180, 0])
TARGET = jaco2.forward_kinematics(np.radians([10, 150, 20, 100, 30, 120, 40]))


def same_angles(a, b):
    return np.allclose(wrap_to_pi(np.asarray(a) - np.asarray(b)), 0.0, atol=1e-9)


def test_without_obstacles_the_pick_is_the_best_solution_and_its_pre_grasp():
    plan = plan_pick(ARM, TARGET, STOW)
    best = ARM.best_swivel_ik(TARGET)
    assert plan.feasible and plan.candidates == 1 and plan.collisions == 0
    assert same_angles(plan.q_grasp, best.q) and plan.c_mod == pytest.approx(float(best.c_mod))
    X_A = ARM.forward_kinematics(plan.q_approach)
    np.testing.assert_allclose(X_A[:3, 3], TARGET[:3, 3] - DEFAULT_APPROACH_DISTANCE * TARGET[:3, 2], atol=1e-9)
    np.testing.assert_allclose(X_A[:3, :3], TARGET[:3, :3], atol=1e-9)
    # Same branch, same swivel: the approach is a short move.
    assert ARM.swivel_angle(plan.q_approach) == pytest.approx(plan.swivel, abs=1e-9)
    assert np.max(np.abs(plan.q_grasp - plan.q_approach)) < 0.5
    # Continuous joints unwrapped so that each move is the short way round.
    continuous = ~ARM.limited
    assert np.all(np.abs(plan.q_approach - STOW)[continuous] <= math.pi + 1e-12)
    assert np.all(np.abs(plan.q_grasp - plan.q_approach)[continuous] <= math.pi + 1e-12)


def test_when_the_best_collides_the_best_collision_free_solution_of_the_grid_is_taken():
    best = ARM.best_swivel_ik(TARGET)
    # An obstacle that refuses every configuration within 40 degrees of swivel of the best one.
    def is_free(q):
        return abs(float(wrap_to_pi(ARM.swivel_angle(q) - best.swivel))) > math.radians(40.0)

    plan = plan_pick(ARM, TARGET, STOW, is_free=is_free, is_path_free=lambda a, b: True)
    assert plan.feasible and plan.collisions >= 1 and plan.candidates == plan.collisions + 1
    assert is_free(plan.q_grasp) and is_free(plan.q_approach)
    np.testing.assert_allclose(ARM.forward_kinematics(plan.q_grasp), TARGET, atol=1e-9)
    assert plan.c_mod < float(best.c_mod)
    # No valid grid solution that the obstacle allows has a higher c_mod.
    swivels = np.arange(0.0, 2 * math.pi, math.radians(2.0))
    grid = ARM.swivel_ik(np.broadcast_to(TARGET, swivels.shape + (4, 4)), swivels)
    allowed = [grid.c_mod[k, b] for k, b in zip(*np.nonzero(grid.valid)) if is_free(grid.q[k, b])]
    assert plan.c_mod == pytest.approx(max(allowed))


def test_a_colliding_move_refuses_the_candidate_and_every_move_is_checked():
    q_place = plan_place(ARM, load_robot_parameters())[0]
    assert len(q_place) == 5
    moves = []

    def is_path_free(a, b):
        moves.append((np.array(a), np.array(b)))
        return True

    plan = plan_pick(ARM, TARGET, STOW, q_place=q_place, is_free=lambda q: True, is_path_free=is_path_free)
    assert plan.feasible and len(moves) == 2 + 2 * len(q_place)
    (a0, b0), (a1, b1) = moves[:2]
    assert same_angles(a0, plan.q_approach) and same_angles(b0, plan.q_grasp)  # in (and out)
    assert same_angles(a1, STOW) and same_angles(b1, plan.q_approach)  # out from home
    for cell, q in enumerate(q_place):  # to each cell of the container, and home from it
        (a2, b2), (a3, b3) = moves[2 + 2 * cell:4 + 2 * cell]
        assert same_angles(a2, plan.q_approach) and same_angles(b2, q)
        assert same_angles(a3, q) and same_angles(b3, STOW)
    one_cell_blocked = plan_pick(ARM, TARGET, STOW, q_place=q_place, is_free=lambda q: True,
                                 is_path_free=lambda a, b: not same_angles(b, q_place[4]), max_candidates=5)
    assert not one_cell_blocked.feasible and one_cell_blocked.collisions == 5
    blocked = plan_pick(ARM, TARGET, STOW, q_place=q_place, is_free=lambda q: True,
                        is_path_free=lambda a, b: not same_angles(b, STOW), max_candidates=20)
    assert not blocked.feasible and blocked.candidates == 20 and blocked.collisions == 20
    assert blocked.reason.startswith("blocked: all 20 IK solutions examined collide")
    assert np.all(blocked.q_grasp == 0.0) and np.all(np.isfinite(blocked.q_approach))


def test_unreachable_targets_say_why_and_never_call_the_checks():
    far = TARGET.copy()
    far[:3, 3] += [2.0, 0.0, 0.0]

    def fail(*args):
        raise AssertionError("a check was called for an unreachable target")

    plan = plan_pick(ARM, far, STOW, is_free=fail, is_path_free=fail)
    assert not plan.feasible and "too far" in plan.reason and plan.candidates == 0


def test_a_zero_approach_distance_makes_the_pre_grasp_the_grasp():
    plan = plan_pick(ARM, TARGET, STOW, approach_distance=0.0)
    np.testing.assert_array_equal(plan.q_approach, plan.q_grasp)


@pytest.mark.parametrize("kwargs, message", [
    ({"q_start": np.full(7, np.nan)}, r"q_start: expected 7 finite joint angles \(rad\), received \[nan"),
    ({"q_start": np.zeros(6)}, r"q_start: expected 7 finite joint angles"),
    ({"q_place": [0.0] * 6}, r"q_place: expected 7 finite joint angles \(rad\) per container cell"),
    ({"q_place": np.zeros((0, 7))}, r"q_place: expected 7 finite joint angles \(rad\) per container cell"),
    ({"approach_distance": -0.1}, r"approach_distance: expected a finite length >= 0 m, received -0.1"),
    ({"swivel_step": 0.0}, r"swivel_step: expected a finite angle in \(0, pi\] rad, received 0.0"),
    ({"is_free": lambda q: True}, r"is_free, is_path_free: expected both collision checks or neither"),
    ({"X_RT": np.full((4, 4), np.nan)}, r"X_RT: expected finite entries"),
    ({"X_RT": np.stack([TARGET, TARGET])}, r"X_RT: expected one 4 x 4 pose, received shape \(2, 4, 4\)"),
])
def test_bad_arguments_are_named(kwargs, message):
    arguments = {"X_RT": TARGET, "q_start": STOW, **kwargs}
    X_RT, q_start = arguments.pop("X_RT"), arguments.pop("q_start")
    with pytest.raises(ValueError, match=message):
        plan_pick(ARM, X_RT, q_start, **arguments)


def test_nearest_equivalent_moves_only_continuous_joints():
    continuous = ~ARM.limited
    q_to = np.radians([350, 300, -170, 200, 190, 100, 720])
    q = nearest_equivalent(np.zeros(7), q_to, continuous)
    np.testing.assert_allclose(np.degrees(q), [-10, 300, -170, 200, -170, 100, 0], atol=1e-9)


def test_release_points_are_the_centres_of_the_cells_of_the_container():
    params = load_robot_parameters()
    c, mount = params.container, np.array(params.mount.offset)
    points = release_points(params)
    assert points.shape == (c.cells[0] * c.cells[1], 3)
    # Cell k is (k mod cells_i) along i, row k // cells_i along j; a cell is size / cells wide.
    width = np.array(c.size[:2]) / c.cells
    corner = np.array(c.position[:2]) - mount[:2] - 0.5 * np.array(c.size[:2])
    for k, p in enumerate(points):
        i, j = k % c.cells[0], k // c.cells[0]
        np.testing.assert_allclose(p[:2], corner + (np.array([i, j]) + 0.5) * width, atol=1e-12)
        assert p[2] == pytest.approx(c.position[2] + c.size[2] + c.release_height - mount[2])
    # A bunch (radius 6 cm) fits in each cell, with room to spare.
    assert np.all(width > 0.12)


def test_release_poses_point_down_over_each_cell_and_plan_place_reaches_every_one():
    params = load_robot_parameters()
    points = release_points(params)
    q, c_mod = plan_place(ARM, params)
    assert q.shape == (len(points), 7) and c_mod.shape == (len(points),)
    for cell, expected in enumerate(points):
        for X in release_poses(params, cell):
            np.testing.assert_allclose(X[:3, 3], expected)
            np.testing.assert_allclose(X[:3, 2], [0, 0, -1])
            np.testing.assert_allclose(X[:3, :3].T @ X[:3, :3], np.eye(3), atol=1e-12)
            assert np.linalg.det(X[:3, :3]) == pytest.approx(1.0)
        X = ARM.forward_kinematics(q[cell])
        np.testing.assert_allclose(X[:3, 3], expected, atol=1e-9)
        np.testing.assert_allclose(X[:3, 2], [0, 0, -1], atol=1e-9)
    assert np.all(c_mod > 0.2)


def test_plan_place_names_the_container_when_nothing_can_reach_it():
    params = load_robot_parameters()
    params.container.position = [3.0, 0.0, 0.04]
    with pytest.raises(ValueError, match=r"container: expected a container the arm can release into"):
        plan_place(ARM, params)
    params = load_robot_parameters()
    with pytest.raises(ValueError, match=r"cell 0 has no collision-free IK solution 2 deg inside the joint limits at "
                                         r"any of 8 headings"):
        plan_place(ARM, params, is_free=lambda q: False)


def test_near_picks_each_cell_s_release_closest_to_it_and_a_bad_one_is_named():
    params, stow = load_robot_parameters(), np.radians([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])
    best, _ = plan_place(ARM, params)
    near, _ = plan_place(ARM, params, near=stow)
    continuous = ~ARM.limited

    def change(q):
        return np.max(np.abs(nearest_equivalent(stow, q, continuous) - stow))

    for q_best, q_near in zip(best, near):
        assert change(q_near) <= change(q_best) + 1e-12
    assert max(change(q) for q in near) < max(change(q) for q in best)  # the cells' releases are closer to home
    with pytest.raises(ValueError, match=r"near: expected 7 finite joint angles \(rad\), received \[0.0, nan"):
        plan_place(ARM, params, near=[0.0, np.nan, 0, 0, 0, 0, 0])


def test_chosen_configurations_keep_the_safety_margin_inside_the_joint_limits():
    from agriq_drake.planning.pick import LIMIT_MARGIN

    limited = ARM.limited
    q_place, _ = plan_place(ARM, load_robot_parameters())
    best_place = ARM.best_swivel_ik(release_poses(load_robot_parameters(), 1))
    # Over cell 1 the unrestricted best release sits on a joint limit; the chosen one keeps the margin.
    assert np.min(np.abs(best_place.q[0][limited] - ARM.lower[limited])) < LIMIT_MARGIN
    for q in (*q_place, plan_pick(ARM, TARGET, STOW).q_grasp, plan_pick(ARM, TARGET, STOW).q_approach):
        assert np.all(q[limited] >= ARM.lower[limited] + LIMIT_MARGIN - 1e-12)
        assert np.all(q[limited] <= ARM.upper[limited] - LIMIT_MARGIN + 1e-12)
    refused = plan_pick(ARM, TARGET, STOW, margin=math.radians(80.0), max_candidates=50)
    assert not refused.feasible and "within 80 deg of a joint limit" in refused.reason
