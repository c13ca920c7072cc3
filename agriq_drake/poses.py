"""Target poses and base states in the units people type: metres and degrees.

The command line (``agriq``) and the scripts in ``sims/`` take a target as a
position in metres and an orientation as roll, pitch, yaw in degrees (R = Rx Ry Rz,
intrinsic X-Y-Z, as Matlab's ``eul2tform(..., 'XYZ')``), and a base state q_P =
(x1, y1, phi1, delta, gamma) with x1, y1 in metres and the three angles in degrees.
This module turns those into the homogeneous transforms and radian states the
kinematics take, and holds the example target that ``agriq plan`` and the paper's
Fig. 6 and 8 scripts share.

>>> import numpy as np
>>> X = pose_from_position_rpy(PLAN_POSITION, PLAN_RPY_DEG)
>>> np.round(X[:3, 2], 3).tolist()  # the approach axis z_E: across the row, 45 deg down
[0.707, 0.0, -0.707]
>>> base_state_to_degrees(base_state_from_degrees(PLAN_BASE)) == list(PLAN_BASE)
True
"""

import math

import numpy as np

from agriq_drake.planning.manipulability_map import DEFAULT_C_MOD_MIN

# The example target of `agriq plan`, sims/fig6_manipulability_maps.py and
# sims/fig8_base_placement.py: a grape cluster 0.45 m to the side of the arm's base
# line, 0.95 m high, approached across the row and 45 deg downward.
PLAN_POSITION = (0.45, 0.30, 0.95)  # m, in {O}
PLAN_RPY_DEG = (0.0, 135.0, 0.0)  # R = Rx Ry Rz
# x1 m, y1 m, phi1 deg, delta deg, gamma deg: heading along the row, gamma = 0.1 rad.
PLAN_BASE = (0.0, 0.0, 90.0, 0.0, 5.73)
PLAN_C_MOD_MIN = DEFAULT_C_MOD_MIN  # the paper's threshold of the optimal area (sec. 3.3)


def rotation_from_xyz_deg(roll, pitch, yaw):
    """R = Rx(roll) Ry(pitch) Rz(yaw) (intrinsic X-Y-Z, as Matlab's eul2tform 'XYZ')."""
    a, b, c = np.radians([roll, pitch, yaw])
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def pose_from_position_rpy(position, rpy_deg):
    """The 4x4 transform with translation ``position`` (m) and rotation R = Rx Ry Rz of ``rpy_deg``."""
    X = np.eye(4)
    X[:3, :3] = rotation_from_xyz_deg(*rpy_deg)
    X[:3, 3] = position
    return X


def base_state_from_degrees(base):
    """q_P = (x1, y1, phi1, delta, gamma) in m and rad from (x1 m, y1 m, phi1, delta, gamma deg)."""
    x1, y1, phi1, delta, gamma = base
    return np.array([x1, y1, math.radians(phi1), math.radians(delta), math.radians(gamma)])


def base_state_to_degrees(q_P):
    """[x1 m, y1 m, phi1 deg, delta deg, gamma deg] (plain floats) from q_P in m and rad."""
    x1, y1, phi1, delta, gamma = (float(v) for v in q_P)
    return [x1, y1, math.degrees(phi1), math.degrees(delta), math.degrees(gamma)]


def add_target_arguments(parser, *, position_help="target P in {O}, m",
                         c_mod_min_help="threshold of the optimal area"):
    """Add ``--position X Y Z``, ``--rpy R P Y`` and ``--c-mod-min`` to an argparse parser.

    Their defaults are the example target (PLAN_POSITION, PLAN_RPY_DEG,
    PLAN_C_MOD_MIN); each help text ends with its default.
    """
    parser.add_argument("--position", type=float, nargs=3, default=PLAN_POSITION, metavar=("X", "Y", "Z"),
                        help=f"{position_help} (default %(default)s)")
    parser.add_argument("--rpy", type=float, nargs=3, default=PLAN_RPY_DEG, metavar=("R", "P", "Y"),
                        help="end-effector orientation, deg, R = Rx Ry Rz (default %(default)s)")
    parser.add_argument("--c-mod-min", type=float, default=PLAN_C_MOD_MIN,
                        help=f"{c_mod_min_help} (default %(default)s)")
