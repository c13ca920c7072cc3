"""A campaign's figures: the table of every bunch, the summary a paper would print, and the comparison of two.

- :func:`write_table`: ``targets.csv``, one row per bunch of every finished run, plain
  columns (``pandas.read_csv`` reads it in one call);
- :func:`summarize`: the sampled-bunch rate with its 95 % Wilson interval, the true grasp
  errors' percentiles (from the simulation's ground truth), c_mod, the time per bunch and
  per phase, the runs that failed, and why bunches were not sampled (the reasons counted,
  their figures taken out);
- :func:`compare`: two campaigns side by side, each difference with its test: Fisher's
  exact test of the two sampled rates, Mann-Whitney's U test of two distributions, a
  difference significant at p < 0.05.
"""

import csv
import math
import re

import numpy as np

__all__ = ["wilson_interval", "placed_base", "table_rows", "write_table", "summarize", "format_summary", "compare",
           "format_comparison", "TABLE_COLUMNS", "SIGNIFICANCE"]

# p below which a difference is called significant.
SIGNIFICANCE = 0.05
# The table's columns, in order.
TABLE_COLUMNS = ("run", "status", "target", "outcome", "sampled", "hand", "x_m", "y_m", "z_m", "approach_yaw_deg",
                 "perception_noise_m", "true_position_error_mm", "true_orientation_error_deg", "c_mod", "s_m",
                 "gamma_deg", "bunch_time_s", "reason")
PERCENTILES = (5, 50, 95)


def wilson_interval(successes, trials, z=1.959963984540054):
    """The Wilson score interval (low, high) of a proportion, 95 % by default; (nan, nan) with no trial."""
    if trials == 0:
        return math.nan, math.nan
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def table_rows(records):
    """One dict per bunch (TABLE_COLUMNS) of ``records`` ({index: record}), by run then bunch."""
    rows = []
    for index in sorted(records):
        record = records[index]
        draw = record["draw"]
        targets = {t["target"]: t for t in record.get("targets", [])}
        for bunch in draw["bunches"]:
            target = targets.get(bunch["name"])
            x, y, z = bunch["position"]
            row = {"run": index, "status": record["status"], "target": bunch["name"], "x_m": x, "y_m": y, "z_m": z,
                   "approach_yaw_deg": bunch["approach_yaw_deg"], "perception_noise_m": draw["perception_noise"]}
            if target is None:  # the run failed before it judged this bunch
                row.update(outcome="error", sampled=False, hand="", reason=record.get("error", ""))
            else:
                error = target["true_position_error_m"]
                row.update(outcome=target["outcome"], sampled=target["outcome"] == "placed", hand=target["hand"],
                           true_position_error_mm=None if error is None else 1e3 * error,
                           true_orientation_error_deg=target["true_orientation_error_deg"], c_mod=target["c_mod"],
                           s_m=target["s_m"], gamma_deg=target["gamma_deg"], bunch_time_s=target["bunch_time_s"],
                           reason=target["reason"])
            rows.append({column: row.get(column) for column in TABLE_COLUMNS})
    return rows


def write_table(records, path):
    """Write ``targets.csv`` (:func:`table_rows`) to ``path``: empty cells where there is no value."""
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=TABLE_COLUMNS)
        writer.writeheader()
        for row in table_rows(records):
            writer.writerow({k: "" if v is None else v for k, v in row.items()})


def placed_base(row):
    """Whether the planner placed the base for this bunch (a table row): not refused as
    infeasible, and its run did not fail first. Only those have a c_mod at a placement."""
    return row["outcome"] != "error" and not (row["reason"] or "").startswith("infeasible")


def _kind(reason):
    """A reason without its figures, so that reasons of one kind count together."""
    return re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "…", reason or "").strip() or "(none given)"


def _percentiles(values):
    values = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if values.size == 0:
        return {"count": 0}
    return {"count": int(values.size), "mean": float(values.mean()),
            **{f"p{q}": float(np.percentile(values, q)) for q in PERCENTILES}, "max": float(values.max())}


