"""The ``agriq`` command line.

Subcommands:
  ik    closed-form swivel IK of the Jaco2 for one target pose in {R}: every
        branch at a swivel angle, and the solution of best modified
        manipulability over all branches and swivel angles.
  plan  base placement for one target pose in {O} (paper sec. 3.3): the row
        travel s and pitch gamma, the arm's goal configuration, and a picture
        of the manipulability maps before and after (paper Fig. 8).
"""

import argparse
import dataclasses
import json
import math
import pathlib
import sys
import typing

import numpy as np

from agriq_drake import base_bridge_command, campaign_command, deploy_command, sim_command
from agriq_drake._argtypes import finite_float

from agriq_drake.poses import (PLAN_BASE, PLAN_C_MOD_MIN, PLAN_POSITION, PLAN_RPY_DEG, base_state_from_degrees,
                               base_state_to_degrees, pose_from_position_rpy)

# The authors' example pose (Jaco2SwivelIK, TestSwivelIK.m): position
# (0.3, -0.4, 0.8) m in {R}, orientation eul2tform([pi/2 0 pi/2], 'XYZ').
EXAMPLE_POSITION = (0.3, -0.4, 0.8)
EXAMPLE_RPY_DEG = (90.0, 0.0, 90.0)


def _add_ik_parser(subparsers):
    parser = subparsers.add_parser(
        "ik", help="swivel IK of the Jaco2 for a target pose",
        description="Closed-form swivel-angle IK of the Kinova Jaco2 (paper sec. 3.2). Prints every "
                    "branch at the chosen swivel angle and the best-manipulability solution.")
    parser.add_argument("--position", nargs=3, type=finite_float, metavar=("X", "Y", "Z"),
                        default=EXAMPLE_POSITION, help="target position of DH frame 7 in {R}, m "
                        "(default: the authors' example %(default)s)")
    parser.add_argument("--rpy", nargs=3, type=finite_float, metavar=("ROLL", "PITCH", "YAW"),
                        default=EXAMPLE_RPY_DEG, help="target orientation, degrees, R = Rx Ry Rz "
                        "(default %(default)s)")
    parser.add_argument("--swivel", type=finite_float, default=None, metavar="DEG",
                        help="list the branches at this swivel angle instead of the best one")
    parser.add_argument("--variant", choices=("authors_code", "paper"), default="authors_code",
                        help="reading of eq. 21-26 for c_mod (default %(default)s)")
    parser.add_argument("--alpha", type=finite_float, default=4.0, help="Chan-Dubey alpha (default 4)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.set_defaults(run=_run_ik)


def _run_ik(args):
    from agriq_drake.kinematics import jaco2

    if args.alpha <= 0.0:
        print(f"agriq ik: --alpha: expected a number > 0, received {args.alpha}", file=sys.stderr)
        return 2
    X = pose_from_position_rpy(args.position, args.rpy)
    best = jaco2.best_swivel_ik(X, variant=args.variant, alpha=args.alpha)
    swivel = math.radians(args.swivel) if args.swivel is not None else float(best.swivel)
    branches = jaco2.swivel_ik(X, swivel, variant=args.variant, alpha=args.alpha)
    report = {
        "target": {"position_m": list(args.position), "rpy_deg": list(args.rpy)},
        "variant": args.variant,
        "reachable": bool(best.success),
        "reason": best.reason_text(),
        "swivel_deg": math.degrees(swivel),
        "branches": [
            {"branch": b, "valid": bool(branches.valid[b]), "c_mod": float(branches.c_mod[b]),
             "q_deg": np.degrees(branches.q[b]).tolist(),
             "feasible_swivel_deg": [[math.degrees(lo), math.degrees(hi)]
                                     for lo, hi in best.feasible_intervals(b)]}
            for b in range(jaco2.BRANCH_COUNT)],
        "best": None,
    }
    if best.success:
        report["best"] = {"branch": int(best.branch), "swivel_deg": math.degrees(float(best.swivel)),
                          "c_mod": float(best.c_mod), "q_deg": np.degrees(best.q).tolist()}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_ik_report(report)
    if not best.success:
        print(f"agriq ik: target not reachable: {best.reason_text()}", file=sys.stderr)
        return 1
    return 0


def _print_ik_report(report):
    t = report["target"]
    print(f"target in {{R}}: position {t['position_m']} m, rpy {t['rpy_deg']} deg; c_mod variant "
          f"{report['variant']}")
    print(f"status: {report['reason']}")
    if not report["reachable"]:
        return
    print(f"branches at swivel {report['swivel_deg']:.4f} deg "
          "(branch = 4*shoulder + 2*elbow + wrist; q in deg):")
    for b in report["branches"]:
        q = " ".join(f"{x:9.4f}" for x in b["q_deg"])
        intervals = ", ".join(f"[{lo:.2f}, {hi:.2f}]" for lo, hi in b["feasible_swivel_deg"]) or "none"
        print(f"  {b['branch']}  {'valid  ' if b['valid'] else 'invalid'}  c_mod {b['c_mod']:.6f}  q [{q}]"
              f"  feasible swivel: {intervals}")
    best = report["best"]
    if best is not None:
        q = " ".join(f"{x:9.4f}" for x in best["q_deg"])
        print(f"best: branch {best['branch']}, swivel {best['swivel_deg']:.6f} deg, "
              f"c_mod {best['c_mod']:.6f}, q [{q}]")


# ----------------------------------------------------------------------------------
# agriq plan

# The default target, base and c_mod_min of `agriq plan` are agriq_drake.poses's
# PLAN_POSITION, PLAN_RPY_DEG, PLAN_BASE and PLAN_C_MOD_MIN (those of sims/fig6_*.py
# and sims/fig8_*.py).
PLAN_MAP_STEP = 0.02  # m: about 2 s per map; 0.01 is four times slower
PLAN_MAP_STEP_RANGE = (0.005, 0.3)  # m: below, a map takes minutes; above, under 4 cells a side
PLAN_PICTURE = pathlib.Path("out") / "plan.png"


@dataclasses.dataclass
class PlanFile:
    """The YAML file of ``agriq plan --file``; every key optional, none other allowed.

    A value given on the command line wins over the file's.
    """

    position: typing.Optional[list[float]] = None  # target in {O}, m: [x, y, z]
    rpy: typing.Optional[list[float]] = None  # target orientation, deg, R = Rx Ry Rz
    base: typing.Optional[list[float]] = None  # [x1 m, y1 m, phi1 deg, delta deg, gamma deg]


class _BadInput(Exception):
    """A bad argument: the message names it; exit code 2."""


def _add_plan_parser(subparsers):
    parser = subparsers.add_parser(
        "plan", help="base placement for a target pose in {O}",
        description="Decoupled base placement (paper sec. 3.3): how far the base travels along the row (s) "
                    "and where the panel pitches (gamma) so that the arm reaches the target with good "
                    "manipulability; prints the plan and writes a Fig.-8-style picture.")
    parser.add_argument("--position", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), default=None,
                        help=f"target position of {{E}} in {{O}}, m (default {PLAN_POSITION})")
    parser.add_argument("--rpy", nargs=3, type=finite_float, metavar=("ROLL", "PITCH", "YAW"), default=None,
                        help=f"target orientation in {{O}}, degrees, R = Rx Ry Rz (default {PLAN_RPY_DEG})")
    parser.add_argument("--base", nargs=5, type=finite_float, default=None,
                        metavar=("X1", "Y1", "PHI1", "DELTA", "GAMMA"),
                        help=f"current base state: x1, y1 in m, phi1, delta, gamma in degrees (default {PLAN_BASE})")
    parser.add_argument("--file", type=pathlib.Path, default=None, metavar="PLAN.yaml",
                        help="YAML with any of the keys position, rpy, base (same units); the command line wins")
    parser.add_argument("--mode", choices=("barycenter", "exact"), default="exact",
                        help="exact: best actual c_mod at the target over (s, gamma); barycenter: the paper's, "
                             "moves the optimal area's barycenter onto the target (default %(default)s)")
    parser.add_argument("--c-mod-min", type=finite_float, default=PLAN_C_MOD_MIN, metavar="C",
                        help="threshold of the optimal area and of a good placement (default %(default)s, the "
                             "paper's)")
    parser.add_argument("--travel", nargs=2, type=finite_float, default=(-1.5, 1.5), metavar=("MIN", "MAX"),
                        help="allowed row travel s, m (default %(default)s)")
    parser.add_argument("--map-step", type=finite_float, default=PLAN_MAP_STEP, metavar="M",
                        help="grid step of the manipulability maps, m (default %(default)s)")
    parser.add_argument("--picture", type=pathlib.Path, default=PLAN_PICTURE, metavar="PATH",
                        help="PNG to write (default %(default)s)")
    parser.add_argument("--no-picture", action="store_true", help="write no picture (and skip its maps)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.set_defaults(run=_run_plan)


def _load_plan_file(path):
    import yaml
    from pydrake.common.yaml import yaml_load_typed

    known = ", ".join(field.name for field in dataclasses.fields(PlanFile))
    counts = {"position": 3, "rpy": 3, "base": 5}
    try:  # each field's raw value first, so that a bad one is named (the typed loader does not)
        raw = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        raw = None  # the typed load below says why
    if isinstance(raw, dict):
        for field, count in counts.items():
            value = raw.get(field)
            if field in raw and not (isinstance(value, list) and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
                raise _BadInput(f"--file {path}: {field}: expected {count} finite numbers, received {value!r}")
    try:
        loaded = yaml_load_typed(schema=PlanFile, filename=str(path), allow_schema_with_no_yaml=True)
    except OSError as error:
        raise _BadInput(f"--file {path}: cannot read it: {error.strerror or error}") from None
    except (RuntimeError, TypeError, ValueError, yaml.YAMLError) as error:
        message = " ".join(str(error).split())
        raise _BadInput(f"--file {path}: {message} (known keys: {known}, each a list of numbers)") from None
    for field, count in counts.items():
        value = getattr(loaded, field)
        if value is not None and (len(value) != count or not all(math.isfinite(v) for v in value)):
            raise _BadInput(f"--file {path}: {field}: expected {count} finite numbers, received {value}")
    return loaded


def _plan_inputs(args, kinematics):
    """(position, rpy, base) merged from the command line, the file and the defaults; checked."""
    loaded = _load_plan_file(args.file) if args.file is not None else PlanFile()
    source = {}
    values = {}
    for field, default in (("position", PLAN_POSITION), ("rpy", PLAN_RPY_DEG), ("base", PLAN_BASE)):
        if getattr(args, field) is not None:
            values[field], source[field] = list(getattr(args, field)), f"--{field}"
        elif getattr(loaded, field) is not None:
            values[field], source[field] = list(getattr(loaded, field)), f"--file {args.file}: {field}"
        else:
            values[field], source[field] = list(default), f"--{field}"
    base = kinematics.base
    _, _, _, delta, gamma = values["base"]
    limit = math.degrees(base.articulation_limit)
    if not -limit <= delta <= limit:
        raise _BadInput(f"{source['base']}: delta: expected within [{-limit:.2f}, {limit:.2f}] deg, "
                        f"received {delta:g}")
    lower, upper = math.degrees(base.pitch_lower), math.degrees(base.pitch_upper)
    if not lower <= gamma <= upper:
        raise _BadInput(f"{source['base']}: gamma: expected within [{lower:.2f}, {upper:.2f}] deg, "
                        f"received {gamma:g}")
    if not 0.0 <= args.c_mod_min < 1.0:
        raise _BadInput(f"--c-mod-min: expected a number in [0, 1), received {args.c_mod_min:g}")
    if not args.travel[0] <= 0.0 <= args.travel[1]:
        raise _BadInput(f"--travel: expected MIN <= 0 <= MAX, m, received {args.travel[0]:g} {args.travel[1]:g}")
    lo, hi = PLAN_MAP_STEP_RANGE
    if not lo <= args.map_step <= hi:
        raise _BadInput(f"--map-step: expected a grid step in [{lo:g}, {hi:g}] m, received {args.map_step:g}")
    return values["position"], values["rpy"], values["base"]


def _run_plan(args):
    from agriq_drake.kinematics.whole_body import default_kinematics
    from agriq_drake.planning import pictures
    from agriq_drake.planning.base_placement import plan_placement
    from agriq_drake.planning.manipulability_map import slice_map

    kinematics = default_kinematics()
    try:
        position, rpy, base = _plan_inputs(args, kinematics)
    except _BadInput as error:
        print(f"agriq plan: {error}", file=sys.stderr)
        return 2
    X_OT = pose_from_position_rpy(position, rpy)
    q_P = base_state_from_degrees(base)
    maps = dict(step=args.map_step, c_mod_min=args.c_mod_min, with_c=False, kinematics=kinematics)
    before = None
    if args.mode == "barycenter" or not args.no_picture:
        before = slice_map(X_OT, q_P, **maps)
    plan = plan_placement(X_OT, q_P, mode=args.mode, c_mod_min=args.c_mod_min, travel=args.travel,
                          cached_map=before if args.mode == "barycenter" else None, map_step=args.map_step,
                          kinematics=kinematics)
    picture, picture_note = None, None
    if not args.no_picture:
        after = slice_map(X_OT, plan.q_P_final, **maps) if plan.feasible and plan.mode != "none" else None
        try:
            picture = str(pictures.figure_8(before, plan, args.picture, after, target=X_OT,
                                            kinematics=kinematics))
        except ValueError as error:
            picture_note = str(error)
    report = {
        "target": {"position_m": list(position), "rpy_deg": list(rpy)},
        "base_initial": base_state_to_degrees(q_P),
        "settings": {"mode": args.mode, "c_mod_min": args.c_mod_min, "travel_m": list(args.travel),
                     "map_step_m": args.map_step},
        "feasible": bool(plan.feasible),
        "mode": plan.mode,
        "reason": plan.reason,
        "s_m": float(plan.s),
        "gamma_deg": math.degrees(plan.gamma),
        "c_mod": float(plan.c_mod),
        "branch": int(plan.branch) if plan.feasible else None,
        "swivel_deg": math.degrees(plan.swivel) if plan.feasible else None,
        "q_deg": np.degrees(plan.q).tolist() if plan.feasible else None,
        "base_final": base_state_to_degrees(plan.q_P_final),
        "barycenter_m": None if plan.barycenter is None else np.asarray(plan.barycenter, float).tolist(),
        "picture": picture,
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_plan_report(report)
    if picture_note is not None:
        print(f"agriq plan: no picture: {picture_note}", file=sys.stderr)
    if not plan.feasible:
        print(f"agriq plan: no placement: {plan.reason}", file=sys.stderr)
        return 1
    return 0


def _base_text(base):
    x1, y1, phi1, delta, gamma = base
    return (f"x1 {x1:.3f} m, y1 {y1:.3f} m, phi1 {phi1:.2f} deg, delta {delta:.2f} deg, "
            f"gamma {gamma:.2f} deg")


def _print_plan_report(report):
    t, settings = report["target"], report["settings"]
    print(f"target in {{O}}: position {t['position_m']} m, rpy {t['rpy_deg']} deg")
    print(f"base now: {_base_text(report['base_initial'])}")
    print(f"plan ({settings['mode']} mode, c_mod_min {settings['c_mod_min']:g}, travel "
          f"{settings['travel_m']} m, map step {settings['map_step_m']:g} m): "
          f"{'feasible' if report['feasible'] else 'infeasible'}, mode {report['mode']}")
    print(f"  reason: {report['reason']}")
    if report["feasible"]:
        q = " ".join(f"{x:9.4f}" for x in report["q_deg"])
        print(f"  row travel s {report['s_m']:+.4f} m, pitch gamma {report['gamma_deg']:.4f} deg")
        print(f"  predicted c_mod at the target {report['c_mod']:.4f}")
        print(f"  arm goal: branch {report['branch']}, swivel {report['swivel_deg']:.4f} deg, q [{q}] deg")
        print(f"  base after: {_base_text(report['base_final'])}")
    if report["barycenter_m"] is not None:
        print(f"  barycenter C (eq. 29) before the motion: {np.round(report['barycenter_m'], 4).tolist()} m")
    if report["picture"] is not None:
        print(f"picture: {report['picture']}")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="agriq", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    subparsers = parser.add_subparsers(dest="command", required=True)
    _add_ik_parser(subparsers)
    _add_plan_parser(subparsers)
    sim_command.add_parser(subparsers)
    base_bridge_command.add_parser(subparsers)
    deploy_command.add_parser(subparsers)
    campaign_command.add_parser(subparsers)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
