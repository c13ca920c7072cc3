"""KinematicSamples: grape bunches that the kinematic hand takes, carries and drops.

The kinematic station's model of a sample, with no contact dynamics:

- a bunch hangs where the world puts it until the hand closes on it: when the gripper's
  frame {E} is within ``GRASP_RADIUS`` of a hanging bunch's centre, the fingers meet it
  at ``CONTACT_ANGLE`` (``hand.finger_stop``), and once at least two of them press on it
  (within ``PRESS_TOLERANCE`` of that angle) the bunch is held: it moves with {E},
  where it was taken;
- a held bunch is let go when fewer than two fingers press on it: it drops straight
  down at once, onto the container's floor when it is over the container's inside
  (``container`` of the parameter file, on the panel), and from then on rides with the
  robot, else onto the ground, where it stays;
- ``samples.position`` (3N, m, in {O}) are the bunches' centres, bunch k at 3k..3k+2.
"""

import dataclasses
import enum

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from agriq_drake.checks import check_time
from agriq_drake.params import HAND_FINGER_COUNT
from agriq_drake.timing import TIMING
from agriq_drake.values import FrozenValue

__all__ = ["KinematicSamples", "SampleState", "GRASP_RADIUS", "CONTACT_ANGLE_FRACTION", "PRESS_TOLERANCE",
           "HOLDING_FINGERS", "container_box", "inside_container"]

# m: {E} this close to a bunch's centre puts the bunch between the fingers. [choice: the
# controller's grasp errors are millimetres; a bunch is several centimetres across]
GRASP_RADIUS = 0.02
# The fingers meet a bunch at this fraction of hand.closed_rad. [choice: fingertips on a
# bunch of the world's size, half-way through the KG-3's closing]
CONTACT_ANGLE_FRACTION = 0.5
# rad: a finger within this of its contact angle presses on the bunch.
PRESS_TOLERANCE = 0.05
# Fingers that hold a bunch: the thumb against one of the other two.
HOLDING_FINGERS = 2


class SampleState(enum.IntEnum):
    HANGING = 0
    HELD = 1
    DROPPED = 2  # on the ground
    IN_CONTAINER = 3


@dataclasses.dataclass(frozen=True)
class _Samples(FrozenValue):
    states: tuple  # a SampleState per bunch
    positions: np.ndarray  # (N, 3) in {O}; in {R} for a bunch IN_CONTAINER
    held_in_E: np.ndarray | None = None  # the held bunch's centre in {E}


def container_box(parameters):
    """The container's inside in {R}: (lower corner, upper corner) (3 each, m) of the box
    whose floor is the container's bottom face; {R} shares the panel's axes."""
    c = parameters.container
    centre = np.array(c.position, dtype=float) - np.array(parameters.mount.offset, dtype=float)
    half = 0.5 * np.array(c.size, dtype=float)
    return centre - [half[0], half[1], 0.0], centre + [half[0], half[1], c.size[2]]


def _in_R(kinematics, q, point):
    """``point`` (3, in {O}) in {R} of the robot at coordinates ``q``, and X_OR."""
    X_OR = kinematics.X_OR(np.asarray(q, dtype=float)[:5])
    return X_OR[:3, :3].T @ (np.asarray(point, dtype=float) - X_OR[:3, 3]), X_OR


def inside_container(kinematics, parameters, q, point):
    """Whether ``point`` (3, in {O}) lies inside the container's walls, floor to rim, with
    the robot at coordinates ``q`` (12)."""
    p_R, _ = _in_R(kinematics, q, point)
    lower, upper = container_box(parameters)
    return bool(np.all(p_R >= lower) and np.all(p_R <= upper))


