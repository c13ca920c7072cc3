"""The control thread made real-time: SCHED_FIFO, locked memory, chosen CPUs, CPUs kept awake.

What ros2_control's real-time guidance asks of a controller's thread (its ``thread_priority``,
50 by default, ``lock_memory`` and ``cpu_affinity``): a FIFO scheduling class so that no
ordinary process preempts a tick, every page locked in RAM (``mlockall(MCL_CURRENT |
MCL_FUTURE)``) so that no tick waits on a page fault, and optionally the CPUs it runs on.
Each step needs a privilege (``CAP_SYS_NICE`` or an ``rtprio`` limit, ``CAP_IPC_LOCK`` or a
``memlock`` limit large enough for the process); where one is not granted, the step is
skipped with a one-line warning and the controller runs on as an ordinary process.

One more step is what rt-tests' ``cyclictest`` does by default: a PM QoS request on
``/dev/cpu_dma_latency`` (the kernel's ``Documentation/power/pm_qos_interface.rst``) that no
CPU enter an idle state slower to leave than ``cpu_dma_latency_us`` (0: the CPUs poll when
idle). The request holds while the file stays open and ends when it is closed or the process
exits, however it exits: it changes nothing that outlives the controller. Between two
statuses the control thread sleeps for most of the 10 ms period, and the tick after it runs
slower than the same work back to back, mostly because other work refilled the core's caches
meanwhile; a CPU kept from halting loses less of them (``benchmarks/RESULTS.md``, "Deploy's
tick after an idle CPU"; ``benchmarks/deploy_idle.py``). Writing the file needs root (the
device is ``0600 root``); without it, a warning line, as for the others.

:func:`enter_realtime` acts on the calling thread (``sched_setscheduler`` with pid 0), so
``agriq deploy`` calls it from its control loop's thread; the planning worker, a process of
its own, keeps the ordinary class and cannot preempt the loop.
"""

import ctypes
import errno
import os
import struct

__all__ = ["enter_realtime", "MCL_CURRENT", "MCL_FUTURE", "PM_QOS_CPU_LATENCY"]

# <sys/mman.h> on Linux.
MCL_CURRENT, MCL_FUTURE = 1, 2
# The kernel's CPU-latency PM QoS device: a request is a 32-bit integer (us) written to it.
PM_QOS_CPU_LATENCY = "/dev/cpu_dma_latency"


def enter_realtime(config, *, device=PM_QOS_CPU_LATENCY):
    """Apply ``config`` (an :class:`agriq_drake.scenario.Realtime`) to the calling thread; returns (what was
    verified, warnings, release): each part read back after it was set, or a one-line reason it was not;
    ``release()`` ends what lasts only while held (the PM QoS request on ``device``)."""
    done, warnings, held = [], [], []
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
    if config.cpu_dma_latency_us >= 0:
        limit = int(config.cpu_dma_latency_us)
        try:
            fd = os.open(device, os.O_RDWR | os.O_CLOEXEC)
        except OSError as error:
            needs = ": writing it needs root" if error.errno in (errno.EACCES, errno.EPERM) else ""
            warnings.append(f"CPU idle latency not limited to {limit} us ({error.strerror}: {device}{needs})")
        else:
            held.append(fd)
            try:
                os.write(fd, struct.pack("i", limit))
                # The kernel's target now, read on the request's own file: the least of every request.
                target = struct.unpack("i", os.pread(fd, 4, 0))[0]
            except (OSError, struct.error) as error:
                os.close(held.pop())
                warnings.append(f"CPU idle latency not limited to {limit} us ({device}: {error})")
            else:
                if target <= limit:
                    done.append(f"CPU idle latency at most {target} us")
                else:
                    warnings.append(f"CPU idle latency of at most {limit} us asked, {device} reads back {target} us")

    def release():
        while held:
            os.close(held.pop())

    return done, warnings, release
