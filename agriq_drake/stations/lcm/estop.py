"""The software e-stop over LCM: ``agriq.lcmt_agriq_estop`` on ``AGRIQ_ESTOP`` (docs/safety.md rule 9)."""

import numbers

import numpy as np

from agriq_drake.lcmtypes import lcmt_agriq_estop
from agriq_drake.stations.lcm.messages import reject
from agriq_drake.stations.lcm.receiver import ValidatingReceiver

__all__ = ["EstopReceiver", "check_estop", "make_estop"]

# The message's command values, as the SafetyLimiter's safety.estop input reads them.
_COMMANDS = {1: "stop", 2: "reset"}


def check_estop(message):
    """``{"command" (1)}`` of an ``lcmt_agriq_estop`` (1 stop, 2 reset), or MessageRejected."""
    command = message.command
    if isinstance(command, bool) or not isinstance(command, numbers.Integral) or command not in _COMMANDS:
        reject("command", "1 (stop) or 2 (reset)", repr(command))
    return {"command": np.array([float(command)])}


def make_estop(utime, reset=False):
    """An e-stop message: stop, or with ``reset`` the reset."""
    message = lcmt_agriq_estop()
    message.utime = int(utime)
    message.command = 2 if reset else 1
    return message


class EstopReceiver(ValidatingReceiver):
    """Unpacks ``lcmt_agriq_estop`` into the station's ``safety.estop`` (0 before any message).

    .. pydrake_system::

        name: EstopReceiver
        input_ports:
        - lcmt_agriq_estop
        output_ports:
        - safety.estop
        - time_measured
        - valid
        - status_age
        - sender_time

    ``safety.estop`` is the last valid message's command: 1 stop, 2 reset; 0
    before the first. The SafetyLimiter latches on 1 and clears only on 2. A stop is
    taken whatever its ``utime`` (never held as the start of a new stream, never refused
    as older: an e-stop may come from several senders, each on its own clock, one press
    at a time); a reset is ordered as every message is. With ``queue`` (a DatagramQueue) the
    messages come from it instead of the input port, and ``commit_each_step`` False leaves the
    commits to the loop's take-ins (:class:`ValidatingReceiver`).
    """

    def __init__(self, *, queue=None, commit_each_step=True):
        super().__init__(lcmt_agriq_estop, "lcmt_agriq_estop", always_accept=lambda values: values["command"][0] == 1,
                         queue=queue, commit_each_step=commit_each_step)
        self.DeclareVectorOutputPort("safety.estop", 1, self._vector_copier("command"),
                                     prerequisites_of_calc={self._memory_ticket})
        self._declare_status_outputs()

    def _check(self, message):
        return check_estop(message)