class KinematicSamples(LeafSystem):
    """Grape bunches taken, carried and dropped by the kinematic hand (module docstring).

    .. pydrake_system::

        name: KinematicSamples
        input_ports:
        - state.q
        - hand.finger_position_measured
        output_ports:
        - hand.finger_stop
        - samples.position

    ``centres`` (N, 3) are the bunches' centres in {O} at the start, ``radius`` (m) their
    radius (the height of a dropped bunch's centre above the surface it lands on).
    """

    def __init__(self, centres, radius, *, kinematics, parameters, period=TIMING.control_period):
        super().__init__()
        self._period = check_time("period", period)
        centres = np.asarray(centres, dtype=float).reshape(-1, 3)
        self._count = len(centres)
        self._radius = float(radius)
        self._kinematics, self._parameters = kinematics, parameters
        self._contact = CONTACT_ANGLE_FRACTION * float(parameters.hand.closed_rad)
        self._q = self.DeclareVectorInputPort("state.q", 12)
        self._fingers = self.DeclareVectorInputPort("hand.finger_position_measured", HAND_FINGER_COUNT)
        self._samples = self.DeclareAbstractState(AbstractValue.Make(
            _Samples((SampleState.HANGING,) * self._count, centres)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        # X_OE of the robot's coordinates: computed once for the fingers' stop and the update.
        self._X_OE_cache = self.DeclareCacheEntry(
            "X_OE", ValueProducer(allocate=AbstractValue.Make(np.eye(4)).Clone,
                                  calc=lambda c, v: v.set_value(self._kinematics.X_OE(
                                      np.asarray(self._q.Eval(c), dtype=float)))),
            prerequisites_of_calc={self._q.ticket()})
        state = {self.abstract_state_ticket(self._samples)}
        self.DeclareVectorOutputPort("hand.finger_stop", HAND_FINGER_COUNT, self._calc_stop,
                                     prerequisites_of_calc=state | {self._q.ticket()})
        self.DeclareVectorOutputPort("samples.position", 3 * self._count, self._calc_positions,
                                     prerequisites_of_calc=state | {self._q.ticket()})

    def samples(self, context):
        return context.get_abstract_state(self._samples).get_value()

    def states(self, context):
        """The SampleState of each bunch."""
        return self.samples(context).states

    def _calc_positions(self, context, output):
        samples = self.samples(context)
        positions = samples.positions
        if SampleState.IN_CONTAINER in samples.states:
            X_OR = self._kinematics.X_OR(np.asarray(self._q.Eval(context), dtype=float)[:5])
            positions = np.array(positions)
            inside = np.array([state == SampleState.IN_CONTAINER for state in samples.states])
            positions[inside] = positions[inside] @ X_OR[:3, :3].T + X_OR[:3, 3]
        output.SetFromVector(positions.reshape(-1))

    def _X_OE(self, context):
        return self._X_OE_cache.Eval(context)

    def _between_fingers(self, samples, X_OE):
        """The index of the hanging bunch within GRASP_RADIUS of {E}, or None."""
        for k, state in enumerate(samples.states):
            if state == SampleState.HANGING and np.linalg.norm(samples.positions[k] - X_OE[:3, 3]) <= GRASP_RADIUS:
                return k
        return None

    def _calc_stop(self, context, output):
        samples = self.samples(context)
        held = SampleState.HELD in samples.states
        there = held or self._between_fingers(samples, self._X_OE(context)) is not None
        output.SetFromVector(np.full(HAND_FINGER_COUNT, self._contact if there else np.nan))

    def _pressing(self, context):
        fingers = np.asarray(self._fingers.Eval(context), dtype=float)
        return np.count_nonzero(fingers >= self._contact - PRESS_TOLERANCE) >= HOLDING_FINGERS

    def _update(self, context, state):
        samples = self.samples(context)
        X_OE = self._X_OE(context)
        states, positions = list(samples.states), np.array(samples.positions)
        held_in_E = samples.held_in_E
        if SampleState.HELD in states:
            k = states.index(SampleState.HELD)
            if self._pressing(context):
                positions[k] = X_OE[:3, :3] @ held_in_E + X_OE[:3, 3]
            else:
                held_in_E = None
                states[k], positions[k] = self._landing(context, positions[k])
        else:
            k = self._between_fingers(samples, X_OE)
            if k is not None and self._pressing(context):
                states[k] = SampleState.HELD
                held_in_E = X_OE[:3, :3].T @ (positions[k] - X_OE[:3, 3])
            else:
                return  # nothing changes
        state.get_mutable_abstract_state(self._samples).set_value(_Samples(tuple(states), positions, held_in_E))

    def _landing(self, context, point):
        """(state, position) of a bunch let go at ``point``: IN_CONTAINER on the container's
        floor ({R}) if it is over the container's inside, else DROPPED on the ground ({O})."""
        p_R, _ = _in_R(self._kinematics, self._q.Eval(context), point)
        lower, upper = container_box(self._parameters)
        inner = np.all(p_R[:2] >= lower[:2] + self._radius) and np.all(p_R[:2] <= upper[:2] - self._radius)
        if inner and p_R[2] >= lower[2]:
            return SampleState.IN_CONTAINER, np.array([p_R[0], p_R[1], lower[2] + self._radius])
        return SampleState.DROPPED, np.array([point[0], point[1], self._radius])
