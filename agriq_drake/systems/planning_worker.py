"""Where the planners solve: in the tick that asks (inline), or in a worker process (background).

The base placement planner and the swivel IK system solve for 40-300 ms when
their target changes (paper sec. 3.2-3.3, with collision checks). Inline, that
time is spent inside one control tick, and every status that comes in meanwhile
waits for it: on the robot each solve would hold the arm's and the base's
commands for up to 30 ticks of 10 ms. In the background, the solve runs in one
worker process (on the other core) while the control loop keeps its 100 Hz; the
planner's ``ready`` output says when its result answers the current request, and
the supervisor waits for it.

The two modes run the same job objects on the same inputs, so a plan does not
depend on where it was solved; only when it arrives does. ``inline`` is the
simulation's default: a result is there at the update that asked for it, so a
run is reproducible tick for tick. ``background`` is the robot's
(``diagrams/hardware.yaml``): results arrive after the wall time the solve took.

A job is a picklable callable; an exception it raises is raised again where its
result is taken (:meth:`Handle.result`), so a failing solve is a fault of the
system that asked for it in either mode (:mod:`agriq_drake.systems.faults`).
"""

import concurrent.futures
import contextlib
import itertools
import multiprocessing
import os
import signal
import sys

PLANNING_MODES = ("inline", "background")
# The worker process runs at this niceness: behind the control loop and the robot's drivers
# (a task at niceness 0 weighs about 10 times as much, and preempts it when it wakes), but never
# starved. Linux's SCHED_IDLE (weight 3 of 1024) was: on a machine with a busy loop per core the
# worker did not answer within 120 s, deploy's exit waited for it, and so did the task.
WORKER_NICENESS = 10


class _Finished:
    """The handle of a job run inline: already done."""

    __slots__ = ("_value", "_error")

    def __init__(self, value=None, error=None):
        self._value, self._error = value, error

    def done(self):
        return True

    def result(self):
        if self._error is not None:
            raise self._error
        return self._value


class InlinePlanning:
    """Runs each job at once, in the caller's thread (the tick that asks)."""

    background = False

    def submit(self, job, *args):
        """The job's handle (``done()`` is already True; ``result()`` returns or raises)."""
        try:
            return _Finished(value=job(*args))
        except Exception as error:  # noqa: BLE001 - raised again by result(), where the caller takes it
            return _Finished(error=error)

    def warm(self, job):
        """Nothing to prepare in this process."""

    def close(self):
        """Nothing to stop."""


# linux/prctl.h: the signal a process gets when its parent dies.
PR_SET_PDEATHSIG = 1


def _start_worker(parent):
    """In the worker process: behind the control loop, Ctrl-C is the parent's to handle, and the
    worker dies with its parent (``parent``, its pid), however that dies: the kernel sends it
    SIGKILL when the parent exits (Linux ``prctl(PR_SET_PDEATHSIG)``), and a parent already gone
    before that was set ends it here."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:
        os._exit(1)
    try:
        os.nice(WORKER_NICENESS)
    except OSError:  # not allowed here: run at the parent's priority
        pass


@contextlib.contextmanager
def _main_module_hidden():
    """While the worker is spawned: it needs nothing from the caller's script, so multiprocessing
    is not told where that script is, and does not run it again in the worker (a script without an
    ``if __name__ == "__main__":`` guard would build its controller, and spawn, once more)."""
    main = sys.modules.get("__main__")
    saved = {name: vars(main)[name] for name in ("__file__", "__spec__") if main is not None and name in vars(main)}
    try:
        for name in saved:
            setattr(main, name, None)
        yield
    finally:
        for name, value in saved.items():
            setattr(main, name, value)


def _started():
    return os.getpid()


def _warm(job):
    warm = getattr(job, "warm", None)
    if warm is not None:
        warm()
    return True


class BackgroundPlanning:
    """Runs jobs one at a time, in submission order, in one worker process.

    The process is started here (``spawn``: of the parent's state, only the jobs
    are shared) and prepared by :meth:`warm`, so that the first solve does not
    also pay for the imports and the collision model. :meth:`close` stops it;
    a job in flight then never finishes (its handle stays not done). If the
    process dies, every handle raises ``BrokenProcessPool`` (a fault).
    """

    background = True

    def __init__(self):
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=_start_worker,
            initargs=(os.getpid(),))
        with _main_module_hidden():  # the pool starts its one process on the first submit
            self._started = self._pool.submit(_started)

    def worker_pid(self, timeout=None):
        """The worker process's id, once it has started (for tests and tools)."""
        return self._started.result(timeout=timeout)

    def submit(self, job, *args):
        """A ``concurrent.futures.Future``: ``done()`` polls, ``result()`` returns or raises the job's error."""
        return self._pool.submit(job, *args)

    def warm(self, job):
        """Let the worker build what ``job`` needs (its ``warm()``), ahead of the first solve. A
        worker that has died already is left to the first solve to report (a fault where the
        planner takes its result), not raised here, while the controller is being built."""
        try:
            self._pool.submit(_warm, job)
        except concurrent.futures.BrokenExecutor:
            pass

    def close(self):
        """Stop the worker now: the queued jobs are cancelled, and a job in flight is not waited
        for (the process is terminated; otherwise the interpreter's exit would wait for it)."""
        pids = list(getattr(self._pool, "_processes", None) or ())  # the pool's {pid: process}
        self._pool.shutdown(wait=False, cancel_futures=True)
        for pid in pids:
            try:
                os.kill(pid, signal.SIGTERM)
            except (ProcessLookupError, PermissionError):
                pass


class InFlight:
    """The solves of one system that are not taken in yet. The system's state holds each one's
    key (an int); this holds its handle, which cannot be copied with a Context."""

    def __init__(self, planning):
        self._planning = planning
        self._handles = {}
        self._keys = itertools.count(1)

    def submit(self, job, *args):
        """(key, None) for a solve left running, or (None, result) for one done at once (inline;
        a job's error raises here)."""
        handle = self._planning.submit(job, *args)
        if handle.done():
            return None, handle.result()
        key = next(self._keys)
        self._handles[key] = handle
        return key, None

    def done(self, key):
        return self._handles[key].done()

    def result(self, key):
        """The finished solve's result (its error raises here); :meth:`forget` it once taken in."""
        return self._handles[key].result()

    def forget(self, key):
        self._handles.pop(key, None)


def make_planning(mode):
    """The planning executor of a scenario's ``planning`` field ("inline" or "background")."""
    if mode == "inline":
        return InlinePlanning()
    if mode == "background":
        return BackgroundPlanning()
    raise ValueError(f"planning: expected one of {PLANNING_MODES}, received {mode!r}")