def summarize(records):
    """The campaign's summary (plain data, written as ``summary.json``)."""
    rows = table_rows(records)
    sampled = sum(row["sampled"] for row in rows)
    low, high = wilson_interval(sampled, len(rows))
    attempted = [row for row in rows if row["true_position_error_mm"] is not None]
    statuses = {}
    for record in records.values():
        statuses[record["status"]] = statuses.get(record["status"], 0) + 1
    reasons = {}
    for row in rows:
        if not row["sampled"]:
            kind = f"{row['outcome']}: {_kind(row['reason'])}"
            reasons[kind] = reasons.get(kind, 0) + 1
    phases = {}
    for record in records.values():
        for target in record.get("targets", []):
            for phase, seconds in target.get("phase_times_s", {}).items():
                phases.setdefault(phase, []).append(seconds)
    wall = [r.get("wall_time_s") for r in records.values()]
    return {"runs": len(records), "run_status": statuses, "bunches": len(rows), "sampled": sampled,
            "sampled_rate": sampled / len(rows) if rows else math.nan, "sampled_rate_95": [low, high],
            "true_position_error_mm": _percentiles(row["true_position_error_mm"] for row in attempted),
            "true_orientation_error_deg": _percentiles(row["true_orientation_error_deg"] for row in attempted),
            "c_mod": _percentiles(row["c_mod"] for row in rows if placed_base(row)),
            "bunch_time_s": _percentiles(row["bunch_time_s"] for row in rows if row["sampled"]),
            "phase_time_s": {phase: _percentiles(v) for phase, v in phases.items()},  # in the task's order
            "run_wall_time_s": _percentiles(wall),
            "not_sampled": dict(sorted(reasons.items(), key=lambda item: (-item[1], item[0])))}


def format_summary(summary, name=""):
    """The summary as the lines ``agriq campaign`` prints."""
    def figure(stats, unit, digits=2):
        if not stats.get("count"):
            return "none"
        return (f"p5 {stats['p5']:.{digits}f}, p50 {stats['p50']:.{digits}f}, p95 {stats['p95']:.{digits}f}, "
                f"max {stats['max']:.{digits}f}{' ' + unit if unit else ''} (n = {stats['count']})")
    low, high = summary["sampled_rate_95"]
    statuses = ", ".join(f"{count} {status}" for status, count in sorted(summary["run_status"].items()))
    lines = [f"campaign {name}: {summary['runs']} runs ({statuses}), {summary['bunches']} bunches".replace(" :", ":"),
             f"  sampled (in the container, by the simulation's truth): {summary['sampled']} of {summary['bunches']}"
             f" = {100 * summary['sampled_rate']:.1f} % (95 % Wilson interval {100 * low:.1f}-{100 * high:.1f} %)",
             f"  true grasp position error: {figure(summary['true_position_error_mm'], 'mm')}",
             f"  true grasp orientation error: {figure(summary['true_orientation_error_deg'], 'deg')}",
             f"  c_mod at the placement: {figure(summary['c_mod'], '', 3)}",
             f"  time per sampled bunch: {figure(summary['bunch_time_s'], 's', 1)}"]
    phases = [f"{phase} {stats['p50']:.1f}" for phase, stats in summary["phase_time_s"].items() if stats.get("count")]
    if phases:
        lines.append(f"  per phase, p50 s: {', '.join(phases)}")
    if summary["not_sampled"]:
        lines.append("  not sampled, by reason:")
        lines += [f"    {count:5d}  {reason}" for reason, count in list(summary["not_sampled"].items())[:8]]
    return lines


def compare(a, b):
    """{figure: (value of a, of b, difference b - a, p-value, significant)} of two summaries'
    records ``a`` and ``b`` ({index: record} each)."""
    from scipy import stats

    rows_a, rows_b = table_rows(a), table_rows(b)
    out = {}
    sa, sb = sum(r["sampled"] for r in rows_a), sum(r["sampled"] for r in rows_b)
    na, nb = len(rows_a), len(rows_b)
    if na and nb:
        p = float(stats.fisher_exact([[sa, na - sa], [sb, nb - sb]]).pvalue)
        out["sampled rate"] = (sa / na, sb / nb, sb / nb - sa / na, p, p < SIGNIFICANCE)
    for key, label, keep in (("true_position_error_mm", "true position error, mm", lambda r: True),
                             ("true_orientation_error_deg", "true orientation error, deg", lambda r: True),
                             ("c_mod", "c_mod", placed_base),
                             ("bunch_time_s", "time per sampled bunch, s", lambda r: r["sampled"])):
        va = [r[key] for r in rows_a if keep(r) and r[key] is not None]
        vb = [r[key] for r in rows_b if keep(r) and r[key] is not None]
        if len(va) >= 1 and len(vb) >= 1:
            p = float(stats.mannwhitneyu(va, vb, alternative="two-sided").pvalue) if len(va) + len(vb) > 2 else math.nan
            ma, mb = float(np.median(va)), float(np.median(vb))
            out[f"{label} (median)"] = (ma, mb, mb - ma, p, p < SIGNIFICANCE)
    return out


def format_comparison(comparison, name_a, name_b):
    width = max([len(k) for k in comparison] + [10])
    lines = [f"{'':{width}}  {name_a:>12}  {name_b:>12}  {'B - A':>10}  {'p':>8}  significant (p < {SIGNIFICANCE})"]
    for key, (va, vb, diff, p, significant) in comparison.items():
        lines.append(f"{key:{width}}  {va:12.4g}  {vb:12.4g}  {diff:+10.4g}  {p:8.3g}  {'yes' if significant else 'no'}")
    return lines
