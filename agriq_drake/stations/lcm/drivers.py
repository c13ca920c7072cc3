"""The robot's side of the LCM contract: what the arm, base and perception drivers do.

The hardware emulator (:func:`agriq_drake.builders.MakeEmulator`) puts these systems
around a simulated station so that it behaves, on LCM, like the real drivers of
docs/lcm_contract.md:

- :class:`JacoCommandReceiver` plays the Kinova driver in velocity mode and the arm:
  by default as drake-jaco-driver is, every valid ``lcmt_jaco_command`` executed as
  it arrives and nothing sent once they stop, the arm stopping on its own buffer
  ``KINOVA_BUFFER`` s later; or (``ordered=True, expiry=ARM_COMMAND_EXPIRY``) a driver
  that meets docs/lcm_contract.md A4;
- :class:`BaseCommandReceiver` plays the base firmware's 10 ms wheel-speed loop:
  it stops the wheels and the pitch motor after 100 ms without a valid command;
- :class:`PerceptionRequestReceiver` gives the perception node the controller's
  request;
- :class:`JacoStatusSender`, :class:`BaseStatusSender` and :class:`TargetSender`
  pack the station's measurements and observations.

Receivers validate like the controller's (:class:`ValidatingReceiver`): a
malformed command (and, ordered, a stale one) is rejected, counted and treated as absent.
The senders stamp from ``clock_origin``, the Unix time at the emulator's start.
"""

import math
import numbers

import numpy as np
from drake import lcmt_jaco_command, lcmt_jaco_status
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from agriq_drake.checks import check_time
from agriq_drake.lcmtypes import (lcmt_agriq_base_command, lcmt_agriq_base_status, lcmt_agriq_perception_request,
                                  lcmt_agriq_target)
from agriq_drake.stations.lcm.jaco import (FINGER_SDK_TO_URDF, FINGER_URDF_TO_SDK, JACO_FINGER_COUNT, JACO_JOINT_COUNT,
                                           check_count)
from agriq_drake.stations.lcm.messages import (finite_array, finite_number, finite_or_zero, reject,
                                               utime_from_seconds)
from agriq_drake.stations.lcm.receiver import ValidatingReceiver
from agriq_drake.stations.lcm.target import ARM_BASE_FRAME
from agriq_drake.stations.perception import NO_TARGET
from agriq_drake.systems.port_reads import value_or
from agriq_drake.timing import TIMING, expired

__all__ = ["ARM_COMMAND_EXPIRY", "BASE_COMMAND_EXPIRY", "KINOVA_BUFFER", "BaseCommandReceiver", "BaseStatusSender",
           "JacoCommandReceiver", "JacoStatusSender", "PerceptionRequestReceiver", "PerceptionRequestSender",
           "TargetSender", "check_base_command", "check_jaco_command", "check_perception_request"]

# s without a valid command after which the arm driver stops the arm, and the base
# firmware the wheels and the pitch (agriq_drake.timing).
ARM_COMMAND_EXPIRY = TIMING.arm_command_expiry
BASE_COMMAND_EXPIRY = TIMING.base_command_expiry
# s the Jaco2 keeps moving at its last velocity once drake-jaco-driver stops sending (the driver
# sends nothing when no command came, and the arm "will stop moving after a short period of
# time": its README). [estimate: the period is not documented; 0.1 s, the base firmware's command
# expiry, until it is measured on the arm]
KINOVA_BUFFER = 0.1


def _clock_origin(value):
    """``clock_origin`` (s) as whole microseconds, added to the stamps exactly."""
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"clock_origin: expected a finite time >= 0 s, received {value!r}")
    return int(round(value * 1e6))


def check_jaco_command(message, *, num_joints=JACO_JOINT_COUNT, num_fingers=JACO_FINGER_COUNT):
    """``{"position", "velocity"}`` (rad, rad/s) of the joints and ``{"finger_position",
    "finger_velocity"}`` of the fingers (rad, rad/s, from the wire's units times
    ``FINGER_SDK_TO_URDF``) of an ``lcmt_jaco_command``, or MessageRejected."""
    check_count(message, "num_joints", num_joints)
    check_count(message, "num_fingers", num_fingers)
    return {"position": finite_array(message.joint_position, "joint_position", num_joints),
            "velocity": finite_array(message.joint_velocity, "joint_velocity", num_joints),
            "finger_position": finite_array(message.finger_position, "finger_position", num_fingers)
            * FINGER_SDK_TO_URDF,
            "finger_velocity": finite_array(message.finger_velocity, "finger_velocity", num_fingers)
            * FINGER_SDK_TO_URDF}


