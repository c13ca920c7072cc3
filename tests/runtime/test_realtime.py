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


def test_the_cpu_latency_request_holds_while_the_controller_runs_and_ends_with_it():
    """The PM QoS request is read back from the kernel while held, and released: the kernel's
    target afterwards is what it was before (the request outlives nothing)."""
    import struct

    from agriq_drake.runtime.realtime import PM_QOS_CPU_LATENCY, enter_realtime
    from agriq_drake.scenario import Realtime

    if not qos_permitted():
        done, warnings, release = enter_realtime(Realtime(lock_memory=False, priority=1, cpu_dma_latency_us=3))
        release()
        assert any(w.startswith("CPU idle latency not limited to 3 us (") for w in warnings), warnings
        return

    def target():
        with open(PM_QOS_CPU_LATENCY, "rb") as device:
            return struct.unpack("i", device.read(4))[0]

    probe = [sys.executable, "-c", "from agriq_drake.runtime.realtime import enter_realtime\n"
             "from agriq_drake.scenario import Realtime\n"
             "import sys\n"
             "done, warnings, release = enter_realtime(Realtime(lock_memory=False, priority=1, cpu_dma_latency_us=3))\n"
             "print(done, warnings, flush=True)\n"
             "sys.stdin.readline()\n"
             "release()\n"
             "print('released', flush=True)\n"
             "sys.stdin.readline()\n"]
    before = target()
    child = subprocess.Popen(probe, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        line = child.stdout.readline()
        assert "CPU idle latency at most" in line, line
        assert target() <= 3  # held: the kernel's target is at most the request
        child.stdin.write("\n")
        child.stdin.flush()
        assert child.stdout.readline().strip() == "released"
        assert target() == before  # released while the process still runs
    finally:
        child.stdin.close()
        child.wait()
    assert target() == before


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
     "scenario.station.realtime.cpu_dma_latency_us: expected an integer number of us >= 0, or -1"),
])
def test_a_bad_realtime_setting_is_one_line_and_exit_2(text, message):
    done = subprocess.run([sys.executable, "-m", "agriq_drake.cli", "deploy", "--scenario_text", text],
                          capture_output=True, text=True)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
