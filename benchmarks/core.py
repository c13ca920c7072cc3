"""The compiled kinematics core against the numpy core it replaced and against Drake, in one run.

The baseline (``--baseline``, by default the last commit with the numpy core) is checked
out with ``git worktree`` and given a venv on this interpreter's packages (as
``benchmarks/against.py`` does), so both trees run on the same numpy and Drake. Each tree
measures itself with its own code, in its own process, the two taking turns ``--rounds``
times, pinned to one core (``taskset``) for the per-call figures:

- ``swivel_ik`` on one pose and one swivel angle (all 8 branches), per call;
- ``best_swivel_ik`` on one pose, per call;
- the whole-body Jacobian (``whole_body.jacobian``) on one q, per call;
- a slice map at 1 cm (1.2 m x 1.2 m, 14,400 cells, ``with_c=False`` as the planner
  uses it), on every core;
- the import of ``agriq_drake.kinematics.jaco2`` and of it plus a first ``swivel_ik``
  call, each in a fresh interpreter (median of 5).

In the same run, in this tree: Drake's InverseKinematics + SNOPT on the poses of the
per-call figures (``benchmarks/drake_ik_baseline.py``), MultibodyPlant's
``CalcJacobianSpatialVelocity`` on models/agriq.sdf, and the compile time of a cold
cache (every kernel's first call in a fresh interpreter with an empty
``NUMBA_CACHE_DIR``, less the same with the cache warm).

Targets (issue 19): ``swivel_ik`` at least 10x the baseline and 20x Drake IK;
``best_swivel_ik`` at least 5x faster than Drake IK; the whole-body Jacobian at least 2x
faster than the plant's; the slice map at least 5x the baseline; a cold cache's compile
at most 10 s; the warm import at most 0.5 s more than the baseline's.

    python benchmarks/core.py                       # about 5 min
    python benchmarks/core.py --baseline REV --rounds 3 --json out.json
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
from _common import ROOT, format_table, verdict  # noqa: E402
from against import _run, baseline_parser, baseline_tree, parse_pinned  # noqa: E402

# The last commit of main with the numpy kinematics core.
DEFAULT_BASELINE = "63d9f8a"
TARGETS = {"swivel_vs_baseline": 10.0, "swivel_vs_drake": 20.0, "best_vs_drake": 5.0, "jacobian_vs_plant": 2.0,
           "map_vs_baseline": 5.0, "compile_s": 10.0, "import_extra_s": 0.5}
SEED = 20261221
CALLS = 2000
BEST_CALLS = 300
DRAKE_POSES = 100
WARMUP = 100

# Run in each tree, from its root, with its own interpreter, on the inputs of ``make_inputs``
# (a file); prints one JSON line. ``time_single_calls`` is each tree's own benchmarks/ik.py's.
WORKER = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    sys.path.insert(0, "benchmarks")
    from ik import time_single_calls
    from agriq_drake.kinematics import jaco2, whole_body

    what, inputs, warmup, best_calls = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    with np.load(inputs) as data:
        X, swivel, q12 = data["X"], data["swivel"], data["q12"]
    kinematics = whole_body.default_kinematics()

    def per_call(function, args):
        return float(np.median(time_single_calls(function, args, warmup))) / 1e3  # us

    out = {}
    if what == "calls":
        out["swivel_us"] = per_call(jaco2.swivel_ik, [(X[i], float(swivel[i])) for i in range(len(X))])
        out["best_us"] = per_call(jaco2.best_swivel_ik, [(X[i],) for i in range(best_calls)])
        out["jacobian_us"] = per_call(kinematics.jacobian, [(q12[i],) for i in range(len(q12))])
    elif what == "map":
        from planning import PLANE_X, Q_P, TILT_DEG, across_row, pose
        from agriq_drake.planning.manipulability_map import slice_map
        X_MAP = pose(across_row(TILT_DEG), [PLANE_X, -0.5, 0.8])  # the planning suite's map
        slice_map(X_MAP, Q_P, step=0.1, with_c=False)
        seconds = []
        for _ in range(3):
            start = time.perf_counter()
            m = slice_map(X_MAP, Q_P, step=0.01, with_c=False)
            seconds.append(time.perf_counter() - start)
        out["map_s"] = float(np.median(seconds))
        out["map_cells"] = int(m.c_mod.size)
        out["map_reachable"] = int(m.reachable.sum())
    print(json.dumps(out), flush=True)
""")

IMPORT = "import agriq_drake.kinematics.jaco2"
FIRST_CALL = ("import numpy as np; from agriq_drake.kinematics import jaco2; "
              "jaco2.swivel_ik(jaco2.forward_kinematics(np.radians([10, 150, 20, 100, 30, 120, 40])), 0.3)")
