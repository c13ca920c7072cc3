"""A/B benchmark: ``agriq sim`` and the controller's tick of this tree against an earlier commit, in one run.

The baseline (``--baseline``, by default the last commit before the KG-3 hand and the
samples' physics, issue 16) is checked out with ``git worktree`` into a temporary folder
and given a virtual environment that reuses this one's packages (``pip install
--no-deps -e``), so both trees run on the same Drake, numpy and interpreter. Both run
on the same core (``taskset``), in lockstep: each tree's process builds its simulation
and then advances it a chunk at a time when told, the two taking turns, so that a
machine whose speed drifts by 10-25 % over minutes (a shared VM) slows both alike and
no tree gets a faster core. Each tree measures itself with its own code:

(1) the README's main job: the Default scenario (the dynamic station, every target of
    the row) built as ``agriq sim`` builds it (MakeSimulation, make_simulator) and run
    to the end of its task in CHUNK_S chunks of simulated time: build and loop wall
    time (the replay, not built here, costs nothing measurable: 127 s with it, 129 s
    without, one run each at once on the two cores);
(2) the controller's cost per 10 ms tick, planning excluded, on the kinematic task
    (``sim.bench_ticks`` of the tree's own ``benchmarks/sim.py``, the definition of
    ``python benchmarks/run.py --suite sim``), the trees taking turns ``--rounds`` times.

Targets of issue 16: (1) at most 1.5x the baseline's wall time (build and loop), and
(2) at most 1 ms mean.

    python benchmarks/against.py                     # against the default baseline (about 10 min)
    python benchmarks/against.py --baseline REV --rounds 3 --json out.json
"""

import argparse
import contextlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import ROOT, format_table, machine_info, verdict  # noqa: E402

# The last commit of main without the hand (issue 15 resolved): no finger ports, a rigid hand.
DEFAULT_BASELINE = "a9417a4"
TARGET_WALL_RATIO = 1.5
TARGET_TICK_MS = 1.0
ROUND_TIMEOUT_S = 1800.0

CHUNK_S = 5.0  # s of simulated time per turn

# What each tree runs, from its own root, with its own interpreter. "task": build the
# main job's simulation, then advance CHUNK_S per line read, answering one JSON line per
# turn until the task is done; "ticks": one bench_ticks run, one JSON line.
WORKER = textwrap.dedent("""
    import json, sys, time
    start = time.perf_counter()
    if sys.argv[1] == "ticks":
        sys.path.insert(0, "benchmarks")
        import sim
        ticks = sim.bench_ticks(sim.task_scenario(sim.FULL, "kinematic"))
        print(json.dumps({"tick_mean_ms": ticks["mean_ms"], "tick_p99_ms": ticks["p99_ms"],
                          "ticks": ticks["ticks"]}), flush=True)
        sys.exit(0)
    from agriq_drake.builders import MakeSimulation
    from agriq_drake.runtime.simulate import make_simulator
    from agriq_drake.scenario import load_scenario, load_scenario_files
    from agriq_drake.systems.pick_supervisor import Phase
    scenario = load_scenario()
    files = load_scenario_files(scenario)
    diagram = MakeSimulation(scenario, files=files).diagram
    simulator = make_simulator(scenario, diagram)
    context = simulator.get_mutable_context()
    print(json.dumps({"build_s": time.perf_counter() - start}), flush=True)
    done = False
    for line in sys.stdin:
        begin = time.perf_counter()
        end = min(context.get_time() + float(line), scenario.simulation_duration)
        while context.get_time() < end - 1e-9 and not done:
            simulator.AdvanceTo(min(context.get_time() + 0.1, end))
            done = diagram.GetOutputPort("phase").Eval(context)[0] == Phase.DONE
        done = done or context.get_time() >= scenario.simulation_duration - 1e-9
        report = diagram.GetOutputPort("report").Eval(context)
        print(json.dumps({"wall_s": time.perf_counter() - begin, "time_s": context.get_time(), "done": bool(done),
                          "placed": sum(bool(o.placed) for o in report)}), flush=True)
        if done:
            break
""")


