"""A latched e-stop that outlives the controller: the file ``agriq deploy`` keeps while it holds.

The SafetyLimiter latches the e-stop in its Context, which dies with the process; a deploy
restarted after a STOP would otherwise drive the robot again although no one reset it
(docs/safety.md rule 9). So deploy writes the latch to a file when it latches, removes the
file when a reset clears it, and a deploy that finds the file starts latched. The file's
place is the hardware scenario's ``estop_latch_file`` (:func:`latch_path`).
"""

import datetime
import os
from pathlib import Path

__all__ = ["EstopLatchFile", "latch_path"]


def latch_path(setting=""):
    """The latch file of the scenario field ``estop_latch_file``: that path, or with "" the
    default ``$XDG_STATE_HOME/agriq_drake/estop_latched`` (``~/.local/state`` without it)."""
    if setting:
        return Path(setting).expanduser()
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "agriq_drake" / "estop_latched"


class EstopLatchFile:
    """The latch file at ``path``: :meth:`held` reads it, :meth:`latch` and :meth:`clear` write it.

    Writing never raises: a latch that cannot be kept on disk still holds in this run, and
    the reason is returned for the caller to print."""

    def __init__(self, path):
        self.path = Path(path)

    def held(self):
        """What the file says (when and by whom the e-stop was latched), or None without one."""
        try:
            return self.path.read_text().strip() or "latched"
        except FileNotFoundError:
            return None
        except OSError as error:  # unreadable: a latch may be there, so treat it as held
            return f"unreadable ({error.strerror})"

    def latch(self, controller_time):
        """Write the file (atomically); None, or why it could not be written."""
        when = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        text = f"latched at {when} by agriq deploy (pid {os.getpid()}, {controller_time:.2f} s into its run)\n"
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            scratch = self.path.with_name(self.path.name + f".{os.getpid()}")
            scratch.write_text(text)
            os.replace(scratch, self.path)
        except OSError as error:
            return f"could not write {self.path} ({error.strerror}): a restarted deploy would not start latched"
        return None

    def clear(self):
        """Remove the file; None, or why it could not be removed."""
        try:
            self.path.unlink(missing_ok=True)
        except OSError as error:
            return f"could not remove {self.path} ({error.strerror}): the next deploy will start latched"
        return None
