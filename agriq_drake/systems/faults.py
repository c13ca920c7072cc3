"""Faults of the controller's systems: an exception is a report, not a dead control loop.

docs/safety.md rule 10: an exception inside any controller system leads to safe-stop
outputs and a fault report. Drake propagates an exception raised in a callback
out of ``Simulator.AdvanceTo``, which would stop the loop with the last commands
still streaming (or none at all). So every controller system derives from
:class:`GuardedLeafSystem`: once the controller builder has given it a
:class:`FaultLog` (:meth:`GuardedLeafSystem.set_fault_log`), each callback it
declares (events and output calculations) runs inside a guard that records the
exception in the log and returns without touching the state. The
:class:`~agriq_drake.systems.safety_limiter.SafetyLimiter`, which reads the same
log, then commands a safe stop and reports the fault. Without a log (a system
used alone) exceptions propagate as usual.

The log is one Python object shared by the systems of one controller, outside
any Context: a fault is a fact about the process, not state to be rolled back.
"""

import dataclasses
import functools
import threading

from pydrake.systems.framework import LeafSystem

__all__ = ["Fault", "FaultLog", "GuardedLeafSystem"]


@dataclasses.dataclass(frozen=True)
class Fault:
    time: float  # context time of the first occurrence, s
    system: str
    callback: str
    message: str  # "<ExceptionType>: <text>"
    count: int = 1


class FaultLog:
    """The faults of one controller: each distinct (system, callback, message) once, with a count."""

    def __init__(self):
        self._faults = {}
        self._lock = threading.Lock()

    def record(self, time, system, callback, error):
        key = (system, callback, f"{type(error).__name__}: {error}")
        with self._lock:
            fault = self._faults.get(key)
            self._faults[key] = (Fault(time, *key) if fault is None
                                 else dataclasses.replace(fault, count=fault.count + 1))

    def faults(self):
        """The faults so far, first first."""
        with self._lock:
            return sorted(self._faults.values(), key=lambda f: f.time)

    def __len__(self):
        with self._lock:
            return len(self._faults)

    def describe(self):
        """One line per fault: "<system>.<callback> at <t> s: <message> (x<count>)"."""
        return [f"{f.system}.{f.callback} at {f.time:.3f} s: {f.message}" + (f" (x{f.count})" if f.count > 1 else "")
                for f in self.faults()]


class GuardedLeafSystem(LeafSystem):
    """A LeafSystem whose declared callbacks record exceptions in a FaultLog instead of raising.

    Subclasses declare events and output ports as usual: each ``Declare*`` method below
    wraps its callback in the guard and hands it to LeafSystem's own.
    :meth:`set_fault_log` switches the guard on. These are the declarations the
    controller's systems use; a system that needs another adds it here.
    """

    def __init__(self):
        super().__init__()
        self._fault_log = None

    def set_fault_log(self, log):
        """Record this system's exceptions in ``log`` (a FaultLog) from now on."""
        self._fault_log = log

    def _guard(self, callback, kind):
        name = getattr(callback, "__name__", kind)

        @functools.wraps(callback)
        def guarded(context, *args):
            if self._fault_log is None:
                return callback(context, *args)
            try:
                return callback(context, *args)
            except Exception as error:  # noqa: BLE001 - any failure becomes a fault report
                self._fault_log.record(context.get_time(), self.get_name(), name, error)
                return None
        return guarded

    # --- events: the callback is the last positional argument -------------------------------
    def DeclarePeriodicUnrestrictedUpdateEvent(self, period_sec, offset_sec, update):  # noqa: N802
        return super().DeclarePeriodicUnrestrictedUpdateEvent(
            period_sec, offset_sec, self._guard(update, "DeclarePeriodicUnrestrictedUpdateEvent"))

    def DeclarePeriodicDiscreteUpdateEvent(self, period_sec, offset_sec, update):  # noqa: N802
        return super().DeclarePeriodicDiscreteUpdateEvent(
            period_sec, offset_sec, self._guard(update, "DeclarePeriodicDiscreteUpdateEvent"))

    def DeclarePeriodicPublishEvent(self, period_sec, offset_sec, publish):  # noqa: N802
        return super().DeclarePeriodicPublishEvent(period_sec, offset_sec,
                                                   self._guard(publish, "DeclarePeriodicPublishEvent"))

    def DeclareInitializationUnrestrictedUpdateEvent(self, update):  # noqa: N802
        return super().DeclareInitializationUnrestrictedUpdateEvent(
            self._guard(update, "DeclareInitializationUnrestrictedUpdateEvent"))

    def DeclareInitializationDiscreteUpdateEvent(self, update):  # noqa: N802
        return super().DeclareInitializationDiscreteUpdateEvent(
            self._guard(update, "DeclareInitializationDiscreteUpdateEvent"))

    def DeclarePerStepUnrestrictedUpdateEvent(self, update):  # noqa: N802
        return super().DeclarePerStepUnrestrictedUpdateEvent(
            self._guard(update, "DeclarePerStepUnrestrictedUpdateEvent"))

    def DeclarePerStepDiscreteUpdateEvent(self, update):  # noqa: N802
        return super().DeclarePerStepDiscreteUpdateEvent(self._guard(update, "DeclarePerStepDiscreteUpdateEvent"))

    def DeclareForcedUnrestrictedUpdateEvent(self, update):  # noqa: N802
        return super().DeclareForcedUnrestrictedUpdateEvent(
            self._guard(update, "DeclareForcedUnrestrictedUpdateEvent"))

    # --- output ports: the calculation is the third argument ---------------------------------
    def DeclareVectorOutputPort(self, name, size, calc, **kwargs):  # noqa: N802
        return super().DeclareVectorOutputPort(name, size, self._guard(calc, "DeclareVectorOutputPort"), **kwargs)

    def DeclareAbstractOutputPort(self, name, alloc, calc, **kwargs):  # noqa: N802
        return super().DeclareAbstractOutputPort(name, alloc, self._guard(calc, "DeclareAbstractOutputPort"),
                                                 **kwargs)
