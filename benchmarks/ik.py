"""IK benchmark: closed-form swivel IK against its targets and two baselines, in one run.

Measures, on seeded random reachable poses (FK of q drawn uniformly within the joint
limits, continuous joints in [0, 2 pi)):

1. ``swivel_ik`` on one pose and one swivel angle (all 8 branches): per-call time.
2. batched ``swivel_ik``: branch solutions (8 per pose) per second.
3. ``best_swivel_ik``: per-call time on one pose, per-pose time batched, and its
   c_mod against the optimum of a dense swivel grid (1e-3 rad, all 8 branches).
4. Baseline A, the authors' published 'optimize' method (Jaco2SwivelIK.m): one
   branch, swivel grid 0:1e-3:2 pi (6284 angles), keep the max c_mod; rebuilt on
   this package's IK.
5. Baseline B, Drake InverseKinematics + SNOPT (benchmarks/drake_ik_baseline.py).

and prints one table with each figure, its target, pass/fail and the ratios against
the baselines measured in the same run. Targets are stated for the default variant
("authors_code"); the "paper" variant is timed for information.

    python benchmarks/run.py --suite ik           # this suite (``python benchmarks/run.py``: all four)
    python benchmarks/ik.py                       # the same, standalone (about 45 s)
    python benchmarks/ik.py --quick               # smoke run, sizes below the targets' minimums
    python benchmarks/ik.py --json out.json
"""

import gc
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402
from _common import Steps, Suite, format_table, summary_row, verdict  # noqa: E402
from drake_ik_baseline import CANDLE_DEG, default_baseline, solve_with_drake_ik  # noqa: E402

from agriq_drake.kinematics import jaco2  # noqa: E402

TWO_PI = 2.0 * math.pi
# The authors' grid, MATLAB 0:1e-3:2*pi.
AUTHORS_GRID = np.arange(int(math.floor(TWO_PI / 1e-3)) + 1) * 1e-3
assert AUTHORS_GRID.shape == (6284,)

TARGET_SINGLE_US = 50.0
TARGET_BATCH_PER_S = 1.0e6
TARGET_BEST_MS = 1.0
TARGET_MARGIN = -1e-6  # best - dense must be >= this

FULL = dict(single=5000, batch_large=200_000, batch_small=10_000, batch_repeats=3,
            best_single=300, best_batch=2000, best_batch_repeats=3,
            dense=300, dense_paper=100, drake=300, warmup=200)
QUICK = dict(single=300, batch_large=20_000, batch_small=2_000, batch_repeats=1,
             best_single=20, best_batch=200, best_batch_repeats=1,
             dense=10, dense_paper=5, drake=10, warmup=20)
# Minimum sizes the brief asks for (checked, so a --quick table says it is too small).
MINIMUM = dict(single=2000, batch_large=200_000, best_single=200, best_batch=2000, dense=100, drake=50)


# ----------------------------------------------------------------------------------
# Inputs.

def random_configurations(rng, count):
    """q uniform within the limits; continuous joints uniform in [0, 2 pi)."""
    model = jaco2.default_model()
    lower = np.where(model.limited, model.lower, 0.0)
    upper = np.where(model.limited, model.upper, TWO_PI)
    return rng.uniform(lower, upper, size=(count, 7))


def poses_and_swivels(rng, count):
    """Poses FK(q) and the swivel angle of q (so at least one branch is valid)."""
    q = random_configurations(rng, count)
    return jaco2.forward_kinematics(q), jaco2.swivel_angle(q)


# ----------------------------------------------------------------------------------
# Measurements.

def time_single_calls(function, arguments, warmup):
    """Nanoseconds of each call ``function(*a)`` for a in arguments (after warm-up)."""
    for a in arguments[:warmup]:
        function(*a)
    gc.collect()
    out = np.empty(len(arguments))
    clock = time.perf_counter_ns
    for i, a in enumerate(arguments):
        start = clock()
        function(*a)
        out[i] = clock() - start
    return out