# Every public kernel once: what a cold cache compiles.
EVERY_KERNEL = textwrap.dedent("""
    import numpy as np
    from agriq_drake.kinematics import jaco2, manipulability, whole_body
    q = np.radians([10, 150, 20, 100, 30, 120, 40])
    X = jaco2.forward_kinematics(q)
    jaco2.geometric_jacobian(q); jaco2.swivel_angle(q)
    for variant in ("authors_code", "paper"):
        jaco2.swivel_ik(X, 0.3, variant=variant); jaco2.best_swivel_ik(X, variant=variant)
    manipulability.penalty_factors(q, jaco2.default_model().lower, jaco2.default_model().upper)
    manipulability.inverse_condition_number(np.ones((6, 7)))
    whole_body.default_kinematics().jacobian(np.r_[0, 0, 0, 0, 0, q])
""")


def make_inputs():
    """Seeded poses FK(q) with the swivel angles of q, and whole-body q: q uniform within
    the joint limits (continuous joints in [0, 2 pi)), the platform as in benchmarks/whole_body.py."""
    from ik import random_configurations
    from whole_body import random_q

    from agriq_drake.kinematics import jaco2
    from agriq_drake.params import load_robot_parameters

    rng = np.random.default_rng(SEED)
    q = random_configurations(rng, CALLS)
    return {"X": jaco2.forward_kinematics(q), "swivel": jaco2.swivel_angle(q),
            "q12": random_q(load_robot_parameters(), rng, CALLS)}


