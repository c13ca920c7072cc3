"""Kinova Jaco2 over LCM: the command sender and the status receiver, with Drake's conventions.

pydrake binds none of Drake's C++ Jaco LCM systems, so these are Python
LeafSystems with the same ports and units (drake/manipulation/kinova_jaco/:
jaco_command_sender.cc, jaco_status_receiver.cc, jaco_constants.h) and, on the
receiving side, the validation of docs/safety.md rules 4-5 (see :mod:`.receiver`).

Conventions kept from Drake:

- 7 joints and 3 fingers by default (``kJacoDefaultArmNumJoints``,
  ``kJacoDefaultArmNumFingers``); joint angles in rad, joint rates in rad/s,
  ``utime`` in microseconds of the sender's clock (for the command sender its ``time``
  input, which the hardware station gives as the arm status's clock).
- Finger values on the wire are the driver's: the Kinova SDK's 0-6800 read as
  radians (0-118.68); the URDF's finger joints are radians. ``kFingerSdkToUrdf = 1.34 / 118.68`` converts positions and
  velocities (the SDK's 0-6800 range, 118.68 once read as radians, maps onto
  the URDF's 0-1.34 rad); its inverse goes the other way. Finger torques and
  currents are not scaled.
- Joint velocities: Drake's current JacoStatusReceiver passes ``joint_velocity``
  through unscaled on ``velocity_measured``; only its removed ``state`` port
  doubled it ("the Jaco reports half of the actual angular velocity"), and
  Drake's JacoStatusSender still halves what it publishes for that legacy
  receiver. Here the wire carries the true joint rate (docs/lcm_contract.md);
  ``joint_velocity_scale`` (default 1) multiplies what is received, so 2 reads a
  publisher that halves, like Drake's C++ JacoStatusSender.
"""

import math

import numpy as np
from drake import lcmt_jaco_command, lcmt_jaco_status
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.stations.lcm.messages import reject, utime_from_seconds
from agriq_drake.stations.lcm.ranges import check_range
from agriq_drake.stations.lcm.receiver import ValidatingReceiver
from agriq_drake.systems.port_reads import value_or
from agriq_drake.timing import TIMING
from agriq_drake.values import sealed

__all__ = ["FINGER_SDK_TO_URDF", "FINGER_URDF_TO_SDK", "JACO_FINGER_COUNT", "JACO_JOINT_COUNT", "JacoCommandSender",
           "JacoStatusReceiver", "check_count", "check_jaco_status", "checked_jaco_status"]

# drake/manipulation/kinova_jaco/jaco_constants.h: kJacoDefaultArmNumJoints (the arm's joint
# count), kJacoDefaultArmNumFingers, kFingerSdkToUrdf, kFingerUrdfToSdk.
JACO_JOINT_COUNT = ARM_JOINT_COUNT
JACO_FINGER_COUNT = 3
FINGER_SDK_TO_URDF = 1.34 / 118.68
FINGER_URDF_TO_SDK = 1.0 / FINGER_SDK_TO_URDF

_JOINT_FIELDS = ("joint_position", "joint_velocity", "joint_torque", "joint_torque_external", "joint_current")
_FINGER_FIELDS = ("finger_position", "finger_velocity", "finger_torque", "finger_torque_external", "finger_current")


def check_count(message, field, expected):
    value = getattr(message, field)
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value != expected:
        reject(field, expected, repr(value))


def _finite_arrays(message, fields, size, counted_by):
    """The ``fields`` of ``message`` as one (len(fields), size) array, each checked
    for length and finiteness (one vectorized test; the loop runs only to name a
    failure)."""
    for field in fields:
        value = getattr(message, field)
        try:
            length = len(value)
        except TypeError:
            reject(field, f"a sequence of {size} numbers ({counted_by})", type(value).__name__)
        if length != size:
            reject(field, f"{size} values ({counted_by})", f"{length} values")
    try:
        arrays = np.array([getattr(message, field) for field in fields]).reshape(len(fields), size)
    except (TypeError, ValueError):
        arrays = None
    if arrays is None or arrays.dtype.kind not in "iuf":
        for field in fields:
            values = np.asarray(getattr(message, field))
            if values.dtype.kind not in "iuf":
                reject(field, f"{size} numbers", repr(list(getattr(message, field)))[:200])
        reject(", ".join(fields), f"{size} numbers each", "values that are not all numbers")
    arrays = arrays.astype(float)
    finite = np.isfinite(arrays)
    if not finite.all():
        row, column = (int(i[0]) for i in np.nonzero(~finite))
        reject(f"{fields[row]}[{column}]", "a finite number", repr(float(arrays[row, column])))
    return arrays