def time_one_call(function, repeats):
    """Seconds of each of ``repeats`` calls ``function()`` (after one warm-up call on
    a small input done by the caller)."""
    seconds = []
    result = None
    for _ in range(repeats):
        gc.collect()
        start = time.perf_counter()
        result = function()
        seconds.append(time.perf_counter() - start)
    return np.array(seconds), result


def bench_swivel_single(X, swivel, variant, warmup):
    args = [(X[i], float(swivel[i])) for i in range(len(X))]
    ns = time_single_calls(lambda x, s: jaco2.swivel_ik(x, s, variant=variant), args, warmup)
    valid = np.array([jaco2.swivel_ik(X[i], float(swivel[i]), variant=variant).valid.sum()
                      for i in range(min(len(X), 1000))])
    return {"median_us": float(np.median(ns)) / 1e3, "p90_us": float(np.percentile(ns, 90)) / 1e3,
            "calls": len(X), "mean_valid_branches": float(valid.mean())}


def bench_swivel_batch(X, swivel, variant, repeats):
    jaco2.swivel_ik(X[:4096], swivel[:4096], variant=variant)  # warm-up
    seconds, result = time_one_call(lambda: jaco2.swivel_ik(X, swivel, variant=variant), repeats)
    median = float(np.median(seconds))
    return {"poses": len(X), "repeats": repeats, "median_s": median, "min_s": float(seconds.min()),
            "branch_solutions_per_s": 8 * len(X) / median,
            "mean_valid_branches": float(result.valid.sum(axis=-1).mean())}


def bench_best_single(X, variant, warmup):
    args = [(X[i],) for i in range(len(X))]
    ns = time_single_calls(lambda x: jaco2.best_swivel_ik(x, variant=variant), args, warmup)
    return {"median_ms": float(np.median(ns)) / 1e6, "p90_ms": float(np.percentile(ns, 90)) / 1e6,
            "calls": len(X), "ns": ns}


def bench_best_batch(X, variant, repeats):
    jaco2.best_swivel_ik(X[:256], variant=variant)  # warm-up
    seconds, result = time_one_call(lambda: jaco2.best_swivel_ik(X, variant=variant), repeats)
    median = float(np.median(seconds))
    return {"poses": len(X), "repeats": repeats, "median_s": median, "ms_per_pose": median / len(X) * 1e3,
            "success_rate": float(result.success.mean())}


def one_branch_optimize(X, grid, variant="authors_code"):
    """Max c_mod of branch 0 over the grid, computing branch 0 only.

    This is what a one-branch rebuild of the authors' 'optimize' needs: the geometry
    of the pose once, then the primary branch at every grid angle, its limits check,
    penalties and c_mod (``_core.branch_scores``, the kernel best_swivel_ik samples
    with); the caller checks it against branch 0 of the public swivel_ik.
    """
    from agriq_drake.kinematics import _core

    out = np.empty(len(grid))
    _core.branch_scores(jaco2.default_model()._packed, np.ascontiguousarray(X, dtype=float), grid, 0,
                        jaco2._manip.DEFAULT_ALPHA, variant == "paper", out)
    return float(out.max())