def check_base_command(message):
    """``{"wheels" (2), "pitch_rate" (1)}`` of an ``lcmt_agriq_base_command``, or MessageRejected."""
    left, right, pitch_rate = (finite_number(message, field) for field in (
        "left_wheel_velocity", "right_wheel_velocity", "pitch_rate"))
    return {"wheels": np.array([left, right]), "pitch_rate": np.array([pitch_rate])}


def check_perception_request(message):
    """``{"request" (1)}`` of an ``lcmt_agriq_perception_request``, or MessageRejected."""
    request = message.request
    if isinstance(request, bool) or not isinstance(request, numbers.Integral) or request < 0:
        reject("request", "an integer >= 0 (k asks for target k - 1; 0 for none)", repr(request))
    return {"request": np.array([float(request)])}


class _ExpiringCommandReceiver(ValidatingReceiver):
    """A command receiver whose velocity-like outputs fall to zero ``expiry`` s after
    the last valid command (and are zero before the first)."""

    def __init__(self, lcm_type, input_name, expiry, *, ordered=True):
        expiry = check_time("expiry", expiry)
        super().__init__(lcm_type, input_name, ordered=ordered)
        self._expiry = expiry

    def _live(self, context):
        """The values of the last valid command, or None if there is none or it expired."""
        memory = self.memory(context)
        if memory.values is None or expired(context.get_time() - memory.accepted_time, self._expiry):
            return None
        return memory.values

    def _expiring(self, key, size):
        def calc(context, output):
            values = self._live(context)
            output.SetFromVector(np.zeros(size) if values is None else values[key])
        return calc

    def _declare_expiring(self, name, key, size):
        self.DeclareVectorOutputPort(name, size, self._expiring(key, size),
                                     prerequisites_of_calc={self._memory_ticket, self.time_ticket()})


class JacoCommandReceiver(_ExpiringCommandReceiver):
    """The Kinova driver and arm's view of ``lcmt_jaco_command``: velocity mode, as the real chain.

    .. pydrake_system::

        name: JacoCommandReceiver
        input_ports:
        - lcmt_jaco_command
        output_ports:
        - arm.position_commanded
        - arm.velocity_commanded
        - hand.finger_velocity_commanded
        - time_measured
        - valid
        - status_age
        - sender_time

    ``arm.velocity_commanded`` (7, rad/s) is the last valid command's joint velocity;
    ``hand.finger_velocity_commanded`` (3, rad/s) its finger velocity.
    ``arm.position_commanded`` (7, rad) is its position reference (zeros before any;
    velocity mode does not act on it).

    By default this is drake-jaco-driver and the Jaco2 (``src/kinova_driver.cc``, its
    README): every valid command is executed as it arrives, whatever its ``utime``
    (``ordered=False``), and when commands stop the driver sends nothing more: the arm
    keeps its last velocity until its own buffer runs out, ``expiry`` =
    ``KINOVA_BUFFER`` s after the last command, and then stops ("the arm will stop moving
    after a short period of time"; the period is an estimate). ``ordered=True, expiry=
    ARM_COMMAND_EXPIRY`` is a driver that meets docs/lcm_contract.md A4: newer commands
    only, and an explicit stop 50 ms after they stop.
    """

    def __init__(self, *, expiry=None, ordered=False):
        super().__init__(lcmt_jaco_command, "lcmt_jaco_command", KINOVA_BUFFER if expiry is None else expiry,
                         ordered=ordered)
        self.DeclareVectorOutputPort("arm.position_commanded", JACO_JOINT_COUNT, self._vector_copier("position"),
                                     prerequisites_of_calc={self._memory_ticket})
        self._declare_expiring("arm.velocity_commanded", "velocity", JACO_JOINT_COUNT)
        self._declare_expiring("hand.finger_velocity_commanded", "finger_velocity", JACO_FINGER_COUNT)
        self._declare_status_outputs()

    def _check(self, message):
        return check_jaco_command(message)


class BaseCommandReceiver(_ExpiringCommandReceiver):
    """The base firmware's view of ``lcmt_agriq_base_command``: wheel speeds and pitch rate with expiry.

    .. pydrake_system::

        name: BaseCommandReceiver
        input_ports:
        - lcmt_agriq_base_command
        output_ports:
        - base.wheel_velocity_commanded
        - base.pitch_rate_commanded
        - time_measured
        - valid
        - status_age
        - sender_time

    Both outputs are the last valid command's, or zero ``expiry`` s after it (and
    before any).
    """

    def __init__(self, *, expiry=BASE_COMMAND_EXPIRY):
        super().__init__(lcmt_agriq_base_command, "lcmt_agriq_base_command", expiry)
        self._declare_expiring("base.wheel_velocity_commanded", "wheels", 2)
        self._declare_expiring("base.pitch_rate_commanded", "pitch_rate", 1)
        self._declare_status_outputs()

    def _check(self, message):
        return check_base_command(message)


