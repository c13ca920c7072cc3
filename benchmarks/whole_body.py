"""Whole-body kinematics benchmark: the analytic model against MultibodyPlant, in one run.

Times, on seeded random q within every limit (x1, y1 in [-10, 10] m, phi1 in
[-pi, pi), delta and gamma within their ranges, arm joints within their limits,
continuous ones in [0, 2 pi)):

- ``base.default_base().G(q_P)`` (paper eq. 11);
- ``whole_body.X_OE(q)`` (eq. 14) and ``whole_body.jacobian(q)`` (eq. 15-18), plus
  ``command_jacobian(q)`` (eq. 20) for information;

each per call on one q and batched (1,000 q in one call, reported per
evaluation), next to the MultibodyPlant equivalents on models/agriq.sdf (front module
on a PlanarJoint, so the plant's coordinates are q plus the 8 wheel angles):
``SetPositions + CalcRelativeTransform(world, end_effector)`` and ``SetPositions +
CalcJacobianSpatialVelocity(kV, end_effector, 0, world, world)``, one evaluation per
call (the plant has no batched form). Target: the analytic Jacobian at least 5x
faster per evaluation than the plant's; judged separately per call and batched.
It also checks that both give the same numbers on the q it timed.

    python benchmarks/run.py --suite whole_body   # this suite (``python benchmarks/run.py``: all four)
    python benchmarks/whole_body.py               # the same, standalone (about 15 s)
    python benchmarks/whole_body.py --quick       # smoke run
    python benchmarks/whole_body.py --json out.json
"""

import gc
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402  (benchmarks/_common.py)
from _common import OtherLoad, Suite, summary_row, verdict  # noqa: E402

from agriq_drake import description  # noqa: E402
from agriq_drake.kinematics import base, whole_body  # noqa: E402
from agriq_drake.params import load_robot_parameters  # noqa: E402

TARGET_SPEEDUP = 5.0  # MultibodyPlant time / analytic time, per evaluation
BATCH = 1000
FULL = dict(rounds=5, single=2000, batch_repeats=30, plant=2000, warmup=200)
QUICK = dict(rounds=1, single=300, batch_repeats=3, plant=300, warmup=20)


def random_q(params, rng, count):
    lower, upper = params.arm.position_limits_rad()
    lower = np.where(np.isfinite(lower), lower, 0.0)
    upper = np.where(np.isfinite(upper), upper, 2.0 * math.pi)
    delta = params.base.articulation_limit
    gamma_lower, gamma_upper = params.pitch.limits
    return np.column_stack([
        rng.uniform(-10.0, 10.0, count), rng.uniform(-10.0, 10.0, count), rng.uniform(-math.pi, math.pi, count),
        rng.uniform(-delta, delta, count), rng.uniform(gamma_lower, gamma_upper, count),
        rng.uniform(lower, upper, size=(count, 7)),
    ])


def time_each(function, arguments, warmup):
    """Seconds of each call function(a), a in arguments, after warm-up calls."""
    for a in arguments[:warmup]:
        function(a)
    gc.collect()
    out = np.empty(len(arguments))
    clock = time.perf_counter_ns
    for i, a in enumerate(arguments):
        start = clock()
        function(a)
        out[i] = clock() - start
    return out * 1e-9


def time_batched(function, batch, repeats):
    """Seconds of each of ``repeats`` calls function(batch), after one warm-up call."""
    function(batch)
    seconds = np.empty(repeats)
    for r in range(repeats):
        gc.collect()
        start = time.perf_counter()
        function(batch)
        seconds[r] = time.perf_counter() - start
    return seconds


