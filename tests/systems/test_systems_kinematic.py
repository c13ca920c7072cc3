"""Tests of the BaseOdometry and SwivelIkSystem LeafSystems, each alone."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from agriq_drake.kinematics import jaco2
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.planning.pick import DEFAULT_APPROACH_DISTANCE
from agriq_drake.planning.trajectories import wrap_to_pi
from agriq_drake.systems.base_odometry import BaseOdometry
from agriq_drake.systems.swivel_ik_system import SwivelIkSystem

KIN = default_kinematics()


def odometry_context(dut, wheels, delta, gamma):
    context = dut.CreateDefaultContext()
    dut.GetInputPort("base.wheel_velocity_measured").FixValue(context, wheels)
    dut.GetInputPort("base.articulation_measured").FixValue(context, [delta])
    dut.GetInputPort("base.pitch_measured").FixValue(context, [gamma])
    return context


def test_odometry_latches_the_angles_and_follows_the_model():
    dut = BaseOdometry(kinematics=KIN, initial_pose=(1.0, 2.0, math.pi / 2))
    assert [dut.get_input_port(i).get_name() for i in range(3)] == [
        "base.wheel_velocity_measured", "base.articulation_measured", "base.pitch_measured"]
    context = odometry_context(dut, [2.0, 3.0], 0.1, 0.2)
    simulator = Simulator(dut, context)
    simulator.Initialize()
    q_P = dut.GetOutputPort("q_P_estimated").Eval(context)
    np.testing.assert_allclose(q_P, [1.0, 2.0, math.pi / 2, 0.1, 0.2])  # latched, not zeros
    simulator.AdvanceTo(1.0)
    expected = np.array([1.0, 2.0, math.pi / 2, 0.1, 0.2])
    for _ in range(100):
        expected = KIN.base.step(expected, [2.0, 3.0, 0.0], 0.01).q_P
        expected[3:] = 0.1, 0.2
    np.testing.assert_allclose(dut.GetOutputPort("q_P_estimated").Eval(context), expected, atol=1e-12)
    X_OR = dut.GetOutputPort("X_OR_estimated").Eval(context)
    np.testing.assert_allclose(X_OR.GetAsMatrix4(), KIN.X_OR(expected), atol=1e-12)


def test_odometry_skips_non_finite_samples_and_clips_angles():
    dut = BaseOdometry(kinematics=KIN)
    context = odometry_context(dut, [1.0, np.nan], 2.0, 0.0)
    simulator = Simulator(dut, context)
    simulator.AdvanceTo(0.05)
    q_P = dut.GetOutputPort("q_P_estimated").Eval(context)
    assert np.all(np.isfinite(q_P)) and np.all(q_P[:3] == 0.0)
    assert q_P[3] == pytest.approx(KIN.base.articulation_limit)  # the sensor's 2 rad clipped to the range
    assert dut.skipped(context) >= 5


def test_odometry_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"initial_pose: expected \(x1, y1, phi1\) finite"):
        BaseOdometry(kinematics=KIN, initial_pose=(0.0, np.nan, 0.0))
    with pytest.raises(ValueError, match=r"period: expected a finite time > 0 s, received 0"):
        BaseOdometry(kinematics=KIN, period=0)


def test_swivel_ik_system_gives_the_best_goal_and_holds_it_on_an_infeasible_target():
    dut = SwivelIkSystem(period=0.1)
    context = dut.CreateDefaultContext()
    q = np.radians([10, 150, 20, 100, 30, 120, 40])
    X = jaco2.forward_kinematics(q)
    dut.GetInputPort("target.X_RT").FixValue(context, RigidTransform(X))
    dut.GetInputPort("q_P_estimated").FixValue(context, np.zeros(5))  # not read without a collision checker
    dut.GetInputPort("arm.position_measured").FixValue(context, np.radians([0, 180, 0, 90, 0, 180, 0]))
    simulator = Simulator(dut, context)
    simulator.Initialize()
    goal = dut.GetOutputPort("grasp.q_goal").Eval(context)
    assert dut.GetOutputPort("grasp.feasible").Eval(context)[0] == 1.0
    best = jaco2.best_swivel_ik(X)
    # The same solution; continuous joints possibly unwrapped by 2 pi for the short way round.
    np.testing.assert_allclose(wrap_to_pi(goal - best.q), 0.0, atol=1e-12)
    assert dut.GetOutputPort("grasp.c_mod").Eval(context)[0] == pytest.approx(best.c_mod)
    assert dut.GetOutputPort("grasp.branch").Eval(context)[0] == best.branch
    np.testing.assert_allclose(jaco2.forward_kinematics(goal), X, atol=1e-9)
    q_approach = np.array(dut.GetOutputPort("grasp.q_approach").Eval(context))
    approach = jaco2.forward_kinematics(q_approach)
    np.testing.assert_allclose(approach[:3, 3], X[:3, 3] - DEFAULT_APPROACH_DISTANCE * X[:3, 2], atol=1e-9)
    far = X.copy()
    far[:3, 3] += [2.0, 0.0, 0.0]
    dut.GetInputPort("target.X_RT").FixValue(context, RigidTransform(far))
    simulator.AdvanceTo(0.25)
    assert dut.GetOutputPort("grasp.feasible").Eval(context)[0] == 0.0
    np.testing.assert_allclose(dut.GetOutputPort("grasp.q_goal").Eval(context), goal)  # the last goal holds
    np.testing.assert_allclose(dut.GetOutputPort("grasp.q_approach").Eval(context), q_approach)
    assert "too far" in dut.reason(context)


class BlockedCell:
    """A collision checker on which every configuration is free and every move is, but those
    ending at ``blocked`` (the release over one cell)."""

    def __init__(self, blocked):
        self.blocked = np.asarray(blocked, dtype=float)

    def arm_checks(self, q_P):
        return (lambda q: True), (lambda q_a, q_b: not (np.allclose(q_b, self.blocked)
                                                          or np.allclose(q_a, self.blocked)))


def test_swivel_ik_system_checks_the_moves_to_the_cell_the_sample_goes_to():
    free, blocked = np.radians([0, 200, 0, 60, 0, 150, 0]), np.radians([20, 200, 0, 60, 0, 150, 0])
    dut = SwivelIkSystem(period=0.1, checker=BlockedCell(blocked), q_place=[free, blocked])
    context = dut.CreateDefaultContext()
    dut.GetInputPort("target.X_RT").FixValue(context, RigidTransform(jaco2.forward_kinematics(
        np.radians([10, 150, 20, 100, 30, 120, 40]))))
    dut.GetInputPort("q_P_estimated").FixValue(context, np.zeros(5))
    dut.GetInputPort("arm.position_measured").FixValue(context, np.radians([0, 180, 0, 90, 0, 180, 0]))
    simulator = Simulator(dut, context)
    simulator.Initialize()  # place.released unconnected: every cell, and one is blocked
    assert dut.GetOutputPort("grasp.feasible").Eval(context)[0] == 0.0
    assert dut.reason(context).startswith("blocked: all")
    expected = {0.0: 1.0, 1.0: 0.0, 2.0: 1.0, 3.0: 0.0}  # released before -> cell released mod 2
    for k, (released, feasible) in enumerate(expected.items()):
        dut.GetInputPort("place.released").FixValue(context, [released])
        assert dut.GetOutputPort("grasp.ready").Eval(context)[0] == 0.0  # not solved for this cell yet
        simulator.AdvanceTo(0.1 * (k + 1))
        assert dut.GetOutputPort("grasp.ready").Eval(context)[0] == 1.0
        assert dut.GetOutputPort("grasp.feasible").Eval(context)[0] == feasible, released


def test_swivel_ik_system_bad_period_is_named():
    with pytest.raises(ValueError, match=r"period: expected a finite time > 0 s, received -1.0"):
        SwivelIkSystem(period=-1.0)


def side_target(position):
    X = np.eye(4)
    X[:3, :3] = np.column_stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]])
    X[:3, 3] = position
    return X


def test_base_placement_planner_plans_when_the_target_changes():
    from agriq_drake.planning.base_placement import plan_placement
    from agriq_drake.systems.base_placement_planner import BasePlacementPlanner

    dut = BasePlacementPlanner(mode="exact", c_mod_min=0.3)
    context = dut.CreateDefaultContext()
    q_P = np.array([0.0, 0.0, np.pi / 2, 0.0, 0.1])
    X = side_target([0.5, 0.3, 0.7])
    dut.GetInputPort("target.X_OT").FixValue(context, RigidTransform(X))
    dut.GetInputPort("q_P_estimated").FixValue(context, q_P)
    simulator = Simulator(dut, context)
    simulator.Initialize()
    expected = plan_placement(X, q_P, mode="exact", c_mod_min=0.3)
    placement = dut.GetOutputPort("placement").Eval(context)
    assert placement.feasible and expected.feasible
    assert dut.GetOutputPort("placement.s").Eval(context)[0] == pytest.approx(expected.s)
    assert dut.GetOutputPort("placement.gamma").Eval(context)[0] == pytest.approx(expected.gamma)
    assert dut.GetOutputPort("placement.feasible").Eval(context)[0] == 1.0
    # an unreachable target: reported, no motion, no exception
    dut.GetInputPort("target.X_OT").FixValue(context, RigidTransform(side_target([0.5, 5.0, 0.7])))
    simulator.AdvanceTo(0.15)
    assert dut.GetOutputPort("placement.feasible").Eval(context)[0] == 0.0
    assert dut.GetOutputPort("placement.s").Eval(context)[0] == 0.0
    assert dut.GetOutputPort("placement.gamma").Eval(context)[0] == pytest.approx(0.1)
    assert dut.GetOutputPort("placement").Eval(context).reason
    # a malformed base state (gamma out of range): refused with the message
    dut.GetInputPort("q_P_estimated").FixValue(context, [0.0, 0.0, np.pi / 2, 0.0, 2.0])
    dut.GetInputPort("target.X_OT").FixValue(context, RigidTransform(side_target([0.5, 0.2, 0.7])))
    simulator.AdvanceTo(0.25)
    assert "gamma" in dut.GetOutputPort("placement").Eval(context).reason
    with pytest.raises(ValueError, match=r"mode: expected one of \('barycenter', 'exact'\), received 'fast'"):
        BasePlacementPlanner(mode="fast")
