"""The arm's joint moves tick by tick: which move, where its reference is now, whether it is over.

A transition function over plain values for
:class:`~agriq_drake.systems.arm_trajectory.ArmTrajectory`: :func:`latch` and
:func:`update` take the :class:`Reference` and :class:`Activity` of the last tick
and the :class:`ArmInputs` of this one to the next pair, and :func:`velocity_command`
is the velocity sent with a reference. Each move is a :class:`JointMove`.
"""

import dataclasses
import math
import typing

import numpy as np

from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.planning.trajectories import JointMove, wrap_to_pi
from agriq_drake.values import FrozenValue

__all__ = ["ARRIVAL_TOLERANCE", "ArmLimits", "ArmInputs", "Reference", "Activity", "arrived", "check_goal",
           "latch", "update", "velocity_command", "closing_velocity"]

# rad per joint: with a position gain, a move is done only once the measured arm
# is this close to its end (0.3 deg: about 2 mm at the gripper). The profile's
# clock alone is not enough when the measurements lag (over LCM, under load).
ARRIVAL_TOLERANCE = math.radians(0.3)


@dataclasses.dataclass(frozen=True)
class ArmLimits:
    """What stays fixed: the arm's limits (rad/s, rad/s^2, rad; ``continuous`` marks the
    joints without position limits) and the position gain (1/s, 0 for a bare profile)."""

    speed: np.ndarray
    acceleration: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    continuous: np.ndarray
    position_gain: float = 0.0


class ArmInputs(typing.NamedTuple):
    """What one tick reads."""

    measured: np.ndarray  # (7,) the measured arm, rad
    goal: np.ndarray  # (7,) the goal, rad
    goal_valid: bool  # goal is a goal
    status_valid: bool  # measured is a valid status
    stopped: bool  # the SafetyLimiter's command last tick was a stop


class Reference(typing.NamedTuple):
    """The reference of a tick: position and profile velocity, the move over (``done``), and
    whether the velocity command closes on the position (``closing``)."""

    position: np.ndarray
    velocity: np.ndarray
    done: bool
    closing: bool


@dataclasses.dataclass(frozen=True)
class Activity(FrozenValue):
    """The last accepted goal, and the move towards it (None when holding): a
    :class:`~agriq_drake.values.FrozenValue` (its arrays are read-only; nothing changes a
    JointMove once made), held as ArmTrajectory's abstract state."""

    goal: np.ndarray | None = None
    move: JointMove | None = None
    start_time: float = 0.0
    refused: np.ndarray | None = None  # the last goal refused, not retried until it changes
    refusal: str = ""
    latched: bool = False  # the hold position was taken from a valid measurement
    interrupted: bool = False  # a safety stop came during the move: restart it from rest when the stop ends


def arrived(limits, goal, measured):
    """The measured arm is within ARRIVAL_TOLERANCE of ``goal`` on every joint (or, without
    a position gain, the arm is not being closed on: the profile's end is the answer)."""
    if limits.position_gain == 0.0:
        return True
    if measured is None or not np.all(np.isfinite(measured)):
        return False
    error = measured - goal
    error = np.where(limits.continuous, wrap_to_pi(error), error)
    return bool(np.all(np.abs(error) <= ARRIVAL_TOLERANCE))


def check_goal(limits, goal):
    """Raise ValueError unless ``goal`` is finite and within the position limits."""
    if not np.all(np.isfinite(goal)):
        raise ValueError(f"arm.goal: expected finite joint angles, received {goal.tolist()}")
    outside = (goal < limits.lower) | (goal > limits.upper)
    if np.any(outside):
        k = int(np.argmax(outside))
        raise ValueError(f"arm.goal: joint {k + 1} at {goal[k]:.6g} rad is outside its limits "
                         f"[{limits.lower[k]:.6g}, {limits.upper[k]:.6g}] rad")


def _hold(position, done=True, closing=False):
    return Reference(position, np.zeros(ARM_JOINT_COUNT), done, closing)


def latch(reference, activity, inputs):
    """Hold the measured position once it is a valid one; until then stand still where the reference is."""
    measured = np.asarray(inputs.measured)
    if inputs.status_valid and np.all(np.isfinite(measured)):
        return _hold(measured), Activity(latched=True)
    return _hold(reference.position), activity


def _restart(limits, reference, activity, inputs, time):
    """The interrupted move again, from rest at the measured position to its end, from ``time``."""
    measured = np.array(inputs.measured)
    try:
        move = JointMove(measured, activity.move.q_end, limits.speed, limits.acceleration, limits.continuous)
    except ValueError:  # no usable measurement: go on from where the reference was held
        held = reference.position.copy()
        move = JointMove(held, activity.move.q_end, limits.speed, limits.acceleration, limits.continuous)
    return activity.replace(move=move, start_time=time, interrupted=False)


def update(limits, reference, activity, inputs, time):
    """(Reference, Activity) of the tick at ``time``."""
    if not activity.latched:
        return latch(reference, activity, inputs)
    if inputs.stopped:
        if (activity.move is not None and not activity.interrupted
                and time - activity.start_time < activity.move.duration):
            activity = activity.replace(interrupted=True)
        return reference._replace(velocity=np.zeros(ARM_JOINT_COUNT), closing=False), activity
    if activity.interrupted:
        activity = _restart(limits, reference, activity, inputs, time)
    if inputs.goal_valid:
        goal = np.array(inputs.goal)
        new = activity.goal is None or not np.array_equal(goal, activity.goal)
        if new and not (activity.refused is not None and np.array_equal(goal, activity.refused)):
            try:
                check_goal(limits, goal)
                move = JointMove(inputs.measured, goal, limits.speed, limits.acceleration, limits.continuous)
            except ValueError as error:
                activity = activity.replace(refused=goal, refusal=str(error))
            else:
                activity = Activity(goal=goal, move=move, start_time=time, latched=True)
    if activity.move is None:  # holding the latched measurement
        return reference._replace(velocity=np.zeros(ARM_JOINT_COUNT), closing=True), activity
    elapsed = time - activity.start_time
    if elapsed >= activity.move.duration:
        measured = np.asarray(inputs.measured)
        return _hold(activity.move.q_end, done=arrived(limits, activity.move.q_end, measured), closing=True), activity
    return Reference(activity.move.position(elapsed), activity.move.velocity(elapsed), False, True), activity


def velocity_command(limits, reference, measured):
    """The profile's velocity + position_gain (position - measured), within the speed limits; the
    bare profile without a gain, while not closing, or with a non-finite measurement."""
    if limits.position_gain == 0.0 or not reference.closing:
        return reference.velocity
    return closing_velocity(limits, reference.velocity, reference.position, measured)


def closing_velocity(limits, velocity, position, measured):
    """``velocity`` + position_gain (``position`` - ``measured``) within the speed limits, for a
    reference that closes on the measurement; ``velocity`` itself when ``measured`` is not finite."""
    if not np.all(np.isfinite(measured)):
        return velocity
    return np.clip(velocity + limits.position_gain * (position - measured), -limits.speed, limits.speed)