def make_plant():
    """models/agriq.sdf with the front module on a PlanarJoint; no SceneGraph (kinematics only)."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step=0.0)
    instance = description.add_robot(plant, base_joint="planar")
    plant.Finalize()
    return plant, instance


def fmt_us(seconds):
    return f"{seconds * 1e6:.2f} us"


def run(quick, seed):
    """The whole-body suite: prints its rounds and table; returns its record (see benchmarks/_common.py)."""
    sizes = QUICK if quick else FULL
    started = time.perf_counter()
    load = OtherLoad()
    by_round = []

    params = load_robot_parameters()
    kinematics = whole_body.default_kinematics()
    base_model = base.default_base()
    rng = np.random.default_rng(seed)
    singles = random_q(params, rng, sizes["single"])
    batch = random_q(params, rng, BATCH)

    from pydrake.multibody.tree import JacobianWrtVariable

    plant, instance = make_plant()
    context = plant.CreateDefaultContext()
    world_frame = plant.world_frame()
    end_effector = plant.GetFrameByName(description.END_EFFECTOR_FRAME, instance)
    positions, velocities = description.coordinate_indices(plant, instance)
    plant_q = np.zeros((sizes["plant"], plant.num_positions()))
    plant_q[:, positions] = singles[:sizes["plant"]]
    zero = np.zeros(3)

    def plant_pose(x):
        plant.SetPositions(context, x)
        return plant.CalcRelativeTransform(context, world_frame, end_effector)

    def plant_jacobian(x):
        plant.SetPositions(context, x)
        return plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, end_effector, zero,
                                                 world_frame, world_frame)

    analytic = [("G(q_P)", base_model.G, lambda q: q[:5], lambda b: b[:, :5]),
                ("X_OE(q)", kinematics.X_OE, None, None),
                ("jacobian(q)", kinematics.jacobian, None, None),
                ("command_jacobian(q)", kinematics.command_jacobian, None, None)]
    PLANT_X = "plant: SetPositions + CalcRelativeTransform"
    PLANT_J = "plant: SetPositions + CalcJacobianSpatialVelocity"
    # Every figure is measured once per round, the rounds one after the other, so that
    # each ratio compares figures taken under the same machine conditions.
    rounds = []  # per round: name -> (per-call median s, per-call p90 s, batched per-evaluation s)
    for r in range(sizes["rounds"]):
        rows = {}
        for name, function, one, many in analytic:
            inputs = [one(q) if one else q for q in singles]
            each = time_each(function, inputs, sizes["warmup"])
            batched = time_batched(function, many(batch) if many else batch, sizes["batch_repeats"])
            rows[name] = (float(np.median(each)), float(np.percentile(each, 90)), float(np.median(batched)) / BATCH)
        for name, function in ((PLANT_X, plant_pose), (PLANT_J, plant_jacobian)):
            each = time_each(function, list(plant_q), sizes["warmup"])
            rows[name] = (float(np.median(each)), float(np.percentile(each, 90)), math.nan)
        rounds.append(rows)
        by_round.append(load.step())
        print(f"  [{time.perf_counter() - started:6.1f} s] round {r + 1} of {sizes['rounds']}: "
              f"{len(analytic)} analytic functions per call and batched of {BATCH}, 2 plant paths "
              f"(other processes used {by_round[-1]:.2f} cores meanwhile)")

    # Same numbers? (on the timed q)
    check = min(200, sizes["plant"])
    X_a, J_a = kinematics.X_OE(singles[:check]), kinematics.jacobian(singles[:check])
    worst_X = worst_J = 0.0
    for k in range(check):
        worst_X = max(worst_X, float(np.abs(plant_pose(plant_q[k]).GetAsMatrix4() - X_a[k]).max()))
        J = plant_jacobian(plant_q[k])
        worst_J = max(worst_J, float(np.abs(np.vstack([J[3:], J[:3]])[:, velocities] - J_a[k]).max()))

    def across(name, column):
        values = np.array([rows[name][column] for rows in rounds])
        return float(np.median(values)), float(values.min()), float(values.max())

    def spread(m, lo, hi, unit=fmt_us):
        return f"{unit(m)} [{unit(lo)[:-3]}-{unit(hi)}]"

    print()
    print(f"median over {len(rounds)} rounds [min-max over rounds] of each round's figure")
    print(f"{'evaluation':50s} {'per call (median of calls)':>28s} {'batched, per evaluation':>26s}")
    print("-" * 106)
    for name in rounds[0]:
        per_call = spread(*across(name, 0))
        per_eval = across(name, 2)
        batched = spread(*per_eval) if math.isfinite(per_eval[0]) else "-"
        print(f"{name:50s} {per_call:>28s} {batched:>26s}")
    p90 = across("jacobian(q)", 1)[0], across(PLANT_J, 1)[0]
    print(f"(p90 of single calls, median over rounds: jacobian {fmt_us(p90[0])}, plant Jacobian {fmt_us(p90[1])})")
    print()
    verdicts = {}
    ratios_by = {}
    for name, plant_name in (("X_OE(q)", PLANT_X), ("jacobian(q)", PLANT_J)):
        for mode, column in (("per call", 0), (f"batched ({BATCH})", 2)):
            ratios = np.array([rows[plant_name][0] / rows[name][column] for rows in rounds])
            ratio = float(np.median(ratios))
            ratios_by[f"{name} {mode}"] = {"median": ratio, "min": float(ratios.min()), "max": float(ratios.max())}
            line = (f"plant / analytic, {name:12s} {mode:15s}: {ratio:7.2f}x "
                    f"[{ratios.min():.2f}-{ratios.max():.2f}]")
            if name == "jacobian(q)":
                verdicts[mode] = verdict(ratio >= TARGET_SPEEDUP)
                line += f"  target >= {TARGET_SPEEDUP:g}x: {verdicts[mode]}"
            print(line)
    g_call, g_batched = across("G(q_P)", 0)[0], across("G(q_P)", 2)[0]
    print(f"G(q_P): per call {fmt_us(g_call)}, batched {fmt_us(g_batched)} per evaluation "
          f"({g_call / g_batched:.0f}x from batching)")
    print(f"agreement on {check} timed q: max |X_OE - plant| = {worst_X:.1e}, "
          f"max |jacobian - plant| = {worst_J:.1e}")
    print(f"target (analytic Jacobian >= {TARGET_SPEEDUP:g}x faster than the plant per evaluation): "
          + ", ".join(f"{mode} {verdict}" for mode, verdict in verdicts.items()))
    if quick:
        print("NOTE: quick sizes: smoke run only, not a measurement.")
    total, other_total = time.perf_counter() - started, load.total()
    print(f"total run time {total:.1f} s; other processes used {other_total:.2f} "
          f"of {os.cpu_count()} cores on average meanwhile")

    figures = {name: {"per_call_median_s": across(name, 0), "per_call_p90_s": across(name, 1),
                      "batched_per_evaluation_s": across(name, 2)} for name in rounds[0]}
    # (median, min, max) over rounds of each round's figure; batched is NaN for the plant paths.
    figures = {name: {key: dict(zip(("median", "min", "max"), value)) for key, value in entry.items()}
               for name, entry in figures.items()}
    for entry in figures.values():
        for key, value in entry.items():
            entry[key] = {k: (None if math.isnan(v) else v) for k, v in value.items()}
    figures["plant_over_analytic"] = ratios_by
    figures["agreement"] = {"q": check, "max_abs_X_OE": worst_X, "max_abs_jacobian": worst_J}
    checks = {"jacobian_per_call": verdicts["per call"] == "PASS",
              "jacobian_batched": verdicts[f"batched ({BATCH})"] == "PASS"}
    j_call, j_batched = across("jacobian(q)", 0)[0], across("jacobian(q)", 2)[0]
    plant_j = across(PLANT_J, 0)[0]
    summary = [
        summary_row("jacobian(q) per call: plant / analytic", f"{ratios_by['jacobian(q) per call']['median']:.2f}x",
                    f">= {TARGET_SPEEDUP:g}x", verdicts["per call"],
                    f"analytic {fmt_us(j_call)}, plant {fmt_us(plant_j)} per evaluation"),
        summary_row(f"jacobian(q) batched ({BATCH}): plant / analytic",
                    f"{ratios_by[f'jacobian(q) batched ({BATCH})']['median']:.2f}x", f">= {TARGET_SPEEDUP:g}x",
                    verdicts[f"batched ({BATCH})"],
                    f"analytic {fmt_us(j_batched)}, plant {fmt_us(plant_j)} per evaluation; "
                    f"X_OE batched: plant / analytic = {ratios_by[f'X_OE(q) batched ({BATCH})']['median']:.2f}x"),
    ]
    return {"sizes": dict(sizes, batch=BATCH), "total_seconds": total, "targets": {"plant_over_analytic": TARGET_SPEEDUP},
            "checks": checks, "figures": figures, "summary": summary,
            "other_processes_cores": {"mean": other_total, "by_round": by_round}}


SUITE = Suite("whole_body", "Whole-body kinematics benchmark",
              ("agriq_drake/kinematics/whole_body.py", "agriq_drake/kinematics/base.py",
               "agriq_drake/kinematics/jaco2.py", "agriq_drake/kinematics/_checks.py",
               "agriq_drake/kinematics/_core.py"), run)


def main(argv=None):
    return _common.main(__doc__.split("\n\n")[0], [SUITE], argv, script="benchmarks/whole_body.py")


if __name__ == "__main__":
    sys.exit(main())
