"""What a status of this robot can read: the physical ranges the status receivers check.

A status that decodes and is finite may still be impossible: a panel pitched 1000 rad, an
articulation of -50 rad, a joint past its mechanical stop, a wheel spinning at ten times
what its motor can. Such a message is noise, a corrupted datagram or another robot's, and
believing it drives the robot on a state it is not in (docs/safety.md rule 5). The ranges
are the robot's own (``models/agriq_parameters.yaml``) widened by a tolerance: a real
reading slightly past a limit (an overshoot, an encoder offset) is still a reading.

- Positions: within ``POSITION_TOLERANCE`` of the limits (the arm's limited joints in raw
  Kinova angles, the panel's pitch range, the articulation's |delta| limit, the fingers'
  0 to closed). The arm's continuous joints and the wheels' angles have no range.
- Speeds: at most ``SPEED_FACTOR`` times the rated speed (the arm's joints, the fingers,
  the wheels). The pitch rate is not on the wire.
"""

import dataclasses
import functools
import math

import numpy as np

from agriq_drake.stations.lcm.messages import reject

__all__ = ["StatusRanges", "check_range", "status_ranges", "POSITION_TOLERANCE", "SPEED_FACTOR"]

# How far past a position limit a reading is still believed (rad; 5 deg) [choice: larger
# than the Jaco2's and the base's overshoot at their stops, far smaller than any wrap].
POSITION_TOLERANCE = math.radians(5.0)
# How much faster than rated a reading is still believed [choice: a velocity estimate's
# noise on a stop or a bump stays well within it; a corrupted value does not].
SPEED_FACTOR = 2.0


@dataclasses.dataclass(frozen=True)
class StatusRanges:
    """The intervals a status's fields must lie in (rad, rad/s), tolerance included."""

    # The arm's joints (raw Kinova angles; -inf/+inf for continuous joints).
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    joint_speed: np.ndarray
    # The fingers (Drake's convention, rad).
    finger_lower: float
    finger_upper: float
    finger_speed: float
    # The base.
    articulation: float           # |delta|
    pitch_lower: float
    pitch_upper: float
    wheel_speed: float            # |omega_L|, |omega_R|

    # The joints' bounds as tuples of floats, for the checks on floats (computed once).
    @functools.cached_property
    def joint_lower_values(self):
        return tuple(self.joint_lower.tolist())

    @functools.cached_property
    def joint_upper_values(self):
        return tuple(self.joint_upper.tolist())

    @functools.cached_property
    def joint_speed_values(self):
        return tuple(self.joint_speed.tolist())

    @functools.cached_property
    def joint_speed_negated(self):
        return tuple((-self.joint_speed).tolist())


def check_range(field, values, lower, upper, unit="rad"):
    """Raise MessageRejected unless every value lies in [lower, upper] (arrays, or scalars, that
    broadcast): naming ``field``, or ``field[k]`` for the first value of an array outside."""
    if isinstance(values, float) and isinstance(lower, float) and isinstance(upper, float) and lower <= values <= upper:
        return  # one reading within its range: plain comparisons (a NaN takes the path below, as before)
    values = np.asarray(values, dtype=float)
    outside = (values < lower) | (values > upper)
    if np.any(outside):
        k = int(np.argmax(outside))
        lo, hi = (float(np.broadcast_to(bound, values.shape).flat[k]) for bound in (lower, upper))
        name = field if values.ndim == 0 else f"{field}[{k}]"
        reject(name, f"within [{lo:.4g}, {hi:.4g}] {unit} (the robot's range)", repr(float(values.flat[k])))


def status_ranges(params):
    """The :class:`StatusRanges` of ``params`` (an :class:`agriq_drake.params.RobotParameters`)."""
    lower, upper = (np.array(x, dtype=float) for x in params.arm.position_limits_rad())
    tol = POSITION_TOLERANCE
    pitch_lower, pitch_upper = params.pitch.limits
    return StatusRanges(
        joint_lower=lower - tol, joint_upper=upper + tol,
        joint_speed=SPEED_FACTOR * np.array(params.arm.speed_limits_rad_per_s(), dtype=float),
        finger_lower=-tol, finger_upper=params.hand.closed_rad + tol,
        finger_speed=SPEED_FACTOR * params.hand.speed_limit,
        articulation=params.base.articulation_limit + tol,
        pitch_lower=pitch_lower - tol, pitch_upper=pitch_upper + tol,
        wheel_speed=SPEED_FACTOR * params.base.wheel_speed_limit)
