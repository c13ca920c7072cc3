"""The ``agriq`` command line.

Subcommands:
  ik    closed-form swivel IK of the Jaco2 for one target pose in {R}: every
        branch at a swivel angle, and the solution of best modified
        manipulability over all branches and swivel angles.
"""

import argparse
import json
import math
import sys

import numpy as np

# The authors' example pose (Jaco2SwivelIK, TestSwivelIK.m): position
# (0.3, -0.4, 0.8) m in {R}, orientation eul2tform([pi/2 0 pi/2], 'XYZ').
EXAMPLE_POSITION = (0.3, -0.4, 0.8)
EXAMPLE_RPY_DEG = (90.0, 0.0, 90.0)


def _finite_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, received {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, received {text!r}")
    return value


def rotation_from_xyz_deg(roll, pitch, yaw):
    """R = Rx(roll) Ry(pitch) Rz(yaw) (intrinsic X-Y-Z, as Matlab's eul2tform 'XYZ')."""
    a, b, c = np.radians([roll, pitch, yaw])
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def _add_ik_parser(subparsers):
    parser = subparsers.add_parser(
        "ik", help="swivel IK of the Jaco2 for a target pose",
        description="Closed-form swivel-angle IK of the Kinova Jaco2 (paper sec. 3.2). Prints every "
                    "branch at the chosen swivel angle and the best-manipulability solution.")
    parser.add_argument("--position", nargs=3, type=_finite_float, metavar=("X", "Y", "Z"),
                        default=EXAMPLE_POSITION, help="target position of DH frame 7 in {R}, m "
                        "(default: the authors' example %(default)s)")
    parser.add_argument("--rpy", nargs=3, type=_finite_float, metavar=("ROLL", "PITCH", "YAW"),
                        default=EXAMPLE_RPY_DEG, help="target orientation, degrees, R = Rx Ry Rz "
                        "(default %(default)s)")
    parser.add_argument("--swivel", type=_finite_float, default=None, metavar="DEG",
                        help="list the branches at this swivel angle instead of the best one")
    parser.add_argument("--variant", choices=("authors_code", "paper"), default="authors_code",
                        help="reading of eq. 21-26 for c_mod (default %(default)s)")
    parser.add_argument("--alpha", type=_finite_float, default=4.0, help="Chan-Dubey alpha (default 4)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.set_defaults(run=_run_ik)


def _run_ik(args):
    from agriq_drake.kinematics import jaco2

    if args.alpha <= 0.0:
        print(f"agriq ik: --alpha: expected a number > 0, received {args.alpha}", file=sys.stderr)
        return 2
    X = np.eye(4)
    X[:3, :3] = rotation_from_xyz_deg(*args.rpy)
    X[:3, 3] = args.position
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


def main(argv=None):
    parser = argparse.ArgumentParser(prog="agriq", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    subparsers = parser.add_subparsers(dest="command", required=True)
    _add_ik_parser(subparsers)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
