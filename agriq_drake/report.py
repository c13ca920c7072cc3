"""The task's outcome per target, as ``agriq sim`` and ``agriq deploy`` print and write it.

One row per target of the supervisor's report (TargetOutcome list): its outcome, the
grasp's errors (the simulation's ground truth where there is one, else the controller's own
view), c_mod, the placement (s, gamma) and the time of each phase of paper sec. 3.

The outcome: in simulation, "placed" only when the sample lies in the container at rest by
the simulation's ground truth (:func:`agriq_drake.runtime.simulate.sample_truth`); else
"missed" (the fingers closed on nothing), "lost" (it slipped out on the way), "dropped"
(released, but not in the container), "reached" (the arm got there, nothing was taken) or
"not" (the arm never went). On the robot, with no ground truth, the hand's verdict decides.
"""

import math

import numpy as np

__all__ = ["table_rows", "print_table", "TABLE_PHASES"]


def table_rows(names, report, truth, samples=None):
    """One dict per target from the supervisor's ``report`` (TargetOutcome list), the
    simulation's ``truth`` ({index: (m, deg)}; empty on the robot) and ``samples`` (a
    SampleTruth per target; None on the robot)."""
    return [_row(name, outcome, truth.get(k), None if samples is None else samples[k])
            for k, (name, outcome) in enumerate(zip(names, report))]


def outcome_of(outcome, sample):
    """The word for a target's outcome (module docstring)."""
    if outcome.hand in ("missed", "lost"):
        return outcome.hand
    if sample is None:  # the robot: the hand's verdict
        return "placed" if outcome.placed else "reached" if outcome.reached else "not"
    if sample.in_container:
        return "placed"
    if outcome.placed:
        return "dropped"
    return "reached" if outcome.reached else "not"


def _reason(word, outcome, sample):
    """The supervisor's reason, unless the ground truth contradicts its "placed" (``word``:
    the outcome's, :func:`outcome_of`)."""
    if word != "dropped":
        return outcome.reason
    where = ", ".join(f"{x:.3f}" for x in sample.position)
    state = "" if sample.at_rest else ", still moving"
    return f"reached and released over the container, but the sample is not in it: at ({where}) m in {{O}}{state}"


def _row(name, outcome, truth, sample):
    def finite(x):
        return None if x is None or not math.isfinite(x) else float(x)
    word = outcome_of(outcome, sample)
    return {"target": name, "outcome": word, "reached": bool(outcome.reached),
            "placed": word == "placed", "hand": outcome.hand,
            "sample_in_container": None if sample is None else sample.in_container,
            "sample_final_position_m": None if sample is None else list(sample.position),
            "reason": _reason(word, outcome, sample),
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
    """One row per target. The errors at the grasp and "in box" (the sample lies in the
    container) are the simulation's ground truth; without one (the robot) the
    controller's own view is shown, and "in box" is "-"."""
    times = "".join(f" {name + ' s':>12}" for name in TABLE_PHASES)
    print(f"{'target':8} {'outcome':9} {'in box':6} {'pos err mm':>10} {'ori err deg':>11} {'c_mod':>6} {'s m':>7} "
          f"{'gamma deg':>9}{times}  reason")
    for r in rows:
        position = r["true_position_error_m"] if r["true_position_error_m"] is not None else r["position_error_m"]
        orientation = (r["true_orientation_error_deg"] if r["true_orientation_error_deg"] is not None
                       else r["orientation_error_deg"])
        pos = f"{1000 * position:.3f}" if position is not None else "-"
        ori = f"{orientation:.4f}" if orientation is not None else "-"
        spent = r["phase_times_s"]
        times = "".join(f" {sum(spent.get(p, 0.0) for p in parts):12.2f}" for parts in TABLE_PHASES.values())
        outcome = r["outcome"]
        in_box = "-" if r["sample_in_container"] is None else "yes" if r["sample_in_container"] else "no"
        print(f"{r['target']:8} {outcome:9} {in_box:6} {pos:>10} {ori:>11} {r['c_mod']:6.3f} "
              f"{r['s_m']:7.3f} {r['gamma_deg']:9.2f}{times}  {r['reason']}")
