"""Perceived targets over LCM: the receiver of ``agriq.lcmt_agriq_target`` messages.

The perception node publishes the grasp pose X_RT of a target in the arm base
frame {R} (``frame_name`` "arm_base"), with the target's id; the receiver turns it
into the station contract's ``perception.X_RT`` and ``perception.target_id``, the
same signals :class:`~agriq_drake.stations.perception.SimulatedPerception` gives
in simulation (id -1: no target, X_RT the identity).
"""

import math
import numbers

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix

from agriq_drake.description.names import ARM_BASE_FRAME
from agriq_drake.lcmtypes import lcmt_agriq_target
from agriq_drake.stations.lcm.messages import finite_array, reject
from agriq_drake.stations.lcm.receiver import ValidatingReceiver
from agriq_drake.stations.perception import NO_TARGET

__all__ = ["ARM_BASE_FRAME", "DEFAULT_QUATERNION_TOLERANCE", "TargetReceiver", "check_target", "checked_target"]

# | |q| - 1 | allowed before normalizing: a double-precision sender is within 1e-12;
# 1e-6 also admits one that went through single precision.
DEFAULT_QUATERNION_TOLERANCE = 1e-6


def _finite_vector(message, field, size):
    return finite_array(getattr(message, field), field, size)


def _quaternion_norm(w, x, y, z):
    """|q| of (w, x, y, z) floats: one formula for both paths of :func:`check_target`."""
    return math.sqrt(w * w + x * x + y * y + z * z)


def _target_on_floats(message, frame_name, quaternion_tolerance):
    """:func:`check_target`'s result for a target whose every check passes, computed on the
    decoder's floats (the same numbers); None as soon as one does not: the checked path then
    rejects it with its reason."""
    target_id, position, quaternion = message.target_id, message.position, message.quaternion
    if (type(target_id) is not int or target_id < NO_TARGET or message.frame_name != frame_name
            or type(position) not in (tuple, list) or len(position) != 3
            or type(quaternion) not in (tuple, list) or len(quaternion) != 4):
        return None
    for value in (*position, *quaternion):
        if type(value) is not float or not math.isfinite(value):
            return None
    w, x, y, z = quaternion
    norm = _quaternion_norm(w, x, y, z)
    if not abs(norm - 1.0) <= quaternion_tolerance:
        return None
    if target_id == NO_TARGET:
        return NO_TARGET, RigidTransform()
    rotation = RotationMatrix(Quaternion(w / norm, x / norm, y / norm, z / norm))
    return target_id, RigidTransform(rotation, np.array(position))


def check_target(message, *, frame_name=ARM_BASE_FRAME, quaternion_tolerance=DEFAULT_QUATERNION_TOLERANCE):
    """``(target_id, X_FT)`` of an ``lcmt_agriq_target``, or :class:`MessageRejected`.

    ``target_id`` must be an integer >= -1 (-1: no target in view); ``frame_name``
    equal to ``frame_name``; ``position`` 3 finite numbers (m); ``quaternion``
    (w, x, y, z) 4 finite numbers whose norm is within ``quaternion_tolerance`` of
    1 (it is then normalized). For id -1 the pose must still pass, and X_FT is
    the identity. A target as a decoder gives it (every number a float) that passes is
    checked on floats; any other goes through the checks that name what is wrong, with
    the same result.
    """
    found = _target_on_floats(message, frame_name, quaternion_tolerance)
    if found is not None:
        return found
    return checked_target(message, frame_name=frame_name, quaternion_tolerance=quaternion_tolerance)


