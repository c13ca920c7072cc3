"""Kinova Jaco2 (j2s7s300) kinematics: DH forward kinematics, geometric Jacobian,
closed-form swivel-angle IK over all eight branches, and the swivel angle of best
modified manipulability (paper sec. 3.1-3.2, eq. 21-26; its ref. [27]).

All functions are batched over leading axes and use numpy only. Frames follow the
Kinova DH convention of docs/frames.md: {R} is the arm base frame b, DH frame 0 is
{R} turned by pi about x, and the end effector {E} is DH frame 7.

The IK, derived here from the geometry
---------------------------------------
Joints 1-2-3 meet at the shoulder S and joints 5-6-7 at the wrist W, so W follows
from the target alone: ``W = p_RE + d7 z_E``. Joint 4 sets the distance |SW|:
``|SW|^2 = d3^2 + d4^2 + d5^2 - 2 d3 d5 cos q4`` (the elbow offset e2 = -d4 runs
along the axis of joint 4, so it enters only as d4^2). Hence cos q4 is known and
q4 has two values, the *elbow* branch. The elbow point (origin of DH frame 3, at
|d3| from S and sqrt(d4^2 + d5^2) from W) lies on a circle about the line SW; the
swivel angle phi picks a point of it, with the authors' reference: u = x_R made
normal to n = SW/|SW|, v = n x u, elbow = c + r (cos phi u + sin phi v).
Given the elbow, each remaining joint is the angle that turns the next axis into
place, measured in the frame the previous joints actually produced, so rounding
never accumulates: q1, q2 point the upper arm at the elbow (two *shoulder*
branches), q3 turns the offset elbow axis so that the forearm reaches W, q4 points
the forearm at W, q5, q6 align joint 7's axis with z_E (two *wrist* branches) and
q7 turns x_7 onto x_E. The second shoulder branch is (q1 + pi, -q2, q3 + pi) and
the second wrist branch (q5 + pi, -q6, q7 + pi): the same links, turned about
their own axes.

Singular families, handled without division by a vanishing quantity:
- wrist straight (sin q6 = 0): q5 and q7 turn about one line; q5 = 0 (pi on the
  flipped wrist) and q7 takes the whole rotation;
- elbow on the axis of joint 1 (sin q2 = 0): q1 = 0 (pi) and q3 takes it;
- arm stretched (q4 = pi) and the edge of the workspace: the elbow branches meet;
  a wrist centre beyond the reach (or inside the inner reach) by less than
  REACH_TOLERANCE is moved onto it, so such a pose is solved to that tolerance;
- shoulder-wrist line along x_R, where the authors' reference u is undefined: u is
  built without cancellation and only an exactly parallel line (|n_y|, |n_z| below
  1e-12) switches to the reference y_R.

Branch index: ``4 * shoulder + 2 * elbow + wrist``, each bit 0 for the primary
branch (q2 in [0, pi], q4 in [0, pi], q6 in [0, pi] before the limits' interval is
applied). Branch 0 is the one the authors' code returns.
"""

import dataclasses
import functools
import math

import numpy as np

from agriq_drake.kinematics import _checks, _ops
from agriq_drake.kinematics import manipulability as _manip

TWO_PI = 2.0 * math.pi
# |SW| may exceed the reach by this much (rounding of a pose that FK produced) and
# still be solved, at the edge.
REACH_TOLERANCE = 1e-10  # m
# Below this the sine of q2 or q6 is taken as zero (singular family).
SINGULAR_TOLERANCE = 1e-12
ORTHONORMAL_TOLERANCE = 1e-6
BRANCH_COUNT = 8
_ELBOW_OF_BRANCH = np.array([(b >> 1) & 1 for b in range(BRANCH_COUNT)])
# Branch b from its primary-shoulder, primary-wrist solution: q_b = q * SIGN + OFFSET.
# The shoulder flip is (q1 + pi, -q2, q3 + pi), the wrist flip (q5 + pi, -q6, q7 + pi).
_BRANCH_SIGN = np.ones((BRANCH_COUNT, 7))
_BRANCH_OFFSET = np.zeros((BRANCH_COUNT, 7))
for _b in range(BRANCH_COUNT):
    if _b >> 2:
        _BRANCH_SIGN[_b, 1] = -1.0
        _BRANCH_OFFSET[_b, [0, 2]] = math.pi
    if _b & 1:
        _BRANCH_SIGN[_b, 5] = -1.0
        _BRANCH_OFFSET[_b, [4, 6]] = math.pi
del _b
_INV_TWO_PI = 1.0 / TWO_PI
# With limits symmetric about pi, branches 0 (elbow +) and 2 (elbow -) stand for
# all eight: the flips keep validity and c_mod.
_DISTINCT_BRANCHES = np.array([0, 2])
# Batches are solved in blocks of this many poses (measured fastest on 2 cores).
BLOCK_POSES = 2048
BEST_BLOCK_POSES = 256
# best_swivel_ik sampling: coarse grid, then nested zoom grids.
BEST_GRID = 48
BEST_LOCAL_MAXIMA = 2
# Segment ends are sampled this far inside the analytic boundary, rad.
_END_INSET = 1e-9
# (stages, points per stage) of the zoom; odd counts keep the centre. One pose is
# bound by numpy's per-call cost (few large stages), a batch by arithmetic.
BEST_ZOOM_SINGLE = (4, 33)
BEST_ZOOM_BATCH = (11, 7)
_BEST_GRID_ANGLES = np.arange(BEST_GRID) * (TWO_PI / BEST_GRID)
# sin q4 of the primary (+) and the second (-) elbow branch.
_ELBOW_SIGNS = np.array([1.0, -1.0])

REACHABLE = 0
TOO_FAR = 1
TOO_CLOSE = 2
JOINT_LIMITS = 3
REASONS = {
    REACHABLE: "reachable",
    TOO_FAR: "too far: the wrist centre is beyond the arm's reach",
    TOO_CLOSE: "too close: the wrist centre is inside the arm's inner reach",
    JOINT_LIMITS: "orientation infeasible within the joint limits",
}


# ----------------------------------------------------------------------------------
# Input validation (public boundary only).

def check_joint_positions(q, name="q"):
    """Return q as a float array of shape (..., 7), or raise ValueError."""
    return _checks.check_vectors(q, name, 7, "joint positions")


def check_pose(X, name="X_RE"):
    """Return X as a float array of shape (..., 4, 4) holding rigid transforms.

    Raises ValueError naming ``name``, what was expected and what was received:
    wrong shape, a NaN or Inf, a last row other than (0, 0, 0, 1), or a rotation
    block that is not orthonormal within ORTHONORMAL_TOLERANCE with det +1.
    """
    try:
        X = np.asarray(X, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a numeric array of shape (..., 4, 4), received {X!r}") from None
    if X.ndim < 2 or X.shape[-2:] != (4, 4):
        raise ValueError(f"{name}: expected shape (..., 4, 4), received shape {X.shape}")
    if X.ndim == 2:
        _check_one_pose(X, name)
        return X
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name}: expected finite entries, received {_checks.first_bad(X)}")
    last_row_error = np.abs(X[..., 3, :] - (0.0, 0.0, 0.0, 1.0)).max(axis=-1)
    if np.any(last_row_error != 0.0):
        index = np.unravel_index(np.argmax(last_row_error), last_row_error.shape)
        _raise_last_row(name, X[index][3].tolist(), index)
    R = X[..., :3, :3]
    error = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(-1, -2))
    determinant = np.sum(R[..., 0, :] * _cross(R[..., 1, :], R[..., 2, :]), axis=-1)
    bad = (error > ORTHONORMAL_TOLERANCE) | (determinant < 0.0)
    if np.any(bad):
        index = np.unravel_index(np.argmax(np.where(bad, error + 1.0, 0.0)), bad.shape)
        _raise_rotation(name, float(error[index]), float(determinant[index]), index)
    return X