def measure(root, python, what, inputs_file, pin=True):
    command = ([] if not pin else ["taskset", "-c", "0"]) + [
        str(python), "-c", WORKER, what, str(inputs_file), str(WARMUP), str(BEST_CALLS)]
    result = subprocess.run(command, cwd=root, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{root}: {what} failed (exit {result.returncode}): {result.stderr[-2000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def fresh_seconds(root, python, code, env=None, repeats=5):
    """Median wall time of ``python -c code`` in a fresh interpreter."""
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        _run([str(python), "-c", code], cwd=root, env=env)
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds)


def drake_figures(inputs):
    """Drake IK + SNOPT per pose (ms) on the per-call poses, and the plant's Jacobian on the
    per-call q (us)."""
    from drake_ik_baseline import CANDLE_DEG, default_baseline, solve_with_drake_ik
    from ik import time_single_calls
    from pydrake.multibody.tree import JacobianWrtVariable
    from whole_body import make_plant

    from agriq_drake import description

    X = inputs["X"]
    default_baseline().solve(X[0], np.radians(CANDLE_DEG), 1e-6, 1e-6)  # build the plant, warm up SNOPT
    results = solve_with_drake_ik(X[:DRAKE_POSES])
    plant, instance = make_plant()
    context = plant.CreateDefaultContext()
    frame, world = plant.GetFrameByName(description.END_EFFECTOR_FRAME, instance), plant.world_frame()
    positions, _ = description.coordinate_indices(plant, instance)
    plant_q = np.zeros((CALLS, plant.num_positions()))
    plant_q[:, positions] = inputs["q12"]
    zero = np.zeros(3)

    def plant_jacobian(x):
        plant.SetPositions(context, x)
        return plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, zero, world, world)

    ns = time_single_calls(plant_jacobian, [(x,) for x in plant_q], WARMUP)
    return {"drake_ik_ms": 1e3 * statistics.median(r["seconds"] for r in results),
            "drake_ik_success": sum(r["success"] for r in results) / len(results),
            "plant_jacobian_us": float(np.median(ns)) / 1e3}


def compile_seconds():
    """A cold cache's compile time: every kernel's first calls with an empty cache, less
    the same with the cache warm (each in a fresh interpreter)."""
    warm = fresh_seconds(ROOT, sys.executable, EVERY_KERNEL, repeats=3)
    with tempfile.TemporaryDirectory(prefix="agriq_numba_cache_") as cache:
        cold = fresh_seconds(ROOT, sys.executable, EVERY_KERNEL, env={**os.environ, "NUMBA_CACHE_DIR": cache},
                             repeats=1)
    return cold - warm, cold, warm


def main(argv=None):
    parser = baseline_parser(__doc__, DEFAULT_BASELINE, rounds="per-call runs of each tree, taking turns (2)")
    args, rev, head, dirty, info = parse_pinned(parser, argv)
    began = time.perf_counter()
    figures = {"ours": {}, "baseline": {}}
    inputs = make_inputs()
    with tempfile.TemporaryDirectory(prefix="agriq_core_") as tmp, baseline_tree(rev) as baseline:
        inputs_file = Path(tmp) / "inputs.npz"
        np.savez(inputs_file, **inputs)
        trees = {"ours": (ROOT, sys.executable), "baseline": baseline}
        calls = {"ours": [], "baseline": []}
        for k in range(args.rounds):
            for name in (("ours", "baseline") if k % 2 == 0 else ("baseline", "ours")):
                calls[name].append(measure(*trees[name], "calls", inputs_file))
            print(f"  round {k + 1}: swivel_ik {calls['ours'][-1]['swivel_us']:.2f} us against "
                  f"{calls['baseline'][-1]['swivel_us']:.2f} us", flush=True)
        for name in ("ours", "baseline"):
            figures[name] = {key: statistics.median(r[key] for r in calls[name]) for key in calls[name][0]}
        for name in ("baseline", "ours"):
            figures[name].update(measure(*trees[name], "map", inputs_file, pin=False))
            figures[name]["import_s"] = fresh_seconds(trees[name][0], trees[name][1], IMPORT)
            figures[name]["first_call_s"] = fresh_seconds(trees[name][0], trees[name][1], FIRST_CALL)
            print(f"  {name}: map {figures[name]['map_s']:.2f} s, import {figures[name]['import_s']:.2f} s",
                  flush=True)
    anchors = drake_figures(inputs)
    compile_s, cold_s, warm_s = compile_seconds()
    ours, base = figures["ours"], figures["baseline"]
    ratios = {"swivel_vs_baseline": base["swivel_us"] / ours["swivel_us"],
              "swivel_vs_drake": anchors["drake_ik_ms"] * 1e3 / ours["swivel_us"],
              "best_vs_drake": anchors["drake_ik_ms"] * 1e3 / ours["best_us"],
              "jacobian_vs_plant": anchors["plant_jacobian_us"] / ours["jacobian_us"],
              "map_vs_baseline": base["map_s"] / ours["map_s"]}
    import_extra = ours["import_s"] - base["import_s"]
    rows = [
        ("swivel_ik, one pose", f"{ours['swivel_us']:.2f} us", f"baseline {base['swivel_us']:.2f} us; "
         f"Drake IK {anchors['drake_ik_ms']:.2f} ms", f"{ratios['swivel_vs_baseline']:.1f}x / "
         f"{ratios['swivel_vs_drake']:.0f}x", ">= 10x / >= 20x",
         verdict(ratios["swivel_vs_baseline"] >= 10 and ratios["swivel_vs_drake"] >= 20)),
        ("best_swivel_ik, one pose", f"{ours['best_us'] / 1e3:.3f} ms", f"baseline {base['best_us'] / 1e3:.3f} ms; "
         f"Drake IK {anchors['drake_ik_ms']:.2f} ms", f"{ratios['best_vs_drake']:.1f}x Drake "
         f"({base['best_us'] / ours['best_us']:.1f}x baseline)", ">= 5x Drake", verdict(ratios["best_vs_drake"] >= 5)),
        ("whole-body Jacobian, one q", f"{ours['jacobian_us']:.2f} us", f"baseline {base['jacobian_us']:.2f} us; "
         f"plant {anchors['plant_jacobian_us']:.2f} us", f"{ratios['jacobian_vs_plant']:.1f}x plant", ">= 2x plant",
         verdict(ratios["jacobian_vs_plant"] >= 2)),
        (f"slice map 1 cm, {ours['map_cells']:,} cells", f"{ours['map_s']:.2f} s", f"baseline {base['map_s']:.2f} s",
         f"{ratios['map_vs_baseline']:.1f}x", ">= 5x", verdict(ratios["map_vs_baseline"] >= 5)),
        ("cold-cache compile", f"{compile_s:.1f} s", f"cold {cold_s:.1f} s, warm {warm_s:.1f} s", "-", "<= 10 s",
         verdict(compile_s <= 10)),
        ("warm import of jaco2", f"{ours['import_s']:.2f} s", f"baseline {base['import_s']:.2f} s",
         f"+{import_extra:.2f} s", "<= +0.5 s", verdict(import_extra <= 0.5)),
        ("import + first swivel_ik", f"{ours['first_call_s']:.2f} s", f"baseline {base['first_call_s']:.2f} s",
         f"+{ours['first_call_s'] - base['first_call_s']:.2f} s", "-", "n/a"),
    ]
    print()
    print(format_table(rows, ("figure", "ours", "same run", "ratio", "target", "result")))
    print(f"\n(map reachable cells: ours {ours['map_reachable']}, baseline {base['map_reachable']}; Drake IK success "
          f"{anchors['drake_ik_success']:.0%}; {time.perf_counter() - began:.0f} s in all)")
    if args.json:
        args.json.write_text(json.dumps({"commit": head, "dirty": dirty, "baseline": rev, "machine": info,
                                         "figures": figures, "anchors": anchors, "ratios": ratios,
                                         "compile_s": compile_s, "import_extra_s": import_extra}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
