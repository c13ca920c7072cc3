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

__all__ = ["Fault", "FaultLog", "GuardedLeafSystem", "SharedState"]

# Declare* methods of LeafSystem whose callback argument is guarded, and the
# position of that argument.
_EVENT_DECLARATIONS = {
    "DeclarePeriodicUnrestrictedUpdateEvent": 2,
    "DeclarePeriodicDiscreteUpdateEvent": 2,
    "DeclarePeriodicPublishEvent": 2,
    "DeclareInitializationUnrestrictedUpdateEvent": 0,
    "DeclareInitializationDiscreteUpdateEvent": 0,
    "DeclarePerStepUnrestrictedUpdateEvent": 0,
    "DeclarePerStepDiscreteUpdateEvent": 0,
    "DeclareForcedUnrestrictedUpdateEvent": 0,
}
_OUTPUT_DECLARATIONS = {"DeclareVectorOutputPort": 2, "DeclareAbstractOutputPort": 2}


class SharedState:
    """Base of abstract-state values that are never changed in place.

    Drake deep-copies a Python abstract state value whenever it clones state (every
    unrestricted update, every step): for a value that callbacks only ever
    replace, never mutate, the copy can be the object itself. That cost was a
    third of the controller's time per tick. A subclass promises: no callback
    mutates an instance it read from a Context (it builds a new one, e.g. with
    ``dataclasses.replace``, and copies any mutable member it changes).
    """

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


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

    Subclasses declare events and output ports as usual; the guard wraps the
    callbacks at declaration. :meth:`set_fault_log` switches it on.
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


def _guarding(method_name, position):
    def declare(self, *args, **kwargs):
        method = getattr(LeafSystem, method_name)  # looked up per call: tools may wrap it (benchmarks/sim.py)
        args = list(args)
        if len(args) > position and callable(args[position]):
            args[position] = self._guard(args[position], method_name)
        else:
            for key in ("update", "calc", "publish"):
                if callable(kwargs.get(key)):
                    kwargs[key] = self._guard(kwargs[key], method_name)
        return method(self, *args, **kwargs)

    declare.__name__ = method_name
    declare.__doc__ = getattr(LeafSystem, method_name).__doc__
    return declare


for _name, _position in {**_EVENT_DECLARATIONS, **_OUTPUT_DECLARATIONS}.items():
    setattr(GuardedLeafSystem, _name, _guarding(_name, _position))
