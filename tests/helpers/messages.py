"""Status messages as the robot's drivers publish them, for the tests of the LCM path."""

import math

import numpy as np
from drake import lcmt_jaco_status

from agriq_drake.lcmtypes import lcmt_agriq_base_status

JOINT_FIELDS = ("joint_position", "joint_velocity", "joint_torque", "joint_torque_external", "joint_current")
FINGER_FIELDS = ("finger_position", "finger_velocity", "finger_torque", "finger_torque_external", "finger_current")


# A pose inside every joint's range (raw Kinova angles: joints 2, 4 and 6 are limited around pi).
DEFAULT_POSITION = np.linspace(0.1, 0.7, 7) + np.array([0.0, np.pi, 0.0, np.pi, 0.0, np.pi, 0.0])


def jaco_status(utime=10_000, position=None, velocity=None, finger_position=None, **overrides):
    message = lcmt_jaco_status()
    message.utime = utime
    message.num_joints = 7
    message.num_fingers = 3
    for field in JOINT_FIELDS:
        setattr(message, field, [0.0] * 7)
    for field in FINGER_FIELDS:
        setattr(message, field, [0.0] * 3)
    message.joint_position = list(position if position is not None else DEFAULT_POSITION)
    message.joint_velocity = list(velocity if velocity is not None else np.linspace(-0.3, 0.3, 7))
    message.joint_torque = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    message.joint_current = [0.5] * 7
    message.finger_position = list(finger_position if finger_position is not None else [0.0, 59.34, 118.68])
    for field, value in overrides.items():
        setattr(message, field, value)
    return message


def base_status(utime=10_000, **overrides):
    message = lcmt_agriq_base_status()
    message.utime = utime
    message.left_wheel_angle, message.right_wheel_angle = 1.5, -2.5
    message.left_wheel_velocity, message.right_wheel_velocity = 0.75, -0.25
    message.articulation_angle = math.radians(12.0)
    message.pitch_angle = math.radians(20.0)
    for field, value in overrides.items():
        setattr(message, field, value)
    return message
