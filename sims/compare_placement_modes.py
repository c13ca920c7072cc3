"""Compare the two base-placement modes (paper sec. 3.3) on vineyard-like targets.

A seeded set of targets in a band beside the row (x across the row in [0.4, 0.7] m,
y along it in [-2.0, 1.0] m, z in [0.55, 1.0] m, all in {O}), each with the gripper
pointing across the row (approach axis +i_O) tilted up or down about j_O by a random
angle in [-max_tilt, max_tilt]. The base starts at q_P = (0, 0, pi/2, 0, 0.1).

For every target and every threshold c_mod_min it runs

- ``barycenter`` (the paper's): with the target's own slice map at 2 cm (computed
  once per target; the thresholds only change which cells are "optimal");
- ``exact`` (ours): the search over (s, gamma) of the best c_mod at the target;

and reports, per mode, how often it is feasible, the c_mod it achieves (mean and
median over its feasible targets), how often exact beats barycenter and by how much,
and whether exact is ever worse (it must not be). For information it also records
the ceiling: the best c_mod at the target over (s, gamma) whatever the threshold
(exact mode's search with the threshold at 0, through the planner's private class),
and why barycenter mode fails. Exits 1 if exact mode was ever worse, else 0.

    python sims/compare_placement_modes.py                      # 60 targets, seed 0
    python sims/compare_placement_modes.py --count 100 --seed 3 --json out.json
    python sims/compare_placement_modes.py --mount-offset 0.4,0,0.08   # arm 0.4 m ahead of the hinge
"""

import argparse
import collections
import dataclasses
import datetime
import importlib.util
import json
import math
import os
import sys
import time

import numpy as np

from agriq_drake.kinematics import manipulability
from agriq_drake.kinematics.whole_body import AgriQKinematics, default_kinematics
from agriq_drake.params import load_robot_parameters
from agriq_drake.planning import base_placement
from agriq_drake.planning.base_placement import plan_placement
from agriq_drake.planning.manipulability_map import slice_map

