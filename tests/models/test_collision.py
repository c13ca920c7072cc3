"""RobotCollisionChecker: the controller's own collision queries, built from models/."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from agriq_drake.collision import RobotCollisionChecker
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.scenario import initial_coordinates, load_scenario
from agriq_drake.systems.swivel_ik_system import SwivelIkSystem

KIN = default_kinematics()
CHECKER = RobotCollisionChecker()
START = initial_coordinates(load_scenario())  # the default scenario's base, the arm stowed
STRETCHED = np.radians([0, 90, 0, 180, 0, 180, 0])  # the arm straight out, horizontal


def with_arm(q_arm, dy=0.0):
    """The 12 coordinates: the default base moved dy along the row, the arm at q_arm (rad)."""
    q = np.concatenate([START[:5], q_arm])
    q[1] += dy
    return q


def swung(q1_deg, dy):
    """The stretched arm turned to q1 with the base moved dy along the row."""
    q_arm = STRETCHED.copy()
    q_arm[0] = np.radians(q1_deg)
    return with_arm(q_arm, dy=dy)


# Forward by this much, the arm base is level with the post at y = 0 (x = 0.75).
LEVEL_WITH_POST = -KIN.X_OR(START[:5])[1, 3]


def test_the_stowed_robot_on_the_ground_is_free():
    # The wheels touch the ground: that is not a collision; the stowed arm clears the rover.
    assert CHECKER.is_free(START)
    assert CHECKER.colliding_bodies(START) == []


def test_the_arm_folded_into_the_panel_collides_with_the_rover():
    q_arm = np.radians([0, 60, 0, 180, 0, 180, 0])
    q = with_arm(q_arm)
    assert not CHECKER.is_free(q)
    names = CHECKER.colliding_bodies(q)
    assert "panel" in names and "link_7" in names
    assert not RobotCollisionChecker(with_world=False).is_free(q)  # a self-collision, world or not


def test_the_arm_swung_through_a_post_collides_and_so_does_the_move_across_it():
    assert LEVEL_WITH_POST == pytest.approx(0.892, abs=0.01)
    # Straight out across the row (q1 = 90 deg) the arm passes through the post.
    through = swung(90, LEVEL_WITH_POST)
    assert not CHECKER.is_free(through)
    assert {"link_5", "link_6", "link_7"} & set(CHECKER.colliding_bodies(through))
    assert RobotCollisionChecker(with_world=False).is_free(through)  # the post, not the robot
    # Either side of it the arm is clear, but the move from one side to the other is not.
    left, right = swung(60, LEVEL_WITH_POST), swung(120, LEVEL_WITH_POST)
    assert CHECKER.is_free(left) and CHECKER.is_free(right)
    assert not CHECKER.is_path_free(left, right)
    assert CHECKER.is_path_free(left, swung(30, LEVEL_WITH_POST))
    # arm_checks holds the base and takes arm configurations.
    is_free, is_path_free = CHECKER.arm_checks(left[:5])
    assert not is_free(through[5:]) and is_free(left[5:])
    assert not is_path_free(left[5:], right[5:])


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"q: expected 12 finite coordinates .* received \[nan"):
        CHECKER.is_free(np.full(12, np.nan))
    with pytest.raises(ValueError, match=r"q_b: expected 12 finite coordinates"):
        CHECKER.is_path_free(START, START[:7])
    with pytest.raises(ValueError, match=r"q_P: expected 5 finite base coordinates"):
        CHECKER.arm_checks([0.0, 0.0, np.inf, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"padding: expected a finite clearance >= 0 m, received -0.01"):
        RobotCollisionChecker(padding=-0.01)
    with pytest.raises(ValueError, match=r"edge_step: expected a finite step > 0 rad, received 0.0"):
        RobotCollisionChecker(edge_step=0.0)


def ik_context(dut, X_RT, q_P):
    context = dut.CreateDefaultContext()
    dut.GetInputPort("target.X_RT").FixValue(context, RigidTransform(X_RT))
    dut.GetInputPort("q_P_estimated").FixValue(context, q_P)
    dut.GetInputPort("arm.position_measured").FixValue(context, START[5:])
    simulator = Simulator(dut, context)
    simulator.Initialize()
    return context


def test_swivel_ik_system_refuses_a_target_it_cannot_reach_without_collision_and_holds_still():
    # The hand inside the panel: every IK solution collides.
    dut = SwivelIkSystem(arm=KIN.arm, checker=CHECKER)
    X_RT = np.linalg.inv(KIN.X_OR(START[:5])) @ KIN.X_OE(with_arm(np.radians([0, 60, 0, 180, 0, 180, 0])))
    assert KIN.arm.best_swivel_ik(X_RT).success  # reachable, were it not for the rover
    context = ik_context(dut, X_RT, START[:5])
    assert dut.GetOutputPort("grasp.feasible").Eval(context)[0] == 0.0
    assert dut.reason(context).startswith("blocked: all")
    np.testing.assert_array_equal(dut.GetOutputPort("grasp.q_goal").Eval(context), np.zeros(7))


def test_swivel_ik_system_with_the_checker_picks_a_collision_free_solution_in_the_open():
    dut = SwivelIkSystem(arm=KIN.arm, checker=CHECKER)
    target = swung(45, 0.0)
    X_RT = np.linalg.inv(KIN.X_OR(START[:5])) @ KIN.X_OE(target)
    context = ik_context(dut, X_RT, START[:5])
    assert dut.GetOutputPort("grasp.feasible").Eval(context)[0] == 1.0
    q = np.concatenate([START[:5], dut.GetOutputPort("grasp.q_goal").Eval(context)])
    assert CHECKER.is_free(q)
    np.testing.assert_allclose(KIN.X_OE(q), KIN.X_OE(target), atol=1e-9)
    assert dut.solution(context).candidates >= 1