def _plain_rows(message, fields, size):
    """The ``fields`` of ``message`` as lists of ``size`` finite floats, or None if any is not
    exactly that (then the checked path of :func:`check_jaco_status` decides, and names why)."""
    rows = []
    for field in fields:
        row = getattr(message, field)
        if type(row) not in (tuple, list) or len(row) != size:
            return None
        for value in row:
            if type(value) is not float or not math.isfinite(value):
                return None
        rows.append(row)
    return rows


def _within(values, lower, upper):
    return all(lo <= value <= hi for value, lo, hi in zip(values, lower, upper))


def _jaco_status_on_floats(message, num_joints, num_fingers, joint_velocity_scale, ranges):
    """:func:`check_jaco_status`'s values for a status whose every check passes, computed on
    floats (the same numbers, bit for bit); None as soon as one does not: the checked path
    then rejects it with its reason."""
    if type(message.num_joints) is not int or message.num_joints != num_joints or \
            type(message.num_fingers) is not int or message.num_fingers != num_fingers:
        return None
    joints = _plain_rows(message, _JOINT_FIELDS, num_joints)
    fingers = _plain_rows(message, _FINGER_FIELDS, num_fingers)
    if joints is None or fingers is None:
        return None
    velocity = [value * joint_velocity_scale for value in joints[1]]
    if not all(map(math.isfinite, velocity)):
        return None
    if ranges is not None:
        if num_joints == len(ranges.joint_lower) and not (
                _within(joints[0], ranges.joint_lower_values, ranges.joint_upper_values)
                and _within(velocity, ranges.joint_speed_negated, ranges.joint_speed_values)):
            return None
        to_wire = FINGER_URDF_TO_SDK
        lower, upper = ranges.finger_lower * to_wire, ranges.finger_upper * to_wire
        speed = ranges.finger_speed * to_wire
        if not (all(lower <= value <= upper for value in fingers[0])
                and all(-speed <= value <= speed for value in fingers[1])):
            return None
    return {
        "position": sealed(np.array(joints[0])),
        "velocity": sealed(np.array(velocity)),
        "torque": sealed(np.array(joints[2])),
        "torque_external": sealed(np.array(joints[3])),
        "current": sealed(np.array(joints[4])),
        "finger_position": sealed(np.array([value * FINGER_SDK_TO_URDF for value in fingers[0]])),
        "finger_velocity": sealed(np.array([value * FINGER_SDK_TO_URDF for value in fingers[1]])),
    }


def check_jaco_status(message, *, num_joints=JACO_JOINT_COUNT, num_fingers=JACO_FINGER_COUNT,
                      joint_velocity_scale=1.0, ranges=None):
    """The measured values of a ``drake.lcmt_jaco_status``, or :class:`MessageRejected`.

    Checks the counts (``num_joints``, ``num_fingers`` equal to the expected
    ones), that every array holds that many values, and that all are finite.
    Returns a dict: ``position`` (rad), ``velocity`` (rad/s, times
    ``joint_velocity_scale``), ``torque``, ``torque_external`` (N m), ``current``
    (A) of the joints, and ``finger_position`` (rad), ``finger_velocity`` (rad/s)
    converted from the SDK's units with :data:`FINGER_SDK_TO_URDF`. With ``ranges``
    (a :class:`~agriq_drake.stations.lcm.ranges.StatusRanges`) the joints' and the
    fingers' positions and speeds must also lie within the robot's ranges. ``utime`` is
    not checked here (the receiver orders messages). A status as a decoder gives it (every
    number a float) that passes is checked and converted on floats; any other goes through
    the checks that name what is wrong (:func:`checked_jaco_status`), with the same result.
    """
    values = _jaco_status_on_floats(message, num_joints, num_fingers, joint_velocity_scale, ranges)
    if values is not None:
        return values
    return checked_jaco_status(message, num_joints=num_joints, num_fingers=num_fingers,
                               joint_velocity_scale=joint_velocity_scale, ranges=ranges)


