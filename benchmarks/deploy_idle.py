"""Benchmark: deploy's tick after the CPU sat idle, and what a CPU-latency PM QoS request buys.

On the robot, deploy's control thread sleeps for most of each 10 ms period, waiting for the
next status. The tick that follows runs on a CPU that went idle meanwhile (its caches shared
with whatever ran there, a virtual CPU halted, a deep C-state), and the same work takes longer
than when ticks run back to back. This suite measures that on deploy's own loop (the workers of
``benchmarks/deploy_against.py``: ``StatusDrivenLoop`` on the hardware station, statuses relayed
from a lock-stepped kinematic emulator on ``memq://``), one tree, four ways, pinned to core 0
and taking turns every ``CHUNK`` ticks so that all of them see the same machine:

- back to back: no pause between ticks (the cost of the work itself, caches warm);
- idle: ``--idle_ms`` (default 8) of sleep before each tick's wait, as deploy sleeps between statuses;
- spinning: the same time spent in a Python loop reading the clock instead of asleep (the
  thread never leaves the CPU: what remains of the slowdown is not the sleep's);
- idle, PM QoS: the idle way, while this process holds a request of 0 us on ``/dev/cpu_dma_latency``
  (what ``agriq deploy --realtime`` holds: ``agriq_drake.runtime.realtime``), only during
  that worker's turns. Needs root; without it that row is left out, and said so.

Per tick, the main thread's CPU (``time.thread_time``): the status -> command path and the
whole tick (the wait and the pause not included), p50 and mean, and the ratios to back to back.

    python benchmarks/deploy_idle.py                  # 10 s of the task each
    python benchmarks/deploy_idle.py --seconds 20 --idle_ms 8
"""

import argparse
import json
import os
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import ROOT, machine_info  # noqa: E402
from deploy_against import CHUNK, SKIP, WORKER  # noqa: E402

PM_QOS = "/dev/cpu_dma_latency"
# Each worker's pause before every wait, then deploy_against's timed loop.
PAUSE = "import time\nfrom agriq_drake.runtime import status_loop as _loop\n_wait = _loop.StatusDrivenLoop.wait\n" \
        "def _paused(self, deadline=None):\n    %(pause)s\n    return _wait(self, deadline)\n" \
        "_loop.StatusDrivenLoop.wait = _paused\n"
SLEEP = "time.sleep(%r)"
SPIN = "end = time.perf_counter() + %r\n    while time.perf_counter() < end: pass"


def run(seconds, idle_s, qos):
    """{way: (path, tick) rows in s}, one lockstep run of the ways."""
    ms = f"{idle_s * 1e3:g} ms"
    ways = {"back to back": ("", False), f"idle {ms}": (SLEEP % idle_s, False),
            f"spinning {ms}": (SPIN % idle_s, False)}
    if qos:
        ways[f"idle {ms}, PM QoS 0 us"] = (SLEEP % idle_s, True)
    # Each worker's stderr to a file of its own: a pipe no one reads while it runs could fill and stall it.
    errors = {name: tempfile.TemporaryFile("w+") for name in ways}
    workers = {name: subprocess.Popen(["taskset", "-c", "0", sys.executable, "-c",
                                       (PAUSE % {"pause": pause} if pause else "") + WORKER, str(seconds)],
                                      cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      stderr=errors[name], text=True)
               for name, (pause, _) in ways.items()}
    figures = {name: [] for name in ways}
    running, held = list(ways), None
    try:
        while running:
            for name in list(running):
                wants = ways[name][1]
                if wants and held is None:  # the request holds during this worker's turn only
                    held = os.open(PM_QOS, os.O_RDWR)
                    os.write(held, struct.pack("i", 0))
                elif not wants and held is not None:
                    os.close(held)
                    held = None
                if figures[name]:  # let it run its next chunk
                    workers[name].stdin.write("\n")
                    workers[name].stdin.flush()
                line = workers[name].stdout.readline()
                if not line.startswith("["):
                    workers[name].wait(timeout=600)
                    if workers[name].returncode != 0:
                        errors[name].seek(0)
                        raise RuntimeError(f"{name}: exit {workers[name].returncode}: {errors[name].read()[-2000:]}")
                    running.remove(name)
                    continue
                figures[name].extend(json.loads(line))
    finally:
        if held is not None:
            os.close(held)
        for name, worker in workers.items():
            if worker.poll() is None:
                worker.kill()
            errors[name].close()
    return {name: np.array(rows[SKIP:]) for name, rows in figures.items()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="seconds of the task each way runs (default 10)")
    parser.add_argument("--idle_ms", type=float, default=8.0, help="pause before each tick's wait, ms (default 8)")
    parser.add_argument("--json", help="also write the figures as JSON to this path")
    args = parser.parse_args(argv)
    for name, value, least in (("--seconds", args.seconds, 3.0), ("--idle_ms", args.idle_ms, 0.0)):
        if not (np.isfinite(value) and value > least):
            parser.exit(2, f"deploy_idle.py: {name}: expected a number > {least:g}, received {value!r}\n")
    qos = os.access(PM_QOS, os.W_OK)
    info = machine_info()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    print(f"deploy's loop after an idle CPU, {commit}, lockstep on core 0, {args.seconds:g} s of the task each, "
          f"turns of {CHUNK} ticks\nmachine: {info['cpu']}, {info['cores']} cores, Python {info['python']}, "
          f"drake {info['drake']}" + ("" if qos else f"\n{PM_QOS} not writable by this process: no PM QoS row"))
    figures = run(args.seconds, args.idle_ms / 1e3, qos)
    summary = {}
    for name, rows in figures.items():
        path, tick = rows[:, 0] * 1e3, rows[:, 1] * 1e3
        summary[name] = {"ticks": len(rows), "path_p50_ms": float(np.median(path)), "path_mean_ms": float(path.mean()),
                         "tick_p50_ms": float(np.median(tick)), "tick_mean_ms": float(tick.mean())}
    base = summary["back to back"]
    for name, s in summary.items():
        print(f"{name:>28}: {s['ticks']} ticks; CPU path p50 {s['path_p50_ms']:.3f} ms (mean {s['path_mean_ms']:.3f}), "
              f"tick p50 {s['tick_p50_ms']:.3f} ms (mean {s['tick_mean_ms']:.3f}); / back to back: path "
              f"{s['path_p50_ms'] / base['path_p50_ms']:.2f}x, tick {s['tick_p50_ms'] / base['tick_p50_ms']:.2f}x")
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "commit": commit, "machine": info,
                                               "idle_ms": args.idle_ms}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
