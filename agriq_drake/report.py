"""The task's outcome per target, as ``agriq sim`` and ``agriq deploy`` print and write it.

One row per target of the supervisor's report (TargetOutcome list): reached and placed, the
grasp's errors (the simulation's ground truth where there is one, else the controller's own
view), c_mod, the placement (s, gamma) and the time of each phase of paper sec. 3.
"""

import math

import numpy as np

__all__ = ["table_rows", "print_table", "TABLE_PHASES"]


def table_rows(names, report, truth):
    """One dict per target from the supervisor's ``report`` (TargetOutcome list)
    and the simulation's ``truth`` ({index: (m, deg)}; empty on the robot)."""
    return [_row(name, outcome, truth.get(k)) for k, (name, outcome) in enumerate(zip(names, report))]


def _row(name, outcome, truth):
    def finite(x):
        return None if x is None or not math.isfinite(x) else float(x)
    return {"target": name, "reached": bool(outcome.reached), "placed": bool(outcome.placed),
            "reason": outcome.reason,
            "true_position_error_m": truth[0] if truth else None,
            "true_orientation_error_deg": truth[1] if truth else None,
            "position_error_m": finite(outcome.position_error),
            "orientation_error_deg": finite(np.degrees(outcome.orientation_error)),
            "c_mod": float(outcome.c_mod), "s_m": float(outcome.s), "gamma_deg": float(np.degrees(outcome.gamma)),
            "phase_times_s": {k: round(v, 3) for k, v in outcome.phase_times.items()}}


# The table's time columns: the paper's phases (sec. 3), each the sum of the
# supervisor's phases it is made of.
TABLE_PHASES = {"perceive": ("perceive",), "base": ("plan_base", "move_base"),
                "perceive 2": ("clear_perception", "perceive_again"),
                "arm": ("solve_arm", "move_arm", "approach", "grasp", "retreat"),
                "place": ("place", "release", "stow")}


def print_table(rows):
    """One row per target. The errors at the grasp are the simulation's ground
    truth; without one (the robot) the controller's own view is shown."""
    times = "".join(f" {name + ' s':>12}" for name in TABLE_PHASES)
    print(f"{'target':8} {'outcome':9} {'pos err mm':>10} {'ori err deg':>11} {'c_mod':>6} {'s m':>7} "
          f"{'gamma deg':>9}{times}  reason")
    for r in rows:
        position = r["true_position_error_m"] if r["true_position_error_m"] is not None else r["position_error_m"]
        orientation = (r["true_orientation_error_deg"] if r["true_orientation_error_deg"] is not None
                       else r["orientation_error_deg"])
        pos = f"{1000 * position:.3f}" if position is not None else "-"
        ori = f"{orientation:.4f}" if orientation is not None else "-"
        spent = r["phase_times_s"]
        times = "".join(f" {sum(spent.get(p, 0.0) for p in parts):12.2f}" for parts in TABLE_PHASES.values())
        outcome = "placed" if r["placed"] else "reached" if r["reached"] else "not"
        print(f"{r['target']:8} {outcome:9} {pos:>10} {ori:>11} {r['c_mod']:6.3f} "
              f"{r['s_m']:7.3f} {r['gamma_deg']:9.2f}{times}  {r['reason']}")
