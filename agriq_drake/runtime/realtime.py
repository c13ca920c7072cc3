"""The control thread made real-time: SCHED_FIFO, locked memory, chosen CPUs.

What ros2_control's real-time guidance asks of a controller's thread (its ``thread_priority``,
50 by default, ``lock_memory`` and ``cpu_affinity``): a FIFO scheduling class so that no
ordinary process preempts a tick, every page locked in RAM (``mlockall(MCL_CURRENT |
MCL_FUTURE)``) so that no tick waits on a page fault, and optionally the CPUs it runs on.
Each step needs a privilege (``CAP_SYS_NICE`` or an ``rtprio`` limit, ``CAP_IPC_LOCK`` or a
``memlock`` limit large enough for the process); where one is not granted, the step is
skipped with a one-line warning and the controller runs on as an ordinary process.

:func:`enter_realtime` acts on the calling thread (``sched_setscheduler`` with pid 0), so
``agriq deploy`` calls it from its control loop's thread; the planning worker, a process of
its own, keeps the ordinary class and cannot preempt the loop.
"""

import ctypes
import os

__all__ = ["enter_realtime", "MCL_CURRENT", "MCL_FUTURE"]

# <sys/mman.h> on Linux.
MCL_CURRENT, MCL_FUTURE = 1, 2


def enter_realtime(config):
    """Apply ``config`` (an :class:`agriq_drake.scenario.Realtime`) to the calling thread; returns (what was verified,
    warnings): each part read back after it was set, or a one-line reason it was not."""
    done, warnings = [], []
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(config.priority)))
        policy, priority = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
        if policy == os.SCHED_FIFO and priority == config.priority:
            done.append(f"SCHED_FIFO at priority {priority}")
        else:
            warnings.append(f"SCHED_FIFO {config.priority} asked, the thread reads back policy {policy} "
                            f"priority {priority}")
    except OSError as error:
        warnings.append(f"SCHED_FIFO at priority {config.priority} not permitted ({error.strerror}: needs "
                        f"CAP_SYS_NICE or an rtprio limit of at least {config.priority})")
    if config.lock_memory:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            done.append("memory locked")
        else:
            warnings.append(f"memory not locked ({os.strerror(ctypes.get_errno())}: mlockall needs CAP_IPC_LOCK "
                            f"or a memlock limit above the process's size)")
    if config.cpus:
        try:
            os.sched_setaffinity(0, set(config.cpus))
            done.append(f"on CPUs {sorted(os.sched_getaffinity(0))}")
        except OSError as error:
            warnings.append(f"CPUs {sorted(config.cpus)} not set ({error.strerror})")
    return done, warnings
