"""The Agri.Q base over LCM: the velocity command sender and the status receiver.

Messages ``agriq.lcmt_agriq_base_command`` and ``agriq.lcmt_agriq_base_status``
(agriq_drake/lcmtypes/, docs/lcm_contract.md). Wheel speeds are the sides' speeds
omega_L, omega_R of paper eq. 10-11 (rad/s), pitch is the panel angle gamma (rad);
the ports carry the station contract's names.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from agriq_drake.lcmtypes import lcmt_agriq_base_command, lcmt_agriq_base_status
from agriq_drake.stations.lcm.messages import finite_number, finite_or_zero, utime_from_seconds
from agriq_drake.stations.lcm.ranges import check_range
from agriq_drake.stations.lcm.receiver import ValidatingReceiver
from agriq_drake.systems.port_reads import value_or
from agriq_drake.timing import TIMING

__all__ = ["BaseCommandSender", "BaseStatusReceiver", "check_base_status"]

_STATUS_FIELDS = ("left_wheel_angle", "right_wheel_angle", "left_wheel_velocity", "right_wheel_velocity",
                  "articulation_angle", "pitch_angle")


def check_base_status(message, ranges=None):
    """The measured values of an ``lcmt_agriq_base_status``, or :class:`MessageRejected`.

    Every field must be a finite number and, with ``ranges`` (a
    :class:`~agriq_drake.stations.lcm.ranges.StatusRanges`), within the robot's range:
    |articulation|, the pitch range and |wheel velocity| (the wheel angles accumulate and
    have none). Returns a dict of arrays: ``wheel_angle`` (2, rad), ``wheel_velocity``
    (2, rad/s), left then right; ``articulation`` (1, rad, delta); ``pitch`` (1, rad,
    gamma). ``utime`` is ordered by the receiver.
    """
    value = {field: finite_number(message, field) for field in _STATUS_FIELDS}
    if ranges is not None:
        check_range("articulation_angle", value["articulation_angle"], -ranges.articulation,
                           ranges.articulation)
        check_range("pitch_angle", value["pitch_angle"], ranges.pitch_lower, ranges.pitch_upper)
        for field in ("left_wheel_velocity", "right_wheel_velocity"):
            check_range(field, value[field], -ranges.wheel_speed, ranges.wheel_speed, "rad/s")
    return {
        "wheel_angle": np.array([value["left_wheel_angle"], value["right_wheel_angle"]]),
        "wheel_velocity": np.array([value["left_wheel_velocity"], value["right_wheel_velocity"]]),
        "articulation": np.array([value["articulation_angle"]]),
        "pitch": np.array([value["pitch_angle"]]),
    }


class BaseCommandSender(LeafSystem):
    """Packs the base's velocity commands into ``lcmt_agriq_base_command`` messages.

    .. pydrake_system::

        name: BaseCommandSender
        input_ports:
        - base.wheel_velocity_commanded
        - base.pitch_rate_commanded
        - time (optional)
        output_ports:
        - lcmt_agriq_base_command

    ``base.wheel_velocity_commanded`` (2) is (omega_L, omega_R), rad/s;
    ``base.pitch_rate_commanded`` (1) is gamma_dot, rad/s. ``utime`` is ``time``
    (s) if connected and finite, else the context time, in microseconds. Connect the output
    to ``LcmPublisherSystem.Make(channel, lcmt_agriq_base_command, lcm,
    use_cpp_serializer=False, ...)``. Stateless, direct feedthrough.

    A non-finite component is sent as 0 (that axis stops): the wire never carries
    NaN or inf. Limits are applied upstream (SafetyLimiter) and again by the
    driver (docs/lcm_contract.md).
    """

    def __init__(self):
        super().__init__()
        self._wheels = self.DeclareVectorInputPort("base.wheel_velocity_commanded", 2)
        self._pitch_rate = self.DeclareVectorInputPort("base.pitch_rate_commanded", 1)
        self._time = self.DeclareVectorInputPort("time", 1)
        self.DeclareAbstractOutputPort("lcmt_agriq_base_command",
                                       lambda: AbstractValue.Make(lcmt_agriq_base_command()), self._calc_command)

    def _calc_command(self, context, output):
        time = value_or(self._time, context, (context.get_time(),))[0]
        wheels = np.asarray(self._wheels.Eval(context), dtype=float)
        wheels = finite_or_zero(wheels)
        pitch_rate = float(self._pitch_rate.Eval(context)[0])
        message = lcmt_agriq_base_command()
        message.utime = utime_from_seconds(time, context.get_time())
        message.left_wheel_velocity = float(wheels[0])
        message.right_wheel_velocity = float(wheels[1])
        message.pitch_rate = pitch_rate if np.isfinite(pitch_rate) else 0.0
        output.set_value(message)


class BaseStatusReceiver(ValidatingReceiver):
    """Unpacks ``lcmt_agriq_base_status`` messages into the base's measured signals, validated.

    .. pydrake_system::

        name: BaseStatusReceiver
        input_ports:
        - lcmt_agriq_base_status
        output_ports:
        - base.wheel_velocity_measured
        - base.wheel_angle_measured
        - base.articulation_measured
        - base.pitch_measured
        - time_measured
        - valid
        - status_age
        - sender_time
        - restarts
        - status_valid

    ``base.wheel_velocity_measured`` (2, rad/s) and ``base.wheel_angle_measured``
    (2, rad) are left then right; ``base.articulation_measured`` (1) is delta and
    ``base.pitch_measured`` (1) gamma, rad. Connect the input to a
    :func:`~agriq_drake.stations.lcm.messages.MakeTolerantLcmSubscriber` of
    ``lcmt_agriq_base_status`` (or feed it raw datagrams).

    A message is accepted when :func:`check_base_status` passes and its ``utime``
    is newer than the last accepted one; otherwise it is rejected and counted
    (:meth:`rejections`, :meth:`last_rejection`) and the outputs keep the last
    accepted message. Before the first, ``valid`` = 0, ``status_age`` = inf and the
    measured outputs are placeholder zeros. See :class:`ValidatingReceiver`.

    ``ranges`` (a :class:`~agriq_drake.stations.lcm.ranges.StatusRanges`, optional): a
    status outside the robot's physical ranges is rejected as well, naming the field.
    ``status_valid`` is 1 while the last accepted status is younger than ``status_timeout``
    s (default ``TIMING.status_timeout``), else 0. With ``queue`` (a DatagramQueue) the
    statuses come from it instead of the input port, and ``commit_each_step`` False leaves the
    commits to the loop's take-ins (:class:`ValidatingReceiver`).
    """

    def __init__(self, ranges=None, *, status_timeout=TIMING.status_timeout, queue=None, commit_each_step=True):
        super().__init__(lcmt_agriq_base_status, "lcmt_agriq_base_status", queue=queue,
                         commit_each_step=commit_each_step)
        self._ranges = ranges
        for port, key, size in (("base.wheel_velocity_measured", "wheel_velocity", 2),
                                ("base.wheel_angle_measured", "wheel_angle", 2),
                                ("base.articulation_measured", "articulation", 1),
                                ("base.pitch_measured", "pitch", 1)):
            self.DeclareVectorOutputPort(port, size, self._vector_copier(key), prerequisites_of_calc={self._memory_ticket})
        self._declare_status_outputs()
        self._declare_status_valid(status_timeout)

    def _check(self, message):
        return check_base_status(message, self._ranges)