def _check_one_pose(X, name):
    """check_pose for one 4 x 4 pose, on Python floats (a few microseconds)."""
    r = X.tolist()
    for row in r:
        for x in row:
            if not math.isfinite(x):
                raise ValueError(f"{name}: expected finite entries, received {_checks.first_bad(X)}")
    if r[3] != [0.0, 0.0, 0.0, 1.0]:
        _raise_last_row(name, r[3], ())
    a, b, c = r[0][:3], r[1][:3], r[2][:3]
    error = max(abs(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] - 1.0),
                abs(b[0] * b[0] + b[1] * b[1] + b[2] * b[2] - 1.0),
                abs(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - 1.0),
                abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]),
                abs(a[0] * c[0] + a[1] * c[1] + a[2] * c[2]),
                abs(b[0] * c[0] + b[1] * c[1] + b[2] * c[2]))
    determinant = _dot3(a, _cross3(b, c))
    if error > ORTHONORMAL_TOLERANCE or determinant < 0.0:
        _raise_rotation(name, error, determinant, ())


def _at(index):
    return f" at index {tuple(int(i) for i in index)}" if len(index) else ""


def _raise_last_row(name, row, index):
    raise ValueError(f"{name}: expected last row (0, 0, 0, 1), received {row}{_at(index)}")


def _raise_rotation(name, error, determinant, index):
    raise ValueError(f"{name}: expected a rotation (R R^T = I within {ORTHONORMAL_TOLERANCE:g}, det +1), "
                     f"received |R R^T - I| = {error:.3g}, det = {determinant:.3g}{_at(index)}")


def _check_ik_arguments(X_RE, variant, alpha):
    """Validate the common IK arguments; returns the pose array and alpha."""
    X_RE = check_pose(X_RE)
    _manip.check_variant(variant)
    return X_RE, _manip._check_alpha(alpha)


def _check_swivel(swivel, batch_shape):
    if batch_shape == () and isinstance(swivel, (float, int)) and not isinstance(swivel, bool):
        if not math.isfinite(swivel):
            raise ValueError(f"swivel: expected a finite angle, received {swivel!r}")
        return np.float64(swivel)
    try:
        swivel = np.asarray(swivel, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"swivel: expected a number or an array broadcastable to {batch_shape}, "
                         f"received {swivel!r}") from None
    if not np.all(np.isfinite(swivel)):
        raise ValueError(f"swivel: expected finite angles, received {_checks.first_bad(swivel)}")
    try:
        return np.broadcast_to(swivel, batch_shape)
    except ValueError:
        raise ValueError(f"swivel: expected a shape broadcastable to {batch_shape}, "
                         f"received shape {swivel.shape}") from None


# ----------------------------------------------------------------------------------
# Vector helpers: (..., 3) arrays for FK, 3-tuples of components for the IK core.

def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross3(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _next_axes(x, y, z, c, s):
    """Axes of DH frame i from those of frame i-1, for alpha_i = -pi/2, a_i = 0."""
    return ((c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2]),
            (-z[0], -z[1], -z[2]),
            (c * y[0] - s * x[0], c * y[1] - s * x[1], c * y[2] - s * x[2]))


class _Geometry:
    """Per-pose quantities of the IK (components: floats or arrays)."""

    __slots__ = ("p", "z_E", "x_E", "W", "n", "u", "v", "ca", "sa", "cos_q4", "reason")

    def __init__(self, p, z_E, x_E, W, n, u, v, ca, sa, cos_q4, reason):
        self.p, self.z_E, self.x_E, self.W, self.n, self.u, self.v = p, z_E, x_E, W, n, u, v
        self.ca, self.sa, self.cos_q4, self.reason = ca, sa, cos_q4, reason

    def take(self, index):
        """The geometry of the poses ``index`` (arrays only)."""
        vectors = [tuple(c[index] for c in getattr(self, k)) for k in ("p", "z_E", "x_E", "W", "n", "u", "v")]
        return _Geometry(*vectors, self.ca[index], self.sa[index], self.cos_q4[index], self.reason[index])

    def expand(self, count):
        """The same geometry with ``count`` unit axes after the batch axes."""
        def grow(x):
            return np.reshape(x, np.shape(x) + (1,) * count)
        vectors = [tuple(grow(c) for c in getattr(self, k)) for k in ("p", "z_E", "x_E", "W", "n", "u", "v")]
        return _Geometry(*vectors, grow(self.ca), grow(self.sa), grow(self.cos_q4), grow(self.reason))


def _take_branches(columns, shape):
    """Jacobian columns of the 2 elbow solutions (components broadcastable to
    ``shape`` = (..., 2)) spread to the 8 branches."""
    return tuple(tuple(np.broadcast_to(c, shape)[..., _ELBOW_OF_BRANCH] if np.ndim(c) else c for c in col)
                 for col in columns)


def _in_blocks(solve_block, X, phi, batch, block):
    """Run ``solve_block`` over blocks of ``block`` poses (keeps temporaries in
    cache) and join the results, reshaped to the batch shape."""
    parts = []
    for start in range(0, X.shape[0], block):
        stop = start + block
        parts.append(solve_block(X[start:stop]) if phi is None else solve_block(X[start:stop], phi[start:stop]))
    fields = {}
    for field in dataclasses.fields(parts[0]):
        joined = np.concatenate([getattr(part, field.name) for part in parts], axis=0)
        fields[field.name] = joined.reshape(batch + joined.shape[1:])
    return type(parts[0])(**fields)


def _sinusoid_roots(A, B, C, bounds):
    """Angles in [0, 2 pi) where A + B cos phi + C sin phi equals each bound.

    A, B, C broadcast to (..., 8, 1); bounds (8, 2). Returns (..., 8, 2, 2): two
    roots per bound, or 0 twice where there is none (a harmless extra cut).
    """
    A, B, C = A[..., None], B[..., None], C[..., None]
    amplitude = np.sqrt(B * B + C * C)
    safe = np.where(amplitude > 0.0, amplitude, 1.0)
    ratio = (bounds[..., None] - A) / safe
    has = (amplitude > 0.0) & (np.abs(ratio) <= 1.0)
    phase = np.arctan2(C, B)
    spread = np.arccos(np.clip(ratio, -1.0, 1.0))
    roots = np.concatenate(np.broadcast_arrays(phase - spread, phase + spread), axis=-1)
    return np.where(has, np.mod(roots, TWO_PI), 0.0)


