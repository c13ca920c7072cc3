"""``agriq deploy`` stops the robot on SIGTERM and SIGHUP as on Ctrl-C, and the planning worker
dies with the process that started it, however that process dies."""

import os
import select
import signal
import subprocess
import sys

import pytest

# A deploy with no robot: the hardware scenario on an in-process bus (nothing answers), for 60 s
# of the controller's clock; the signal comes long before.
DEPLOY = [sys.executable, "-m", "agriq_drake.cli", "deploy", "--duration", "60",
          "--scenario_text", '{lcm_buses: {default: {lcm_url: "memq://"}}, controller: {planning: !Inline {}}}']


def wait_for_exit(pid):
    """Block until process ``pid`` (not a child of this one) has exited: a pidfd becomes readable."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return
    try:
        select.select([fd], [], [])
    finally:
        os.close(fd)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_signal_stops_the_robot_as_ctrl_c_does(signum):
    process = subprocess.Popen(DEPLOY, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    lines = []
    for line in process.stderr:  # the banner comes once the handlers are in place
        lines.append(line)
        if "Ctrl-C stops the robot" in line:
            break
    process.send_signal(signum)
    out, err = process.communicate()
    err = "".join(lines) + err
    assert process.returncode == 128 + signum, err
    assert f"{signal.Signals(signum).name}; stopping the robot" in err, err
    assert "published zero velocities to the arm and the base" in err, err


# A signal that lands where Python drops exceptions: inside an object's __del__ ("Exception
# ignored in ..."; llvmlite's ObjectRef.__del__ runs during numba's compiles). The handler's
# exception is lost there; the run must stop all the same.
SIGNAL_IN_DEL = """
import os, signal, sys
from pydrake.lcm import DrakeLcm
from agriq_drake.deploy_command import hardware_scenario_file
from agriq_drake.runtime.deploy import run_on_robot
from agriq_drake.runtime.status_loop import LoopObserver
from agriq_drake.scenario import load_scenario

class SignalInDel:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGNAME)
        for _ in range(1000):  # the handler runs here, inside __del__
            pass

class Observer(LoopObserver):
    sent = False
    def woke(self, arrived):  # the first wait's end, however slowly the machine got there
        if not self.sent:
            self.sent = True
            SignalInDel()  # made and dropped at once: its __del__ runs now

scenario = load_scenario(hardware_scenario_file(), scenario_text=SCENARIO)
sys.exit(run_on_robot(scenario, DrakeLcm("memq://"), duration=60.0, loop_observer=Observer()))
"""


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_whose_exception_python_drops_still_stops_the_robot(signum):
    script = SIGNAL_IN_DEL.replace("SIGNAME", signal.Signals(signum).name).replace("SCENARIO", repr(DEPLOY[-1]))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert "Exception ignored in" in done.stderr, done.stderr  # the signal did land in __del__
    assert done.returncode == 128 + signum, done.stderr
    said = f"{signal.Signals(signum).name}; stopping the robot" if signum != signal.SIGINT else "interrupted; stopping"
    assert said in done.stderr, done.stderr
    assert "published zero velocities to the arm and the base" in done.stderr, done.stderr


WORKER_PARENT = """
import sys
from agriq_drake.systems.planning_worker import BackgroundPlanning
planning = BackgroundPlanning()
print(planning.worker_pid(), flush=True)
sys.stdin.read()  # until killed
"""


def test_the_planning_worker_dies_with_its_parent_on_sigkill():
    parent = subprocess.Popen([sys.executable, "-c", WORKER_PARENT], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    worker = int(parent.stdout.readline())
    assert os.path.exists(f"/proc/{worker}")
    parent.kill()  # SIGKILL: no handler, no atexit, nothing of the parent's runs
    parent.wait()
    # The kernel sends the parent-death signal while the parent exits, before wait() can return:
    # the worker is gone, a zombie, or has SIGKILL pending.
    assert killed_or_gone(worker), open(f"/proc/{worker}/status").read()
    wait_for_exit(worker)


def killed_or_gone(pid):
    try:
        with open(f"/proc/{pid}/status") as status:
            fields = dict(line.split(":", 1) for line in status if ":" in line)
    except FileNotFoundError:
        return True
    sigkill = 1 << (signal.SIGKILL - 1)
    pending = int(fields["SigPnd"], 16) | int(fields["ShdPnd"], 16)
    return fields["State"].split()[0] in ("Z", "X") or bool(pending & sigkill)