Q_P = np.array([0.0, 0.0, 0.5 * math.pi, 0.0, 0.1])
R_ACROSS = np.column_stack([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
BAND_X = (0.4, 0.7)
BAND_Y = (-2.0, 1.0)
BAND_Z = (0.55, 1.0)
MODES = ("barycenter", "exact")
TIE = 1e-6  # c_mod differences below this are ties


def _benchmark_helpers():
    """machine_info and code_state (of kinematics/ and planning/) from benchmarks/_common.py."""
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks", "_common.py")
    spec = importlib.util.spec_from_file_location("benchmarks_common", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.machine_info, lambda: module.code_state(("agriq_drake/kinematics", "agriq_drake/planning"),
                                                          watch=("agriq_drake",))


def across_row(tilt_deg):
    """Gripper across the row, approach axis tilted up by tilt_deg about j_O (down if negative)."""
    a = -math.radians(tilt_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) @ R_ACROSS


def make_targets(rng, count, max_tilt):
    targets = []
    for _ in range(count):
        X = np.eye(4)
        tilt = rng.uniform(-max_tilt, max_tilt)
        X[:3, :3] = across_row(tilt)
        X[:3, 3] = [rng.uniform(*BAND_X), rng.uniform(*BAND_Y), rng.uniform(*BAND_Z)]
        targets.append((X, tilt))
    return targets


def barycenter_failure(reason):
    """A short category of barycenter mode's reason (information only)."""
    for key, label in (("already reachable", "already reachable (no motion)"),
                       ("is empty", "optimal area empty"),
                       ("cannot be moved onto the target", "C cannot be moved onto P (travel/pitch ranges)"),
                       ("not reachable with its orientation", "C on P, but P unreachable there"),
                       ("not above", "C on P, but c_mod at P below the threshold"),
                       ("no admissible base motion", "no admissible base motion")):
        if key in reason:
            return label
    return "other: " + reason[:60]


def pitch_z_range(C, kinematics, samples=41):
    """Heights (min, max) in {O} that C (fixed in {R}) takes over the pitch range.

    The row travel does not change heights (the base heads along j_O on flat ground),
    so barycenter mode can only place C on targets within this range of z.
    """
    X0 = kinematics.X_OR(Q_P)
    C_R = X0[:3, :3].T @ (np.asarray(C) - X0[:3, 3])
    q = np.tile(Q_P, (samples, 1))
    q[:, 4] = np.linspace(kinematics.base.pitch_lower, kinematics.base.pitch_upper, samples)
    z = [(X[:3, :3] @ C_R + X[:3, 3])[2] for X in (kinematics.X_OR(row) for row in q)]
    return [float(min(z)), float(max(z))]


def ceiling(X, kinematics):
    """Best c_mod at the target over (s, gamma), threshold 0 (exact mode's search; private API)."""
    try:
        planner = base_placement._Planner(kinematics, X, Q_P, 0.0, np.asarray(base_placement.DEFAULT_TRAVEL),
                                          manipulability.DEFAULT_VARIANT, manipulability.DEFAULT_ALPHA)
        p = planner.exact()
        return float(p.c_mod) if p.feasible else 0.0
    except Exception:  # the private class changed: no ceiling
        return math.nan


def summarise(records, thresholds):
    out = {}
    for thr in thresholds:
        key = f"{thr:g}"
        rs = [r["by_threshold"][key] for r in records]
        s = {}
        for mode in MODES:
            feasible = np.array([r[mode]["feasible"] for r in rs])
            c = np.array([r[mode]["c_mod"] for r in rs])
            seconds = np.array([r[mode]["seconds"] for r in rs])
            s[mode] = {"feasible": int(feasible.sum()), "of": len(rs),
                       "no_motion": int(sum(r[mode]["mode"] == "none" for r in rs)),
                       "c_mod_mean": float(c[feasible].mean()) if feasible.any() else None,
                       "c_mod_median": float(np.median(c[feasible])) if feasible.any() else None,
                       "median_ms": float(np.median(seconds)) * 1e3, "p90_ms": float(np.percentile(seconds, 90)) * 1e3}
        fb = np.array([r["barycenter"]["feasible"] for r in rs])
        fe = np.array([r["exact"]["feasible"] for r in rs])
        cb = np.array([r["barycenter"]["c_mod"] for r in rs])
        ce = np.array([r["exact"]["c_mod"] for r in rs])
        both = fb & fe
        margin = ce - cb
        higher = both & (margin > TIE)
        lower = both & (margin < -TIE)
        moved_both = both & np.array([r["barycenter"]["mode"] != "none" for r in rs])
        s["exact_vs_barycenter"] = {
            "both_feasible": int(both.sum()),
            "both_feasible_base_moves": int(moved_both.sum()),
            "exact_higher": int(higher.sum()),
            "exact_higher_mean_margin": float(margin[higher].mean()) if higher.any() else None,
            "exact_higher_max_margin": float(margin[higher].max()) if higher.any() else None,
            "mean_margin_both_feasible": float(margin[both].mean()) if both.any() else None,
            "ties": int((both & (np.abs(margin) <= TIE)).sum()),
            "only_exact_feasible": int((fe & ~fb).sum()),
            "only_barycenter_feasible": int((fb & ~fe).sum()),
            "exact_lower_both_feasible": int(lower.sum()),
            "exact_lower_worst": float(margin[lower].min()) if lower.any() else None,
        }
        s["exact_ever_worse"] = bool(s["exact_vs_barycenter"]["only_barycenter_feasible"]
                                     or s["exact_vs_barycenter"]["exact_lower_both_feasible"])
        s["barycenter_reasons"] = dict(collections.Counter(barycenter_failure(r["barycenter"]["reason"])
                                                           for r in rs if not r["barycenter"]["feasible"]))
        spans, within = [], 0
        for r, x in zip(records, rs):
            if x.get("C_z_range_over_pitch") is not None:
                lo, hi = x["C_z_range_over_pitch"]
                spans.append(hi - lo)
                within += int(lo <= r["position"][2] <= hi)
        s["C_z_span_over_pitch_median"] = float(np.median(spans)) if spans else None
        s["P_z_within_C_z_range"] = within
        ceil = np.array([r["ceiling"] for r in records])
        s["ceiling_above_threshold"] = int(np.sum(ceil > thr)) if np.all(np.isfinite(ceil)) else None
        s["exact_feasible_but_ceiling_not_above"] = int(np.sum(fe & ~(ceil > thr) & np.array(
            [r["exact"]["mode"] != "none" for r in rs])))
        out[key] = s
    return out


def format_summary(summary, records, thresholds):
    lines = []
    n = len(records)
    header = (f"{'c_mod_min':>9}  {'mode':10}  {'feasible':>14}  {'no motion':>9}  {'c_mod mean':>10}  "
              f"{'c_mod median':>12}  {'query median':>12}  {'p90':>8}")
    lines.append(header)
    lines.append("-" * len(header))
    for thr in thresholds:
        s = summary[f"{thr:g}"]
        for mode in MODES:
            m = s[mode]
            mean = "-" if m["c_mod_mean"] is None else f"{m['c_mod_mean']:.3f}"
            median = "-" if m["c_mod_median"] is None else f"{m['c_mod_median']:.3f}"
            lines.append(f"{thr:>9g}  {mode:10}  {m['feasible']:>4}/{n:<3} ({100 * m['feasible'] / n:3.0f} %)  "
                         f"{m['no_motion']:>9}  {mean:>10}  {median:>12}  {m['median_ms']:>9.1f} ms  "
                         f"{m['p90_ms']:>5.1f} ms")
    lines.append("")
    for thr in thresholds:
        s = summary[f"{thr:g}"]
        e = s["exact_vs_barycenter"]
        hi = ("" if e["exact_higher"] == 0 else
              f" (by {e['exact_higher_mean_margin']:+.3f} on average, {e['exact_higher_max_margin']:+.3f} at most)")
        lines.append(f"c_mod_min {thr:g}: both feasible on {e['both_feasible']} ({e['both_feasible_base_moves']} with "
                     f"base motion): exact higher on {e['exact_higher']}{hi}, ties {e['ties']}, exact lower "
                     f"{e['exact_lower_both_feasible']}")
        lines.append(f"               only exact feasible on {e['only_exact_feasible']}; only barycenter feasible on "
                     f"{e['only_barycenter_feasible']}; exact ever worse: {'YES' if s['exact_ever_worse'] else 'no'}")
        reasons = "; ".join(f"{k}: {v}" for k, v in sorted(s["barycenter_reasons"].items(), key=lambda kv: -kv[1]))
        lines.append(f"               barycenter infeasible because: {reasons or '-'}")
        if s["C_z_span_over_pitch_median"] is not None:
            lines.append(f"               C's height moves by {100 * s['C_z_span_over_pitch_median']:.1f} cm (median) "
                         f"over the pitch range; P's height is within C's range on {s['P_z_within_C_z_range']}/{n}")
        if s["ceiling_above_threshold"] is not None:
            lines.append(f"               ceiling (best c_mod at P over (s, gamma)) above {thr:g} on "
                         f"{s['ceiling_above_threshold']}/{n}")
    ceil = np.array([r["ceiling"] for r in records])
    if np.all(np.isfinite(ceil)):
        q = np.percentile(ceil, [0, 10, 50, 90, 100])
        lines.append(f"ceiling over all targets: min {q[0]:.3f}, p10 {q[1]:.3f}, median {q[2]:.3f}, "
                     f"p90 {q[3]:.3f}, max {q[4]:.3f}")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=60, help="number of targets (default 60)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--thresholds", default="0.3,0.4", help="c_mod_min values, comma separated (default 0.3,0.4)")
    parser.add_argument("--map-step", type=float, default=0.02, help="slice map step, m (default 0.02)")
    parser.add_argument("--max-tilt", type=float, default=30.0, help="max |tilt| about j_O, deg (default 30)")
    parser.add_argument("--mount-offset", metavar="X,Y,Z",
                        help="arm mount offset from the pitch hinge, m, panel frame (default: the YAML's "
                             "[estimated] value); a sensitivity study of the barycenter mode")
    parser.add_argument("--json", metavar="PATH", help="also write every record and the summary as JSON")
    args = parser.parse_args(argv)
    thresholds = sorted(float(x) for x in args.thresholds.split(","))
    if args.count < 1:
        parser.error("--count: expected at least 1")
    started = datetime.datetime.now(datetime.timezone.utc)
    run_start = time.perf_counter()
    machine_info, code_state = _benchmark_helpers()
    machine, code = machine_info(), code_state()
    command = "python sims/compare_placement_modes.py" + "".join(
        f" {a}" for a in (sys.argv[1:] if argv is None else argv))
    print(f"Placement modes on vineyard-like targets: {args.count} targets, seed {args.seed}, "
          f"{started:%Y-%m-%d %H:%M:%S} UTC")
    print(f"band x {BAND_X} m, y {BAND_Y} m, z {BAND_Z} m, gripper across the row, tilt uniform in "
          f"+-{args.max_tilt:g} deg about j_O; q_P = (0, 0, pi/2, 0, 0.1); thresholds {thresholds}; "
          f"barycenter map step {args.map_step * 100:g} cm")
    changes = code["uncommitted"]
    print(f"code: commit {code['commit']}, uncommitted changes in agriq_drake: {len(changes)} file(s)"
          f"{' ' + ', '.join(c.split()[-1] for c in changes) if changes else ''}; kinematics/ + planning/ sha256 "
          f"{code['sources_sha256_12']}; machine {machine['cpu']}, {machine['cores']} cores")
    print(f"command: {command}", flush=True)

    if args.mount_offset:
        params = load_robot_parameters()
        params.mount.offset = [float(v) for v in args.mount_offset.split(",")]
        if len(params.mount.offset) != 3:
            parser.error("--mount-offset: expected X,Y,Z")
        kinematics = AgriQKinematics(params)
    else:
        kinematics = default_kinematics()
    mount = [float(v) for v in kinematics.mount]
    print(f"mount offset (x0, y0, z0) = {mount} m{'' if args.mount_offset else ' (the YAML default)'}; "
          f"{{R}} at {np.round(kinematics.X_OR(Q_P)[:3, 3], 3).tolist()} m in {{O}}", flush=True)
    rng = np.random.default_rng(args.seed)
    targets = make_targets(rng, args.count, args.max_tilt)
    records = []
    map_seconds = []
    for i, (X, tilt) in enumerate(targets):
        start = time.perf_counter()
        base_map = slice_map(X, Q_P, step=args.map_step, with_c=False, c_mod_min=thresholds[0],
                             kinematics=kinematics)
        map_seconds.append(time.perf_counter() - start)
        C = base_map.barycenter()
        record = {"position": X[:3, 3].tolist(), "tilt_deg": tilt, "map_seconds": map_seconds[-1],
                  "map_max_c_mod": float(base_map.c_mod.max()), "ceiling": ceiling(X, kinematics),
                  "by_threshold": {}}
        for thr in thresholds:
            m = dataclasses.replace(base_map, c_mod_min=thr)
            C = m.barycenter()
            entry = {"barycenter_C": None if C is None else C.tolist()}
            if C is not None:
                iz, iy = int(np.argmin(np.abs(m.z - C[2]))), int(np.argmin(np.abs(m.y - C[1])))
                entry["C_in_optimal_area"] = bool(m.optimal[iz, iy])
                entry["C_z_range_over_pitch"] = pitch_z_range(C, kinematics)
            for mode in MODES:
                kwargs = {"cached_map": m} if mode == "barycenter" else {}
                start = time.perf_counter()
                p = plan_placement(X, Q_P, mode=mode, c_mod_min=thr, kinematics=kinematics, **kwargs)
                entry[mode] = {"seconds": time.perf_counter() - start, "feasible": bool(p.feasible),
                               "mode": p.mode, "c_mod": float(p.c_mod), "s": float(p.s), "gamma": float(p.gamma),
                               "reason": p.reason}
            record["by_threshold"][f"{thr:g}"] = entry
        records.append(record)
        if (i + 1) % 10 == 0 or i + 1 == len(targets):
            print(f"  [{time.perf_counter() - run_start:6.1f} s] {i + 1}/{len(targets)} targets", flush=True)

    summary = summarise(records, thresholds)
    c_in = {f"{thr:g}": int(sum(r["by_threshold"][f"{thr:g}"].get("C_in_optimal_area", False) for r in records))
            for thr in thresholds}
    c_any = {f"{thr:g}": int(sum(r["by_threshold"][f"{thr:g}"]["barycenter_C"] is not None for r in records))
             for thr in thresholds}
    print()
    print(format_summary(summary, records, thresholds))
    print("barycenter C exists / its cell is in the optimal area: "
          + ", ".join(f"c_mod_min {k}: {c_any[k]} / {c_in[k]}" for k in c_any))
    print(f"slice map ({args.map_step * 100:g} cm, with_c=False) per target: median "
          f"{np.median(map_seconds):.2f} s (not in the barycenter query times above)")
    worse = any(summary[k]["exact_ever_worse"] for k in summary)
    print(f"exact never worse than barycenter: {'no, it was worse (see above)' if worse else 'yes'}")
    total = time.perf_counter() - run_start
    print(f"total run time {total:.1f} s")
    if args.json:
        out = {"date_utc": started.isoformat(timespec="seconds"), "command": command, "seed": args.seed,
               "count": args.count, "thresholds": thresholds, "map_step": args.map_step,
               "max_tilt_deg": args.max_tilt, "band": {"x": BAND_X, "y": BAND_Y, "z": BAND_Z},
               "q_P": Q_P.tolist(), "mount_offset": mount, "machine": machine, "code": code, "total_seconds": total,
               "summary": summary, "barycenter_C_exists": c_any, "barycenter_C_in_optimal_area": c_in,
               "records": records}
        with open(args.json, "w") as fp:
            json.dump(out, fp, indent=2)
        print(f"wrote {args.json}")
    return 1 if worse else 0


if __name__ == "__main__":
    sys.exit(main())