def checked_jaco_status(message, *, num_joints=JACO_JOINT_COUNT, num_fingers=JACO_FINGER_COUNT,
                        joint_velocity_scale=1.0, ranges=None):
    """:func:`check_jaco_status` through its vectorized checks, each naming the field it rejects."""
    check_count(message, "num_joints", num_joints)
    check_count(message, "num_fingers", num_fingers)
    joints = _finite_arrays(message, _JOINT_FIELDS, num_joints, "num_joints")
    fingers = _finite_arrays(message, _FINGER_FIELDS, num_fingers, "num_fingers")
    with np.errstate(over="ignore"):  # an overflow is a rejection, just below
        velocity = joints[1] * joint_velocity_scale
    if not np.all(np.isfinite(velocity)):  # finite on the wire, but not once scaled
        k = int(np.argmax(~np.isfinite(velocity)))
        reject(f"joint_velocity[{k}]", f"a number that stays finite times {joint_velocity_scale:g}",
               repr(float(joints[1][k])))
    finger_position, finger_velocity = fingers[0] * FINGER_SDK_TO_URDF, fingers[1] * FINGER_SDK_TO_URDF
    if ranges is not None and num_joints == len(ranges.joint_lower):
        check_range("joint_position", joints[0], ranges.joint_lower, ranges.joint_upper)
        check_range("joint_velocity", velocity, -ranges.joint_speed, ranges.joint_speed, "rad/s")
    if ranges is not None:  # in the wire's units (the driver's), as received
        to_wire = FINGER_URDF_TO_SDK
        check_range("finger_position", fingers[0], ranges.finger_lower * to_wire,
                            ranges.finger_upper * to_wire, "(the driver's units)")
        check_range("finger_velocity", fingers[1], -ranges.finger_speed * to_wire,
                            ranges.finger_speed * to_wire, "(the driver's units)")
    return {
        "position": joints[0],
        "velocity": velocity,
        "torque": joints[2],
        "torque_external": joints[3],
        "current": joints[4],
        "finger_position": finger_position,
        "finger_velocity": finger_velocity,
    }


class JacoCommandSender(LeafSystem):
    """Packs joint commands into ``drake.lcmt_jaco_command`` messages.

    .. pydrake_system::

        name: JacoCommandSender
        input_ports:
        - position
        - velocity
        - finger_position (optional)
        - finger_velocity (optional)
        - time (optional)
        output_ports:
        - lcmt_jaco_command

    ``position`` and ``velocity`` (``num_joints`` each) are the joint position
    reference (rad, raw Kinova angles) and the joint velocity command (rad/s).
    Unlike Drake's JacoCommandSender, whose two ports hold joints and fingers
    together, the fingers have their own ports, ``finger_position`` and
    ``finger_velocity`` (``num_fingers`` each, URDF radians, sent times
    :data:`FINGER_URDF_TO_SDK`); left unconnected, the fingers are sent position
    0 and velocity 0 (hold, in velocity mode). The message always carries
    ``num_fingers`` fingers, since Drake's JacoCommandReceiver throws on any other
    count. ``utime`` is ``time`` (s) if that port is connected, else the context
    time, in microseconds (:func:`~agriq_drake.stations.lcm.messages.utime_from_seconds`;
    a ``time`` that is not finite falls back to the context time).

    Connect the output to ``LcmPublisherSystem.Make(channel, lcmt_jaco_command,
    lcm, use_cpp_serializer=False, ...)``. The output has direct feedthrough and
    no state (Drake's semantics).

    Last line before the wire, it never sends a non-finite number: a non-finite
    velocity component is sent as 0 (that joint stops) and a non-finite position
    component as 0 with velocity 0 for that joint (drivers run the Jaco2 in
    velocity mode, where the position is a reference only; see
    docs/lcm_contract.md). Limits are the SafetyLimiter's job, upstream.
    """

    def __init__(self, num_joints=JACO_JOINT_COUNT, num_fingers=JACO_FINGER_COUNT):
        super().__init__()
        for name, value in (("num_joints", num_joints), ("num_fingers", num_fingers)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name}: expected an integer >= 0, received {value!r}")
        self._num_joints = int(num_joints)
        self._num_fingers = int(num_fingers)
        self._no_fingers = sealed(np.zeros(self._num_fingers))  # an unconnected finger input
        self._position = self.DeclareVectorInputPort("position", self._num_joints)
        self._velocity = self.DeclareVectorInputPort("velocity", self._num_joints)
        self._finger_position = self.DeclareVectorInputPort("finger_position", self._num_fingers)
        self._finger_velocity = self.DeclareVectorInputPort("finger_velocity", self._num_fingers)
        self._time = self.DeclareVectorInputPort("time", 1)
        self.DeclareAbstractOutputPort("lcmt_jaco_command", lambda: AbstractValue.Make(lcmt_jaco_command()),
                                       self._calc_command)

    @staticmethod
    def _sanitized(position, velocity):
        position = np.array(position, dtype=float)
        velocity = np.array(velocity, dtype=float)
        stop = ~(np.isfinite(position) & np.isfinite(velocity))
        velocity[stop] = 0.0
        position[~np.isfinite(position)] = 0.0
        return position, velocity

    def _calc_command(self, context, output):
        time = value_or(self._time, context, (context.get_time(),))[0]
        position, velocity = self._sanitized(self._position.Eval(context), self._velocity.Eval(context))
        finger_position, finger_velocity = self._sanitized(value_or(self._finger_position, context, self._no_fingers),
                                                           value_or(self._finger_velocity, context, self._no_fingers))
        message = lcmt_jaco_command()
        message.utime = utime_from_seconds(time, context.get_time())
        message.num_joints = self._num_joints
        message.joint_position = position.tolist()
        message.joint_velocity = velocity.tolist()
        message.num_fingers = self._num_fingers
        message.finger_position = (finger_position * FINGER_URDF_TO_SDK).tolist()
        message.finger_velocity = (finger_velocity * FINGER_URDF_TO_SDK).tolist()
        output.set_value(message)