class PerceptionRequestReceiver(ValidatingReceiver):
    """The perception node's view of ``lcmt_agriq_perception_request``.

    .. pydrake_system::

        name: PerceptionRequestReceiver
        input_ports:
        - lcmt_agriq_perception_request
        output_ports:
        - perception.request
        - time_measured
        - valid
        - status_age
        - sender_time

    ``perception.request`` (1) is the last valid request, 0 (none) before any.
    """

    def __init__(self):
        super().__init__(lcmt_agriq_perception_request, "lcmt_agriq_perception_request")
        self.DeclareVectorOutputPort("perception.request", 1, self._vector_copier("request"),
                                     prerequisites_of_calc={self._memory_ticket})
        self._declare_status_outputs()

    def _check(self, message):
        return check_perception_request(message)


class JacoStatusSender(LeafSystem):
    """Packs the arm's measurements into ``drake.lcmt_jaco_status`` (the driver's status).

    .. pydrake_system::

        name: JacoStatusSender
        input_ports:
        - arm.position_measured
        - arm.velocity_measured
        - hand.finger_position_measured
        - arm.torque_measured (optional)
        - hand.finger_velocity_measured (optional)
        output_ports:
        - lcmt_jaco_status

    What drake-jaco-driver's ``PublishStatus`` (``src/kinova_driver.cc``) fills, from the
    station: joint positions (rad) and velocities (rad/s, the true rate:
    docs/lcm_contract.md), ``joint_torque`` (N m, the SDK's AngularForce: the station's
    ``arm.torque_measured``), the 3 finger positions and velocities (rad, rad/s, sent
    times ``FINGER_URDF_TO_SDK`` as Drake's JacoStatusSender does: the driver's units,
    0-118.68 for positions). Not simulated, sent as 0: ``joint_torque_external`` (the
    SDK's gravity-free AngularForce), currents and the fingers' torques. An optional
    input left unconnected is sent as 0. ``utime`` is ``clock_origin`` plus the context
    time (drake-jaco-driver stamps with ``gettimeofday()``: give the Unix time at the
    start). Stateless, direct feedthrough.
    """

    def __init__(self, *, clock_origin=0.0):
        super().__init__()
        self._origin = _clock_origin(clock_origin)
        self._position = self.DeclareVectorInputPort("arm.position_measured", JACO_JOINT_COUNT)
        self._velocity = self.DeclareVectorInputPort("arm.velocity_measured", JACO_JOINT_COUNT)
        self._fingers = self.DeclareVectorInputPort("hand.finger_position_measured", JACO_FINGER_COUNT)
        self._torque = self.DeclareVectorInputPort("arm.torque_measured", JACO_JOINT_COUNT)
        self._finger_velocity = self.DeclareVectorInputPort("hand.finger_velocity_measured", JACO_FINGER_COUNT)
        self.DeclareAbstractOutputPort("lcmt_jaco_status", lambda: AbstractValue.Make(lcmt_jaco_status()),
                                       self._calc)

    def _calc(self, context, output):
        message = lcmt_jaco_status()
        message.utime = self._origin + utime_from_seconds(context.get_time(), 0.0)
        message.num_joints = JACO_JOINT_COUNT
        message.joint_position = finite_or_zero(self._position.Eval(context)).tolist()
        message.joint_velocity = finite_or_zero(self._velocity.Eval(context)).tolist()
        zeros = [0.0] * JACO_JOINT_COUNT
        torque = value_or(self._torque, context)
        message.joint_torque = zeros if torque is None else finite_or_zero(torque).tolist()
        message.joint_torque_external = message.joint_current = zeros
        message.num_fingers = JACO_FINGER_COUNT
        message.finger_position = (finite_or_zero(self._fingers.Eval(context)) * FINGER_URDF_TO_SDK).tolist()
        fingers = [0.0] * JACO_FINGER_COUNT
        finger_velocity = value_or(self._finger_velocity, context)
        message.finger_velocity = (fingers if finger_velocity is None
                                   else (finite_or_zero(finger_velocity) * FINGER_URDF_TO_SDK).tolist())
        message.finger_torque = message.finger_torque_external = message.finger_current = fingers
        output.set_value(message)