def _run(command, **kwargs):
    return subprocess.run(command, check=True, capture_output=True, text=True, **kwargs)


def make_baseline(rev, folder):
    """A worktree of ``rev`` in ``folder`` with a venv on this interpreter's packages; its python."""
    _run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(folder), rev])
    venv = folder / ".venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    site = _run([str(python), "-c", "import site; print(site.getsitepackages()[0])"]).stdout.strip()
    # Every package folder this interpreter sees (a venv may itself reach another's by a .pth).
    ours = [p for p in sys.path if Path(p).name in ("site-packages", "dist-packages") and Path(p).is_dir()]
    Path(site, "baseline-deps.pth").write_text("".join(f"{p}\n" for p in ours))
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", "-e", str(folder)])
    found = _run([str(python), "-c", "import agriq_drake, numpy, pydrake; print(agriq_drake.__file__)"],
                 cwd=folder).stdout.strip()
    if not found.startswith(str(folder)):
        raise RuntimeError(f"the baseline's interpreter imports agriq_drake from {found}, not from {folder}")
    return python


def baseline_parser(doc, default, rounds=None):
    """An argument parser with --baseline (default ``default``) and --json, and with
    ``rounds`` (its help) --rounds, checked by ``parse_pinned``."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser.add_argument("--baseline", default=default, help=f"commit to compare with ({default})")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    if rounds:
        parser.add_argument("--rounds", type=int, default=2, help=rounds)
    return parser


def parse_pinned(parser, argv):
    """The arguments of a run whose trees take turns on one core: --rounds checked,
    taskset found, the trees resolved and the header printed. (args, rev, head, dirty, info)."""
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds: expected a whole number >= 1, received {args.rounds}")
    if shutil.which("taskset") is None:
        parser.error("expected taskset (util-linux) to pin the two trees to one core, received none on PATH")
    rev, head, dirty = resolve_trees(parser, args.baseline)
    return args, rev, head, dirty, print_header(rev, head, dirty, f"{args.rounds} rounds")


def print_header(rev, head, dirty, what):
    """Print the machine and the two trees; the machine's facts."""
    info = machine_info()
    print(f"machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, Drake {info['drake']}")
    print(f"this tree: {head}{' with uncommitted changes' if dirty else ''}; baseline: {rev}; {what}", flush=True)
    return info


def resolve_trees(parser, baseline):
    """(the baseline's short commit, this tree's short HEAD, whether this tree has
    uncommitted changes); a parser error naming --baseline if it is no commit here."""
    try:
        rev = _run(["git", "-C", str(ROOT), "rev-parse", "--short", f"{baseline}^{{commit}}"]).stdout.strip()
    except subprocess.CalledProcessError:
        parser.error(f"--baseline: expected a commit of this repository, received {baseline!r}")
    head = _run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"]).stdout.strip()
    dirty = bool(_run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"]).stdout.strip())
    return rev, head, dirty


@contextlib.contextmanager
def baseline_tree(rev):
    """A worktree of ``rev`` with its venv (``make_baseline``), removed on exit: (folder, python)."""
    with tempfile.TemporaryDirectory(prefix="agriq_baseline_") as tmp:
        folder = Path(tmp) / "tree"
        try:
            yield folder, make_baseline(rev, folder)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(folder)], capture_output=True)


