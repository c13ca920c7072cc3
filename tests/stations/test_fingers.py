"""The simulated stations' fingers: KinematicFingers (the kinematic station and the emulator) and
FingerDrive (the dynamic station's plant fingers)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from agriq_drake.description import FINGER_JOINT_NAMES, add_arm
from agriq_drake.params import load_robot_parameters
from agriq_drake.stations.fingers import FINGER_LEAD, FingerDrive, KinematicFingers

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


def test_the_finger_velocities_are_each_finger_s_rate_over_the_last_period():
    fingers = KinematicFingers(parameters=PARAMS)
    simulator = Simulator(fingers)
    context = simulator.get_mutable_context()
    fingers.GetInputPort("hand.finger_velocity_commanded").FixValue(context, np.array([0.5, 5.0, 0.4]))
    fingers.GetInputPort("hand.finger_stop").FixValue(context, np.array([np.nan, np.nan, 0.2]))
    rate = fingers.GetOutputPort("hand.finger_velocity_measured")
    simulator.AdvanceTo(0.7)
    # 5 rad/s is the speed limit, 1 rad/s; the third finger met its object at 0.2 rad (0.5 s) and stands.
    np.testing.assert_allclose(rate.Eval(context), [0.5, 1.0, 0.0], atol=1e-9)
    simulator.AdvanceTo(1.5)  # the second finger closed at 1.34 rad
    np.testing.assert_allclose(rate.Eval(context), [0.5, 0.0, 0.0], atol=1e-9)


def test_a_closing_finger_stops_at_its_object_and_opens_freely():
    np.testing.assert_allclose(run([1.0, 1.0, 1.0], 2.0, stop=[0.6, np.nan, 0.8]), [0.6, 1.34, 0.8], atol=1e-9)
    np.testing.assert_allclose(run([-1.0, -1.0, -1.0], 0.3, stop=[0.6, 0.6, 0.6], initial=[1.0, 1.0, 1.0]),
                               np.full(3, 0.7), atol=1e-9)


def test_a_bad_initial_hand_is_refused():
    with pytest.raises(ValueError, match=r"initial: expected 3 finger angles in \[0, 1.34\] rad"):
        KinematicFingers(parameters=PARAMS, initial=[0.0, 2.0, 0.0])


# ----------------------------------------------------------------------------------
# FingerDrive: the dynamic station's desired finger states, against a plant state held fixed.

def drive_against(measured, commands, lead=FINGER_LEAD):
    """FingerDrive with the plant's fingers held at ``measured`` (3); each (command (3,
    rad/s), seconds) applied in turn. The desired angles and rates after each."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step=0.002)
    instance = add_arm(plant)
    plant.Finalize()
    joints = [plant.GetJointByName(name, instance) for name in FINGER_JOINT_NAMES]
    drive = FingerDrive(plant, joints, parameters=PARAMS, lead=lead)
    simulator = Simulator(drive)
    context = simulator.get_mutable_context()
    state = np.zeros(plant.num_multibody_states())
    state[[joint.position_start() for joint in joints]] = measured
    drive.GetInputPort("state").FixValue(context, state)
    np.testing.assert_array_equal(drive.GetOutputPort("hand.finger_position_measured").Eval(context), measured)
    results = []
    for command, seconds in commands:
        drive.GetInputPort("hand.finger_velocity_commanded").FixValue(context, np.asarray(command, dtype=float))
        simulator.AdvanceTo(context.get_time() + seconds)
        x = drive.GetOutputPort("x_desired").Eval(context)
        results.append((x[:3].copy(), x[3:].copy()))
    return results


def test_a_stalled_finger_is_asked_for_at_most_the_lead_and_opens_at_once():
    stalled = np.full(3, 0.6)
    (pressing, rate), (opening, opening_rate) = drive_against(stalled, [([0.8] * 3, 0.3), ([-0.8] * 3, 0.02)])
    # Closing on an object that does not give: the desired angle stops FINGER_LEAD ahead.
    np.testing.assert_allclose(pressing, stalled + FINGER_LEAD, atol=1e-12)
    np.testing.assert_array_equal(rate, np.zeros(3))
    # Told to open, it ramps from the measured angle at once: two periods at 0.8 rad/s
    # below it (it would still be pressing from 0.7 had it kept its lead).
    np.testing.assert_allclose(opening, stalled - 0.8 * 0.02, atol=1e-12)
    np.testing.assert_allclose(opening_rate, np.full(3, -0.8), atol=1e-12)


def test_a_free_finger_follows_its_command_within_the_speed_limit_and_the_range():
    [(desired, rate)] = drive_against(np.zeros(3), [([0.05, 5.0, -1.0], 0.055)])
    np.testing.assert_allclose(rate, [0.05, 1.0, 0.0], atol=1e-12)  # 5 rad/s is the 1 rad/s limit; 0 is open
    np.testing.assert_allclose(desired, [0.05 * 0.055, 1.0 * 0.055, 0.0], atol=1e-12)


def test_a_bad_lead_or_joint_list_is_refused():
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step=0.002)
    instance = add_arm(plant)
    plant.Finalize()
    joints = [plant.GetJointByName(name, instance) for name in FINGER_JOINT_NAMES]
    with pytest.raises(ValueError, match=r"lead: expected a finite angle > 0 rad, received 0.0"):
        FingerDrive(plant, joints, parameters=PARAMS, lead=0.0)
    with pytest.raises(ValueError, match=r"finger_joints: expected 3 joints, received 2"):
        FingerDrive(plant, joints[:2], parameters=PARAMS)
