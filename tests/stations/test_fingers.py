"""KinematicFingers: the hand of the kinematic station and the emulator."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from agriq_drake.params import load_robot_parameters
from agriq_drake.stations.fingers import KinematicFingers

PARAMS = load_robot_parameters()


def run(velocity, seconds, stop=None, initial=None):
    fingers = KinematicFingers(parameters=PARAMS, initial=initial)
    simulator = Simulator(fingers)
    context = simulator.get_mutable_context()
    fingers.GetInputPort("hand.finger_velocity_commanded").FixValue(context, np.asarray(velocity, dtype=float))
    if stop is not None:
        fingers.GetInputPort("hand.finger_stop").FixValue(context, np.asarray(stop, dtype=float))
    simulator.AdvanceTo(seconds)
    return fingers.GetOutputPort("hand.finger_position_measured").Eval(context)


def test_the_fingers_follow_their_velocity_within_the_speed_limit_and_the_range():
    np.testing.assert_allclose(run([0.5, 5.0, -1.0], 0.5), [0.25, 0.5, 0.0], atol=1e-9)  # 5 rad/s is 1 rad/s
    np.testing.assert_allclose(run([1.0, 1.0, 1.0], 3.0), np.full(3, PARAMS.hand.closed_rad), atol=1e-12)
    np.testing.assert_allclose(run([np.nan, 0.2, 0.0], 1.0), [0.0, 0.2, 0.0], atol=1e-9)


def test_a_closing_finger_stops_at_its_object_and_opens_freely():
    np.testing.assert_allclose(run([1.0, 1.0, 1.0], 2.0, stop=[0.6, np.nan, 0.8]), [0.6, 1.34, 0.8], atol=1e-9)
    np.testing.assert_allclose(run([-1.0, -1.0, -1.0], 0.3, stop=[0.6, 0.6, 0.6], initial=[1.0, 1.0, 1.0]),
                               np.full(3, 0.7), atol=1e-9)


def test_a_bad_initial_hand_is_refused():
    with pytest.raises(ValueError, match=r"initial: expected 3 finger angles in \[0, 1.34\] rad"):
        KinematicFingers(parameters=PARAMS, initial=[0.0, 2.0, 0.0])
