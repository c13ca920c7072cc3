"""Benchmark: where deploy's tick goes on the LCM station, piece by piece, over udpm.

``agriq deploy`` (its own ``run_on_robot``, on deploy's arguments) against ``agriq emulate
--scenario_name KinematicEmulator``, the two alone on a udpm bus in a network namespace
(root: ``unshare -n``, ``ip link set lo up``, a multicast route on lo), for ``--seconds``
of the task. Deploy's main thread's CPU (``time.thread_time``) is added up per tick in each
piece of its loop, and per tick the p50 and the mean over the ticks after the first ``SKIP``:

- wait: ``StatusDrivenLoop.wait``, the bus's handling (its poll and datagrams) and each status's
  decode and check as it arrives (``DatagramQueue.inspect_with``);
- take-in, by receiver: ``ValidatingReceiver.take_in``, the ordering and commit of what came,
  and the perceived target's deferred decode and check;
- publish: ``StatusDrivenLoop.publish``, the SafetyLimiter's decision (which pulls the
  controller's outputs), both commands encoded and sent;
- updates: the rest of ``StatusDrivenLoop.tick``, the Simulator's advance to the next tick
  (every system's periodic update);
- checks: what deploy runs after each tick (the e-stop latch, the restart watch, the stop report);
- between the pieces: the loop's own code (its clock arithmetic, the phase and target it reads
  for its log);
- the whole iteration: from one wait's start to the next, each piece's share of it.

A take-in's cost is mostly Drake's: its write of the receiver's memory
(``get_mutable_abstract_state``) marks out of date every cache entry and port downstream, so
the arm status's take-in costs the most.

These are what ``benchmarks/lcm.py`` counts as deploy's CPU per tick (C14 of issue 17), cut
into parts; the wrappers that time them cost a few us per piece and are in the figures.

    python benchmarks/tick_pieces.py                 # 30 s of the task
    python benchmarks/tick_pieces.py --seconds 60
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import ROOT, interrupt, machine_info  # noqa: E402

ROLE = "__tick_pieces_role__"
URL = "udpm://239.255.76.67:7667?ttl=0"
SKIP = 200  # ticks left out at the start (the first target's approach builds up)
STARTUP_TIMEOUT_S = 60.0


def _deploy_main(out, *argv):
    """Deploy on ``argv`` with its loop's pieces timed; writes {"ticks": [{piece: CPU s, "whole": CPU s}]}
    to ``out``, one entry per loop iteration."""
    from agriq_drake import cli
    from agriq_drake.runtime import deploy, restarts, status_loop
    from agriq_drake.stations.lcm import receiver

    ticks = []  # per loop iteration: {piece: CPU s}
    inner = []  # per open piece, the CPU of the pieces it called: each piece counts only its own

    def timed(owner, name, piece_of):
        function = getattr(owner, name)

        def wrapper(*args, **kwargs):
            if not ticks:
                return function(*args, **kwargs)
            piece, started = piece_of(*args), time.thread_time()
            inner.append(0.0)
            try:
                return function(*args, **kwargs)
            finally:
                elapsed = time.thread_time() - started
                row = ticks[-1]
                row[piece] = row.get(piece, 0.0) + elapsed - inner.pop()
                if inner:
                    inner[-1] += elapsed
        setattr(owner, name, wrapper)

    wait = status_loop.StatusDrivenLoop.wait

    def wait_wrapper(self, *args, **kwargs):  # an iteration starts at each wait
        started = time.thread_time()
        if ticks:
            ticks[-1]["_end"] = started
        ticks.append({"_start": started})
        try:
            return wait(self, *args, **kwargs)
        finally:
            ticks[-1]["wait"] = time.thread_time() - started

    status_loop.StatusDrivenLoop.wait = wait_wrapper
    timed(status_loop.StatusDrivenLoop, "tick", lambda *a: "updates")
    timed(status_loop.StatusDrivenLoop, "publish", lambda *a: "publish")
    timed(receiver.ValidatingReceiver, "take_in", lambda self, *a: f"take-in, {type(self).__name__}")
    for owner, name in ((restarts.RestartWatch, "check"), (deploy._Latch, "follow")):
        timed(owner, name, lambda *a: "checks")
    timed(deploy, "_report_stop", lambda *a: "checks")
    try:
        code = cli.main(list(argv))
    finally:
        rows = [{k: v for k, v in row.items() if not k.startswith("_")} | {"whole": row["_end"] - row["_start"]}
                for row in ticks if "_end" in row]
        Path(out).write_text(json.dumps({"ticks": rows}))
    return code


def _netns_main(config_json):
    """In the new network namespace: multicast on lo, the emulator, then deploy timed."""
    config = json.loads(config_json)
    folder = Path(config["folder"])
    for command in (["ip", "link", "set", "lo", "up"], ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"]):
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode:
            (folder / "error.txt").write_text(f"{' '.join(command)}: exit {done.returncode}: {done.stderr.strip()}")
            return 1
    from pydrake.lcm import DrakeLcm

    from agriq_drake.lcmtypes import KINOVA_JACO_STATUS

    text = json.dumps({"lcm_buses": {"default": {"lcm_url": URL}}})
    seconds = float(config["seconds"])
    with open(folder / "emulate.log", "w") as log:
        emulator = subprocess.Popen([sys.executable, "-m", "agriq_drake.cli", "emulate", "--scenario_name",
                                     "KinematicEmulator", "--scenario_text", text, "--duration",
                                     str(seconds + 2 * STARTUP_TIMEOUT_S)], cwd=ROOT, stdout=log,
                                    stderr=subprocess.STDOUT)
    try:
        heard = []
        lcm = DrakeLcm(URL)
        lcm.Subscribe(KINOVA_JACO_STATUS, heard.append)
        end = time.monotonic() + STARTUP_TIMEOUT_S
        while not heard and time.monotonic() < end and emulator.poll() is None:
            lcm.HandleSubscriptions(100)
        if not heard:
            (folder / "error.txt").write_text("no status from agriq emulate")
            return 1
        del lcm
        with open(folder / "deploy.log", "w") as log:
            deploy = subprocess.run([sys.executable, os.path.abspath(__file__), ROLE, "deploy",
                                     str(folder / "pieces.json"), "deploy", "--scenario_text", text,
                                     "--duration", str(seconds)], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                    timeout=seconds + 4 * STARTUP_TIMEOUT_S)
        (folder / "deploy_exit.txt").write_text(str(deploy.returncode))
    finally:
        interrupt(emulator)
    return 0


def _role_main(argv):
    role, *rest = argv
    return {"netns": _netns_main, "deploy": _deploy_main}[role](*rest)


def summarize(rows):
    """{piece: (p50 s, mean s)} over ``rows`` (one per tick), the whole iteration's under "whole"."""
    names = dict.fromkeys(k for row in rows for k in row)
    return {name: (statistics.median(row.get(name, 0.0) for row in rows),
                   statistics.fmean(row.get(name, 0.0) for row in rows)) for name in names}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="seconds of the task (default 30)")
    args = parser.parse_args(argv)
    if not args.seconds >= 5.0:
        parser.exit(2, f"tick_pieces.py: --seconds: expected a number >= 5, received {args.seconds!r}\n")
    missing = [tool for tool in ("unshare", "ip") if shutil.which(tool) is None]
    if os.geteuid() != 0 or missing:
        why = "root" if os.geteuid() != 0 else ", ".join(missing)
        parser.exit(2, f"tick_pieces.py: needs {why} (a network namespace with a multicast route on lo)\n")
    info = machine_info()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    print(f"deploy's tick on the LCM station, piece by piece, {commit}\nmachine: {info['cpu']}, {info['cores']} "
          f"cores, Python {info['python']}, drake {info['drake']}\n"
          f"agriq deploy against agriq emulate (KinematicEmulator) over udpm in a network namespace, "
          f"{args.seconds:g} s; main-thread CPU per tick after the first {SKIP} ticks", flush=True)
    with tempfile.TemporaryDirectory(prefix="agriq_tick_pieces_") as folder:
        config = json.dumps({"folder": folder, "seconds": args.seconds})
        subprocess.run(["unshare", "-n", "--", sys.executable, os.path.abspath(__file__), ROLE, "netns", config],
                       cwd=ROOT, timeout=args.seconds + 6 * STARTUP_TIMEOUT_S)
        folder = Path(folder)
        if (folder / "error.txt").exists() or not (folder / "pieces.json").exists():
            error = (folder / "error.txt").read_text() if (folder / "error.txt").exists() else "no record"
            log = (folder / "deploy.log").read_text()[-1500:] if (folder / "deploy.log").exists() else ""
            print(f"tick_pieces.py: the run failed: {error}\n{log}", file=sys.stderr)
            return 1
        rows = json.loads((folder / "pieces.json").read_text())["ticks"][SKIP:]
        exit_code = (folder / "deploy_exit.txt").read_text().strip()
    if not rows:
        print(f"tick_pieces.py: fewer than {SKIP} ticks ran", file=sys.stderr)
        return 1
    figures = summarize(rows)
    whole_mean = figures["whole"][1]
    print(f"\n{len(rows)} ticks; deploy's exit status {exit_code} (1 also when the task outlasts --seconds)\n")
    print(f"  {'piece':34s} {'p50':>9s} {'mean':>9s} {'share of the mean':>18s}")
    order = ["wait"] + sorted(k for k in figures if k.startswith("take-in")) + ["publish", "updates", "checks"]
    accounted = 0.0
    for name in order:
        if name in figures:
            p50, mean = figures[name]
            accounted += mean
            print(f"  {name:34s} {p50 * 1e6:7.0f} us {mean * 1e6:7.0f} us {100 * mean / whole_mean:16.1f} %")
    print(f"  {'(between the pieces)':34s} {'':>9s} {(whole_mean - accounted) * 1e6:7.0f} us "
          f"{100 * (whole_mean - accounted) / whole_mean:16.1f} %")
    p50, mean = figures["whole"]
    print(f"  {'the whole iteration':34s} {p50 * 1e6:7.0f} us {mean * 1e6:7.0f} us {100.0:16.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(_role_main(sys.argv[2:]) if sys.argv[1:2] == [ROLE] else main())
