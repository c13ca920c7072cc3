"""A robot whose state jumped: a restarted robot side the task must not trust.

The controller's plan and its odometry rest on the robot's state as the statuses have shown
it, tick after tick. A restarted robot side breaks that: a base driver counts its wheel
angles from 0 again, and a restarted robot (its emulator, a power cycle) stands wherever it
came up, its arm and panel wherever they start. Its statuses may or may not say so in their
clock: a driver that stamps with the wall clock (drake-jaco-driver's ``gettimeofday()``)
resumes its stream as if nothing happened, and one that counts from 0 starts a new stream
(docs/lcm_contract.md R6), as does a wall clock stepped by NTP, with the robot untouched.

So the state is what is judged. Between two accepted statuses a reading can move at most
its rated speed over the time between them, and never for longer than ``STOP_BOUND``: with
no status the watchdogs stop the robot within 50 ms and its drivers within 100 ms, so a
robot that is still the same one moves no further however long the gap. A reading that
moved further (beyond ``JUMP_TOLERANCE`` of noise) is a state the plan does not hold: the
task ends there, and each target not yet placed says why. A new stream whose state is
continuous is a stepped clock, said once, and the task goes on.

:class:`RestartWatch` is run by ``agriq deploy`` after every tick.
"""

import dataclasses
import math

import numpy as np

from agriq_drake.lcmtypes import AGRIQ_BASE_STATUS, KINOVA_JACO_STATUS

__all__ = ["RestartWatch", "Verdict", "JUMP_TOLERANCE", "STOP_BOUND", "rated_rates"]

# How far a reading may move beyond its rated speed's reach and still be the same state, per
# value of a status receiver (rad) [choice: larger than a reading's noise and a stop's
# overshoot, far smaller than a restarted robot's jump to its start].
JUMP_TOLERANCE = {"position": 0.05, "finger_position": 0.1, "articulation": 0.05, "pitch": 0.05,
                  "wheel_angle": 0.2}
# s: the longest a robot that is still the same one keeps moving without statuses (the
# status timeout, 50 ms, stops the commands; the drivers stop within 100 ms of the last one;
# its deceleration) [choice, above their sum].
STOP_BOUND = 0.5


def rated_rates(params):
    """The fastest each status reading can change (rad/s), from ``params`` (RobotParameters):
    the joints', the fingers' and the wheels' rated speeds, the pitch rate, and for the
    articulation twice the yaw rate limit [estimate: delta_dot is the difference of the two
    modules' yaw rates]."""
    return {"position": np.array(params.arm.speed_limits_rad_per_s(), float), "finger_position": params.hand.speed_limit,
            "wheel_angle": params.base.wheel_speed_limit, "articulation": 2.0 * params.base.yaw_rate_limit,
            "pitch": params.pitch.rate_limit}


@dataclasses.dataclass(frozen=True)
class Verdict:
    """What a new stream meant: ``ends`` (the task may not go on) and the line to print."""

    ends: bool
    message: str