@dataclasses.dataclass
class SwivelIkResult:
    """Every branch of the swivel IK at one swivel angle per pose.

    Attributes
    ----------
    q : ndarray, shape (..., 8, 7)
        Joint positions per branch (rad); limited joints in their limits'
        interval, continuous ones in [0, 2 pi). Zero where the pose is unreachable.
    valid : ndarray of bool, shape (..., 8)
        Reachable and within every joint limit.
    c_mod : ndarray, shape (..., 8)
        Modified manipulability (eq. 26); 0 where not valid.
    swivel : ndarray, shape (...)
    reason : ndarray of int, shape (...)
        REACHABLE, TOO_FAR, TOO_CLOSE or JOINT_LIMITS (no valid branch).
    """

    q: np.ndarray
    valid: np.ndarray
    c_mod: np.ndarray
    swivel: np.ndarray
    reason: np.ndarray

    def reason_text(self, index=()):
        return REASONS[int(self.reason[index])]


@dataclasses.dataclass
class BestSwivelResult:
    """The IK solution of highest c_mod over all branches and swivel angles.

    Attributes
    ----------
    q : ndarray, shape (..., 7)
    swivel : ndarray, shape (...)
    branch : ndarray of int, shape (...)
        Branch index (module docstring); -1 when there is no solution.
    c_mod : ndarray, shape (...)
    success : ndarray of bool, shape (...)
    reason : ndarray of int, shape (...)
    swivel_breaks : ndarray, shape (..., 8, 10)
        Sorted angles in [0, 2 pi] cutting the circle into 9 segments per branch.
    swivel_segment_valid : ndarray of bool, shape (..., 8, 9)
        Whether the branch is within all joint limits on each segment. The
        feasible swivel set is exact (analytic); see :meth:`feasible_intervals`.
    """

    q: np.ndarray
    swivel: np.ndarray
    branch: np.ndarray
    c_mod: np.ndarray
    success: np.ndarray
    reason: np.ndarray
    swivel_breaks: np.ndarray
    swivel_segment_valid: np.ndarray

    def reason_text(self, index=()):
        return REASONS[int(self.reason[index])]

    def feasible_intervals(self, branch, index=()):
        """Feasible swivel intervals [(start, end), ...] of one branch, in [0, 2 pi].

        An interval that wraps through 0 is returned as two pieces, one ending at
        2 pi and one starting at 0.
        """
        breaks = self.swivel_breaks[index][branch]
        valid = self.swivel_segment_valid[index][branch]
        intervals = []
        for k in range(valid.shape[0]):
            if not valid[k] or breaks[k + 1] <= breaks[k]:
                continue
            if intervals and intervals[-1][1] >= breaks[k]:
                intervals[-1] = (intervals[-1][0], float(breaks[k + 1]))
            else:
                intervals.append((float(breaks[k]), float(breaks[k + 1])))
        return intervals


