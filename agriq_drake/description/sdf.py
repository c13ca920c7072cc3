"""SDFormat text: numbers, poses, inertias and primitive shapes, as the generators write them.

Kinematic numbers are written by :func:`exact` (the shortest text that parses back to the same
double); geometry and inertia numbers by :func:`approx` (10 significant digits). Shared by the
robot's generators (:mod:`agriq_drake.description`) and the vineyard's (:mod:`agriq_drake.world`).
"""

import math

import numpy as np

# ----------------------------------------------------------------------------------
# Small rigid-transform helpers (4x4 numpy arrays).

def rot_x(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def transform(R=None, p=None):
    X = np.eye(4)
    if R is not None:
        X[:3, :3] = R
    if p is not None:
        X[:3, 3] = p
    return X


def inverse(X):
    R = X[:3, :3]
    return transform(R.T, -R.T @ X[:3, 3])


def apply(X, p):
    return X[:3, :3] @ np.asarray(p, dtype=float) + X[:3, 3]


# ----------------------------------------------------------------------------------
# Number formatting. Kinematic numbers: shortest repr that round-trips the double.
# Geometry and inertia numbers: 10 significant digits, tiny rounding residue -> 0.

def exact(x) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"expected a finite number, received {x!r}")
    return "0" if x == 0.0 else repr(x)


def approx(x) -> str:
    x = float(x)
    if abs(x) < 1e-12:
        return "0"
    return f"{x:.10g}"


def pose_exact(xyz, rpy, relative_to) -> str:
    values = " ".join(exact(v) for v in (*xyz, *rpy))
    return f'<pose relative_to="{relative_to}">{values}</pose>'


def pose_approx(xyz, rpy) -> str:
    return "<pose>" + " ".join(approx(v) for v in (*xyz, *rpy)) + "</pose>"



def cylinder_inertia(mass, radius, length):
    """Principal moments (Ixx = Iyy, Izz) of a uniform solid cylinder along z."""
    transverse = mass * (3.0 * radius * radius + length * length) / 12.0
    axial = 0.5 * mass * radius * radius
    return transverse, transverse, axial


def box_inertia(mass, size):
    """Principal moments of a uniform solid box (sizes along x, y, z)."""
    x, y, z = size
    return mass * (y * y + z * z) / 12.0, mass * (x * x + z * z) / 12.0, mass * (x * x + y * y) / 12.0


def inertial_xml(mass, centre, moments, note, rpy=(0, 0, 0)):
    """<inertial> lines: principal moments (ixx, iyy, izz) about axes turned by rpy."""
    ixx, iyy, izz = moments
    return [
        "      <inertial>",
        f"        <!-- {note} -->",
        f"        {pose_approx(centre, rpy)}",
        f"        <mass>{approx(mass)}</mass>",
        "        <inertia>",
        f"          <ixx>{approx(ixx)}</ixx><ixy>0</ixy><ixz>0</ixz>",
        f"          <iyy>{approx(iyy)}</iyy><iyz>0</iyz>",
        f"          <izz>{approx(izz)}</izz>",
        "        </inertia>",
        "      </inertial>",
    ]


def shape_xml(name, centre, rpy, geometry, colour):
    """A visual and a collision of one primitive ``geometry`` at ``centre``/``rpy``."""
    pose = pose_approx(centre, rpy)
    return [
        f'      <visual name="{name}_visual">',
        f"        {pose}",
        f"        <geometry>{geometry}</geometry>",
        f"        <material><diffuse>{colour}</diffuse></material>",
        "      </visual>",
        f'      <collision name="{name}_collision">',
        f"        {pose}",
        f"        <geometry>{geometry}</geometry>",
        "      </collision>",
    ]


def box(size):
    return "<box><size>" + " ".join(approx(v) for v in size) + "</size></box>"


def cylinder(radius, length):
    return f"<cylinder><radius>{approx(radius)}</radius><length>{approx(length)}</length></cylinder>"
