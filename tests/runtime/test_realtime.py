"""``agriq deploy --realtime``: the control thread SCHED_FIFO with its memory locked, read back;
where the privileges are missing, one warning line per part and the controller runs on
(agriq_drake/runtime/realtime.py). Each test runs deploy in a process of its own: the policy
is the thread's, and a FIFO pytest worker would be another test's trouble."""

import os
import subprocess
import sys

import pytest

MEMQ = '{lcm_buses: {default: {lcm_url: "memq://"}}, controller: {planning: !Inline {}}}'
DEPLOY = [sys.executable, "-m", "agriq_drake.cli", "deploy", "--realtime", "--duration", "0.1", "--scenario_text"]
# Run a command with no rtprio or memlock allowance and, for root, without the two capabilities
# that override them (util-linux's prlimit and setpriv): what an unprivileged user has.
UNPRIVILEGED = (["setpriv", "--inh-caps=-sys_nice,-ipc_lock", "--bounding-set=-sys_nice,-ipc_lock"]
                if os.geteuid() == 0 else []) + ["prlimit", "--rtprio=0", "--memlock=65536"]


def permitted():
    """Whether this machine grants this user SCHED_FIFO (a probe in a process of its own)."""
    probe = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


def test_deploy_realtime_sets_the_policy_and_reads_it_back_or_says_why_not():
    done = subprocess.run(DEPLOY + [MEMQ], capture_output=True, text=True)
    assert done.returncode == 1, done.stderr  # no robot on the bus: the task was not done
    assert "published zero velocities to the arm and the base" in done.stderr
    if permitted():
        assert "agriq deploy: real-time: SCHED_FIFO at priority 50, memory locked" in done.stderr
        assert "warning: real-time: SCHED_FIFO" not in done.stderr
    else:
        assert "warning: real-time: SCHED_FIFO at priority 50 not permitted" in done.stderr
    if qos_permitted():
        assert "CPU idle latency at most 0 us (read back)" in done.stderr, done.stderr
    else:
        assert "warning: real-time: CPU idle latency not limited to 0 us (" in done.stderr, done.stderr


# A process of its own enters real time (so no pytest worker becomes SCHED_FIFO) on the given
# PM QoS device, and says after each step whether it holds a file of that device open.
QOS_PROBE = """
import os, sys
from agriq_drake.runtime.realtime import enter_realtime
from agriq_drake.scenario import Realtime
device = sys.argv[1]
def holds():
    return any(os.path.realpath(os.path.join("/proc/self/fd", fd)) == os.path.realpath(device)
               for fd in os.listdir("/proc/self/fd"))
done, warnings, release = enter_realtime(Realtime(lock_memory=False, priority=1, cpu_dma_latency_us=3), device=device)
print(repr((done, warnings, holds())), flush=True)
sys.stdin.readline()
release()
print(repr(holds()), flush=True)
"""


def _probe(device, while_held=None):
    """The probe's (done, warnings, holding) after entering, and its holding after the release;
    ``while_held()`` is called while it holds its request."""
    import ast

    child = subprocess.Popen([sys.executable, "-c", QOS_PROBE, device], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
    try:
        entered = ast.literal_eval(child.stdout.readline())
        if while_held is not None:
            while_held()
        child.stdin.write("\n")
        child.stdin.flush()
        released = ast.literal_eval(child.stdout.readline())
    finally:
        child.stdin.close()
        child.wait()
    return entered, released


def test_the_cpu_latency_request_is_read_back_while_held_and_released_with_its_file():
    """While held, the kernel's target (the least of every request of the machine) is at most the
    request; the release closes the request's file, which is what ends it."""
    import struct

    from agriq_drake.runtime.realtime import PM_QOS_CPU_LATENCY

    if not qos_permitted():
        (done, warnings, holding), released = _probe(PM_QOS_CPU_LATENCY)
        assert any(w.startswith("CPU idle latency not limited to 3 us (") for w in warnings), warnings
        assert not holding and not released
        return
    targets = []

    def read_target():
        with open(PM_QOS_CPU_LATENCY, "rb") as device:
            targets.append(struct.unpack("i", device.read(4))[0])

    (done, warnings, holding), released = _probe(PM_QOS_CPU_LATENCY, read_target)
    assert any(d.startswith("CPU idle latency at most") for d in done), (done, warnings)
    assert holding and targets[0] <= 3  # held: no request of the machine can raise the target above it
    assert not released  # the request's file is closed: the kernel drops the request with it


def test_without_the_pm_qos_device_one_warning_and_nothing_held(tmp_path):
    (done, warnings, holding), released = _probe(str(tmp_path / "no_such_device"))
    lines = [w for w in warnings if w.startswith("CPU idle latency")]
    assert lines == [f"CPU idle latency not limited to 3 us (No such file or directory: {tmp_path / 'no_such_device'})"]
    assert not any("CPU idle latency" in d for d in done) and not holding and not released


def qos_permitted():
    """Whether this process may write the kernel's CPU-latency PM QoS device."""
    from agriq_drake.runtime.realtime import PM_QOS_CPU_LATENCY

    return os.access(PM_QOS_CPU_LATENCY, os.W_OK)


def test_the_scenario_sets_the_priority_and_the_cpus():
    cpu = min(os.sched_getaffinity(0))
    text = MEMQ[:-1] + f", station: !Hardware {{realtime: {{priority: 7, cpus: [{cpu}]}}}}}}"
    done = subprocess.run(DEPLOY + [text], capture_output=True, text=True)
    assert f"on CPUs [{cpu}]" in done.stderr, done.stderr
    if permitted():
        assert "SCHED_FIFO at priority 7" in done.stderr, done.stderr


def test_without_the_privileges_each_part_warns_once_and_the_controller_runs_on():
    done = subprocess.run(UNPRIVILEGED + DEPLOY + [MEMQ], capture_output=True, text=True)
    warnings = [line for line in done.stderr.splitlines()
                if "warning: real-time" in line and "CPU idle latency" not in line]  # root keeps the device
    assert len(warnings) == 2, done.stderr
    assert "SCHED_FIFO at priority 50 not permitted (Operation not permitted" in warnings[0]
    assert warnings[1].startswith("agriq deploy: warning: real-time: memory not locked (")
    read_back = [line for line in done.stderr.splitlines() if line.endswith("(read back)")]
    assert not any("SCHED_FIFO" in line or "memory locked" in line for line in read_back), read_back
    assert done.returncode == 1 and "published zero velocities to the arm and the base" in done.stderr


@pytest.mark.parametrize("text, message", [
    ("{station: !Hardware {realtime: {priority: 0}}}",
     "scenario.station.realtime.priority: expected a SCHED_FIFO priority in [1, 99], received 0"),
    ("{station: !Hardware {realtime: {cpus: [4096]}}}",
     "scenario.station.realtime.cpus: expected CPUs of this machine"),
    ("{station: !Hardware {realtime: {cpu_dma_latency_us: -5}}}",
     "scenario.station.realtime.cpu_dma_latency_us: expected an integer number of us in [0, 2**31 - 1], or -1"),
    ("{station: !Hardware {realtime: {cpu_dma_latency_us: 3000000000}}}",
     "received 3000000000"),
    ("{station: !Hardware {realtime: {cpu_dma_latency_us: 1.5}}}",
     "Expected a <class 'int'> value for 'cpu_dma_latency_us'"),
])
def test_a_bad_realtime_setting_is_one_line_and_exit_2(text, message):
    done = subprocess.run([sys.executable, "-m", "agriq_drake.cli", "deploy", "--scenario_text", text],
                          capture_output=True, text=True)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
