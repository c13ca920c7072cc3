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
    python benchmarks/deploy_against.py --udpm --baseline REV   # over udpm, as deployed (root)

``--udpm`` measures what the relay cannot: deploy's own ``run_on_robot`` (its clock, its
checks after each tick) against ``agriq emulate`` over udpm in a network namespace, the two
trees in turn for ``--rounds`` rounds (not in lockstep: each round is one run of each), the
main thread's CPU per tick from one tick's start to the next's, after the first ``SKIP_S``.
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


SKIP_S = 3.0  # s of each udpm run left out (start-up and the first approach)

# Each tree's udpm run, from its root, inside a network namespace: agriq emulate, then deploy's
# run_on_robot timed per tick; prints one JSON list of CPU seconds per tick.
UDPM_WORKER = textwrap.dedent("""
    import contextlib, io, json, subprocess, sys, time
    from agriq_drake.runtime import deploy, status_loop
    ticks, last = [], [None]
    tick = status_loop.StatusDrivenLoop.tick
    def timed_tick(self, until):
        now = time.thread_time()
        if last[0] is not None:
            ticks.append(now - last[0])
        last[0] = now
        return tick(self, until)
    status_loop.StatusDrivenLoop.tick = timed_tick
    seconds = float(sys.argv[1])
    emulator = subprocess.Popen([sys.executable, "-m", "agriq_drake.cli", "emulate", "--scenario_name",
                                 "KinematicEmulator", "--duration", str(seconds + 30)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        from pydrake.lcm import DrakeLcm
        from agriq_drake.deploy_command import hardware_scenario_file
        from agriq_drake.scenario import load_scenario
        scenario = load_scenario(hardware_scenario_file())
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            deploy.run_on_robot(scenario, DrakeLcm(scenario.lcm_url()), duration=seconds)
    finally:
        emulator.terminate()
        emulator.wait()
    print(json.dumps(ticks[round(%(skip)r / scenario.controller.control_period):]))
""") % {"skip": SKIP_S}
NETNS = "ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec \"$@\""


def run_udpm(baseline, seconds, rounds):
    """Both trees' CPU per tick (s) over udpm, by name: ``rounds`` runs of each, in turn."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        raise SystemExit("--udpm: expected root with unshare (a network namespace per run), received "
                         f"uid {os.geteuid()}")
    folder = Path(tempfile.mkdtemp(prefix="agriq-deploy-baseline-"))
    try:
        trees = {"this tree": (ROOT, Path(sys.executable)),
                 f"baseline {baseline}": (folder / "tree", make_baseline(baseline, folder / "tree"))}
        figures = {name: [] for name in trees}
        for _ in range(rounds):
            for name, (root, python) in trees.items():
                done = subprocess.run(["unshare", "-n", "sh", "-c", NETNS, "netns", str(python), "-c", UDPM_WORKER,
                                       str(seconds)], cwd=root, capture_output=True, text=True, timeout=600)
                if done.returncode != 0:
                    raise RuntimeError(f"{name}: exit {done.returncode}: {done.stderr[-2000:]}")
                figures[name].append(np.array(json.loads(done.stdout.strip().splitlines()[-1])))
        return figures
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(folder / "tree")],
                       capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


def main_udpm(args, commit, info):
    print(f"deploy over udpm, this tree ({commit}) against {args.baseline}, {args.rounds} rounds of "
          f"{args.seconds:g} s each, in turn\nmachine: {info['cpu']}, {info['cores']} cores, "
          f"Python {info['python']}, drake {info['drake']}")
    figures = run_udpm(args.baseline, args.seconds, args.rounds)
    summary = {name: [float(np.median(run) * 1e3) for run in runs] for name, runs in figures.items()}
    for name, p50s in summary.items():
        print(f"{name:>20}: CPU per tick p50 by round " + ", ".join(f"{v:.3f}" for v in p50s) + " ms")
    ours, theirs = summary["this tree"], summary[f"baseline {args.baseline}"]
    ratio = float(np.median(ours) / np.median(theirs))
    print(f"this tree / baseline: tick p50 {ratio:.3f}x (median of the rounds)")
    if args.json:
        Path(args.json).write_text(json.dumps({"udpm_tick_p50_ms": summary, "ratio": ratio, "baseline": args.baseline,
                                               "commit": commit, "machine": info}, indent=1))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=DEFAULT_BASELINE,
                        help=f"commit to compare with (default {DEFAULT_BASELINE})")
    parser.add_argument("--seconds", type=float, default=10.0, help="seconds of the task each tree runs (default 10)")
    parser.add_argument("--json", help="also write the figures as JSON to this path")
    parser.add_argument("--udpm", action="store_true", help="deploy's run_on_robot over udpm in a network namespace")
    parser.add_argument("--rounds", type=int, default=2, help="with --udpm: runs of each tree (default 2)")
    args = parser.parse_args(argv)
    if not args.seconds > 0.0:
        parser.error(f"--seconds: expected a duration > 0 s, received {args.seconds}")
    if args.rounds < 1:
        parser.error(f"--rounds: expected at least 1, received {args.rounds}")
    if args.udpm and args.seconds <= SKIP_S:
        parser.error(f"--seconds: expected more than the {SKIP_S:g} s left out with --udpm, received {args.seconds}")
    info = machine_info()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    if args.udpm:
        return main_udpm(args, commit, info)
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
