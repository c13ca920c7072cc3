"""A campaign's pictures (matplotlib, Agg canvas): the distributions, and success against the draw.

:func:`write_pictures` writes into a campaign's folder:

- ``histograms.png``: the true grasp position error, c_mod at the placement and the time
  per sampled bunch;
- ``success.png``: the sampled rate against the bunch's height and against its approach
  yaw, in bins, each with its 95 % Wilson interval.
"""

import numpy as np

from agriq_drake.campaign.statistics import placed_base, table_rows, wilson_interval

__all__ = ["write_pictures", "PICTURES"]

PICTURES = ("histograms.png", "success.png")
BINS = 8


def _figure(columns):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    figure = Figure(figsize=(4.2 * columns, 3.4), layout="constrained")
    return figure, figure.subplots(1, columns)


def _histogram(axes, values, label):
    values = [v for v in values if v is not None]
    if values:
        axes.hist(values, bins=20, color="tab:blue", alpha=0.8)
    else:
        axes.text(0.5, 0.5, "no values", ha="center", va="center", transform=axes.transAxes)
    axes.set_xlabel(label)
    axes.set_ylabel("bunches")


def _rate(axes, rows, key, label):
    values = np.array([row[key] for row in rows], dtype=float)
    sampled = np.array([row["sampled"] for row in rows], dtype=bool)
    if values.size == 0:
        axes.text(0.5, 0.5, "no bunches", ha="center", va="center", transform=axes.transAxes)
    else:
        low, high = float(values.min()), float(values.max())
        edges = np.linspace(low, high if high > low else low + 1e-9, BINS + 1)
        which = np.clip(np.digitize(values, edges) - 1, 0, BINS - 1)
        centres, rates, lows, highs = [], [], [], []
        for k in range(BINS):
            inside = which == k
            n = int(inside.sum())
            if n == 0:
                continue
            s = int(sampled[inside].sum())
            interval = wilson_interval(s, n)
            centres.append(0.5 * (edges[k] + edges[k + 1]))
            rates.append(s / n)
            lows.append(s / n - interval[0])
            highs.append(interval[1] - s / n)
        axes.errorbar(centres, rates, yerr=[lows, highs], fmt="o-", capsize=3, color="tab:green")
    axes.set_ylim(-0.05, 1.05)
    axes.set_xlabel(label)
    axes.set_ylabel("sampled rate (95 % Wilson)")


def write_pictures(records, folder):
    """Write PICTURES into ``folder`` from ``records`` ({index: record}); their paths."""
    from pathlib import Path

    rows = table_rows(records)
    folder = Path(folder)
    figure, axes = _figure(3)
    _histogram(axes[0], [r["true_position_error_mm"] for r in rows], "true grasp position error (mm)")
    _histogram(axes[1], [r["c_mod"] for r in rows if placed_base(r)], "c_mod at the placement")
    _histogram(axes[2], [r["bunch_time_s"] for r in rows if r["sampled"]], "time per sampled bunch (s)")
    figure.savefig(folder / PICTURES[0], dpi=100)
    figure, axes = _figure(2)
    _rate(axes[0], rows, "z_m", "bunch height above the ground (m)")
    _rate(axes[1], rows, "approach_yaw_deg", "approach yaw (deg)")
    figure.savefig(folder / PICTURES[1], dpi=100)
    return [folder / name for name in PICTURES]