class RestartWatch:
    """Watches the arm's and the base's status receivers among the hardware ``station``'s
    ``receivers`` ({channel: ValidatingReceiver}) in the Diagram context ``root``, against the
    rates of ``params`` (RobotParameters): :meth:`check` after each tick returns a
    :class:`Verdict` when a reading jumped (``ends``) or a stream restarted with the state
    continuous, else None."""

    def __init__(self, receivers, station, root, params):
        self._rates = rated_rates(params)
        # The continuous joints' raw angles are compared modulo a turn (a driver may wrap them).
        self._wrapped = {"position": ~np.isfinite(np.array(params.arm.position_limits_rad()[0], float))}
        # The same as Python floats, for the check of a tick whose state is continuous (_continuous).
        self._float_rates = {key: (rate.tolist() if isinstance(rate, np.ndarray) else float(rate))
                             for key, rate in self._rates.items()}
        self._float_wrapped = {key: mask.tolist() for key, mask in self._wrapped.items()}
        self._watched = []
        for channel, receiver in receivers.items():
            if channel not in (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS):
                continue
            context = station.GetSubsystemContext(receiver, station.GetMyContextFromRoot(root))
            memory = receiver.committed(context)
            self._watched.append([channel, receiver, context, memory])

    def check(self):
        verdicts = []
        for entry in self._watched:
            channel, receiver, context, before = entry
            memory = receiver.committed(context)  # what the tick took in, as committed
            if memory.accepted == before.accepted:
                continue
            jumps = self._jumps(before, memory)
            if jumps:
                how = (f"a new stream ({memory.last_restart})" if memory.restarts != before.restarts
                       else "the same stream")
                verdicts.append(Verdict(True, f"{channel}: the robot's state jumped between two statuses "
                                              f"({', '.join(jumps)}; {how}): a restarted robot, whose state the "
                                              f"plan does not hold; the task ends here"))
            elif memory.restarts != before.restarts:
                verdicts.append(Verdict(False, f"{channel}: {memory.last_restart}; the robot's state is continuous "
                                               f"across it (a stepped clock): the task goes on"))
            entry[3] = memory
        # One line per tick: a jump before a clock step.
        return min(verdicts, key=lambda verdict: not verdict.ends, default=None)

    def _jumps(self, before, memory):
        if before.values is None or memory.values is None:
            return []
        elapsed = memory.seen_time - before.seen_time
        if memory.restarts == before.restarts and memory.utime is not None and before.utime is not None:
            # One stream: its own clock says how long the robot moved between the two readings.
            # A busy controller takes statuses in late and bunched, and its clock alone would see
            # a robot moving at its rated speed as faster than it can.
            elapsed = max(elapsed, (memory.utime - before.utime) / 1e6)
        elapsed = min(max(elapsed, 0.0), STOP_BOUND)
        if self._continuous(before.values, memory.values, elapsed):
            return []
        return self._array_jumps(before.values, memory.values, elapsed)

    def _array_jumps(self, before, after, elapsed):
        """Each reading of ``after`` further from ``before`` than its reach in ``elapsed`` s, described."""
        jumps = []
        for key, tolerance in JUMP_TOLERANCE.items():
            if key not in before or key not in after:
                continue
            change = np.asarray(after[key], float) - np.asarray(before[key], float)
            if key in self._wrapped and change.shape == self._wrapped[key].shape:
                change = np.where(self._wrapped[key], np.angle(np.exp(1j * change)), change)
            change = np.abs(change)
            reach = tolerance + np.asarray(self._rates[key], float) * elapsed
            beyond = change > reach
            if change.size and np.any(beyond):
                k = int(np.argmax(change - reach))
                bound = float(np.broadcast_to(reach, change.shape)[k])
                jumps.append(f"{key}[{k}] by {change[k]:.3g} rad in {elapsed:.3g} s, at most {bound:.3g}")
        return jumps

    def _continuous(self, before, after, elapsed):
        """True if every reading of ``after`` lies within its reach of ``before`` by at least
        ``_MARGIN`` (so :meth:`_jumps`'s arrays would find no jump), on Python floats: a
        tick's usual case at a fraction of the arrays' cost. False decides nothing: the arrays judge."""
        for key, tolerance in JUMP_TOLERANCE.items():
            old, new = before.get(key), after.get(key)
            if old is None or new is None:
                continue
            old, new = _floats(old), _floats(new)
            rate, wrapped = self._float_rates[key], self._float_wrapped.get(key)
            if (old is None or new is None or len(old) != len(new) or (wrapped is not None and len(wrapped) != len(old))
                    or (type(rate) is not float and len(rate) != len(old))):
                return False
            for i, (a, b) in enumerate(zip(old, new)):
                change = b - a
                if wrapped is not None and wrapped[i]:
                    change = math.remainder(change, math.tau)
                reach = tolerance + (rate if type(rate) is float else rate[i]) * elapsed
                if not abs(change) < reach - _MARGIN:  # NaN is not continuous either
                    return False
        return True


# rad: how far inside its reach a reading must be for _continuous to decide without the arrays
# (the two compute a wrapped angle's change with different roundings).
_MARGIN = 1e-9


def _floats(value):
    """A reading as a sequence of floats: an array's list, a number as one; None for anything else."""
    if type(value) is np.ndarray:
        return value.tolist() if value.ndim == 1 else None
    if isinstance(value, (float, int)):
        return (float(value),)
    if isinstance(value, (list, tuple)):
        return value
    return None