class JacoStatusReceiver(ValidatingReceiver):
    """Unpacks ``drake.lcmt_jaco_status`` messages into measured joint signals, validated.

    .. pydrake_system::

        name: JacoStatusReceiver
        input_ports:
        - lcmt_jaco_status
        output_ports:
        - position_measured
        - velocity_measured
        - torque_measured
        - torque_external
        - current
        - finger_position_measured
        - finger_velocity_measured
        - time_measured
        - valid
        - status_age
        - sender_time
        - restarts
        - status_valid

    Connect the input to an ``LcmSubscriberSystem`` of ``lcmt_jaco_status``
    (preferably :func:`~agriq_drake.stations.lcm.messages.MakeTolerantLcmSubscriber`),
    or feed it raw datagrams (``bytes``), which it decodes itself. Joint outputs
    have ``num_joints`` entries (rad, rad/s, N m, A), finger outputs
    ``num_fingers`` (URDF rad and rad/s, converted with :data:`FINGER_SDK_TO_URDF`);
    port names follow Drake's JacoStatusReceiver, which puts joints and fingers in
    one vector where this one separates them.

    A message is accepted when :func:`check_jaco_status` passes and its ``utime``
    is newer than the last accepted one; otherwise it is rejected and counted
    (:meth:`rejections`, :meth:`last_rejection`) and the outputs keep the last
    accepted message. Before any is accepted, ``valid`` is 0, ``status_age`` is
    inf and the measured outputs are zeros that are not a measurement (Drake's
    receiver outputs the same zeros with no flag). See :class:`ValidatingReceiver`
    for ``status_age``, ``time_measured`` and ``sender_time``; ``status_valid`` is 1 while
    the last accepted status is younger than ``status_timeout``.

    Parameters
    ----------
    num_joints, num_fingers : int
        Expected counts (a message with others is rejected). Default 7 and 3.
    joint_velocity_scale : float
        Factor on the received ``joint_velocity`` (default 1; 2 reads Drake's C++
        JacoStatusSender, which halves).
    ranges : StatusRanges, optional
        The robot's physical ranges (:func:`~agriq_drake.stations.lcm.ranges.status_ranges`):
        a status outside them is rejected, naming the field.
    status_timeout : float
        s (default ``TIMING.status_timeout``): how long an accepted status keeps ``status_valid`` at 1.
    queue : DatagramQueue, optional
        Take the statuses from this queue instead of the input port (:class:`ValidatingReceiver`).
    commit_each_step : bool
        False: no per-step commit, the loop's ``take_in`` at each tick commits (with a ``queue`` only).
    """

    def __init__(self, num_joints=JACO_JOINT_COUNT, num_fingers=JACO_FINGER_COUNT, *, joint_velocity_scale=1.0,
                 ranges=None, status_timeout=TIMING.status_timeout, queue=None, commit_each_step=True):
        for name, value in (("num_joints", num_joints), ("num_fingers", num_fingers)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name}: expected an integer >= 0, received {value!r}")
        scale = float(joint_velocity_scale)
        if not (np.isfinite(scale) and scale > 0.0):
            raise ValueError(f"joint_velocity_scale: expected a finite factor > 0, received {joint_velocity_scale!r}")
        super().__init__(lcmt_jaco_status, "lcmt_jaco_status", queue=queue, commit_each_step=commit_each_step)
        self._num_joints = int(num_joints)
        self._num_fingers = int(num_fingers)
        self._joint_velocity_scale = scale
        self._ranges = ranges
        sizes = {"position": self._num_joints, "velocity": self._num_joints, "torque": self._num_joints,
                 "torque_external": self._num_joints, "current": self._num_joints,
                 "finger_position": self._num_fingers, "finger_velocity": self._num_fingers}
        for port, key in (("position_measured", "position"), ("velocity_measured", "velocity"),
                          ("torque_measured", "torque"), ("torque_external", "torque_external"),
                          ("current", "current"), ("finger_position_measured", "finger_position"),
                          ("finger_velocity_measured", "finger_velocity")):
            self.DeclareVectorOutputPort(port, sizes[key], self._vector_copier(key),
                                         prerequisites_of_calc={self._memory_ticket})
        self._declare_status_outputs()
        self._declare_status_valid(status_timeout)

    def _check(self, message):
        return check_jaco_status(message, num_joints=self._num_joints, num_fingers=self._num_fingers,
                                 joint_velocity_scale=self._joint_velocity_scale, ranges=self._ranges)
