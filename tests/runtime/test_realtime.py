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
        assert "agriq deploy: real-time: SCHED_FIFO at priority 50, memory locked (read back)" in done.stderr
        assert "warning: real-time" not in done.stderr
    else:
        assert "warning: real-time: SCHED_FIFO at priority 50 not permitted" in done.stderr


def test_the_scenario_sets_the_priority_and_the_cpus():
    cpu = min(os.sched_getaffinity(0))
    text = MEMQ[:-1] + f", station: !Hardware {{realtime: {{priority: 7, cpus: [{cpu}]}}}}}}"
    done = subprocess.run(DEPLOY + [text], capture_output=True, text=True)
    assert f"on CPUs [{cpu}]" in done.stderr, done.stderr
    if permitted():
        assert "SCHED_FIFO at priority 7" in done.stderr, done.stderr


def test_without_the_privileges_each_part_warns_once_and_the_controller_runs_on():
    done = subprocess.run(UNPRIVILEGED + DEPLOY + [MEMQ], capture_output=True, text=True)
    warnings = [line for line in done.stderr.splitlines() if "warning: real-time" in line]
    assert len(warnings) == 2, done.stderr
    assert "SCHED_FIFO at priority 50 not permitted (Operation not permitted" in warnings[0]
    assert warnings[1].startswith("agriq deploy: warning: real-time: memory not locked (")
    assert "(read back)" not in done.stderr
    assert done.returncode == 1 and "published zero velocities to the arm and the base" in done.stderr


@pytest.mark.parametrize("text, message", [
    ("{station: !Hardware {realtime: {priority: 0}}}",
     "scenario.station.realtime.priority: expected a SCHED_FIFO priority in [1, 99], received 0"),
    ("{station: !Hardware {realtime: {cpus: [4096]}}}",
     "scenario.station.realtime.cpus: expected CPUs of this machine"),
])
def test_a_bad_realtime_setting_is_one_line_and_exit_2(text, message):
    done = subprocess.run([sys.executable, "-m", "agriq_drake.cli", "deploy", "--scenario_text", text],
                          capture_output=True, text=True)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
