"""A/B benchmark: ``agriq sim`` and the controller's tick of this tree against an earlier commit, in one run.

The baseline (``--baseline``, by default the last commit before the KG-3 hand and the
samples' physics, issue 16) is checked out with ``git worktree`` into a temporary folder
and given a virtual environment that reuses this one's packages (``pip install
--no-deps -e``), so both trees run on the same Drake, numpy and interpreter. Each
round runs the two trees at once, each pinned to one core (``taskset``), the cores
swapped from one round to the next: a machine whose speed drifts by 10-25 % over
minutes (a shared VM) slows both alike, and neither gets the faster core every time.
In each round each tree measures itself with its own ``benchmarks/sim.py``:

(1) the README's main job, ``agriq sim`` on the Default scenario (the dynamic
    station, with the replay), in a subprocess: wall time from launch to exit;
(2) the controller's cost per 10 ms tick, planning excluded, on the kinematic task
    (``sim.bench_ticks``, the definition of ``python benchmarks/run.py --suite sim``).

Targets of issue 16, on the ratios of the round means: wall time of (1) at most 1.5x
the baseline's, and (2) at most 1 ms mean.

    python benchmarks/against.py                     # 2 rounds against the default baseline (about 10 min)
    python benchmarks/against.py --baseline REV --rounds 3 --json out.json
"""

import argparse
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

# What each tree runs, from its own root, with its own interpreter: one JSON line.
MEASURE = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, "benchmarks")
    import sim
    cli = sim.bench_cli(sim.FULL, replay=True)
    ticks = sim.bench_ticks(sim.task_scenario(sim.FULL, "kinematic"))
    print(json.dumps({"cli_s": cli["seconds"], "cli_returncode": cli["returncode"],
                      "simulated_s": cli.get("simulated_s"), "tick_mean_ms": ticks["mean_ms"],
                      "tick_p99_ms": ticks["p99_ms"], "ticks": ticks["ticks"]}))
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


def measure(root, python, core):
    """Starts one tree's measurement pinned to ``core``; the Popen."""
    return subprocess.Popen(["taskset", "-c", str(core), str(python), "-c", MEASURE], cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def result(process):
    out, err = process.communicate(timeout=ROUND_TIMEOUT_S)
    if process.returncode != 0:
        raise RuntimeError(f"a measurement failed (exit {process.returncode}): {err[-2000:]}")
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help=f"commit to compare with ({DEFAULT_BASELINE})")
    parser.add_argument("--rounds", type=int, default=2, help="concurrent rounds, cores swapped (2)")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds: expected a whole number >= 1, received {args.rounds}")
    if (os.cpu_count() or 1) < 2 or shutil.which("taskset") is None:
        parser.error("expected 2 cores and taskset (util-linux) to pin the two trees, "
                     f"received {os.cpu_count()} cores, taskset {'found' if shutil.which('taskset') else 'missing'}")
    try:
        rev = _run(["git", "-C", str(ROOT), "rev-parse", "--short", f"{args.baseline}^{{commit}}"]).stdout.strip()
    except subprocess.CalledProcessError:
        parser.error(f"--baseline: expected a commit of this repository, received {args.baseline!r}")
    head = _run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"]).stdout.strip()
    dirty = bool(_run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"]).stdout.strip())
    info = machine_info()
    print(f"machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, Drake {info['drake']}")
    print(f"this tree: {head}{' with uncommitted changes' if dirty else ''}; baseline: {rev}; {args.rounds} rounds")
    start = time.perf_counter()
    rounds = []
    with tempfile.TemporaryDirectory(prefix="agriq_baseline_") as tmp:
        folder = Path(tmp) / "tree"
        try:
            baseline_python = make_baseline(rev, folder)
            for k in range(args.rounds):
                cores = (0, 1) if k % 2 == 0 else (1, 0)
                ours = measure(ROOT, sys.executable, cores[0])
                theirs = measure(folder, baseline_python, cores[1])
                pair = {"ours": result(ours), "baseline": result(theirs), "cores": cores}
                rounds.append(pair)
                print(f"round {k + 1}: agriq sim {pair['ours']['cli_s']:.1f} s against "
                      f"{pair['baseline']['cli_s']:.1f} s; tick {pair['ours']['tick_mean_ms']:.3f} ms against "
                      f"{pair['baseline']['tick_mean_ms']:.3f} ms (this tree on core {cores[0]})", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(folder)], capture_output=True)
    figures = {}
    for key in ("cli_s", "tick_mean_ms"):
        ours = [r["ours"][key] for r in rounds]
        base = [r["baseline"][key] for r in rounds]
        figures[key] = {"ours": statistics.mean(ours), "baseline": statistics.mean(base),
                        "ratio": statistics.mean(ours) / statistics.mean(base),
                        "ratio_by_round": [a / b for a, b in zip(ours, base)]}
    wall, tick = figures["cli_s"], figures["tick_mean_ms"]
    exits = [(r["ours"]["cli_returncode"], r["baseline"]["cli_returncode"]) for r in rounds]
    checks = {"agriq_sim_wall_ratio": wall["ratio"] <= TARGET_WALL_RATIO, "tick_mean": tick["ours"] <= TARGET_TICK_MS}
    rows = [("1", "agriq sim (Default), wall time", f"{wall['ours']:.1f} s", f"<= {TARGET_WALL_RATIO:g}x baseline",
             verdict(checks["agriq_sim_wall_ratio"]),
             f"baseline {wall['baseline']:.1f} s; ratio {wall['ratio']:.2f}x (by round "
             f"{', '.join(f'{x:.2f}' for x in wall['ratio_by_round'])}); exits (ours, baseline) {exits}"),
            ("2", "controller per 10 ms tick, mean", f"{tick['ours']:.3f} ms", f"<= {TARGET_TICK_MS:g} ms",
             verdict(checks["tick_mean"]),
             f"baseline {tick['baseline']:.3f} ms; ratio {tick['ratio']:.2f}x (by round "
             f"{', '.join(f'{x:.2f}' for x in tick['ratio_by_round'])})")]
    print()
    print(format_table(rows))
    print(f"targets: {sum(checks.values())}/{len(checks)} met; total {time.perf_counter() - start:.0f} s")
    if args.json:
        args.json.write_text(json.dumps({"head": head, "dirty": dirty, "baseline": rev, "machine": info,
                                         "rounds": rounds, "figures": figures, "checks": checks}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
