"""Tests of the BaseMotionController LeafSystem, closed around the kinematic base model."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.systems.base_motion_controller import BaseMotionController

BASE = default_kinematics().base


def drive(q_P, goal, seconds, **kwargs):
    """Close the loop: the controller's commands integrated by the base model. At each tick the
    command is read with that tick's pose (the outputs are direct feedthrough), held over the
    period, and the tick's update stores what the law gave."""
    dut = BaseMotionController(kinematics=default_kinematics(), **kwargs)
    context = dut.CreateDefaultContext()
    simulator = Simulator(dut, context)
    q_P = np.array(q_P, dtype=float)
    dut.GetInputPort("base.goal").FixValue(context, goal)
    history = []
    for k in range(int(round(seconds / 0.01))):
        dut.GetInputPort("q_P_estimated").FixValue(context, q_P)
        wheels = dut.GetOutputPort("base.wheel_velocity_requested").Eval(context).copy()
        pitch_rate = dut.GetOutputPort("base.pitch_rate_requested").Eval(context)[0]
        simulator.AdvanceTo((k + 1) * 0.01)
        done = dut.GetOutputPort("base.arrived").Eval(context)[0]
        history.append((q_P.copy(), wheels, pitch_rate, done))
        q_P = BASE.step(q_P, [wheels[0], wheels[1], pitch_rate], 0.01).q_P
    return q_P, history


def test_drives_along_the_row_to_the_goal_and_pitches():
    final, history = drive([0.0, 0.0, math.pi / 2, 0.0, 0.1], [0.0, 1.2, 0.4], 12.0)
    assert final[1] == pytest.approx(1.2, abs=0.01)
    assert final[4] == pytest.approx(0.4, abs=math.radians(0.3))
    assert abs(final[0]) < 0.01
    assert history[-1][3] == 1.0 and history[0][3] == 0.0
    wheels = np.array([h[1] for h in history])
    rates = np.array([h[2] for h in history])
    assert np.abs(wheels).max() <= BASE.wheel_speed_limit + 1e-12
    assert np.abs(rates).max() <= BASE.pitch_rate_limit + 1e-12
    speed = 0.5 * BASE.wheel_radius * wheels.sum(axis=1)
    assert np.abs(speed).max() <= 0.3 + 1e-9
    assert np.abs(np.diff(speed)).max() <= 0.3 * 0.01 + 1e-9  # acceleration limit


def test_steers_back_onto_the_row():
    final, _ = drive([0.05, 0.0, math.pi / 2 + 0.05, 0.0, 0.1], [0.0, 2.0, 0.1], 14.0)
    assert final[1] == pytest.approx(2.0, abs=0.01)
    assert abs(final[0]) < 0.01 and abs(final[2] - math.pi / 2) < 0.01


def test_drives_backwards_to_a_goal_behind():
    """A differential drive corrects its lateral offset only while it travels, and
    reversing folds the towed module (delta grows), so only y1 and the heading are
    asked of a short reverse."""
    final, _ = drive([0.0, 0.5, math.pi / 2 + 0.05, 0.0, 0.1], [0.0, -0.3, 0.1], 10.0)
    assert final[1] == pytest.approx(-0.3, abs=0.01)
    assert abs(final[2] - math.pi / 2) < 0.02


def test_non_finite_input_commands_no_motion_and_bad_arguments_are_named():
    dut = BaseMotionController(kinematics=default_kinematics())
    context = dut.CreateDefaultContext()
    dut.GetInputPort("q_P_estimated").FixValue(context, [0.0, 0.0, np.nan, 0.0, 0.0])
    dut.GetInputPort("base.goal").FixValue(context, [0.0, 1.0, 0.0])
    Simulator(dut, context).AdvanceTo(0.05)
    np.testing.assert_array_equal(dut.GetOutputPort("base.wheel_velocity_requested").Eval(context), [0.0, 0.0])
    assert dut.GetOutputPort("base.pitch_rate_requested").Eval(context)[0] == 0.0
    with pytest.raises(ValueError, match=r"speed: expected a finite number > 0, received 0"):
        BaseMotionController(kinematics=default_kinematics(), speed=0)


def test_the_command_answers_the_pose_it_is_read_with_and_the_update_keeps_it():
    dut = BaseMotionController(kinematics=default_kinematics())
    context = dut.CreateDefaultContext()
    dut.GetInputPort("base.goal").FixValue(context, [0.0, 1.0, 0.3])
    dut.GetInputPort("q_P_estimated").FixValue(context, [0.0, 0.0, math.pi / 2, 0.0, 0.1])
    rate = dut.GetOutputPort("base.pitch_rate_requested").Eval(context)[0]
    # The same instant, a new measured pitch (a status taken in): the command follows it at once.
    dut.GetInputPort("q_P_estimated").FixValue(context, [0.0, 0.0, math.pi / 2, 0.0, 0.25])
    closer = dut.GetOutputPort("base.pitch_rate_requested").Eval(context)[0]
    assert 0.0 < closer < rate
    assert closer == pytest.approx(min(2.0 * (0.3 - 0.25), BASE.pitch_rate_limit))
    wheels = dut.GetOutputPort("base.wheel_velocity_requested").Eval(context).copy()
    assert np.all(wheels > 0.0)  # one acceleration step from rest, straight ahead
    # The tick's update stores what was read: the next tick ramps from that speed.
    Simulator(dut, context).AdvanceTo(0.01)
    speed = context.get_discrete_state(0).value()[4]
    assert speed == pytest.approx(0.5 * BASE.wheel_radius * wheels.sum())
    assert [(i, o) for i in range(2) for o in range(3) if dut.HasDirectFeedthrough(i, o)] == [
        (0, 0), (0, 1), (1, 0), (1, 1)]
