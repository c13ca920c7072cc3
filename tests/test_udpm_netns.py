"""Two processes over udpm://, inside a network namespace this test creates.

``unshare -n`` gives the test a network namespace of its own, with only the
loopback interface: ``ip link set lo up`` and a multicast route on it
(ARCHITECTURE.md, "LCM interface"). Inside it run ``agriq emulate`` (the kinematic
station behind the drivers, in the background), ``agriq deploy`` (the controller,
in the foreground; both read diagrams/hardware.yaml) and a listener that writes
every message of the bus, with its arrival time, to an LCM log (``lcm.EventLog``,
the lcm-logger format). The test then reads the log: DrakeLcm only prints a
warning when multicast has no route, so what arrived is what counts.

Nothing leaves the namespace (it has no other interface), so the test neither
needs nor disturbs the machine's network. It takes about 35 s: the
single-target task runs in real time for about 27 s.
"""

import collections
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import lcm
import pytest
from _debian import debian_tool
from drake import lcmt_jaco_command

from agriq_drake.deploy_command import STOP_REPEATS, hardware_scenario_file
from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, AGRIQ_PERCEPTION_REQUEST, AGRIQ_TARGET,
                                  KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS, LCM_PERIOD, lcmt_agriq_base_command)
from agriq_drake.scenario import load_scenario

# The channels of docs/lcm_contract.md §2 that the velocity interface streams.
CONTRACT_CHANNELS = (KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS, AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, AGRIQ_TARGET,
                     AGRIQ_PERCEPTION_REQUEST)
# s: deploy stops at the end of the task (about 27 s of the robot's time lock-stepped, 35-45 s
# in real time next to the dynamic emulator on 2 cores: a status later than the 50 ms watchdog
# stops the arm, and its move restarts from rest) or at this cap, whichever comes first; the
# emulator is stopped once deploy is done.
DEPLOY_DURATION = 60.0
# s for the whole namespace script before the test gives up and kills it.
TIMEOUT = 150.0

LISTENER = textwrap.dedent("""\
    # Every message on the bus, stamped with its arrival (Unix time, us), to an LCM log.
    import signal, sys, time
    import lcm

    url, path, ready, limit = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    # SIGTERM stops the listener; blocked, so that it never interrupts LCM's select()
    # (lcm_handle_timeout() returns -1 on EINTR), and polled between handles.
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    bus = lcm.LCM(url)
    log = lcm.EventLog(path, "w", overwrite=True)
    bus.subscribe(".*", lambda channel, data: log.write_event(int(time.time() * 1e6), channel, data))
    open(ready, "w").close()
    deadline = time.monotonic() + limit
    while signal.SIGTERM not in signal.sigpending() and time.monotonic() < deadline:
        bus.handle_timeout(50)
    while bus.handle_timeout(20) > 0:  # what is still queued
        pass
    log.close()
    """)

# Runs inside `unshare -n`: $IP, $PY, $AGRIQ (a command line), $URL, $DURATION from the test.
SCRIPT = textwrap.dedent("""\
    set -u
    "$IP" link set lo up
    "$IP" route add 224.0.0.0/4 dev lo
    "$PY" listener.py "$URL" bus.lcmlog listener.ready 300 >listener.out 2>&1 &
    LISTENER=$!
    EMULATOR=
    trap 'kill $LISTENER $EMULATOR 2>/dev/null' EXIT
    i=0
    while [ ! -e listener.ready ] && [ $i -lt 400 ]; do sleep 0.05; i=$((i + 1)); done
    $AGRIQ emulate --scenario_name KinematicEmulator \\
        --scenario_text "{targets: [grape_0], lcm_url: '$URL'}" --duration 300 >emulate.out 2>emulate.err &
    EMULATOR=$!
    $AGRIQ deploy --scenario_text "{targets: [grape_0]}" --duration "$DURATION" >deploy.out 2>deploy.err
    echo $? >deploy.rc
    sleep 0.5  # the stops travel; the listener drains its queue on SIGTERM anyway
    kill -TERM $LISTENER
    wait $LISTENER
    echo $? >listener.rc
    kill -TERM $EMULATOR
    wait $EMULATOR
    EMULATOR=
    """)


def agriq_command():
    """The ``agriq`` of this interpreter's environment (or ``python -m agriq_drake.cli``)."""
    script = Path(sys.executable).parent / "agriq"
    if script.exists():
        return str(script)
    return f"{sys.executable} -m agriq_drake.cli"