def start(root, python, core, what):
    """One tree's worker pinned to ``core``; the Popen."""
    return subprocess.Popen(["taskset", "-c", str(core), str(python), "-c", WORKER, what], cwd=root,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def answer(process):
    """The worker's next JSON line; RuntimeError with its error output if it has none."""
    line = process.stdout.readline()
    if not line:
        process.wait(timeout=ROUND_TIMEOUT_S)
        raise RuntimeError(f"a worker failed (exit {process.returncode}): {process.stderr.read()[-2000:]}")
    return json.loads(line)


def lockstep_task(trees, core):
    """Both trees' main job, advanced CHUNK_S in turn on ``core``: {name: figures}."""
    workers, figures = {}, {}
    for name, (root, python) in trees.items():  # one build at a time, too
        workers[name] = start(root, python, core, "task")
        figures[name] = {"build_s": answer(workers[name])["build_s"], "loop_s": 0.0, "turns": 0}
    running = dict(workers)
    while running:
        for name in list(running):
            worker = running[name]
            worker.stdin.write(f"{CHUNK_S}\n")
            worker.stdin.flush()
            turn = answer(worker)
            f = figures[name]
            f["loop_s"] += turn["wall_s"]
            f["turns"] += 1
            f["simulated_s"], f["placed"] = turn["time_s"], turn["placed"]
            if turn["done"]:
                worker.stdin.close()
                worker.wait(timeout=ROUND_TIMEOUT_S)
                del running[name]
    for f in figures.values():
        f["wall_s"] = f["build_s"] + f["loop_s"]
    return figures


def ticks(root, python, core):
    worker = start(root, python, core, "ticks")
    worker.stdin.close()
    return answer(worker)


def main(argv=None):
    parser = baseline_parser(__doc__, DEFAULT_BASELINE, rounds="tick runs of each tree, taking turns (2)")
    args, rev, head, dirty, info = parse_pinned(parser, argv)
    began = time.perf_counter()
    with baseline_tree(rev) as baseline:
        trees = {"ours": (ROOT, sys.executable), "baseline": baseline}
        task = lockstep_task(trees, core=0)
        for name, f in task.items():
            print(f"(1) {name}: build {f['build_s']:.1f} s, loop {f['loop_s']:.1f} s for {f['simulated_s']:.1f} s "
                  f"simulated ({f['turns']} turns), {f['placed']} placed", flush=True)
        tick_runs = {"ours": [], "baseline": []}
        for k in range(args.rounds):
            for name in (("ours", "baseline") if k % 2 == 0 else ("baseline", "ours")):
                tick_runs[name].append(ticks(*trees[name], core=0))
            print(f"(2) round {k + 1}: tick {tick_runs['ours'][-1]['tick_mean_ms']:.3f} ms against "
                  f"{tick_runs['baseline'][-1]['tick_mean_ms']:.3f} ms", flush=True)
    ours_tick = statistics.mean(r["tick_mean_ms"] for r in tick_runs["ours"])
    base_tick = statistics.mean(r["tick_mean_ms"] for r in tick_runs["baseline"])
    wall_ratio = task["ours"]["wall_s"] / task["baseline"]["wall_s"]
    loop_ratio = (task["ours"]["loop_s"] / task["ours"]["simulated_s"]) / (
        task["baseline"]["loop_s"] / task["baseline"]["simulated_s"])
    checks = {"agriq_sim_wall_ratio": wall_ratio <= TARGET_WALL_RATIO, "tick_mean": ours_tick <= TARGET_TICK_MS}
    rows = [("1", "main job (Default): build + loop wall", f"{task['ours']['wall_s']:.1f} s",
             f"<= {TARGET_WALL_RATIO:g}x baseline", verdict(checks["agriq_sim_wall_ratio"]),
             f"baseline {task['baseline']['wall_s']:.1f} s; ratio {wall_ratio:.2f}x; per simulated second "
             f"{loop_ratio:.2f}x ({task['ours']['simulated_s']:.1f} s against {task['baseline']['simulated_s']:.1f} s "
             f"simulated); placed {task['ours']['placed']} and {task['baseline']['placed']}"),
            ("2", "controller per 10 ms tick, mean", f"{ours_tick:.3f} ms", f"<= {TARGET_TICK_MS:g} ms",
             verdict(checks["tick_mean"]),
             f"baseline {base_tick:.3f} ms; ratio {ours_tick / base_tick:.2f}x; by round "
             + ", ".join(f"{a['tick_mean_ms']:.3f}/{b['tick_mean_ms']:.3f}"
                         for a, b in zip(tick_runs["ours"], tick_runs["baseline"])))]
    print()
    print(format_table(rows))
    print(f"targets: {sum(checks.values())}/{len(checks)} met; total {time.perf_counter() - began:.0f} s")
    if args.json:
        args.json.write_text(json.dumps({"head": head, "dirty": dirty, "baseline": rev, "machine": info,
                                         "task": task, "ticks": tick_runs, "checks": checks}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