class Jaco2Model:
    """Kinematics of one Jaco2 described by a :class:`~agriq_drake.params.Jaco2Parameters`."""

    def __init__(self, params):
        L = params.lengths
        # Kinova DH table (docs/frames.md): a = 0, alpha = -pi/2 except -pi last.
        self.d = np.array([-L.D1, 0.0, -(L.D2 + L.D3), -L.e2, -(L.D4 + L.D5), 0.0, -(L.D6 + L.D7)])
        self.alpha = np.array([-math.pi / 2] * 6 + [-math.pi])
        lower, upper = params.position_limits_rad()
        self.lower = np.array(lower)
        self.upper = np.array(upper)
        self.limited = np.isfinite(self.lower)
        self.speed_limits = np.array(params.speed_limits_rad_per_s())
        d1, _, d3, d4, d5, _, d7 = self.d
        self.shoulder = np.array([0.0, 0.0, -d1])  # origin of DH frame 1 in {R}
        self.upper_arm = -d3  # |S - elbow|, m
        self.forearm_sq = d4 * d4 + d5 * d5  # |elbow - W|^2
        base = d3 * d3 + self.forearm_sq
        self.reach_max = math.sqrt(base + 2.0 * d3 * d5)
        self.reach_min = math.sqrt(max(base - 2.0 * d3 * d5, 0.0))
        # The shoulder and wrist flips map q -> 2 pi - q on joints 2 and 6; when
        # their limits are symmetric about pi, a flip keeps validity and c_mod.
        self.flip_symmetric = all(
            (not self.limited[j]) or abs(self.lower[j] + self.upper[j] - TWO_PI) < 1e-12 for j in (1, 5))
        # q1..q7 wrapped into [offset, offset + 2 pi): the lower limit, or 0.
        self._wrap_offset = np.where(self.limited, self.lower, 0.0)
        self._lower_list = self.lower.tolist()
        self._upper_list = self.upper.tolist()
        self._offset_list = self._wrap_offset.tolist()
        self._limited_list = [j for j in range(7) if self.limited[j]]
        # Per branch, the interval of cos q2 and of cos q6 inside the limits.
        self._cos_bounds_2 = np.array([self._cos_bounds(1, b >> 2) for b in range(BRANCH_COUNT)])
        self._cos_bounds_6 = np.array([self._cos_bounds(5, b & 1) for b in range(BRANCH_COUNT)])

    # ------------------------------------------------------------------------------
    # Forward kinematics and Jacobian.

    def _frames(self, q):
        """Rotations (..., 8, 3, 3) and origins (..., 8, 3) of DH frames 0..7 in {R}."""
        c = np.cos(q)
        s = np.sin(q)
        ca = np.cos(self.alpha)
        sa = np.sin(self.alpha)
        shape = q.shape[:-1]
        R = np.empty(shape + (8, 3, 3))
        p = np.empty(shape + (8, 3))
        R[..., 0, :, :] = np.diag([1.0, -1.0, -1.0])  # X_b0: rotation pi about x
        p[..., 0, :] = 0.0
        for i in range(7):
            local = np.zeros(shape + (3, 3))
            local[..., 0, 0] = c[..., i]
            local[..., 0, 1] = -s[..., i] * ca[i]
            local[..., 0, 2] = s[..., i] * sa[i]
            local[..., 1, 0] = s[..., i]
            local[..., 1, 1] = c[..., i] * ca[i]
            local[..., 1, 2] = -c[..., i] * sa[i]
            local[..., 2, 1] = sa[i]
            local[..., 2, 2] = ca[i]
            R[..., i + 1, :, :] = R[..., i, :, :] @ local
            p[..., i + 1, :] = p[..., i, :] + self.d[i] * R[..., i, :, 2]
        return R, p

    def forward_kinematics(self, q):
        """X_RE of DH frame 7 in {R}.

        Parameters
        ----------
        q : array-like, shape (..., 7)
            Raw Kinova joint angles, rad.

        Returns
        -------
        X_RE : ndarray, shape (..., 4, 4)

        Examples
        --------
        The candle pose puts the tip 1.2604 m above the base:

        >>> X = forward_kinematics(np.radians([0, 180, 0, 180, 0, 180, 0]))
        >>> round(float(X[2, 3]), 4)
        1.2604
        """
        q = check_joint_positions(q)
        R, p = self._frames(q)
        X = np.zeros(q.shape[:-1] + (4, 4))
        X[..., :3, :3] = R[..., 7, :, :]
        X[..., :3, 3] = p[..., 7, :]
        X[..., 3, 3] = 1.0
        return X

    def geometric_jacobian(self, q):
        """Geometric Jacobian of DH frame 7, expressed in {R}.

        Returns
        -------
        J : ndarray, shape (..., 6, 7)
            Rows [linear velocity of the frame-7 origin; angular velocity].
        """
        q = check_joint_positions(q)
        R, p = self._frames(q)
        axes = R[..., :7, :, 2]
        linear = _cross(axes, p[..., 7:8, :] - p[..., :7, :])
        return np.swapaxes(np.concatenate([linear, axes], axis=-1), -1, -2)

    # ------------------------------------------------------------------------------
    # Swivel IK. The core (_geometry, _solve, _c_mod) works on vector components
    # and runs on Python floats for one pose (ops.FLOAT) or on arrays (ops.ARRAY).

    def _geometry(self, ops, p, z_E, x_E):
        """Quantities of a pose that do not depend on the swivel angle."""
        d7, Sz = self.d[6], self.shoulder[2]
        W = (p[0] + d7 * z_E[0], p[1] + d7 * z_E[1], p[2] + d7 * z_E[2])
        SW = (W[0], W[1], W[2] - Sz)
        distance_sq = SW[0] * SW[0] + SW[1] * SW[1] + SW[2] * SW[2]
        distance = ops.sqrt(distance_sq)
        reason = ops.select(distance > self.reach_max + REACH_TOLERANCE, TOO_FAR,
                            ops.select(distance < self.reach_min - REACH_TOLERANCE, TOO_CLOSE, REACHABLE))
        positive = distance > 0.0
        safe = ops.select(positive, distance, 1.0)
        n = (SW[0] / safe, SW[1] / safe, ops.select(positive, SW[2] / safe, 1.0))
        # A wrist centre outside the reach by less than REACH_TOLERANCE (a pose that
        # FK itself produced at the edge) is moved onto the reach along n, so the
        # solution is exact for a pose within that tolerance of the target.
        clipped = ops.clip(distance, self.reach_min, self.reach_max)
        moved = clipped != distance
        W = (ops.select(moved, clipped * n[0], W[0]), ops.select(moved, clipped * n[1], W[1]),
             ops.select(moved, Sz + clipped * n[2], W[2]))
        p = (ops.select(moved, W[0] - d7 * z_E[0], p[0]), ops.select(moved, W[1] - d7 * z_E[1], p[1]),
             ops.select(moved, W[2] - d7 * z_E[2], p[2]))
        distance_sq = ops.select(moved, clipped * clipped, distance_sq)
        safe = ops.select(moved, clipped, safe)
        d3, d5, U = self.d[2], self.d[4], self.upper_arm
        cos_q4 = ops.clip((d3 * d3 + self.forearm_sq - distance_sq) / (2.0 * d3 * d5), -1.0, 1.0)
        ca = ops.clip((U * U + distance_sq - self.forearm_sq) / (2.0 * U * safe), -1.0, 1.0)
        sa = ops.sqrt(ops.nonnegative(1.0 - ca * ca))
        # u = x_R made normal to n, written with no difference of near-equal
        # numbers: |x - (x.n) n| = sqrt(n_y^2 + n_z^2) =: rho.
        rho = ops.sqrt(n[1] * n[1] + n[2] * n[2])
        use_x = rho > SINGULAR_TOLERANCE
        rho_x = ops.select(use_x, rho, 1.0)
        rho_y = ops.sqrt(n[0] * n[0] + n[2] * n[2])
        rho_y = ops.select(rho_y > 0.0, rho_y, 1.0)
        u = (ops.select(use_x, rho, -n[1] * n[0] / rho_y),
             ops.select(use_x, -n[0] * n[1] / rho_x, rho_y),
             ops.select(use_x, -n[0] * n[2] / rho_x, -n[1] * n[2] / rho_y))
        v = _cross3(n, u)
        return _Geometry(p, z_E, x_E, W, n, u, v, ca, sa, cos_q4, reason)

    def _solve(self, ops, g, cos_phi, sin_phi, elbow_sign, jacobian=False, forearm_only=False, with_q7=True):
        """The primary-shoulder, primary-wrist branch for one elbow sign.

        Returns q as a 7-tuple and, with ``jacobian``, the linear and angular
        Jacobian columns as 7-tuples of 3-tuples; with ``forearm_only``, just q4
        and the forearm axis z4. ``with_q7=False`` skips q7 (returned as 0), which
        neither the Jacobian nor the limits need.
        """
        _, _, d3, d4, d5, _, _ = self.d
        Sz = self.shoulder[2]
        n, u, v, ca, sa = g.n, g.u, g.v, g.ca, g.sa
        # Unit vector shoulder -> elbow; z2 = -e, whose frame-0 coordinates are
        # (gx, gy, gz) = (-e_x, e_y, e_z) since (x0, y0, z0) = (x_R, -y_R, -z_R).
        ec, es = sa * cos_phi, sa * sin_phi
        gx = -(ca * n[0] + ec * u[0] + es * v[0])
        gy = ca * n[1] + ec * u[1] + es * v[1]
        gz = ca * n[2] + ec * u[2] + es * v[2]
        rho2 = ops.sqrt(gx * gx + gy * gy)
        q1 = ops.select(rho2 > SINGULAR_TOLERANCE, ops.atan2(-gy, -gx), 0.0)
        q2 = ops.atan2(rho2, -gz)
        c1, s1, c2, s2 = ops.cos(q1), ops.sin(q1), ops.cos(q2), ops.sin(q2)
        z1 = (-s1, -c1, 0.0)
        x2 = (c2 * c1, -c2 * s1, s2)
        y2 = (s1, c1, 0.0)
        z2 = (-s2 * c1, s2 * s1, c2)
        o3 = (d3 * z2[0], d3 * z2[1], Sz + d3 * z2[2])
        W = g.W
        r3 = (W[0] - o3[0], W[1] - o3[1], W[2] - o3[2])
        sin_q4 = elbow_sign * ops.sqrt(ops.nonnegative(1.0 - g.cos_q4 * g.cos_q4))
        q3 = ops.atan2(_dot3(r3, y2), _dot3(r3, x2)) - ops.atan2(d4, -d5 * sin_q4)
        x3, y3, z3 = _next_axes(x2, y2, z2, ops.cos(q3), ops.sin(q3))
        o4 = (o3[0] + d4 * z3[0], o3[1] + d4 * z3[1], o3[2] + d4 * z3[2])
        inv_d5 = 1.0 / d5
        t = ((W[0] - o4[0]) * inv_d5, (W[1] - o4[1]) * inv_d5, (W[2] - o4[2]) * inv_d5)
        q4 = ops.atan2(-_dot3(t, x3), _dot3(t, y3))
        x4, y4, z4 = _next_axes(x3, y3, z3, ops.cos(q4), ops.sin(q4))
        if forearm_only:
            return q4, z4
        z_E = g.z_E
        hx, hy, hz = -_dot3(z_E, x4), -_dot3(z_E, y4), -_dot3(z_E, z4)  # z6 = -z_E in frame 4
        rho6 = ops.sqrt(hx * hx + hy * hy)
        q5 = ops.select(rho6 > SINGULAR_TOLERANCE, ops.atan2(-hy, -hx), 0.0)
        q6 = ops.atan2(rho6, -hz)
        x5, y5, z5 = _next_axes(x4, y4, z4, ops.cos(q5), ops.sin(q5))
        if with_q7:
            x6, y6, z6 = _next_axes(x5, y5, z5, ops.cos(q6), ops.sin(q6))
            q7 = ops.atan2(_dot3(g.x_E, y6), _dot3(g.x_E, x6))
        else:
            z6, q7 = (-z_E[0], -z_E[1], -z_E[2]), 0.0  # z6 = -z_E by construction
        q = (q1, q2, q3, q4, q5, q6, q7)
        if not jacobian:
            return q
        # Columns z_j x (tip - o_j) and z_j, j = 0..6; z0 = -z_R, o0 = 0,
        # o1 = o2 = S, o5 = o6 = W; the last linear column vanishes (tip on z6).
        p = g.p
        r_S = (p[0], p[1], p[2] - Sz)
        r_W = (p[0] - W[0], p[1] - W[1], p[2] - W[2])
        linear = ((p[1], -p[0], 0.0), _cross3(z1, r_S), _cross3(z2, r_S),
                  _cross3(z3, (p[0] - o3[0], p[1] - o3[1], p[2] - o3[2])),
                  _cross3(z4, (p[0] - o4[0], p[1] - o4[1], p[2] - o4[2])),
                  _cross3(z5, r_W), (0.0, 0.0, 0.0))
        angular = ((0.0, 0.0, -1.0), z1, z2, z3, z4, z5, z6)
        return q, linear, angular

    def _c_mod(self, ops, penalty, linear, angular, variant):
        """c_mod from Jacobian columns and per-joint penalties (floats or arrays).

        Negating a column (what a shoulder or wrist flip does) leaves the Gram
        matrix J J^T unchanged, so the flipped branches need only their penalties.
        """
        if variant == "authors_code":
            w = [pj * pj for pj in penalty]
            G = [0.0] * 6  # a00, a11, a22, a01, a02, a12
            for j in range(6):  # the 7th linear column is zero
                lx, ly, lz = linear[j]
                wj = w[j]
                wx, wy = wj * lx, wj * ly
                G[0] = G[0] + wx * lx
                G[1] = G[1] + wy * ly
                G[2] = G[2] + wj * lz * lz
                G[3] = G[3] + wx * ly
                G[4] = G[4] + wx * lz
                G[5] = G[5] + wy * lz
            return _manip.inverse_condition_sym3(ops, *G)
        entries = [linear[j][r] * penalty[j] for r in range(3) for j in range(7)]
        entries += [angular[j][r] * penalty[j] for r in range(3) for j in range(7)]
        entries = np.broadcast_arrays(*entries)
        J = np.stack(entries, axis=-1).reshape(entries[0].shape + (6, 7))
        c = _manip._inverse_condition(J)
        return float(c) if ops is _ops.FLOAT else c

    def _penalties(self, ops, q, alpha, variant):
        return [_manip.penalty_of(ops, q[j], self.lower[j], self.upper[j], alpha, variant)
                if self.limited[j] else 1.0 for j in range(7)]

    def _wrap(self, q):
        """Limited joints into [lower, lower + 2 pi), continuous ones into [0, 2 pi)."""
        offset = self._wrap_offset
        w = q - TWO_PI * np.floor((q - offset) * (1.0 / TWO_PI))
        return np.where((w >= offset + TWO_PI) | (w < offset), offset, w)

    def _wrap_joint(self, x, j):
        offset = self._wrap_offset[j]
        w = x - TWO_PI * np.floor((x - offset) * (1.0 / TWO_PI))
        return np.where((w >= offset + TWO_PI) | (w < offset), offset, w)

    def _within_limits(self, q):
        return np.all((q >= self.lower) & (q <= self.upper), axis=-1)

    def _float_geometry(self, X):
        rows = X.tolist()
        return self._geometry(_ops.FLOAT, (rows[0][3], rows[1][3], rows[2][3]),
                              (rows[0][2], rows[1][2], rows[2][2]), (rows[0][0], rows[1][0], rows[2][0]))

    def _swivel_ik_from_geometry(self, g, phi, variant, alpha):
        """swivel_ik for one pose, on Python floats."""
        if g.reason != REACHABLE:
            return SwivelIkResult(q=np.zeros((8, 7)), valid=np.zeros(8, bool), c_mod=np.zeros(8),
                                  swivel=np.array(phi), reason=np.array(g.reason))
        cos_phi, sin_phi = math.cos(phi), math.sin(phi)
        lower, upper, offset = self._lower_list, self._upper_list, self._offset_list

        def wrapped(x, j):
            x -= TWO_PI * math.floor((x - offset[j]) * _INV_TWO_PI)
            return offset[j] if (x >= offset[j] + TWO_PI or x < offset[j]) else x

        def within(values, first_joint):
            for k, x in enumerate(values):
                j = first_joint + k
                if not lower[j] <= x <= upper[j]:
                    return False
            return True

        q_out, valid, c_mod = [None] * 8, [False] * 8, [0.0] * 8
        for elbow, sign in enumerate((1.0, -1.0)):
            q, linear, angular = self._solve(_ops.FLOAT, g, cos_phi, sin_phi, sign, jacobian=True)
            # The flips act on joints 1-3 (shoulder) and 5-7 (wrist) only.
            shoulders = ([wrapped(q[0], 0), wrapped(q[1], 1), wrapped(q[2], 2)],
                         [wrapped(q[0] + math.pi, 0), wrapped(-q[1], 1), wrapped(q[2] + math.pi, 2)])
            wrists = ([wrapped(q[4], 4), wrapped(q[5], 5), wrapped(q[6], 6)],
                      [wrapped(q[4] + math.pi, 4), wrapped(-q[5], 5), wrapped(q[6] + math.pi, 6)])
            elbow_q = wrapped(q[3], 3)
            if not lower[3] <= elbow_q <= upper[3]:
                for branch in (2 * elbow, 2 * elbow + 1, 4 + 2 * elbow, 5 + 2 * elbow):
                    q_out[branch] = shoulders[branch >> 2] + [elbow_q] + wrists[branch & 1]
                continue
            shoulder_ok = (within(shoulders[0], 0), within(shoulders[1], 0))
            wrist_ok = (within(wrists[0], 4), within(wrists[1], 4))
            c_shared = None
            for shoulder in (0, 1):
                for wrist in (0, 1):
                    branch = 4 * shoulder + 2 * elbow + wrist
                    q_b = shoulders[shoulder] + [elbow_q] + wrists[wrist]
                    q_out[branch] = q_b
                    valid[branch] = shoulder_ok[shoulder] and wrist_ok[wrist]
                    if not valid[branch]:
                        continue
                    if c_shared is None or not self.flip_symmetric:
                        c_shared = self._c_mod(_ops.FLOAT, self._penalties(_ops.FLOAT, q_b, alpha, variant),
                                               linear, angular, variant)
                    c_mod[branch] = c_shared
        reason = REACHABLE if any(valid) else JOINT_LIMITS
        return SwivelIkResult(q=np.array(q_out), valid=np.array(valid), c_mod=np.array(c_mod),
                              swivel=np.array(phi), reason=np.array(reason))

    def _array_geometry(self, X):
        return self._geometry(_ops.ARRAY, (X[..., 0, 3], X[..., 1, 3], X[..., 2, 3]),
                              (X[..., 0, 2], X[..., 1, 2], X[..., 2, 2]),
                              (X[..., 0, 0], X[..., 1, 0], X[..., 2, 0]))

    def _swivel_ik_block(self, X, phi, variant, alpha):
        """swivel_ik for a block of poses (N, 4, 4), swivel (N,), on arrays."""
        g = self._array_geometry(X).expand(1)
        phi = phi[:, None]
        q, linear, angular = self._solve(_ops.ARRAY, g, np.cos(phi), np.sin(phi), _ELBOW_SIGNS, jacobian=True)
        q_e = np.stack(np.broadcast_arrays(*q), axis=-1)  # (N, 2, 7)
        q8 = self._wrap(q_e[:, _ELBOW_OF_BRANCH, :] * _BRANCH_SIGN + _BRANCH_OFFSET)
        reachable = g.reason[:, 0] == REACHABLE
        valid = self._within_limits(q8) & reachable[:, None]
        if self.flip_symmetric:
            penalty = self._penalties(_ops.ARRAY, np.moveaxis(q8[:, [0, 2], :], -1, 0), alpha, variant)
            c_mod = self._c_mod(_ops.ARRAY, penalty, linear, angular, variant)[:, _ELBOW_OF_BRANCH]
        else:
            linear8 = _take_branches(linear, q_e.shape[:-1])
            angular8 = _take_branches(angular, q_e.shape[:-1])
            penalty = self._penalties(_ops.ARRAY, np.moveaxis(q8, -1, 0), alpha, variant)
            c_mod = self._c_mod(_ops.ARRAY, penalty, linear8, angular8, variant)
        c_mod = np.where(valid, c_mod, 0.0)
        q8 = np.where(reachable[:, None, None], q8, 0.0)
        reason = np.where(reachable & ~valid.any(axis=-1), JOINT_LIMITS, g.reason[:, 0])
        return SwivelIkResult(q=q8, valid=valid, c_mod=c_mod, swivel=np.array(phi[:, 0]), reason=reason)

    def swivel_ik(self, X_RE, swivel, *, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA):
        """All eight IK branches of each pose at the given swivel angle.

        Parameters
        ----------
        X_RE : array-like, shape (..., 4, 4)
            Target pose of DH frame 7 in {R}.
        swivel : float or array-like broadcastable to (...)
            Swivel angle, rad, defined as in the authors' code (module docstring).
        variant, alpha : see :mod:`agriq_drake.kinematics.manipulability`.

        Returns
        -------
        SwivelIkResult
        """
        X_RE, alpha = _check_ik_arguments(X_RE, variant, alpha)
        batch = X_RE.shape[:-2]
        phi = _check_swivel(swivel, batch)
        if batch == ():
            return self._swivel_ik_from_geometry(self._float_geometry(X_RE), float(phi), variant, alpha)
        return _in_blocks(lambda X, p: self._swivel_ik_block(X, p, variant, alpha),
                          X_RE.reshape(-1, 4, 4), phi.reshape(-1), batch, BLOCK_POSES)

    def swivel_angle(self, q):
        """Swivel angle (rad, in [0, 2 pi)) of a configuration, the inverse of the IK's phi."""
        q = check_joint_positions(q)
        R, p = self._frames(q)
        X = np.zeros(q.shape[:-1] + (4, 4))
        X[..., :3, :3] = R[..., 7, :, :]
        X[..., :3, 3] = p[..., 7, :]
        g = self._array_geometry(X)
        e = p[..., 3, :] - self.shoulder  # elbow point minus shoulder
        n, u, v = (np.stack(np.broadcast_arrays(*vec), axis=-1) for vec in (g.n, g.u, g.v))
        radial = e - np.sum(e * n, axis=-1)[..., None] * n
        return np.mod(np.arctan2(np.sum(radial * v, axis=-1), np.sum(radial * u, axis=-1)), TWO_PI)

    # ------------------------------------------------------------------------------
    # Feasible swivel set and best swivel.

    def _feasible_segments(self, g):
        """Analytic feasible swivel set of each of the 8 branches.

        Over the swivel circle cos q2 = -e_z(phi) and cos q6 = z_E . z4(phi) are
        sinusoids A + B cos phi + C sin phi (the arm turns rigidly about SW), and
        q4 does not change, so each joint limit cuts the circle at the roots of a
        sinusoid. ``g`` has batch shape (...). Returns breaks (..., 8, 10),
        segment validity (..., 8, 9) and the extremes of the two sinusoids
        (..., 8, 4).
        """
        n, u, v = g.n, g.u, g.v
        # Joint 2: cos q2 = -e_z = -(ca n_z + sa (u_z cos phi + v_z sin phi)).
        j2 = [np.asarray(x)[..., None, None] for x in (-g.ca * n[2], -g.sa * u[2], -g.sa * v[2])]
        # Joint 6: the forearm axis z4 at phi = 0 for each elbow, turned about n.
        ge = g.expand(1)
        q4, z4 = self._solve(_ops.ARRAY, ge, 1.0, 0.0, _ELBOW_SIGNS, forearm_only=True)  # (..., 2)
        nn, zE = ge.n, ge.z_E
        a6 = _dot3(z4, nn) * _dot3(zE, nn)
        j6 = [x[..., _ELBOW_OF_BRANCH, None] for x in (a6, _dot3(zE, z4) - a6, _dot3(zE, _cross3(nn, z4)))]
        q4 = self._wrap_joint(q4, 3)
        q4_ok = ((q4 >= self.lower[3]) & (q4 <= self.upper[3]))[..., _ELBOW_OF_BRANCH, None]  # (..., 8, 1)
        batch = q4_ok.shape[:-2]
        b2, b6 = self._cos_bounds_2, self._cos_bounds_6
        cuts = np.sort(np.concatenate(
            [np.zeros(batch + (BRANCH_COUNT, 1)),
             _sinusoid_roots(*j2, b2).reshape(batch + (BRANCH_COUNT, 4)),
             _sinusoid_roots(*j6, b6).reshape(batch + (BRANCH_COUNT, 4)),
             np.full(batch + (BRANCH_COUNT, 1), TWO_PI)], axis=-1), axis=-1)
        middle = 0.5 * (cuts[..., 1:] + cuts[..., :-1])  # (..., 8, 9)
        cm, sm = np.cos(middle), np.sin(middle)
        v2 = j2[0] + j2[1] * cm + j2[2] * sm
        v6 = j6[0] + j6[1] * cm + j6[2] * sm
        valid = ((v2 >= b2[:, :1]) & (v2 <= b2[:, 1:]) & (v6 >= b6[:, :1]) & (v6 <= b6[:, 1:]) & q4_ok
                 & (np.asarray(g.reason) == REACHABLE)[..., None, None])
        # Where q2 and q6 come closest to pi (the extremes of their sinusoids) the
        # arm passes nearest a shoulder or wrist singularity: c_mod can have a
        # narrow peak there, which the best-swivel search must not step over.
        phase2 = np.broadcast_to(np.arctan2(j2[2], j2[1])[..., 0], batch + (BRANCH_COUNT,))
        phase6 = np.arctan2(j6[2], j6[1])[..., 0]
        special = np.mod(np.stack([phase2, phase2 + math.pi, phase6, phase6 + math.pi], axis=-1), TWO_PI)
        return cuts, valid, special

    def _cos_bounds(self, j, flipped):
        """Interval of cos q_j that keeps joint j in its limits, q_j from the
        primary branch (in [0, pi]); the flipped branch has 2 pi - q_j."""
        lo, hi = (self.lower[j], self.upper[j]) if self.limited[j] else (0.0, TWO_PI)
        a, b = (TWO_PI - hi, TWO_PI - lo) if flipped else (lo, hi)
        a, b = max(a, 0.0), min(b, math.pi)
        if a > b:
            return (2.0, -2.0)  # empty
        return (math.cos(b), math.cos(a))

    def best_swivel_ik(self, X_RE, *, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA,
                       objective="c_mod"):
        """The solution of highest c_mod over all branches and feasible swivel angles.

        Each distinct branch is sampled at BEST_GRID swivel angles, the middle of
        every feasible segment and the angles nearest the shoulder and wrist
        singularities, and just inside both ends of every feasible segment; per
        branch its two best grid peaks, the best middle of a segment too narrow for
        the grid, the best near-singular sample and the best segment end (those on
        a valid sample) are refined by nested grids (BEST_ZOOM_SINGLE or
        BEST_ZOOM_BATCH) down to a bracket below 1e-6 rad. The maximum can lie on
        a segment's end: a penalty p_j -> 0 at a joint limit zeroes one column of
        seven, which need not make the Jacobian ill-conditioned.

        Parameters
        ----------
        X_RE : array-like, shape (..., 4, 4)
        variant, alpha : see :mod:`agriq_drake.kinematics.manipulability`.
        objective : "c_mod" (default) or "c"
            What is maximised: the joint-limit-penalised index of eq. 26, or the
            plain c = 1/kappa of eq. 21 (still within the joint limits; the
            result's ``c_mod`` field then holds c).

        Returns
        -------
        BestSwivelResult
        """
        X_RE, alpha = _check_ik_arguments(X_RE, variant, alpha)
        if objective not in ("c_mod", "c"):
            raise ValueError(f"objective: expected 'c_mod' or 'c', received {objective!r}")
        if objective == "c":
            alpha = math.inf  # the penalty's gradient vanishes: p_j = 1 inside the limits
        batch = X_RE.shape[:-2]
        if batch == ():
            return self._best_block(self._float_geometry(X_RE), (), variant, alpha)
        return _in_blocks(lambda X: self._best_block(self._array_geometry(X), X.shape[:1], variant, alpha),
                          X_RE.reshape(-1, 4, 4), None, batch, BEST_BLOCK_POSES)

    def _best_block(self, g, batch, variant, alpha):
        cuts, segment_valid, special = self._feasible_segments(g)
        feasible = segment_valid.any(axis=(-1, -2))
        if np.all(feasible):
            return self._best_search(g, batch, cuts, segment_valid, special, variant, alpha)
        # Poses with an empty feasible set (out of reach, or no orientation within
        # the limits) fail without a search; the others are searched together.
        reason = np.where(np.asarray(g.reason) == REACHABLE, JOINT_LIMITS, g.reason)
        result = BestSwivelResult(q=np.zeros(batch + (7,)), swivel=np.zeros(batch), branch=np.full(batch, -1),
                                  c_mod=np.zeros(batch), success=np.zeros(batch, bool), reason=reason,
                                  swivel_breaks=cuts, swivel_segment_valid=segment_valid)
        if batch and feasible.any():
            index = np.flatnonzero(feasible)
            found = self._best_search(g.take(index), index.shape, cuts[index], segment_valid[index],
                                      special[index], variant, alpha)
            for name in ("q", "swivel", "branch", "c_mod", "success", "reason"):
                getattr(result, name)[index] = getattr(found, name)
        return result

    def _best_search(self, g, batch, cuts, segment_valid, special, variant, alpha):
        branches = _DISTINCT_BRANCHES if self.flip_symmetric else np.arange(BRANCH_COUNT)
        gg = g.expand(2) if batch else g
        middles = 0.5 * (cuts[..., 1:] + cuts[..., :-1])[..., branches, :]  # (..., B, 9)
        # Just inside both ends of every segment: c_mod need not vanish at a joint
        # limit (one penalised column of seven leaves the rows well spanned), so the
        # maximum can sit on a segment's end.
        valid_segment = segment_valid[..., branches, :]
        width = (cuts[..., 1:] - cuts[..., :-1])[..., branches, :]
        ends = np.concatenate([cuts[..., :-1][..., branches, :] + _END_INSET,
                               cuts[..., 1:][..., branches, :] - _END_INSET], axis=-1)  # (..., B, 18)
        uniform = np.broadcast_to(_BEST_GRID_ANGLES, batch + (len(branches), BEST_GRID))
        phi = np.concatenate([uniform, middles, special[..., branches, :], ends], axis=-1)  # (..., B, K)
        score = self._score(gg, phi, branches, variant, alpha)
        # Candidate starts per branch: the best BEST_LOCAL_MAXIMA local maxima of
        # the uniform grid (two peaks can end within 1e-5 of each other), the best
        # middle of a segment too narrow for the grid (a wider one shows its peaks
        # on the grid), the best near-singular sample and the best segment end.
        uniform_score = score[..., :BEST_GRID]
        peak = ((uniform_score >= np.roll(uniform_score, 1, axis=-1))
                & (uniform_score >= np.roll(uniform_score, -1, axis=-1)))
        ranked = np.argsort(np.where(peak, -uniform_score, 1.0), axis=-1)[..., :BEST_LOCAL_MAXIMA]
        first_middle = BEST_GRID
        first_special = first_middle + middles.shape[-1]
        first_end = first_special + special.shape[-1]
        narrow = (width > 0.0) & (width < 2.0 * TWO_PI / BEST_GRID) & valid_segment
        middle_score = np.where(narrow, score[..., first_middle:first_special], 0.0)
        long_enough = np.concatenate([valid_segment & (width > 2.0 * _END_INSET)] * 2, axis=-1)
        end_score = np.where(long_enough, score[..., first_end:], 0.0)
        start = np.concatenate([ranked, first_middle + np.argmax(middle_score, axis=-1)[..., None],
                                first_special + np.argmax(score[..., first_special:first_end], axis=-1)[..., None],
                                first_end + np.argmax(end_score, axis=-1)[..., None]], axis=-1)
        center = np.take_along_axis(phi, start, axis=-1).reshape(batch + (-1,))  # (..., B * starts)
        value = np.take_along_axis(score, start, axis=-1)
        is_peak = np.take_along_axis(peak, ranked, axis=-1)
        has_middle = np.take_along_axis(middle_score, start[..., -3:-2] - first_middle, axis=-1) > 0.0
        has_end = np.take_along_axis(end_score, start[..., -1:] - first_end, axis=-1) > 0.0
        usable = np.concatenate([is_peak, has_middle, np.ones(has_middle.shape, bool), has_end], axis=-1)
        value = np.where(usable, value, 0.0).reshape(batch + (-1,))
        owner = np.broadcast_to(np.repeat(branches, start.shape[-1]), value.shape)
        # Every start with a valid sample is refined (ranking starts by their value
        # and refining only the best drops the true peak: measured on 2 of 300
        # poses, by up to 0.017); starts without one are dropped. The windows of
        # all poses are refined together as one flat list.
        keep = value > 0.0
        pose = np.nonzero(keep)[0] if batch else None
        center, value, owner = center[keep], value[keep], owner[keep]
        gw = g.take(pose).expand(1) if batch else g
        stages, points = BEST_ZOOM_BATCH if batch else BEST_ZOOM_SINGLE
        offsets = np.linspace(-1.0, 1.0, points)
        half = TWO_PI / BEST_GRID
        for _ in range(stages):
            trial = center[:, None] + half * offsets  # (windows, points)
            s = self._score(gw, trial, owner, variant, alpha)
            k = np.argmax(s, axis=-1)[:, None]
            found = np.take_along_axis(s, k, axis=-1)[:, 0]
            better = found > value
            center = np.where(better, np.take_along_axis(trial, k, axis=-1)[:, 0], center)
            value = np.where(better, found, value)
            half *= 2.0 / (points - 1)
        # Per pose the highest c_mod; among equal ones the lowest branch index.
        if batch:
            order = np.lexsort((owner, -value, pose))
            first = order[np.r_[True, pose[order][1:] != pose[order][:-1]]]
            swivel = np.zeros(batch)
            branch = np.zeros(batch, int)
            swivel[pose[first]] = np.mod(center[first], TWO_PI)
            branch[pose[first]] = owner[first]
        else:
            pick = np.lexsort((owner, -value))[0]
            swivel, branch = np.mod(center[pick], TWO_PI), owner[pick]
        reachable = np.asarray(g.reason) == REACHABLE
        # Final solution at the chosen swivel, all branches, then the chosen one.
        if batch:
            q8, valid8, c8 = self._branches_at(g, swivel, batch, variant, alpha)
        else:
            one = self._swivel_ik_from_geometry(g, float(swivel), variant, alpha)
            q8, valid8, c8 = one.q, one.valid, one.c_mod
        q = np.take_along_axis(q8, branch[..., None, None], axis=-2)[..., 0, :]
        ok = np.take_along_axis(valid8, branch[..., None], axis=-1)[..., 0] & reachable
        c_mod = np.take_along_axis(c8, branch[..., None], axis=-1)[..., 0]
        reason = np.where(reachable & ~ok, JOINT_LIMITS, np.asarray(g.reason))
        return BestSwivelResult(q=np.where(ok[..., None], q, 0.0), swivel=np.where(ok, swivel, 0.0),
                                branch=np.where(ok, branch, -1), c_mod=np.where(ok, c_mod, 0.0),
                                success=np.asarray(ok), reason=np.asarray(reason), swivel_breaks=cuts,
                                swivel_segment_valid=segment_valid)

    def _branches_at(self, g, swivel, batch, variant, alpha):
        """q8, valid8, c_mod8 at one swivel per pose (uses the branch scoring)."""
        gg = g.expand(2) if batch else g
        phi = np.broadcast_to(np.asarray(swivel)[..., None, None], batch + (BRANCH_COUNT, 1))
        q, valid, c = self._score(gg, phi, np.arange(BRANCH_COUNT), variant, alpha, full=True)
        return q[..., 0, :], valid[..., 0], c[..., 0]

    def _score(self, g, phi, branches, variant, alpha, full=False):
        """c_mod (0 where not valid) at swivel angles phi (..., K) of ``branches``,
        an integer array broadcastable to phi's shape without its last axis.

        With ``full`` also the wrapped q (..., K, 7) and validity; otherwise only
        the limited joints are wrapped, which is all c_mod and validity need.
        """
        elbow = _ELBOW_SIGNS[_ELBOW_OF_BRANCH[branches]][..., None]
        q, linear, angular = self._solve(_ops.ARRAY, g, np.cos(phi), np.sin(phi), elbow, jacobian=True,
                                         with_q7=full)
        reachable = np.asarray(g.reason) == REACHABLE
        sign, offset = _BRANCH_SIGN[branches], _BRANCH_OFFSET[branches]
        if full:
            q = np.stack(np.broadcast_arrays(*q), axis=-1)
            q = self._wrap(q * sign[..., None, :] + offset[..., None, :])
            valid = self._within_limits(q) & reachable
            penalty = self._penalties(_ops.ARRAY, np.moveaxis(q, -1, 0), alpha, variant)
        else:
            valid = reachable
            penalty = [1.0] * 7
            for j in self._limited_list:
                x = self._wrap_joint(q[j] * sign[..., j, None] + offset[..., j, None], j)
                valid = valid & (x >= self.lower[j]) & (x <= self.upper[j])
                penalty[j] = _manip.penalty_of(_ops.ARRAY, x, self.lower[j], self.upper[j], alpha, variant)
        c = np.where(valid, self._c_mod(_ops.ARRAY, penalty, linear, angular, variant), 0.0)
        if full:
            return np.where(reachable[..., None], q, 0.0), valid, c
        return c


@functools.lru_cache(maxsize=1)
def default_model():
    """The Jaco2 of ``models/agriq_parameters.yaml``, loaded once."""
    from agriq_drake.params import load_robot_parameters

    return Jaco2Model(load_robot_parameters().arm)


def forward_kinematics(q):
    """See :meth:`Jaco2Model.forward_kinematics` (default arm)."""
    return default_model().forward_kinematics(q)


def geometric_jacobian(q):
    """See :meth:`Jaco2Model.geometric_jacobian` (default arm)."""
    return default_model().geometric_jacobian(q)


def swivel_ik(X_RE, swivel, *, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA):
    """See :meth:`Jaco2Model.swivel_ik` (default arm)."""
    return default_model().swivel_ik(X_RE, swivel, variant=variant, alpha=alpha)


def best_swivel_ik(X_RE, *, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA, objective="c_mod"):
    """See :meth:`Jaco2Model.best_swivel_ik` (default arm)."""
    return default_model().best_swivel_ik(X_RE, variant=variant, alpha=alpha, objective=objective)


def swivel_angle(q):
    """See :meth:`Jaco2Model.swivel_angle` (default arm)."""
    return default_model().swivel_angle(q)