def read(path):
    return path.read_text() if path.exists() else "(missing)"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Run the namespace script once; returns (folder, {channel: [(arrival s, data)]}, seconds)."""
    unshare = debian_tool("unshare", "util-linux")
    ip = debian_tool("ip", "iproute2")
    folder = tmp_path_factory.mktemp("udpm_netns")
    (folder / "listener.py").write_text(LISTENER)
    (folder / "run.sh").write_text(SCRIPT)
    url = load_scenario(hardware_scenario_file(), scenario_name="Default").lcm_url
    assert url.startswith("udpm://"), url
    env = dict(os.environ, IP=ip, PY=sys.executable, AGRIQ=agriq_command(), URL=url, DURATION=str(DEPLOY_DURATION))
    env.pop("LCM_DEFAULT_URL", None)
    started = time.monotonic()
    process = subprocess.Popen([unshare, "-n", "sh", "run.sh"], cwd=folder, env=env, start_new_session=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        output, _ = process.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        pytest.fail(f"the namespace script took more than {TIMEOUT} s; deploy said:\n{read(folder / 'deploy.err')}")
    seconds = time.monotonic() - started
    assert process.returncode == 0, f"run.sh: exit {process.returncode}\n{output}"
    channels = collections.defaultdict(list)
    log = lcm.EventLog(str(folder / "bus.lcmlog"), "r")
    for event in log:
        channels[event.channel].append((event.timestamp * 1e-6, bytes(event.data)))
    log.close()
    return folder, channels, seconds


@pytest.mark.slow
def test_deploy_against_the_emulator_over_udpm_places_the_target(run):
    folder, _, seconds = run
    deploy = f"deploy stdout:\n{read(folder / 'deploy.out')}\ndeploy stderr:\n{read(folder / 'deploy.err')}"
    assert read(folder / "deploy.rc").strip() == "0", deploy
    assert re.search(r"^grape_0\s+placed\b", read(folder / "deploy.out"), re.MULTILINE), deploy
    assert "published zero velocities" in read(folder / "deploy.err"), deploy
    assert "planning in a worker process" in read(folder / "deploy.err"), deploy  # diagrams/hardware.yaml
    assert read(folder / "listener.rc").strip() == "0", read(folder / "listener.out")
    assert seconds < 90.0, f"the run took {seconds:.1f} s"


@pytest.mark.slow
def test_every_contract_channel_carried_messages_at_100_hz(run):
    folder, channels, _ = run
    missing = [c for c in CONTRACT_CHANNELS if not channels.get(c)]
    assert not missing, f"no message on {missing}; heard {sorted(channels)}; emulator:\n{read(folder / 'emulate.err')}"
    rate = 1.0 / LCM_PERIOD
    for channel in CONTRACT_CHANNELS:
        stamps = [t for t, _ in channels[channel]]
        observed = stamps[-1] - stamps[0]
        # deploy ran the whole task (about 27 s) while the emulator ran
        assert observed > 20.0, f"{channel}: messages over {observed:.1f} s only"
        assert len(stamps) > 0.8 * rate * observed, (
            f"{channel}: {len(stamps)} messages in {observed:.1f} s, {len(stamps) / observed:.1f} Hz")


@pytest.mark.slow
def test_the_last_commands_after_deploy_exits_are_stops(run):
    _, channels, _ = run
    arm = [lcmt_jaco_command.decode(d) for _, d in channels[KINOVA_JACO_COMMAND][-STOP_REPEATS:]]
    base = [lcmt_agriq_base_command.decode(d) for _, d in channels[AGRIQ_BASE_COMMAND][-STOP_REPEATS:]]
    assert len(arm) == len(base) == STOP_REPEATS
    for message in arm:
        assert message.num_joints == 7 and list(message.joint_velocity) == [0.0] * 7
        assert message.num_fingers == 3 and list(message.finger_velocity) == [0.0] * 3
    for message in base:
        assert (message.left_wheel_velocity, message.right_wheel_velocity, message.pitch_rate) == (0.0, 0.0, 0.0)
    # and the controller did move the robot before that (not a stream of stops)
    moving = [lcmt_jaco_command.decode(d) for _, d in channels[KINOVA_JACO_COMMAND]]
    assert max(abs(v) for m in moving for v in m.joint_velocity) > 0.05
    wheels = [lcmt_agriq_base_command.decode(d) for _, d in channels[AGRIQ_BASE_COMMAND]]
    assert max(abs(m.left_wheel_velocity) + abs(m.right_wheel_velocity) for m in wheels) > 0.5
