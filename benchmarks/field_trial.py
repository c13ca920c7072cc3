"""The field trial: deploy against the emulator over udpm, and what the field does to them.

Run as root (it makes a network namespace of its own, ``unshare -n``, with only the
loopback and a multicast route on it, so nothing leaves the machine)::

    python benchmarks/field_trial.py [--json FILE]

Three acts, each with its own emulator (``KinematicEmulator``, one target) and deploy on
one ``udpm://`` bus, while a listener logs every command on the bus with its arrival time:

1. **Noise.** Once deploy commands the robot, a noise process sends, after every status
   it hears, five bad datagrams on that status's channel (random bytes, random bytes
   behind the channel's fingerprint, a NaN reading, a truncated status, a replay) and an
   impossible status (pitch 1000 rad, articulation -50 rad; an arm joint past its stop),
   for ``NOISE_S`` s. Counted: deploy's safety stops in that window (target 0).
2. **Outage and restart.** The emulator is killed (SIGKILL) for ``OUTAGE_S`` s and a new
   one started (its robot back at the start, its clock a new stream). Counted: the
   gaps between deploy's commands during the outage, from their datagrams' kernel receive
   stamps (the loop's rate; contract: every 10 ms, never more than 20 ms apart), whether
   deploy said why the robot stopped, how it judged the new stream, its exit code and its
   table (target: not "placed").
3. **Signals and the e-stop across a restart.** ``agriq estop`` (STOP), then SIGTERM to
   deploy (target: exit 143, its last commands zero); a new deploy (target: it starts
   latched and says so; no base command moves in ``LATCHED_S`` s); ``agriq estop
   --reset`` (target: it says the reset, and the base moves again); SIGTERM.

The figures go to stdout (and ``--json``); docs/safety.md holds those of the last run.
"""

import argparse
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import KernelStampedListener  # noqa: E402

NOISE_S = 5.0
OUTAGE_S = 5.0
LATCHED_S = 4.0
TARGET = "{task: {targets: [grape_0]}}"
URL = "udpm://239.255.76.67:7667?ttl=0"


def agriq():
    script = Path(sys.executable).parent / "agriq"
    return [str(script)] if script.exists() else [sys.executable, "-m", "agriq_drake.cli"]


class Bus:
    """A listener of the bus in a thread: every command's arrival (time.monotonic) and message."""

    def __init__(self):
        import lcm

        from drake import lcmt_jaco_command, lcmt_jaco_status

        from agriq_drake.lcmtypes import lcmt_agriq_base_command, lcmt_agriq_base_status

        self.lcm = lcm.LCM(URL)
        self.types = {"KINOVA_JACO_COMMAND": lcmt_jaco_command, "AGRIQ_BASE_COMMAND": lcmt_agriq_base_command,
                      "KINOVA_JACO_STATUS": lcmt_jaco_status, "AGRIQ_BASE_STATUS": lcmt_agriq_base_status}
        self.heard = {channel: [] for channel in self.types}
        self.last = {}
        self.on_status = None
        self._stop = False
        for channel in self.types:
            self.lcm.subscribe(channel, self._handle)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _handle(self, channel, data):
        try:
            message = self.types[channel].decode(data)
        except Exception:  # noqa: BLE001 - the noise itself
            return
        self.heard[channel].append((time.monotonic(), message))
        if channel.endswith("STATUS"):
            self.last[channel] = data
            if self.on_status is not None:
                self.on_status(channel, data, message)

    def _run(self):
        while not self._stop:
            self.lcm.handle_timeout(50)

    def commands(self, channel, start, end):
        return [(t, m) for t, m in self.heard[channel] if start <= t < end]

    def close(self):
        self._stop = True
        self.thread.join()


