"""Two processes over udpm://, inside a network namespace this test creates.

``unshare -n`` gives the test a network namespace of its own, with only the
loopback interface: ``ip link set lo up`` and a multicast route on it
(the README, "Run it on the robot"). Inside it run ``agriq emulate`` (the kinematic
station behind the drivers, in the background), ``agriq deploy`` (the controller,
in the foreground; both read diagrams/hardware.yaml) and a listener that writes
every message of the bus, with its arrival time, to an LCM log (``lcm.EventLog``,
the lcm-logger format). The test then reads the log: DrakeLcm only prints a
warning when multicast has no route, so what arrived is what counts.

Nothing ends on timing: deploy ends when the task is done, the emulator is then
stopped, and the listener ends when it takes in an end marker published after
both have exited. Rates are counted in each sender's own clock (``utime``); the
wall-clock figures are benchmarks/lcm.py's.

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
from pathlib import Path

import lcm
import numpy as np
import pytest
from helpers.debian import debian_tool
from drake import lcmt_jaco_command, lcmt_jaco_status

from agriq_drake.deploy_command import hardware_scenario_file
from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, AGRIQ_PERCEPTION_REQUEST, AGRIQ_TARGET,
                                  KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS, LCM_PERIOD, lcmt_agriq_base_command,
                                  lcmt_agriq_base_status, lcmt_agriq_perception_request, lcmt_agriq_target)
from agriq_drake.scenario import load_scenario
from agriq_drake.timing import TIMING

# The channels of docs/lcm_contract.md §2 that the velocity interface streams.
CONTRACT_CHANNELS = (KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS, AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, AGRIQ_TARGET,
                     AGRIQ_PERCEPTION_REQUEST)
# s of the controller's time: deploy stops at the end of the task (about 27 s of the robot's
# time) or at this cap, whichever comes first. A hang guard, far above the task: on a busy
# machine a stall longer than the 50 ms watchdogs stops the arm and its move restarts from
# rest, which lengthens the task without failing it.
DEPLOY_DURATION = 240.0
# s for the whole namespace script before the test gives up and kills it (a hang guard).
TIMEOUT = 600.0
# The channel of the end marker: the script publishes it once deploy and the emulator have
# exited, and the listener stops when it has taken it in. It is not a contract channel.
END_CHANNEL = "TEST_LISTENER_END"

LISTENER = textwrap.dedent("""\
    # Every message on the bus, stamped with its arrival (Unix time, us), to an LCM log, until
    # the end marker arrives. The marker is published after every other sender has exited, and
    # a udpm socket delivers in order, so nothing sent before it is left out.
    import sys, time
    import lcm

    url, path, ready, end_channel, limit = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], float(sys.argv[5])
    bus = lcm.LCM(url)
    log = lcm.EventLog(path, "w", overwrite=True)
    ended = []
    bus.subscribe(".*", lambda channel, data: ended.append(channel) if channel == end_channel
                  else log.write_event(int(time.time() * 1e6), channel, data))
    open(ready, "w").close()
    deadline = time.monotonic() + limit  # a hang guard only
    while not ended and time.monotonic() < deadline:
        bus.handle_timeout(100)
    log.close()
    if not ended:
        sys.exit(f"listener: no end marker on {end_channel} within {limit} s")
    """)

# Runs inside `unshare -n`: $IP, $PY, $AGRIQ (a command line), $URL, $DURATION, $END from the test.
SCRIPT = textwrap.dedent("""\
    set -u
    "$IP" link set lo up
    "$IP" route add 224.0.0.0/4 dev lo
    "$PY" listener.py "$URL" bus.lcmlog listener.ready "$END" 600 >listener.out 2>&1 &
    LISTENER=$!
    EMULATOR=
    trap 'kill $LISTENER $EMULATOR 2>/dev/null' EXIT
    i=0
    while [ ! -e listener.ready ] && [ $i -lt 1200 ]; do sleep 0.05; i=$((i + 1)); done
    [ -e listener.ready ] || { echo "run.sh: the listener did not subscribe within 60 s" >&2; exit 3; }
    $AGRIQ emulate --scenario_name KinematicEmulator \\
        --scenario_text "{task: {targets: [grape_0]}, lcm_buses: {default: {lcm_url: '$URL'}}}" >emulate.out 2>emulate.err &
    EMULATOR=$!
    $AGRIQ deploy --scenario_text "{task: {targets: [grape_0]}}" --duration "$DURATION" >deploy.out 2>deploy.err
    echo $? >deploy.rc
    kill -TERM $EMULATOR
    wait $EMULATOR
    EMULATOR=
    "$PY" -c 'import lcm, sys; lcm.LCM(sys.argv[1]).publish(sys.argv[2], b"end")' "$URL" "$END"
    wait $LISTENER
    echo $? >listener.rc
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
    """Run the namespace script once; returns (folder, {channel: [(arrival s, data)]})."""
    unshare = debian_tool("unshare", "util-linux")
    ip = debian_tool("ip", "iproute2")
    folder = tmp_path_factory.mktemp("udpm_netns")
    (folder / "listener.py").write_text(LISTENER)
    (folder / "run.sh").write_text(SCRIPT)
    url = load_scenario(hardware_scenario_file(), scenario_name="Default").lcm_url()
    assert url.startswith("udpm://"), url
    env = dict(os.environ, IP=ip, PY=sys.executable, AGRIQ=agriq_command(), URL=url, DURATION=str(DEPLOY_DURATION),
               END=END_CHANNEL)
    env.pop("LCM_DEFAULT_URL", None)
    process = subprocess.Popen([unshare, "-n", "sh", "run.sh"], cwd=folder, env=env, start_new_session=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        output, _ = process.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        waiting = "the listener's end marker" if (folder / "deploy.rc").exists() else "deploy to finish"
        pytest.fail(f"the namespace script was still waiting for {waiting} after {TIMEOUT} s; deploy said:\n"
                    f"{read(folder / 'deploy.err')}\nthe emulator said:\n{read(folder / 'emulate.err')}\n"
                    f"the listener said:\n{read(folder / 'listener.out')}")
    assert process.returncode == 0, f"run.sh: exit {process.returncode}\n{output}"
    channels = collections.defaultdict(list)
    log = lcm.EventLog(str(folder / "bus.lcmlog"), "r")
    for event in log:
        channels[event.channel].append((event.timestamp * 1e-6, bytes(event.data)))
    log.close()
    return folder, channels


@pytest.mark.slow
def test_deploy_against_the_emulator_over_udpm_places_the_target(run):
    folder, _ = run
    deploy = f"deploy stdout:\n{read(folder / 'deploy.out')}\ndeploy stderr:\n{read(folder / 'deploy.err')}"
    assert read(folder / "deploy.rc").strip() == "0", deploy
    assert re.search(r"^grape_0\s+placed\b", read(folder / "deploy.out"), re.MULTILINE), deploy
    assert "published zero velocities" in read(folder / "deploy.err"), deploy
    assert "planning in a worker process" in read(folder / "deploy.err"), deploy  # diagrams/hardware.yaml
    assert read(folder / "listener.rc").strip() == "0", read(folder / "listener.out")


# Each contract channel's message type, and whether its sender publishes every period of its
# own clock (the emulator's Simulator does; deploy's commands skip the ticks a late loop
# catches up on, agriq_drake.runtime.status_loop.next_tick).
MESSAGE_TYPES = {KINOVA_JACO_COMMAND: (lcmt_jaco_command, False), KINOVA_JACO_STATUS: (lcmt_jaco_status, True),
                 AGRIQ_BASE_COMMAND: (lcmt_agriq_base_command, False), AGRIQ_BASE_STATUS: (lcmt_agriq_base_status, True),
                 AGRIQ_TARGET: (lcmt_agriq_target, True),
                 AGRIQ_PERCEPTION_REQUEST: (lcmt_agriq_perception_request, True)}


@pytest.mark.slow
def test_every_contract_channel_carried_messages_at_100_hz(run):
    """At 100 Hz of each sender's own clock (its ``utime``): the wall-clock rate is the machine's,
    and is measured by benchmarks/lcm.py."""
    folder, channels = run
    missing = [c for c in CONTRACT_CHANNELS if not channels.get(c)]
    assert not missing, f"no message on {missing}; heard {sorted(channels)}; emulator:\n{read(folder / 'emulate.err')}"
    period_us = round(LCM_PERIOD * 1e6)
    for channel in CONTRACT_CHANNELS:
        decode, every_period = MESSAGE_TYPES[channel]
        utimes = np.array([decode.decode(data).utime for _, data in channels[channel]])
        steps = np.diff(utimes)
        assert steps.min() > 0, f"{channel}: utime went back or repeated (step {steps.min()} us)"
        off_grid = np.abs(steps - period_us * np.round(steps / period_us)).max()
        # A command is stamped in its status's clock, and GatedLcmPublisher sends one that would
        # not be newer on the wire 1 us after the last; a few such moves in a row (the statuses
        # late on a loaded machine) leave it microseconds off its tick, never a tick's fraction.
        allowed = 1 if every_period else period_us // 10
        assert off_grid <= allowed, f"{channel}: a utime step is {off_grid} us off the {period_us} us grid"
        span = (utimes[-1] - utimes[0]) * 1e-6
        # the whole task (about 27 s of the robot's time) streamed
        assert span > 20.0, f"{channel}: messages over {span:.1f} s of the sender's clock only"
        if every_period:
            sent = round(span / LCM_PERIOD) + 1
            assert len(utimes) >= 0.95 * sent, (
                f"{channel}: the listener logged {len(utimes)} of the {sent} messages of {span:.1f} s at 100 Hz")


@pytest.mark.slow
def test_the_last_commands_after_deploy_exits_are_stops(run):
    _, channels = run
    arm = [lcmt_jaco_command.decode(d) for _, d in channels[KINOVA_JACO_COMMAND][-TIMING.stop_repeats:]]
    base = [lcmt_agriq_base_command.decode(d) for _, d in channels[AGRIQ_BASE_COMMAND][-TIMING.stop_repeats:]]
    assert len(arm) == len(base) == TIMING.stop_repeats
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