def bench_dense_and_baseline_a(X, variant, with_one_branch):
    """Per pose: one public swivel_ik call on the authors' grid (all 8 branches).

    Gives the dense optimum over all 8 branches (accuracy reference) and baseline A
    (branch 0's max). Our call computes all 8 branches where the authors' code
    computes one, so its time is an upper bound for a one-branch numpy rebuild;
    with ``with_one_branch`` the one-branch version is timed too.
    """
    grid = AUTHORS_GRID
    n = len(X)
    dense = np.empty(n)
    branch0 = np.empty(n)
    seconds = np.empty(n)
    one_seconds = np.full(n, np.nan)
    one_value = np.full(n, np.nan)
    jaco2.swivel_ik(np.broadcast_to(X[0], (len(grid), 4, 4)), grid, variant=variant)  # warm-up
    one_error = None
    if with_one_branch:
        try:
            one_branch_optimize(X[0], grid, variant)
        except Exception as error:  # private core changed: report n/a
            one_error = f"{type(error).__name__}: {error}"
    gc.collect()
    for i in range(n):
        start = time.perf_counter()
        result = jaco2.swivel_ik(np.broadcast_to(X[i], (len(grid), 4, 4)), grid, variant=variant)
        branch0[i] = result.c_mod[:, 0].max()
        seconds[i] = time.perf_counter() - start
        dense[i] = result.c_mod.max()
        if with_one_branch and one_error is None:
            start = time.perf_counter()
            one_value[i] = one_branch_optimize(X[i], grid, variant)
            one_seconds[i] = time.perf_counter() - start
    return {"dense": dense, "branch0": branch0, "seconds": seconds,
            "one_branch_seconds": one_seconds, "one_branch_value": one_value, "one_branch_error": one_error}


def best_on(X, variant):
    """best_swivel_ik on each pose alone: results and per-call seconds."""
    jaco2.best_swivel_ik(X[0], variant=variant)
    c, branch, success, seconds = (np.empty(len(X)), np.empty(len(X), int), np.empty(len(X), bool),
                                   np.empty(len(X)))
    gc.collect()
    for i in range(len(X)):
        start = time.perf_counter()
        r = jaco2.best_swivel_ik(X[i], variant=variant)
        seconds[i] = time.perf_counter() - start
        c[i], branch[i], success[i] = float(r.c_mod), int(r.branch), bool(r.success)
    return {"c_mod": c, "branch": branch, "success": success, "seconds": seconds}


def bench_drake(X):
    seed = np.radians(CANDLE_DEG)
    default_baseline().solve(X[0], seed, 1e-6, 1e-6)  # build the plant, warm up SNOPT
    gc.collect()
    results = solve_with_drake_ik(X)
    seconds = np.array([r["seconds"] for r in results])
    solve_seconds = np.array([r["solve_seconds"] for r in results])
    return {"poses": len(X), "median_ms": float(np.median(seconds)) * 1e3,
            "p90_ms": float(np.percentile(seconds, 90)) * 1e3,
            "solve_only_median_ms": float(np.median(solve_seconds)) * 1e3,
            "success_rate": float(np.mean([r["success"] for r in results])),
            "solver_success_rate": float(np.mean([r["solver_success"] for r in results]))}


# ----------------------------------------------------------------------------------