def noise_for(channel, data, message, rng):
    """The bad datagrams sent after one status of ``channel``."""
    import copy

    out = [rng.bytes(64), data[:8] + rng.bytes(len(data) - 8), data[: len(data) // 2]]
    nan, impossible = copy.deepcopy(message), copy.deepcopy(message)
    nan.utime = impossible.utime = message.utime + 1
    if channel == "AGRIQ_BASE_STATUS":
        nan.pitch_angle = math.nan
        impossible.pitch_angle, impossible.articulation_angle = 1000.0, -50.0
    else:
        nan.joint_velocity = [math.nan] * len(message.joint_velocity)
        impossible.joint_position = list(message.joint_position)
        impossible.joint_position[1] = 0.0  # joint 2's range is 47-313 deg
    replay = copy.deepcopy(message)
    replay.utime = message.utime - 30_000
    return out + [nan.encode(), impossible.encode(), replay.encode()]


def start(command, log, env):
    return subprocess.Popen(command, stdout=open(log.with_suffix(".out"), "w"), stderr=open(log, "w"), env=env)


def wait_for(predicate, limit, what):
    deadline = time.monotonic() + limit
    while not predicate():
        if time.monotonic() > deadline:
            raise SystemExit(f"field trial: {what} did not happen within {limit} s")
        time.sleep(0.05)


def moving_base(messages):
    return [m for _, m in messages if abs(m.left_wheel_velocity) + abs(m.right_wheel_velocity) > 1e-9]


def inside(folder):
    env = dict(os.environ, XDG_STATE_HOME=str(folder / "state"))
    env.pop("LCM_DEFAULT_URL", None)
    url_text = f"{{task: {{targets: [grape_0]}}, lcm_buses: {{default: {{lcm_url: '{URL}'}}}}}}"
    emulate = agriq() + ["emulate", "--scenario_name", "KinematicEmulator", "--scenario_text", url_text]
    deploy = agriq() + ["deploy", "--scenario_text", TARGET, "--duration", "300"]
    bus, rng, figures = Bus(), np.random.default_rng(1), {}

    # Act 1: noise.
    emulator = start(emulate, folder / "emulate1.err", env)
    controller = start(deploy, folder / "deploy1.err", env)
    wait_for(lambda: moving_base(bus.heard["AGRIQ_BASE_COMMAND"]), 120, "the base moving")
    sent, ours = [0], set()

    def inject(channel, data, message):  # after a status of the robot's, not one of our own
        if data in ours:
            return
        for datagram in noise_for(channel, data, message, rng):
            ours.add(datagram)
            bus.lcm.publish(channel, datagram)
            sent[0] += 1

    before = (folder / "deploy1.err").read_text().count("safety stop:")
    noise_start = time.monotonic()
    bus.on_status = inject
    time.sleep(NOISE_S)
    bus.on_status = None
    noise_end = time.monotonic()
    time.sleep(0.5)
    stops = (folder / "deploy1.err").read_text().count("safety stop:") - before
    figures["noise"] = {"seconds": round(noise_end - noise_start, 2), "bad_datagrams_sent": sent[0],
                        "bad_datagrams_per_s": round(sent[0] / (noise_end - noise_start)),
                        "safety_stops": stops}

    # Act 2: outage, then a restarted robot side. The commands' gaps are those of the kernel's
    # receive stamps, so that this process's own scheduling is in none of them.
    listener = KernelStampedListener(URL, ["KINOVA_JACO_COMMAND"])
    emulator.kill()
    emulator.wait()
    outage_start = time.perf_counter()
    listener.pump(lambda: False, OUTAGE_S)
    outage_end = time.perf_counter()
    listener.close()
    arrivals = np.array([t for t, _ in listener.arrivals["KINOVA_JACO_COMMAND"]
                         if outage_start + 0.2 <= t < outage_end])
    gaps = np.diff(arrivals) * 1e3 if len(arrivals) > 1 else np.array([math.inf])
    err = (folder / "deploy1.err").read_text()
    figures["outage"] = {"seconds": round(outage_end - outage_start, 2), "commands": int(len(arrivals)),
                         "gap_ms_p50": round(float(np.median(gaps)), 2), "gap_ms_max": round(float(gaps.max()), 2),
                         "kernel_stamps": listener.kernel_stamps,
                         "said_why": "status not valid" in err.split("safety stop cleared")[-1]}
    emulator = start(emulate, folder / "emulate2.err", env)
    restarted_at = time.monotonic()
    try:
        code = controller.wait(timeout=120)
    except subprocess.TimeoutExpired:
        controller.kill()
        code = "killed after 120 s"
    err, out = (folder / "deploy1.err").read_text(), (folder / "deploy1.out").read_text()
    verdict = next((line for line in err.splitlines() if "the robot's state jumped" in line), "")
    figures["startup_new_streams"] = err.count("a new stream:")
    figures["restart"] = {"deploy_exit": code, "seconds_to_verdict": round(time.monotonic() - restarted_at, 2),
                          "verdict": verdict.strip(), "table": out.strip().splitlines()[-1] if out.strip() else "",
                          "placed_claimed": bool(re.search(r"^grape_0\s+placed\b", out, re.MULTILINE))}
    emulator.terminate()
    emulator.wait()

    # Act 3: a STOP, SIGTERM, a restarted deploy that starts latched, a reset.
    emulator = start(emulate, folder / "emulate3.err", env)
    controller = start(deploy, folder / "deploy2.err", env)
    mark = len(bus.heard["AGRIQ_BASE_COMMAND"])
    wait_for(lambda: moving_base(bus.heard["AGRIQ_BASE_COMMAND"][mark:]), 120, "the base moving")
    estop = subprocess.run(agriq() + ["estop", "--lcm_url", URL], capture_output=True, text=True, env=env)
    time.sleep(1.0)
    controller.send_signal(signal.SIGTERM)
    term_code = controller.wait(timeout=30)
    time.sleep(0.2)
    last = [m for _, m in bus.heard["AGRIQ_BASE_COMMAND"][-5:]]
    figures["sigterm"] = {"estop_exit": estop.returncode, "estop_said": estop.stderr.strip(),
                          "deploy_exit": term_code,
                          "last_base_commands_zero": not moving_base([(0, m) for m in last]),
                          "latched_said": "e-stop latched:" in (folder / "deploy2.err").read_text()}
    controller = start(deploy, folder / "deploy3.err", env)
    restart = time.monotonic()
    time.sleep(LATCHED_S)
    moved = moving_base(bus.commands("AGRIQ_BASE_COMMAND", restart, time.monotonic()))
    said = "the e-stop is latched from an earlier run" in (folder / "deploy3.err").read_text()
    reset = subprocess.run(agriq() + ["estop", "--reset", "--lcm_url", URL], capture_output=True, text=True, env=env)
    reset_at = time.monotonic()
    wait_for(lambda: moving_base(bus.commands("AGRIQ_BASE_COMMAND", reset_at, math.inf)), 60, "the base moving after the reset")
    figures["estop_across_restart"] = {"started_latched_said": said, "base_commands_moving_while_latched": len(moved),
                                       "seconds_latched": LATCHED_S, "reset_exit": reset.returncode,
                                       "cleared_said": "e-stop cleared by a reset" in (folder / "deploy3.err").read_text(),
                                       "seconds_to_move_after_reset": round(time.monotonic() - reset_at, 2)}
    controller.send_signal(signal.SIGTERM)
    figures["estop_across_restart"]["deploy_exit"] = controller.wait(timeout=30)
    emulator.terminate()
    emulator.wait()
    bus.close()
    return figures


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    parser.add_argument("--inside", default=None, help=argparse.SUPPRESS)  # the namespace's side
    args = parser.parse_args(argv)
    if args.inside is not None:
        figures = inside(Path(args.inside))
        print(json.dumps(figures, indent=2))
        return 0
    folder = Path(tempfile.mkdtemp(prefix="field_trial_"))
    setup = "ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec \"$@\""
    done = subprocess.run(["unshare", "-n", "sh", "-c", setup, "sh", sys.executable, __file__, "--inside",
                           str(folder)], capture_output=True, text=True)
    if done.returncode != 0:
        print(f"field trial: failed (exit {done.returncode}); logs in {folder}\n{done.stderr[-3000:]}", file=sys.stderr)
        return 1
    print(done.stdout, end="")
    print(f"(logs in {folder})", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(done.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