def checked_target(message, *, frame_name=ARM_BASE_FRAME, quaternion_tolerance=DEFAULT_QUATERNION_TOLERANCE):
    """:func:`check_target` through its checks of any numbers, each naming the field it rejects."""
    target_id = message.target_id
    if isinstance(target_id, bool) or not isinstance(target_id, numbers.Integral) or target_id < NO_TARGET:
        reject("target_id", f"an integer >= 0, or {NO_TARGET} for no target", repr(target_id))
    if message.frame_name != frame_name:
        reject("frame_name", repr(frame_name), repr(message.frame_name))
    position = _finite_vector(message, "position", 3)
    quaternion = _finite_vector(message, "quaternion", 4)
    norm = _quaternion_norm(*quaternion.tolist())
    if not abs(norm - 1.0) <= quaternion_tolerance:
        reject("quaternion", f"a unit quaternion (| |q| - 1 | <= {quaternion_tolerance:g})",
               f"|q| = {norm!r}")
    if target_id == NO_TARGET:
        return NO_TARGET, RigidTransform()
    w, x, y, z = quaternion.tolist()
    rotation = RotationMatrix(Quaternion(w / norm, x / norm, y / norm, z / norm))
    return int(target_id), RigidTransform(rotation, position)


class TargetReceiver(ValidatingReceiver):
    """Unpacks ``lcmt_agriq_target`` messages into the perceived target, validated.

    .. pydrake_system::

        name: TargetReceiver
        input_ports:
        - lcmt_agriq_target
        output_ports:
        - perception.X_RT
        - perception.target_id
        - time_measured
        - valid
        - status_age
        - sender_time

    ``perception.X_RT`` (abstract RigidTransform) is the target's pose in the arm
    base frame {R}; ``perception.target_id`` (1) its id, or -1 (no target, X_RT
    the identity). A message is accepted when :func:`check_target` passes and its
    ``utime`` is newer than the last accepted one; otherwise it is rejected and
    counted (:meth:`rejections`, :meth:`last_rejection`) and the outputs keep the
    last accepted target. Before the first, the outputs are id -1 and the
    identity with ``valid`` = 0 and ``status_age`` = inf. Validation here is of the
    message only; the workspace and IK checks of docs/safety.md rule 7 are the controller's.
    See :class:`ValidatingReceiver`.

    Parameters
    ----------
    frame_name : str
        The only frame accepted (default ``"arm_base"``, {R}).
    quaternion_tolerance : float
        Largest accepted | |q| - 1 | (default :data:`DEFAULT_QUATERNION_TOLERANCE`).
    queue : DatagramQueue, optional
        Take the targets from this queue instead of the input port (:class:`ValidatingReceiver`).
    commit_each_step : bool
        False: no per-step commit, the loop's ``take_in`` at each tick commits (with a ``queue`` only).
    """

    def __init__(self, *, frame_name=ARM_BASE_FRAME, quaternion_tolerance=DEFAULT_QUATERNION_TOLERANCE, queue=None,
                 commit_each_step=True):
        if not isinstance(frame_name, str) or not frame_name:
            raise ValueError(f"frame_name: expected a frame name, received {frame_name!r}")
        tolerance = float(quaternion_tolerance)
        if not (np.isfinite(tolerance) and 0.0 < tolerance < 1.0):
            raise ValueError(f"quaternion_tolerance: expected a number in (0, 1), received {quaternion_tolerance!r}")
        super().__init__(lcmt_agriq_target, "lcmt_agriq_target", queue=queue, commit_each_step=commit_each_step)
        self._frame_name = frame_name
        self._tolerance = tolerance
        self.DeclareAbstractOutputPort("perception.X_RT", lambda: AbstractValue.Make(RigidTransform()),
                                       self._output_X_RT, prerequisites_of_calc={self._memory_ticket})
        self.DeclareVectorOutputPort("perception.target_id", 1, self._output_target_id,
                                     prerequisites_of_calc={self._memory_ticket})
        self._declare_status_outputs()

    def _check(self, message):
        return check_target(message, frame_name=self._frame_name, quaternion_tolerance=self._tolerance)

    def _output_X_RT(self, context, output):
        values = self._accepted_values(context)
        output.set_value(RigidTransform() if values is None else values[1])

    def _output_target_id(self, context, output):
        values = self._accepted_values(context)
        output.SetAtIndex(0, float(NO_TARGET if values is None else values[0]))
