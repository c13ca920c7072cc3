"""The hand's grasp tick by tick: close or open the fingers, and say what they found.

A transition function over plain values for :class:`~agriq_drake.systems.hand.HandController`:
:func:`step` takes the :class:`Grip` of the last tick, the command and the measured finger
angles (Drake's finger convention, rad: 0 open, ``closed`` closed on nothing) to the next
Grip, whose ``velocity`` is the finger velocity to request and whose ``verdict`` is:

- ``GRASPED``: closing, the fingers stalled on an object short of closed, at least
  ``HOLDING_FINGERS`` of them;
- ``MISSED``: closing, fewer than ``HOLDING_FINGERS`` stopped short of closed: the hand
  closed on nothing (or on too little to hold);
- ``LOST``: after GRASPED, the fingers closed on past their grasp (the object slipped
  out) until fewer than ``HOLDING_FINGERS`` hold it;
- ``OPENED``: opening, every finger is open;
- ``MOVING``: a command is being carried out and nothing is known yet; ``IDLE`` before
  any command.

A finger stalls when it has not closed by ``STALL_STEP`` for ``STALL_TIME``: a velocity
driven finger pressed on an object stops moving, one closing freely does not.
"""

import dataclasses
import enum

import numpy as np

from agriq_drake.params import HAND_FINGER_COUNT
from agriq_drake.values import FrozenValue

__all__ = ["HandCommand", "Verdict", "Grip", "HandLimits", "STALL_STEP", "STALL_TIME", "CLOSED_TOLERANCE",
           "OPEN_TOLERANCE", "SLIP_ANGLE", "HOLDING_FINGERS", "CLOSING_SPEED_FRACTION", "step"]

# rad: a finger within this of closed is closed on nothing.
CLOSED_TOLERANCE = 0.05
# rad: a finger within this of 0 is open.
OPEN_TOLERANCE = 0.02
# rad and s: a finger that has not closed by STALL_STEP in STALL_TIME has stalled. [choice: at
# the closing speed a free finger moves 0.16 rad in 0.2 s, eight times the step]
STALL_STEP = 0.02
STALL_TIME = 0.2
# rad: a holding finger that closes this much beyond its grasp angle no longer holds.
SLIP_ANGLE = 0.15
# The fingers that must hold an object: the thumb against at least one of the other two.
HOLDING_FINGERS = 2
# The closing and opening speed, as a fraction of the fingers' speed limit. [choice]
CLOSING_SPEED_FRACTION = 0.8


class HandCommand(enum.IntEnum):
    """What the supervisor asks of the hand (the ``hand.command`` port's value)."""

    HOLD = 0  # keep the fingers where they are
    OPEN = 1
    CLOSE = 2


class Verdict(enum.IntEnum):
    """What the hand reports (the ``hand.verdict`` port's value)."""

    IDLE = 0
    MOVING = 1
    OPENED = 2
    GRASPED = 3
    MISSED = 4
    LOST = 5


@dataclasses.dataclass(frozen=True)
class HandLimits:
    """The fingers' range (``closed``, rad) and speed limit (rad/s)."""

    closed: float
    speed_limit: float


@dataclasses.dataclass(frozen=True)
class Grip(FrozenValue):
    """The hand's memory: a :class:`~agriq_drake.values.FrozenValue` (HandController's
    abstract state)."""

    command: HandCommand = HandCommand.HOLD
    verdict: Verdict = Verdict.IDLE
    velocity: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(HAND_FINGER_COUNT))
    progress: np.ndarray | None = None  # per finger, the angle it last closed past by STALL_STEP
    progress_time: np.ndarray | None = None  # per finger, when
    grasp: np.ndarray | None = None  # the finger angles at GRASPED


_STILL = np.zeros(HAND_FINGER_COUNT)


def _holding(limits, fingers, grasp):
    """Which fingers hold an object: short of closed and, once grasped, not slipped past their grasp angle."""
    short = fingers < limits.closed - CLOSED_TOLERANCE
    return short if grasp is None else short & (fingers - grasp < SLIP_ANGLE)


def step(limits, grip, command, fingers, now):
    """The Grip after one tick at time ``now``: ``command`` (a HandCommand) and the measured
    finger angles ``fingers`` (3, rad). A non-finite measurement requests no motion and
    keeps the verdict."""
    command = HandCommand(command)
    fingers = np.asarray(fingers, dtype=float)
    if not np.all(np.isfinite(fingers)):
        return grip.replace(velocity=_STILL) if np.any(grip.velocity) else grip
    if command != grip.command:  # a new command starts from nothing known
        grip = Grip(command=command, verdict=Verdict.IDLE if command == HandCommand.HOLD else Verdict.MOVING,
                    progress=fingers, progress_time=np.full(HAND_FINGER_COUNT, now))
    speed = CLOSING_SPEED_FRACTION * limits.speed_limit
    if command == HandCommand.HOLD:
        return grip if not np.any(grip.velocity) else grip.replace(velocity=_STILL)
    if command == HandCommand.OPEN:
        opened = bool(np.all(fingers <= OPEN_TOLERANCE))
        verdict = Verdict.OPENED if opened else Verdict.MOVING
        velocity = np.where(fingers > 0.0, -speed, 0.0)
        if verdict == grip.verdict and np.array_equal(velocity, grip.velocity):
            return grip  # nothing new: the same memory (no copy made each tick)
        return grip.replace(verdict=verdict, velocity=velocity)
    # CLOSE: keep closing (a stalled finger keeps pressing), and judge once the fingers stop.
    velocity = np.full(HAND_FINGER_COUNT, speed)
    moved = fingers - grip.progress >= STALL_STEP
    if moved.any() or not np.array_equal(velocity, grip.velocity):
        grip = grip.replace(velocity=velocity, progress=np.where(moved, fingers, grip.progress),
                            progress_time=np.where(moved, now, grip.progress_time))
    progress_time = grip.progress_time
    if grip.verdict == Verdict.GRASPED:
        if np.count_nonzero(_holding(limits, fingers, grip.grasp)) < HOLDING_FINGERS:
            return grip.replace(verdict=Verdict.LOST)
        return grip
    if grip.verdict != Verdict.MOVING:  # MISSED or LOST: final until the next command
        return grip
    closed = fingers >= limits.closed - CLOSED_TOLERANCE
    stalled = closed | (now - progress_time >= STALL_TIME)
    if not np.all(stalled):
        return grip
    if np.count_nonzero(~closed) >= HOLDING_FINGERS:
        return grip.replace(verdict=Verdict.GRASPED, grasp=fingers)
    return grip.replace(verdict=Verdict.MISSED)
