"""Reproduce the paper's Fig. 6: manipulability maps in terms of c and of c_mod.

Colucci et al. 2022, sec. 3.2 and Fig. 6: for a fixed end-effector orientation,
the best c = 1/kappa and the best joint-limit-penalised c_mod (over every IK
branch and swivel angle) on a slice of the workspace, with the areas above 0.5
and 0.6. Here the slice is the plane x = P_x of {O} through a target P, as in
sec. 3.3, computed by ``agriq_drake.planning.manipulability_map.slice_map`` for
the robot at its base state, and drawn by
``agriq_drake.planning.pictures.figure_6``.

The paper does not give the pose behind its figure. The default target is our
choice, in a vineyard-like band: a grape cluster at P = (0.45, 0.30, 0.95) m in
{O}, 0.45 m to the side of the arm's base line (about over the outer edge of the
right wheels; the rows run along j_O) and 0.95 m above the ground, approached
across the row and 45 deg downward (rpy (0, 135, 0) deg, R = Rx Ry Rz: z_E =
(i_O - k_O)/sqrt 2, y_E = j_O); the base heads along the row (x1 = y1 = 0,
phi1 = 90 deg, delta = 0, gamma = 5.73 deg); the paper's c_mod_min = 0.4.

At that distance c_mod does not reach the paper's 0.5 and 0.6 levels (its maximum
is about 0.43; c reaches 0.5 on a few per cent of the cells): the figure says so
in each panel's title. Closer to the arm they appear, e.g. ``--position 0.3 0.3
0.9``.

Usage::

    python sims/fig6_manipulability_maps.py                  # 1 cm grid, ~10 s
    python sims/fig6_manipulability_maps.py --step 0.03      # quick look
"""

import argparse
import math
import pathlib
import sys
import time

import numpy as np

from agriq_drake.planning import pictures
from agriq_drake.planning.manipulability_map import slice_map
from agriq_drake.poses import PLAN_BASE, add_target_arguments, base_state_from_degrees, pose_from_position_rpy

FILE_NAME = "fig6_manipulability_maps.png"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output", type=pathlib.Path, default=pathlib.Path("out"),
                        help=f"folder for {FILE_NAME} (default %(default)s)")
    parser.add_argument("--step", type=float, default=0.01, help="grid step, m (default %(default)s)")
    add_target_arguments(parser, position_help="target P in {O}, m; the slice is x = X",
                         c_mod_min_help="threshold drawn on the c_mod panel")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.step) and 0.0 < args.step <= 0.3):
        parser.error(f"--step: expected a grid step in (0, 0.3] m, received {args.step}")

    X_OT = pose_from_position_rpy(args.position, args.rpy)
    q_P = base_state_from_degrees(PLAN_BASE)
    start = time.perf_counter()
    m = slice_map(X_OT, q_P, step=args.step, c_mod_min=args.c_mod_min, with_c=True)
    elapsed = time.perf_counter() - start
    path = pictures.figure_6(m, args.output / FILE_NAME)
    reachable = m.reachable
    print(f"slice x = {m.plane_x:.3f} m, {m.c.size} cells of {args.step:g} m ({elapsed:.1f} s), "
          f"{reachable.mean():.0%} reachable with the orientation")
    for name, values in (("c", m.c), ("c_mod", m.c_mod)):
        shares = ", ".join(f"> {level:g}: {np.mean(values[reachable] > level):.1%}"
                           for level in (args.c_mod_min, 0.5, 0.6))
        print(f"  {name:5s} max {values[reachable].max():.3f}; share of the reachable cells {shares}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
