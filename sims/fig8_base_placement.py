"""Reproduce the paper's Fig. 8: the base placement by the manipulability barycenter.

Colucci et al. 2022, sec. 3.3, Fig. 7-8: on the slice x = P_x of {O} through the
target P, the region reachable with the target's orientation (red outline), the
optimal area c_mod > c_mod_min (grey outline) and its manipulability barycenter C
(eq. 29); the base travels s along the row and pitches the panel to gamma so that
C lands on P. The script plans the same target twice with
``agriq_drake.planning.base_placement.plan_placement`` and draws each plan with
``agriq_drake.planning.pictures.figure_8``:

- ``fig8_base_placement_barycenter.png``: the paper's method;
- ``fig8_base_placement_exact.png``: our "exact" mode (the best actual c_mod at P
  over (s, gamma)).

The "after" panel of each shows the map recomputed for the new base state, with
the before-map carried rigidly with {R} (the paper's assumption) dashed on top:
the difference is what the paper's assumption costs (the target's orientation
seen from {R} changes with gamma).

The paper does not give the pose behind its figure. The default target is our
choice, in a vineyard-like band, the same as ``fig6_manipulability_maps.py``: a
grape cluster at P = (0.45, 0.30, 0.95) m in {O} (0.45 m to the side of the arm's
base line, 0.95 m high), approached across the row and 45 deg downward (rpy
(0, 135, 0) deg, R = Rx Ry Rz); base at x1 = y1 = 0, phi1 = 90 deg (along the
row), delta = 0, gamma = 5.73 deg; the paper's c_mod_min = 0.4; row travel within
+-1.5 m. The barycenter method needs P at about the height of C: pitching turns C
about the hinge, which sits nearly under C, so it moves C along the row more than
up or down (try ``--position 0.45 0.3 0.85``: the barycenter mode fails, the
exact mode does not).

Usage::

    python sims/fig8_base_placement.py                 # 1 cm maps, ~15 s
    python sims/fig8_base_placement.py --step 0.03     # quick look
"""

import argparse
import math
import pathlib
import sys
import time

import numpy as np

from agriq_drake.planning import pictures
from agriq_drake.planning.base_placement import DEFAULT_TRAVEL, MODES, plan_placement
from agriq_drake.planning.manipulability_map import slice_map
from agriq_drake.poses import PLAN_BASE, add_target_arguments, base_state_from_degrees, pose_from_position_rpy

FILE_NAME = "fig8_base_placement_{mode}.png"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output", type=pathlib.Path, default=pathlib.Path("out"),
                        help="folder for the PNGs (default %(default)s)")
    parser.add_argument("--step", type=float, default=0.01, help="grid step of the maps, m (default %(default)s)")
    add_target_arguments(parser)
    args = parser.parse_args(argv)
    if not (math.isfinite(args.step) and 0.0 < args.step <= 0.3):
        parser.error(f"--step: expected a grid step in (0, 0.3] m, received {args.step}")

    X_OT = pose_from_position_rpy(args.position, args.rpy)
    q_P = base_state_from_degrees(PLAN_BASE)
    start = time.perf_counter()
    before = slice_map(X_OT, q_P, step=args.step, c_mod_min=args.c_mod_min, with_c=False)
    C = before.barycenter()
    print(f"target P {list(args.position)} m, rpy {list(args.rpy)} deg; slice x = {before.plane_x:.3f} m, "
          f"{before.c_mod.size} cells of {args.step:g} m; optimal area (c_mod > {args.c_mod_min:g}) "
          f"{before.optimal.sum()} cells; C = {None if C is None else np.round(C, 3).tolist()} m "
          f"({time.perf_counter() - start:.1f} s)")
    for mode in MODES:
        plan = plan_placement(X_OT, q_P, mode=mode, c_mod_min=args.c_mod_min, travel=DEFAULT_TRAVEL,
                              cached_map=before)
        after = None
        if plan.feasible and plan.mode != "none":
            after = slice_map(X_OT, plan.q_P_final, step=args.step, c_mod_min=args.c_mod_min, with_c=False)
        path = pictures.figure_8(before, plan, args.output / FILE_NAME.format(mode=mode), after, target=X_OT)
        status = (f"s = {plan.s:+.3f} m, gamma = {math.degrees(plan.gamma):.2f} deg, predicted c_mod "
                  f"{plan.c_mod:.3f}" if plan.feasible else "infeasible")
        print(f"{mode:10s} {status}: {plan.reason}")
        if after is not None:
            C_after = after.barycenter()
            print(f"{'':10s} recomputed map: optimal area {after.optimal.sum()} cells, its barycenter "
                  f"{None if C_after is None else np.round(C_after, 3).tolist()} m")
        print(f"{'':10s} wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