class BaseStatusSender(LeafSystem):
    """Packs the base's measurements into ``lcmt_agriq_base_status`` (the firmware's status).

    .. pydrake_system::

        name: BaseStatusSender
        input_ports:
        - base.wheel_velocity_measured
        - base.articulation_measured
        - base.pitch_measured
        output_ports:
        - lcmt_agriq_base_status

    The wheel angles are the measured wheel speeds integrated every ``period``
    (the firmware counts encoder ticks; the simulated stations give speeds only).
    ``utime`` is ``clock_origin`` plus the context time.
    """

    def __init__(self, *, period=TIMING.control_period, clock_origin=0.0):
        super().__init__()
        self._origin = _clock_origin(clock_origin)
        self._wheels = self.DeclareVectorInputPort("base.wheel_velocity_measured", 2)
        self._articulation = self.DeclareVectorInputPort("base.articulation_measured", 1)
        self._pitch = self.DeclareVectorInputPort("base.pitch_measured", 1)
        self._angles = self.DeclareDiscreteState(2)
        self._period = check_time("period", period)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._integrate)
        self.DeclareAbstractOutputPort("lcmt_agriq_base_status", lambda: AbstractValue.Make(lcmt_agriq_base_status()),
                                       self._calc)

    def _integrate(self, context, discrete_state):
        angles = context.get_discrete_state(self._angles).value()
        discrete_state.set_value(self._angles, angles + self._period * finite_or_zero(self._wheels.Eval(context)))

    def _calc(self, context, output):
        angles = context.get_discrete_state(self._angles).value()
        wheels = finite_or_zero(self._wheels.Eval(context))
        message = lcmt_agriq_base_status()
        message.utime = self._origin + utime_from_seconds(context.get_time(), 0.0)
        message.left_wheel_angle, message.right_wheel_angle = float(angles[0]), float(angles[1])
        message.left_wheel_velocity, message.right_wheel_velocity = float(wheels[0]), float(wheels[1])
        message.articulation_angle = float(finite_or_zero(self._articulation.Eval(context))[0])
        message.pitch_angle = float(finite_or_zero(self._pitch.Eval(context))[0])
        output.set_value(message)


class TargetSender(LeafSystem):
    """Packs an observation into ``lcmt_agriq_target`` (the perception node's output).

    .. pydrake_system::

        name: TargetSender
        input_ports:
        - perception.X_RT
        - perception.target_id
        output_ports:
        - lcmt_agriq_target

    The pose X_RT in {R} (frame name "arm_base") and the target's id (-1: none);
    ``utime`` is ``clock_origin`` plus the context time.
    """

    def __init__(self, *, clock_origin=0.0):
        super().__init__()
        self._origin = _clock_origin(clock_origin)
        self._X_RT = self.DeclareAbstractInputPort("perception.X_RT", AbstractValue.Make(RigidTransform()))
        self._id = self.DeclareVectorInputPort("perception.target_id", 1)
        self.DeclareAbstractOutputPort("lcmt_agriq_target", lambda: AbstractValue.Make(lcmt_agriq_target()),
                                       self._calc)

    def _calc(self, context, output):
        X_RT = self._X_RT.Eval(context)
        target_id = self._id.Eval(context)[0]
        message = lcmt_agriq_target()
        message.utime = self._origin + utime_from_seconds(context.get_time(), 0.0)
        message.target_id = int(target_id) if np.isfinite(target_id) and target_id >= 0 else NO_TARGET
        message.frame_name = ARM_BASE_FRAME
        message.position = X_RT.translation().tolist()
        q = X_RT.rotation().ToQuaternion()
        message.quaternion = [q.w(), q.x(), q.y(), q.z()]
        output.set_value(message)


class PerceptionRequestSender(LeafSystem):
    """The controller's side: packs ``perception.request`` into ``lcmt_agriq_perception_request``.

    .. pydrake_system::

        name: PerceptionRequestSender
        input_ports:
        - perception.request
        output_ports:
        - lcmt_agriq_perception_request

    A request that is not a finite integer >= 0 is sent as 0 (ask for nothing).
    ``utime`` is the context time.
    """

    def __init__(self):
        super().__init__()
        self._request = self.DeclareVectorInputPort("perception.request", 1)
        self.DeclareAbstractOutputPort("lcmt_agriq_perception_request",
                                       lambda: AbstractValue.Make(lcmt_agriq_perception_request()), self._calc)

    def _calc(self, context, output):
        request = float(self._request.Eval(context)[0])
        message = lcmt_agriq_perception_request()
        message.utime = utime_from_seconds(context.get_time(), 0.0)
        valid = math.isfinite(request) and request >= 0.0 and request == round(request) and request < 2**31
        message.request = int(request) if valid else 0
        output.set_value(message)