def run(quick, seed):
    """The IK suite: prints its steps and table; returns its record (see benchmarks/_common.py)."""
    sizes = QUICK if quick else FULL
    rng = np.random.default_rng(seed)

    # Independent pose sets, drawn in a fixed order from one seeded generator.
    X_single, s_single = poses_and_swivels(rng, sizes["single"])
    X_batch, s_batch = poses_and_swivels(rng, sizes["batch_large"])
    X_best, _ = poses_and_swivels(rng, sizes["best_single"])
    X_best_batch, _ = poses_and_swivels(rng, sizes["best_batch"])
    X_dense, _ = poses_and_swivels(rng, max(sizes["dense"], sizes["drake"]))

    f = {}
    timings = {}

    step = Steps()

    for variant in ("authors_code", "paper"):
        step(f"1. swivel_ik single pose, {variant}")
        f[f"swivel_single_{variant}"] = bench_swivel_single(X_single, s_single, variant, sizes["warmup"])
        step(f"2. swivel_ik batched, {variant}")
        f[f"swivel_batch_large_{variant}"] = bench_swivel_batch(X_batch, s_batch, variant, sizes["batch_repeats"])
        n_small = sizes["batch_small"]
        f[f"swivel_batch_small_{variant}"] = bench_swivel_batch(X_batch[:n_small], s_batch[:n_small], variant,
                                                                max(3, sizes["batch_repeats"]))
        step(f"3a. best_swivel_ik single pose, {variant}")
        single = bench_best_single(X_best, variant, min(sizes["warmup"], 20))
        timings[f"best_single_{variant}"] = single.pop("ns")
        f[f"best_single_{variant}"] = single
        step(f"3b. best_swivel_ik batched, {variant}")
        f[f"best_batch_{variant}"] = bench_best_batch(X_best_batch, variant, sizes["best_batch_repeats"])

    # 3 (accuracy) and 4 (baseline A): one dense-grid call per pose.
    n_dense = sizes["dense"]
    step(f"3c/4. dense grid (6284 angles x 8 branches) and baseline A on {n_dense} poses, authors_code")
    dense = bench_dense_and_baseline_a(X_dense[:n_dense], "authors_code", with_one_branch=True)
    step(f"3c/4. best_swivel_ik on the same {n_dense} poses, authors_code")
    best = best_on(X_dense[:n_dense], "authors_code")
    margin = np.where(best["success"], best["c_mod"], 0.0) - dense["dense"]
    worst = int(np.argmin(margin))
    accuracy = {"poses": n_dense, "worst_margin": float(margin.min()), "worst_pose": worst,
                "median_margin": float(np.median(margin)), "max_margin": float(margin.max()),
                "best_success_rate": float(best["success"].mean()),
                "dense_feasible_rate": float(np.mean(dense["dense"] > 0.0)),
                "best_median_ms_same_poses": float(np.median(best["seconds"])) * 1e3}
    accuracy["count_below_minus_1e-6"] = int(np.sum(margin < TARGET_MARGIN))
    f["accuracy_authors_code"] = accuracy
    gain = best["c_mod"] - dense["branch0"]
    one_ok = dense["one_branch_error"] is None
    baseline_a = {
        "poses": n_dense, "grid_angles": len(AUTHORS_GRID),
        "median_ms_8_branch_call": float(np.median(dense["seconds"])) * 1e3,
        "median_ms_one_branch": float(np.median(dense["one_branch_seconds"])) * 1e3 if one_ok else None,
        "one_branch_error": dense["one_branch_error"],
        "one_branch_max_abs_diff_vs_branch0": (float(np.max(np.abs(dense["one_branch_value"] - dense["branch0"])))
                                              if one_ok else None),
        "branch0_infeasible_on_grid": int(np.sum(dense["branch0"] <= 0.0)),
        "best_higher_count": int(np.sum(gain > 1e-6)),
        "best_lower_count": int(np.sum(gain < -1e-6)),
        "best_branch_not_0_count": int(np.sum(best["branch"] != 0)),
        # Higher by more than 1e-6 on another branch (the all-branch search) or on
        # branch 0 itself (refinement beyond the 1e-3 rad grid).
        "higher_on_other_branch": int(np.sum((gain > 1e-6) & (best["branch"] != 0))),
        "higher_on_branch_0": int(np.sum((gain > 1e-6) & (best["branch"] == 0))),
        "mean_gain_other_branch": (float(gain[(gain > 1e-6) & (best["branch"] != 0)].mean())
                                   if np.any((gain > 1e-6) & (best["branch"] != 0)) else 0.0),
        "mean_gain": float(gain.mean()),
        "mean_gain_where_higher": float(gain[gain > 1e-6].mean()) if np.any(gain > 1e-6) else 0.0,
        "max_gain": float(gain.max()),
    }
    f["baseline_a"] = baseline_a

    n_paper = sizes["dense_paper"]
    step(f"3c. dense grid and best_swivel_ik on {n_paper} poses, paper (information)")
    dense_p = bench_dense_and_baseline_a(X_dense[:n_paper], "paper", with_one_branch=False)
    best_p = best_on(X_dense[:n_paper], "paper")
    margin_p = np.where(best_p["success"], best_p["c_mod"], 0.0) - dense_p["dense"]
    worst_p = int(np.argmin(margin_p))
    f["accuracy_paper"] = {"poses": n_paper, "worst_margin": float(margin_p.min()), "worst_pose": worst_p,
                           "worst_pose_best_c_mod": float(best_p["c_mod"][worst_p]),
                           "worst_pose_dense_c_mod": float(dense_p["dense"][worst_p]),
                           "count_below_minus_1e-6": int(np.sum(margin_p < TARGET_MARGIN)),
                           "median_margin": float(np.median(margin_p))}

    n_drake = sizes["drake"]
    step(f"5. Drake InverseKinematics + SNOPT on {n_drake} poses (the first {min(n_drake, n_dense)} are "
         f"those of baseline A)")
    f["drake"] = bench_drake(X_dense[:n_drake])
    total, other_total = step.done()

    # ------------------------------------------------------------------------------
    # Table.
    sa, ba, bb = f["swivel_single_authors_code"], f["swivel_batch_large_authors_code"], f["best_single_authors_code"]
    bbb, dr = f["best_batch_authors_code"], f["drake"]
    a_ms = baseline_a["median_ms_8_branch_call"]
    a1_ms = baseline_a["median_ms_one_branch"]
    best_same = accuracy["best_median_ms_same_poses"]

    def a_ratios(ms):
        parts = [f"A(8-br call)/this = {a_ms / ms:.1f}x"]
        if a1_ms is not None:
            parts.append(f"A(1-br)/this = {a1_ms / ms:.1f}x")
        return ", ".join(parts)

    rows = []
    for variant, tag in (("authors_code", ""), ("paper", " [paper]")):
        s = f[f"swivel_single_{variant}"]
        rows.append(("1", f"swivel_ik single, median per call{tag}", f"{s['median_us']:.1f} us",
                     f"<= {TARGET_SINGLE_US:g} us", verdict(s["median_us"] <= TARGET_SINGLE_US),
                     f"p90 {s['p90_us']:.1f} us; {s['calls']} calls; {s['median_us'] / TARGET_SINGLE_US:.2f}x target; "
                     f"Drake/this = {dr['median_ms'] * 1e3 / s['median_us']:.1f}x; "
                     f"mean valid branches {s['mean_valid_branches']:.2f}"))
        for size in ("large", "small"):
            b = f[f"swivel_batch_{size}_{variant}"]
            rows.append(("2", f"swivel_ik batched, {b['poses']:,} poses{tag}",
                         f"{b['branch_solutions_per_s'] / 1e6:.2f} M/s", f">= {TARGET_BATCH_PER_S / 1e6:g} M/s",
                         verdict(b["branch_solutions_per_s"] >= TARGET_BATCH_PER_S),
                         f"median of {b['repeats']}: {b['median_s'] * 1e3:.0f} ms per call; "
                         f"{b['branch_solutions_per_s'] / TARGET_BATCH_PER_S:.2f}x target"))
        s = f[f"best_single_{variant}"]
        rows.append(("3a", f"best_swivel_ik single, median per call{tag}", f"{s['median_ms']:.3f} ms",
                     f"<= {TARGET_BEST_MS:g} ms", verdict(s["median_ms"] <= TARGET_BEST_MS),
                     f"p90 {s['p90_ms']:.3f} ms; {s['calls']} calls; {s['median_ms'] / TARGET_BEST_MS:.2f}x target; "
                     f"Drake/this = {dr['median_ms'] / s['median_ms']:.2f}x"
                     + (f"; {a_ratios(best_same)} (same {n_dense} poses: {best_same:.3f} ms)" if not tag else "")))
        b = f[f"best_batch_{variant}"]
        rows.append(("3b", f"best_swivel_ik batched, {b['poses']:,} poses{tag}", f"{b['ms_per_pose']:.3f} ms/pose",
                     f"<= {TARGET_BEST_MS:g} ms", verdict(b["ms_per_pose"] <= TARGET_BEST_MS),
                     f"median of {b['repeats']}: {b['median_s']:.2f} s per call; "
                     f"{b['ms_per_pose'] / TARGET_BEST_MS:.2f}x target; Drake/this = "
                     f"{dr['median_ms'] / b['ms_per_pose']:.1f}x" + (f"; {a_ratios(b['ms_per_pose'])}" if not tag else "")))
    rows.append(("3c", "best_swivel_ik c_mod - dense grid optimum, worst", f"{accuracy['worst_margin']:+.2e}",
                 f">= {TARGET_MARGIN:g}", verdict(accuracy["worst_margin"] >= TARGET_MARGIN),
                 f"{n_dense} poses, grid 1e-3 rad x 8 branches; median {accuracy['median_margin']:+.1e}, "
                 f"max {accuracy['max_margin']:+.1e}; best success {100 * accuracy['best_success_rate']:.0f} %"))
    rows.append(("3c", "  same, variant paper (information)", f"{f['accuracy_paper']['worst_margin']:+.2e}",
                 f">= {TARGET_MARGIN:g}", verdict(f["accuracy_paper"]["worst_margin"] >= TARGET_MARGIN),
                 f"{n_paper} poses; median {f['accuracy_paper']['median_margin']:+.1e}; below -1e-6 on "
                 f"{f['accuracy_paper']['count_below_minus_1e-6']} poses (worst: pose {worst_p} of the dense set, "
                 f"best {f['accuracy_paper']['worst_pose_best_c_mod']:.6f} vs dense "
                 f"{f['accuracy_paper']['worst_pose_dense_c_mod']:.6f})"))
    rows.append(("4", "baseline A (authors' optimize), 8-branch call", f"{a_ms:.2f} ms/pose", "-", "-",
                 f"{n_dense} poses x 6284 angles; upper bound (computes 8 branches, theirs 1); "
                 f"A/best single = {a_ms / best_same:.1f}x, A/best batched = {a_ms / bbb['ms_per_pose']:.1f}x"))
    if a1_ms is not None:
        rows.append(("4", "baseline A, one-branch rebuild", f"{a1_ms:.2f} ms/pose", "-", "-",
                     f"A/best single = {a1_ms / best_same:.1f}x, A/best batched = {a1_ms / bbb['ms_per_pose']:.1f}x; "
                     f"|diff| vs branch 0 of swivel_ik {baseline_a['one_branch_max_abs_diff_vs_branch0']:.1e}"))
    else:
        rows.append(("4", "baseline A, one-branch rebuild", "n/a", "-", "-", str(baseline_a["one_branch_error"])))
    rows.append(("4", "best_swivel_ik c_mod vs baseline A", f"higher {baseline_a['best_higher_count']}/{n_dense}",
                 "-", "-",
                 f"(by > 1e-6; on another branch {baseline_a['higher_on_other_branch']}, mean gain there "
                 f"{baseline_a['mean_gain_other_branch']:+.4f}; on branch 0, finer than the grid, "
                 f"{baseline_a['higher_on_branch_0']}); mean gain over all poses {baseline_a['mean_gain']:+.4f} "
                 f"(where higher {baseline_a['mean_gain_where_higher']:+.4f}, max {baseline_a['max_gain']:+.4f}); "
                 f"lower {baseline_a['best_lower_count']}; best branch != 0: "
                 f"{baseline_a['best_branch_not_0_count']}; branch 0 infeasible on whole grid: "
                 f"{baseline_a['branch0_infeasible_on_grid']}"))
    rows.append(("5", "baseline B: Drake IK + SNOPT, median per solve", f"{dr['median_ms']:.2f} ms", "-", "-",
                 f"{dr['poses']} poses, candle seed; success {100 * dr['success_rate']:.0f} % "
                 f"(solver said success {100 * dr['solver_success_rate']:.0f} %), tol 1e-6 m/rad; p90 "
                 f"{dr['p90_ms']:.2f} ms, Solve only {dr['solve_only_median_ms']:.2f} ms; one arbitrary solution, "
                 f"no c_mod optimisation; Drake/swivel_ik single = {dr['median_ms'] * 1e3 / sa['median_us']:.1f}x, "
                 f"Drake/best single = {dr['median_ms'] / bb['median_ms']:.2f}x"))
    print()
    print(format_table(rows))
    print()
    checks = {"swivel_single": sa["median_us"] <= TARGET_SINGLE_US,
              "swivel_batch_200k": ba["branch_solutions_per_s"] >= TARGET_BATCH_PER_S,
              "best_single": bb["median_ms"] <= TARGET_BEST_MS,
              "best_batch": bbb["ms_per_pose"] <= TARGET_BEST_MS,
              "best_accuracy": accuracy["worst_margin"] >= TARGET_MARGIN}
    small = [k for k, v in MINIMUM.items() if sizes[k] < v]
    print(f"targets (authors_code): {sum(checks.values())}/{len(checks)} met: "
          + ", ".join(f"{k} {verdict(v)}" for k, v in checks.items()))
    if small:
        print(f"NOTE: sizes below the required minimums ({', '.join(small)}): smoke run only, not a measurement.")
    print(f"total run time {total:.1f} s; other processes used {other_total:.2f} of {os.cpu_count()} cores on "
          f"average meanwhile (max over steps {step.max_other():.2f})")

    summary = [
        summary_row("1 swivel_ik single, median per call", f"{sa['median_us']:.1f} us", f"<= {TARGET_SINGLE_US:g} us",
                    verdict(checks["swivel_single"]),
                    f"Drake/this = {dr['median_ms'] * 1e3 / sa['median_us']:.1f}x"),
        summary_row(f"2 swivel_ik batched, {ba['poses']:,} poses", f"{ba['branch_solutions_per_s'] / 1e6:.2f} M/s",
                    f">= {TARGET_BATCH_PER_S / 1e6:g} M/s", verdict(checks["swivel_batch_200k"]),
                    f"{ba['branch_solutions_per_s'] / TARGET_BATCH_PER_S:.2f}x target"),
        summary_row("3a best_swivel_ik single, median per call", f"{bb['median_ms']:.3f} ms",
                    f"<= {TARGET_BEST_MS:g} ms", verdict(checks["best_single"]),
                    f"Drake/this = {dr['median_ms'] / bb['median_ms']:.2f}x; {a_ratios(best_same)} (same poses)"),
        summary_row(f"3b best_swivel_ik batched, {bbb['poses']:,} poses", f"{bbb['ms_per_pose']:.3f} ms/pose",
                    f"<= {TARGET_BEST_MS:g} ms", verdict(checks["best_batch"]),
                    f"Drake/this = {dr['median_ms'] / bbb['ms_per_pose']:.1f}x; {a_ratios(bbb['ms_per_pose'])}"),
        summary_row("3c best_swivel_ik c_mod - dense grid optimum, worst", f"{accuracy['worst_margin']:+.2e}",
                    f">= {TARGET_MARGIN:g}", verdict(checks["best_accuracy"]),
                    f"c_mod higher than baseline A on {baseline_a['best_higher_count']}/{n_dense}, lower on "
                    f"{baseline_a['best_lower_count']}"),
    ]
    return {"sizes": sizes, "total_seconds": total,
            "targets": {"swivel_single_us": TARGET_SINGLE_US, "swivel_batch_per_s": TARGET_BATCH_PER_S,
                        "best_ms_per_pose": TARGET_BEST_MS, "worst_margin": TARGET_MARGIN},
            "checks": checks, "figures": f, "summary": summary,
            "other_processes_cores": {"mean": other_total, "by_step": step.log}}


SUITE = Suite("ik", "IK benchmark",
              ("agriq_drake/kinematics/jaco2.py", "agriq_drake/kinematics/manipulability.py",
               "agriq_drake/kinematics/_core.py"), run)


def main(argv=None):
    return _common.main(__doc__.split("\n\n")[0], [SUITE], argv, script="benchmarks/ik.py")


if __name__ == "__main__":
    sys.exit(main())
