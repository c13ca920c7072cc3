"""A/B benchmark: deploy's loop of this tree against an earlier commit, in lockstep on one core.

``benchmarks/lcm.py`` measures deploy on a real bus, but on a shared VM whose speed drifts
by 20-50 % between runs its figures of two commits measured minutes apart cannot be told
apart. This suite runs deploy's own loop (``StatusDrivenLoop`` on the hardware station,
the statuses relayed from a lock-stepped kinematic emulator on ``memq://``: part (1b) of
``benchmarks/lcm.py``, ``_relayed_run``) for this tree and for the baseline (checked out
with ``git worktree`` as ``benchmarks/against.py`` does, on the same packages), both pinned
to core 0, taking turns every ``CHUNK`` ticks, so that both see the same machine. Per
tick, the main thread's CPU (``time.thread_time``): the status -> command path (from the
start of the tick to the end of its publish) and the whole tick (path and updates). The
first ``SKIP`` ticks of each are left out (build-up of the first target's approach).

    python benchmarks/deploy_against.py                         # against 1d06ca4, 10 s of the task
    python benchmarks/deploy_against.py --baseline REV --seconds 20
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import ROOT, machine_info  # noqa: E402
from against import make_baseline  # noqa: E402

# The head of main before the station's receivers took their datagrams from queues.
DEFAULT_BASELINE = "1d06ca4"
CHUNK = 50   # ticks per turn
SKIP = 200   # ticks left out at the start of each tree's run

# Each tree's worker, run from its root: its own deploy loop, timed per tick; after every
# CHUNK ticks it prints their figures (one JSON line) and waits for a line to go on.
WORKER = textwrap.dedent("""
    import importlib.util, json, sys, time
    sys.path.insert(0, "benchmarks")
    spec = importlib.util.spec_from_file_location("lcm_bench", "benchmarks/lcm.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    from agriq_drake.runtime import status_loop
    tick, publish = status_loop.StatusDrivenLoop.tick, status_loop.StatusDrivenLoop.publish
    rows, marks = [], {}
    def timed_publish(self):
        publish(self)
        marks["published"] = time.thread_time()
    def timed_tick(self, until):
        start = time.thread_time()
        tick(self, until)
        rows.append((marks["published"] - start, time.thread_time() - start))
        if len(rows) == %(chunk)d:
            print(json.dumps(rows), flush=True)
            rows.clear()
            sys.stdin.readline()
    status_loop.StatusDrivenLoop.publish, status_loop.StatusDrivenLoop.tick = timed_publish, timed_tick
    bench._relayed_run(bench.hardware_scenario(inline=True), bench.task_poses(), float(sys.argv[1]))
    print("end", flush=True)
""") % {"chunk": CHUNK}


def run(baseline, seconds):
    """Both trees' per-tick figures (path, tick; s), by name, from one lockstep run."""
    folder = Path(tempfile.mkdtemp(prefix="agriq-deploy-baseline-"))
    try:
        trees = {"this tree": (ROOT, Path(sys.executable)),
                 f"baseline {baseline}": (folder / "tree", make_baseline(baseline, folder / "tree"))}
        workers = {name: subprocess.Popen(["taskset", "-c", "0", str(python), "-c", WORKER, str(seconds)], cwd=root,
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                          text=True)
                   for name, (root, python) in trees.items()}
        figures = {name: [] for name in trees}
        running = set(trees)
        while running:
            for name in list(running):
                line = workers[name].stdout.readline()
                if not line.startswith("["):
                    workers[name].wait(timeout=600)
                    if workers[name].returncode != 0:
                        raise RuntimeError(f"{name}: exit {workers[name].returncode}: "
                                           f"{workers[name].stderr.read()[-2000:]}")
                    running.discard(name)
                    continue
                figures[name].extend(json.loads(line))
                workers[name].stdin.write("\n")
                workers[name].stdin.flush()
        return {name: np.array(rows[SKIP:]) for name, rows in figures.items()}
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(folder / "tree")],
                       capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=DEFAULT_BASELINE,
                        help=f"commit to compare with (default {DEFAULT_BASELINE})")
    parser.add_argument("--seconds", type=float, default=10.0, help="seconds of the task each tree runs (default 10)")
    parser.add_argument("--json", help="also write the figures as JSON to this path")
    args = parser.parse_args(argv)
    if not args.seconds > 0.0:
        parser.error(f"--seconds: expected a duration > 0 s, received {args.seconds}")
    info = machine_info()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    print(f"deploy's loop, this tree ({commit}) against {args.baseline}, lockstep on core 0, {args.seconds:g} s of "
          f"the task each\nmachine: {info['cpu']}, {info['cores']} cores, Python {info['python']}, "
          f"drake {info['drake']}")
    figures = run(args.baseline, args.seconds)
    count = min(len(rows) for rows in figures.values())
    summary = {}
    for name, rows in figures.items():
        path, tick = rows[:count, 0] * 1e3, rows[:count, 1] * 1e3
        summary[name] = {"ticks": count, "path_p50_ms": float(np.median(path)), "tick_p50_ms": float(np.median(tick)),
                         "path_mean_ms": float(path.mean()), "tick_mean_ms": float(tick.mean())}
        print(f"{name:>20}: {count} ticks; CPU per tick: path p50 {summary[name]['path_p50_ms']:.3f} ms "
              f"(mean {summary[name]['path_mean_ms']:.3f}), whole tick p50 {summary[name]['tick_p50_ms']:.3f} ms "
              f"(mean {summary[name]['tick_mean_ms']:.3f})")
    ours, theirs = summary["this tree"], summary[f"baseline {args.baseline}"]
    ratios = {key: ours[key] / theirs[key] for key in ("path_p50_ms", "tick_p50_ms")}
    print(f"this tree / baseline: path p50 {ratios['path_p50_ms']:.3f}x, tick p50 {ratios['tick_p50_ms']:.3f}x")
    if args.json:
        Path(args.json).write_text(json.dumps({"figures": summary, "ratios": ratios, "baseline": args.baseline,
                                               "commit": commit, "machine": info}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
