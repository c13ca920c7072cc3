"""The e-stop outlives the controller: a deploy restarted after a STOP starts latched, says so,
and only a reset clears it (agriq_drake/runtime/estop_latch.py, docs/safety.md rule 9); and
``agriq estop`` confirms only what it verified."""

import os
import subprocess
import sys

import pytest
from pydrake.lcm import DrakeLcm

from agriq_drake.deploy_command import hardware_scenario_file
from agriq_drake.lcmtypes import AGRIQ_ESTOP
from agriq_drake.runtime.deploy import run_on_robot
from agriq_drake.runtime.estop_latch import EstopLatchFile, latch_path
from agriq_drake.scenario import load_scenario
from agriq_drake.stations.lcm.estop import make_estop

MEMQ_INLINE = '{lcm_buses: {default: {lcm_url: "memq://"}}, controller: {planning: !Inline {}}}'


def deploy(tmp_path, send=None):
    """One short deploy on its own memq bus with no robot (what a restart is), sending ``send``
    (an e-stop message) on the bus before the first tick; (its stderr, whether the limiter
    ended latched). The latch file is the scenario's."""
    text = MEMQ_INLINE[:-1] + f", station: !Hardware {{estop_latch_file: '{tmp_path / 'latch'}'}}}}"
    scenario = load_scenario(hardware_scenario_file(), scenario_text=text)
    lcm, built = DrakeLcm("memq://"), []

    def on_built(control, simulator):
        built.append((control, simulator))
        if send is not None:
            lcm.Publish(AGRIQ_ESTOP, send.encode())

    run_on_robot(scenario, lcm, duration=0.1, on_built=on_built)
    control, simulator = built[0]
    limiter = control.controller.safety
    return limiter.estop_latched(limiter.GetMyContextFromRoot(simulator.get_context()))


def test_a_stop_latches_across_a_restart_until_a_reset(tmp_path, capsys):
    latch = EstopLatchFile(tmp_path / "latch")
    assert deploy(tmp_path, send=make_estop(10**15)) is True
    err = capsys.readouterr().err
    assert "e-stop latched: every velocity zero until a reset" in err, err
    assert latch.held().startswith("latched at ")
    # The restarted deploy hears no STOP, and starts latched all the same.
    assert deploy(tmp_path) is True
    err = capsys.readouterr().err
    assert "the e-stop is latched from an earlier run (latched at " in err, err
    assert "e-stop latched:" not in err and latch.held() is not None
    # A reset clears it, for this run and the next.
    assert deploy(tmp_path, send=make_estop(10**15 + 1, reset=True)) is False
    err = capsys.readouterr().err
    assert "e-stop cleared by a reset" in err and latch.held() is None, err
    assert deploy(tmp_path) is False
    assert "latched" not in capsys.readouterr().err


def test_the_latch_file_defaults_to_the_state_folder(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    assert latch_path("") == tmp_path / "agriq_drake" / "estop_latched"
    assert latch_path("~/x") == latch_path("~/x").expanduser()


def test_a_latch_file_that_cannot_be_written_is_said_and_one_that_cannot_be_read_holds(tmp_path):
    (tmp_path / "file").write_text("")
    latch = EstopLatchFile(tmp_path / "file" / "latch")  # its folder is a file
    assert "could not write" in latch.latch(1.0)
    assert latch.held().startswith("unreadable")  # a latch may be there: a deploy starts latched


def in_namespace(command, route):
    setup = "ip link set lo up" + ("; ip route add 224.0.0.0/4 dev lo" if route else "")
    return subprocess.run(["unshare", "-n", "sh", "-c", f"{setup}; exec \"$@\"", "sh", *command],
                          capture_output=True, text=True, env={**os.environ})


ESTOP = [sys.executable, "-m", "agriq_drake.cli", "estop", "--lcm_url", "udpm://239.255.76.67:7667?ttl=0",
         "--repeats", "1"]


def test_agriq_estop_with_no_multicast_route_sends_nothing_and_says_why():
    done = in_namespace(ESTOP, route=False)
    assert done.returncode == 1, done.stderr
    assert "agriq estop: STOP not sent: no route to the multicast group 239.255.76.67:7667" in done.stderr
    assert "published" not in done.stderr


def test_agriq_estop_with_a_route_says_what_it_published():
    done = in_namespace(ESTOP, route=True)
    assert done.returncode == 0, done.stderr
    assert "agriq estop: STOP published 1 time(s) on udpm://239.255.76.67:7667?ttl=0" in done.stderr


@pytest.mark.parametrize("url", ["memq://", "memq://x"])
def test_agriq_estop_refuses_a_bus_inside_one_process(url):
    done = subprocess.run([sys.executable, "-m", "agriq_drake.cli", "estop", "--lcm_url", url],
                          capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().endswith("nothing sent") and "expected a bus other processes share" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
