"""Kinova Jaco2 (j2s7s300) kinematics: DH forward kinematics, geometric Jacobian,
closed-form swivel-angle IK over all eight branches, and the swivel angle of best
modified manipulability (paper sec. 3.1-3.2, eq. 21-26; its ref. [27]).

All functions are batched over leading axes and use numpy only. Frames follow the
Kinova DH convention of ARCHITECTURE.md: {R} is the arm base frame b, DH frame 0 is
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
- arm stretched (q4 = pi) and the edge of the workspace: cos q4 is clipped when
  |SW| exceeds the reach by less than REACH_TOLERANCE, and the elbow branches meet;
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
# A shoulder flip negates the Jacobian column of joint 2, a wrist flip that of joint 6.
_FLIP_COLUMN_SIGNS = np.ones((BRANCH_COUNT, 1, 7))
_FLIP_COLUMN_SIGNS[[4, 5, 6, 7], :, 1] = -1.0
_FLIP_COLUMN_SIGNS[[1, 3, 5, 7], :, 5] = -1.0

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
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a numeric array of shape (..., 7), received {q!r}") from None
    if q.ndim < 1 or q.shape[-1] != 7:
        raise ValueError(f"{name}: expected shape (..., 7), received shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{name}: expected finite joint positions, received {_first_bad(q)}")
    return q


def check_pose(X, name="X_RE"):
    """Return X as a float array of shape (..., 4, 4) holding rigid transforms."""
    try:
        X = np.asarray(X, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a numeric array of shape (..., 4, 4), received {X!r}") from None
    if X.ndim < 2 or X.shape[-2:] != (4, 4):
        raise ValueError(f"{name}: expected shape (..., 4, 4), received shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name}: expected finite entries, received {_first_bad(X)}")
    last_row_error = np.abs(X[..., 3, :] - (0.0, 0.0, 0.0, 1.0)).max(axis=-1)
    if np.any(last_row_error != 0.0):
        index = np.unravel_index(np.argmax(last_row_error), last_row_error.shape)
        raise ValueError(f"{name}: expected last row (0, 0, 0, 1), received "
                         f"{X[index][3].tolist()} at index {tuple(int(i) for i in index)}")
    R = X[..., :3, :3]
    error = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(-1, -2))
    determinant = np.linalg.det(R)
    bad = (error > ORTHONORMAL_TOLERANCE) | (determinant < 0.0)
    if np.any(bad):
        index = np.unravel_index(np.argmax(np.where(bad, error + 1.0, 0.0)), bad.shape)
        raise ValueError(f"{name}: expected a rotation (R R^T = I within {ORTHONORMAL_TOLERANCE:g}, det +1), "
                         f"received |R R^T - I| = {float(error[index]):.3g}, det = {float(determinant[index]):.3g} "
                         f"at index {tuple(int(i) for i in index)}")
    return X


def _first_bad(a):
    index = np.unravel_index(np.argmax(~np.isfinite(a)), a.shape)
    return f"{a[index]} at index {tuple(int(i) for i in index)}"


def _check_swivel(swivel, batch_shape):
    try:
        swivel = np.asarray(swivel, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"swivel: expected a number or an array broadcastable to {batch_shape}, "
                         f"received {swivel!r}") from None
    if not np.all(np.isfinite(swivel)):
        raise ValueError(f"swivel: expected finite angles, received {_first_bad(swivel)}")
    try:
        return np.broadcast_to(swivel, batch_shape)
    except ValueError:
        raise ValueError(f"swivel: expected a shape broadcastable to {batch_shape}, "
                         f"received shape {swivel.shape}") from None


# ----------------------------------------------------------------------------------
# Small vector helpers on (..., 3) arrays.

def _dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _next_frame(x, y, z, c, s):
    """Axes of DH frame i from frame i-1 for alpha_i = -pi/2 and a_i = 0."""
    c = c[..., None]
    s = s[..., None]
    return c * x + s * y, -z, c * y - s * x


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
        # Kinova DH table (ARCHITECTURE.md): a = 0, alpha = -pi/2 except -pi last.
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
        return self._jacobian_from(R[..., :7, :, 2], p[..., :7, :], p[..., 7, :])

    @staticmethod
    def _jacobian_from(axes, origins, tip):
        """J (..., 6, 7) from joint axes (..., 7, 3), joint origins (..., 7, 3), tip (..., 3)."""
        linear = _cross(axes, tip[..., None, :] - origins)
        return np.swapaxes(np.concatenate([linear, axes], axis=-1), -1, -2)

    # ------------------------------------------------------------------------------
    # Swivel IK.

    def _pose_geometry(self, X):
        """Quantities of each pose that do not depend on the swivel angle."""
        p = X[..., :3, 3]
        z_E = X[..., :3, 2]
        x_E = X[..., :3, 0]
        W = p + self.d[6] * z_E
        SW = W - self.shoulder
        distance = np.sqrt(_dot(SW, SW))
        reason = np.where(distance > self.reach_max + REACH_TOLERANCE, TOO_FAR,
                          np.where(distance < self.reach_min - REACH_TOLERANCE, TOO_CLOSE, REACHABLE))
        safe = np.where(distance > 0.0, distance, 1.0)
        n = SW / safe[..., None]
        n = np.where((distance > 0.0)[..., None], n, (0.0, 0.0, 1.0))
        d3, d4, d5 = self.d[2], self.d[3], self.d[4]
        U = self.upper_arm
        cos_q4 = np.clip((d3 * d3 + self.forearm_sq - distance**2) / (2.0 * d3 * d5), -1.0, 1.0)
        cos_alpha = np.clip((U * U + distance**2 - self.forearm_sq) / (2.0 * U * safe), -1.0, 1.0)
        sin_alpha = np.sqrt(1.0 - cos_alpha**2)
        # u = x_R made normal to n, written so that no difference of near-equal
        # numbers appears: |x - (x.n) n| = sqrt(n_y^2 + n_z^2) =: rho.
        rho = np.sqrt(n[..., 1] ** 2 + n[..., 2] ** 2)
        use_x = rho > SINGULAR_TOLERANCE
        rho_x = np.where(use_x, rho, 1.0)
        u_x = np.stack([rho, -n[..., 0] * n[..., 1] / rho_x, -n[..., 0] * n[..., 2] / rho_x], axis=-1)
        rho_y = np.sqrt(n[..., 0] ** 2 + n[..., 2] ** 2)
        rho_y = np.where(rho_y > 0.0, rho_y, 1.0)
        u_y = np.stack([-n[..., 1] * n[..., 0] / rho_y, rho_y, -n[..., 1] * n[..., 2] / rho_y], axis=-1)
        u = np.where(use_x[..., None], u_x, u_y)
        v = _cross(n, u)
        return dict(p=p, z_E=z_E, x_E=x_E, W=W, n=n, u=u, v=v, cos_alpha=cos_alpha, sin_alpha=sin_alpha,
                    cos_q4=cos_q4, reason=reason)

    def _solve(self, g, phi, elbow_sign, with_frames=False):
        """Primary-shoulder, primary-wrist solution for each (swivel, elbow sign).

        ``g`` holds pose geometry of shape (..., [3]); ``phi`` and ``elbow_sign``
        broadcast against g's batch shape. Returns q (..., 7) and optionally the
        joint axes, origins and tip for the Jacobian.
        """
        d1, _, d3, d4, d5, _, _ = self.d
        cp = np.cos(phi)[..., None]
        sp = np.sin(phi)[..., None]
        ca = g["cos_alpha"][..., None]
        sa = g["sin_alpha"][..., None]
        e = ca * g["n"] + sa * (cp * g["u"] + sp * g["v"])  # unit S -> elbow
        # z2 = -e; in frame-0 coordinates (x0, y0, z0) = (x_R, -y_R, -z_R):
        gx, gy, gz = -e[..., 0], e[..., 1], e[..., 2]
        rho2 = np.sqrt(gx * gx + gy * gy)
        regular2 = rho2 > SINGULAR_TOLERANCE
        q1 = np.where(regular2, np.arctan2(-gy, -gx), 0.0)
        q2 = np.arctan2(rho2, -gz)
        c1, s1, c2, s2 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
        zeros = np.zeros_like(c1)
        x1 = np.stack([c1, -s1, zeros], axis=-1)
        z1 = np.stack([-s1, -c1, zeros], axis=-1)
        x2 = np.stack([c2 * c1, -c2 * s1, s2], axis=-1)
        y2 = -z1
        z2 = np.stack([-s2 * c1, s2 * s1, c2], axis=-1)
        shoulder = self.shoulder
        o3 = shoulder + d3 * z2
        W = g["W"]
        d = W - o3
        sin_q4 = elbow_sign * np.sqrt(np.maximum(1.0 - g["cos_q4"] ** 2, 0.0))
        q3 = np.arctan2(_dot(d, y2), _dot(d, x2)) - np.arctan2(d4, -d5 * sin_q4)
        x3, y3, z3 = _next_frame(x2, y2, z2, np.cos(q3), np.sin(q3))
        o4 = o3 + d4 * z3
        t = (W - o4) / d5
        q4 = np.arctan2(-_dot(t, x3), _dot(t, y3))
        x4, y4, z4 = _next_frame(x3, y3, z3, np.cos(q4), np.sin(q4))
        z6 = -g["z_E"]
        hx, hy, hz = _dot(z6, x4), _dot(z6, y4), _dot(z6, z4)
        rho6 = np.sqrt(hx * hx + hy * hy)
        q5 = np.where(rho6 > SINGULAR_TOLERANCE, np.arctan2(-hy, -hx), 0.0)
        q6 = np.arctan2(rho6, -hz)
        x5, y5, z5 = _next_frame(x4, y4, z4, np.cos(q5), np.sin(q5))
        x6, y6, z6 = _next_frame(x5, y5, z5, np.cos(q6), np.sin(q6))
        x_E = g["x_E"]
        q7 = np.arctan2(_dot(x_E, y6), _dot(x_E, x6))
        q = np.stack(np.broadcast_arrays(q1, q2, q3, q4, q5, q6, q7), axis=-1)
        if not with_frames:
            return q
        shape = z6.shape
        z0 = np.broadcast_to((0.0, 0.0, -1.0), shape)
        S = np.broadcast_to(shoulder, shape)
        Wb = np.broadcast_to(W, shape)
        axes = np.stack(np.broadcast_arrays(z0, z1, z2, z3, z4, z5, z6), axis=-2)
        origins = np.stack(np.broadcast_arrays(np.zeros(shape), S, S, o3, o4, Wb, Wb), axis=-2)
        return q, axes, origins, np.broadcast_to(g["p"], shape)

    def _wrap(self, q):
        """Limited joints into [lower, lower + 2 pi), continuous ones into [0, 2 pi)."""
        w = self._wrap_offset + np.mod(q - self._wrap_offset, TWO_PI)
        return np.where(w >= self._wrap_offset + TWO_PI, self._wrap_offset, w)

    def _within_limits(self, q):
        return np.all((q >= self.lower) & (q <= self.upper), axis=-1)

    @staticmethod
    def _flip_shoulder(q):
        return q + (math.pi, 0.0, math.pi, 0.0, 0.0, 0.0, 0.0) - (0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0) * q

    @staticmethod
    def _flip_wrist(q):
        return q + (0.0, 0.0, 0.0, 0.0, math.pi, 0.0, math.pi) - (0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0) * q

    def _all_branches(self, g, phi, variant, alpha):
        """q (..., 8, 7), valid (..., 8), c_mod (..., 8) at swivel phi (...)."""
        elbow = np.array([1.0, -1.0])
        q_e, axes, origins, tip = self._solve(
            _expand(g, 1), phi[..., None], elbow, with_frames=True)  # (..., 2, ...)
        J = self._jacobian_from(axes, origins, tip)  # (..., 2, 6, 7)
        q_s = self._flip_shoulder(q_e)
        # (..., elbow, shoulder, wrist, 7) -> branch order 4*shoulder + 2*elbow + wrist.
        q8 = np.stack([q_e, self._flip_wrist(q_e), q_s, self._flip_wrist(q_s)], axis=-2)
        q8 = np.swapaxes(q8.reshape(q8.shape[:-2] + (2, 2, 7)), -4, -3)
        q8 = self._wrap(q8.reshape(q8.shape[:-4] + (8, 7)))
        reachable = g["reason"] == REACHABLE
        valid = self._within_limits(q8) & reachable[..., None]
        rows = _manip.rows_for(variant)
        if self.flip_symmetric:
            # Flips negate a Jacobian column and keep the penalties: c_mod per elbow.
            p = _manip._penalty(q8[..., [0, 2], :], self.lower, self.upper, alpha, variant)
            c2 = _manip._inverse_condition(J[..., rows, :] * p[..., None, :])  # (..., 2)
            c_mod = c2[..., _ELBOW_OF_BRANCH]
        else:
            J8 = J[..., _ELBOW_OF_BRANCH, :, :] * _FLIP_COLUMN_SIGNS
            p = _manip._penalty(q8, self.lower, self.upper, alpha, variant)
            c_mod = _manip._inverse_condition(J8[..., rows, :] * p[..., None, :])
        c_mod = np.where(valid, c_mod, 0.0)
        q8 = np.where(reachable[..., None, None], q8, 0.0)
        return q8, valid, c_mod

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
        X_RE = check_pose(X_RE)
        _manip.check_variant(variant)
        alpha = _manip._check_alpha(alpha)
        batch = X_RE.shape[:-2]
        phi = _check_swivel(swivel, batch)
        g = self._pose_geometry(X_RE)
        q, valid, c_mod = self._all_branches(g, phi, variant, alpha)
        reason = np.where((g["reason"] == REACHABLE) & ~valid.any(axis=-1), JOINT_LIMITS, g["reason"])
        return SwivelIkResult(q=q, valid=valid, c_mod=c_mod, swivel=np.array(phi), reason=reason)

    def swivel_angle(self, q):
        """Swivel angle (rad, in [0, 2 pi)) of a configuration, the inverse of the IK's phi."""
        q = check_joint_positions(q)
        R, p = self._frames(q)
        X = np.zeros(q.shape[:-1] + (4, 4))
        X[..., :3, :3] = R[..., 7, :, :]
        X[..., :3, 3] = p[..., 7, :]
        g = self._pose_geometry(X)
        e = p[..., 3, :] - self.shoulder  # elbow point minus shoulder
        radial = e - _dot(e, g["n"])[..., None] * g["n"]
        return np.mod(np.arctan2(_dot(radial, g["v"]), _dot(radial, g["u"])), TWO_PI)

    # ------------------------------------------------------------------------------
    # Feasible swivel set and best swivel.

    def _feasible_segments(self, g):
        """Analytic feasible swivel set of each of the 8 branches.

        Over the swivel circle cos q2 = -e_z(phi) and cos q6 = z_E . z4(phi) are
        sinusoids A + B cos phi + C sin phi (the arm turns rigidly about SW), and
        q4 does not change, so each joint limit cuts the circle at the roots of a
        sinusoid. Returns breaks (..., 8, 10) and segment validity (..., 8, 9).
        """
        batch = g["reason"].shape
        n, u, v = g["n"], g["u"], g["v"]
        ca, sa = g["cos_alpha"], g["sin_alpha"]
        # Joint 2: cos q2 = -e_z = -(ca n_z + sa (u_z cos + v_z sin)).
        j2 = np.stack([-ca * n[..., 2], -sa * u[..., 2], -sa * v[..., 2]], axis=-1)  # (..., 3)
        # Joint 6: z4 at phi = 0 for each elbow branch, turned about n.
        q0 = self._solve(_expand(g, 1), np.zeros(batch + (1,)), np.array([1.0, -1.0]))  # (..., 2, 7)
        _, axes, _, _ = self._solve(_expand(g, 1), np.zeros(batch + (1,)), np.array([1.0, -1.0]),
                                    with_frames=True)
        z4 = axes[..., 4, :]  # (..., 2, 3)
        zE = g["z_E"][..., None, :]
        nn = n[..., None, :]
        a6 = _dot(z4, nn) * _dot(zE, nn)
        j6 = np.stack([a6, _dot(zE, z4) - a6, _dot(zE, _cross(nn, z4))], axis=-1)  # (..., 2, 3)
        q4 = self._wrap(q0)[..., 3]  # (..., 2)
        q4_ok = (q4 >= self.lower[3]) & (q4 <= self.upper[3]) if self.limited[3] else np.ones_like(q4, bool)

        def cos_bounds(j, flipped):
            # The primary branch has q_j in [0, pi]; the flipped one 2 pi - q_j.
            lo, hi = (self.lower[j], self.upper[j]) if self.limited[j] else (0.0, TWO_PI)
            a, b = (TWO_PI - hi, TWO_PI - lo) if flipped else (lo, hi)
            a, b = max(a, 0.0), min(b, math.pi)
            if a > b:
                return 2.0, -2.0  # empty
            return math.cos(b), math.cos(a)

        breaks = []
        conditions = []
        for branch in range(BRANCH_COUNT):
            shoulder, elbow, wrist = branch >> 2, (branch >> 1) & 1, branch & 1
            lo2, hi2 = cos_bounds(1, shoulder)
            lo6, hi6 = cos_bounds(5, wrist)
            s6 = j6[..., elbow, :]
            roots = [_sinusoid_roots(j2, lo2), _sinusoid_roots(j2, hi2),
                     _sinusoid_roots(s6, lo6), _sinusoid_roots(s6, hi6)]
            breaks.append(np.concatenate(roots, axis=-1))
            conditions.append((j2, lo2, hi2, s6, lo6, hi6, q4_ok[..., elbow]))
        cuts = np.sort(np.concatenate([np.zeros(batch + (8, 1)), np.stack(breaks, axis=-2),
                                       np.full(batch + (8, 1), TWO_PI)], axis=-1), axis=-1)
        middle = 0.5 * (cuts[..., 1:] + cuts[..., :-1])  # (..., 8, 9)
        cm, sm = np.cos(middle), np.sin(middle)
        valid = np.empty(middle.shape, bool)
        for branch, (s2, lo2, hi2, s6, lo6, hi6, ok4) in enumerate(conditions):
            f2 = s2[..., 0, None] + s2[..., 1, None] * cm[..., branch, :] + s2[..., 2, None] * sm[..., branch, :]
            f6 = s6[..., 0, None] + s6[..., 1, None] * cm[..., branch, :] + s6[..., 2, None] * sm[..., branch, :]
            valid[..., branch, :] = ((f2 >= lo2) & (f2 <= hi2) & (f6 >= lo6) & (f6 <= hi6) & ok4[..., None])
        reachable = (g["reason"] == REACHABLE)[..., None, None]
        return cuts, valid & reachable

    def best_swivel_ik(self, X_RE, *, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA,
                       grid=48, zoom_points=24, zoom_stages=5):
        """The solution of highest c_mod over all branches and feasible swivel angles.

        The swivel circle is sampled at ``grid`` angles plus the middle of every
        feasible segment, then the best sample of each distinct branch is refined
        by ``zoom_stages`` nested grids of ``zoom_points`` angles each, which
        shrinks the bracket to about 1e-7 rad (c_mod vanishes at every joint
        limit, so the maximum is inside a feasible segment).

        Parameters
        ----------
        X_RE : array-like, shape (..., 4, 4)

        Returns
        -------
        BestSwivelResult
        """
        X_RE = check_pose(X_RE)
        _manip.check_variant(variant)
        alpha = _manip._check_alpha(alpha)
        batch = X_RE.shape[:-2]
        g = self._pose_geometry(X_RE)
        cuts, segment_valid = self._feasible_segments(g)
        branches = [0, 2] if self.flip_symmetric else list(range(BRANCH_COUNT))
        elbow_sign = np.array([1.0 if (b >> 1) & 1 == 0 else -1.0 for b in branches])
        shoulder = np.array([b >> 2 for b in branches])
        wrist = np.array([b & 1 for b in branches])
        middles = 0.5 * (cuts[..., 1:] + cuts[..., :-1])[..., branches, :]  # (..., B, 9)
        uniform = np.broadcast_to(np.arange(grid) * (TWO_PI / grid), batch + (len(branches), grid))
        phi = np.concatenate([uniform, middles], axis=-1)  # (..., B, K)
        score = self._score(g, phi, elbow_sign, shoulder, wrist, variant, alpha)
        best = np.argmax(score, axis=-1)
        center = np.take_along_axis(phi, best[..., None], axis=-1)[..., 0]
        value = np.take_along_axis(score, best[..., None], axis=-1)[..., 0]
        half = np.full(center.shape, TWO_PI / grid)
        offsets = np.linspace(-1.0, 1.0, zoom_points)
        for _ in range(zoom_stages):
            trial = center[..., None] + half[..., None] * offsets
            s = self._score(g, trial, elbow_sign, shoulder, wrist, variant, alpha)
            k = np.argmax(s, axis=-1)
            better = np.take_along_axis(s, k[..., None], axis=-1)[..., 0] > value
            center = np.where(better, np.take_along_axis(trial, k[..., None], axis=-1)[..., 0], center)
            value = np.where(better, np.take_along_axis(s, k[..., None], axis=-1)[..., 0], value)
            half = half * (2.0 / (zoom_points - 1))
        pick = np.argmax(value, axis=-1)  # first maximum: lowest branch index
        swivel = np.mod(np.take_along_axis(center, pick[..., None], axis=-1)[..., 0], TWO_PI)
        branch = np.array(branches)[pick]
        full = self._all_branches(g, swivel, variant, alpha)
        q8, valid8, c8 = full
        q = np.take_along_axis(q8, branch[..., None, None], axis=-2)[..., 0, :]
        ok = np.take_along_axis(valid8, branch[..., None], axis=-1)[..., 0]
        c_mod = np.take_along_axis(c8, branch[..., None], axis=-1)[..., 0]
        reason = np.where((g["reason"] == REACHABLE) & ~ok, JOINT_LIMITS, g["reason"])
        return BestSwivelResult(q=np.where(ok[..., None], q, 0.0), swivel=np.where(ok, swivel, 0.0),
                                branch=np.where(ok, branch, -1), c_mod=np.where(ok, c_mod, 0.0),
                                success=ok, reason=reason, swivel_breaks=cuts,
                                swivel_segment_valid=segment_valid)

    def _score(self, g, phi, elbow_sign, shoulder, wrist, variant, alpha):
        """c_mod (0 when not valid) of branches (B) at swivel angles phi (..., B, K)."""
        gg = _expand(g, 2)
        q, axes, origins, tip = self._solve(gg, phi, elbow_sign[:, None], with_frames=True)
        flip_s = shoulder[:, None, None].astype(bool)
        flip_w = wrist[:, None, None].astype(bool)
        q = np.where(flip_s, self._flip_shoulder(q), q)
        q = self._wrap(np.where(flip_w, self._flip_wrist(q), q))
        valid = self._within_limits(q) & (g["reason"] == REACHABLE)[..., None, None]
        rows = _manip.rows_for(variant)
        J = self._jacobian_from(axes, origins, tip)[..., rows, :]
        p = _manip._penalty(q, self.lower, self.upper, alpha, variant)
        c = _manip._inverse_condition(J * p[..., None, :])
        return np.where(valid, c, 0.0)


def _expand(g, count):
    """Pose geometry with ``count`` unit axes appended after the batch axes."""
    out = {}
    for key, value in g.items():
        if key in ("p", "z_E", "x_E", "W", "n", "u", "v"):
            out[key] = value.reshape(value.shape[:-1] + (1,) * count + (3,))
        else:
            out[key] = value.reshape(value.shape + (1,) * count)
    return out


def _sinusoid_roots(coefficients, level):
    """Angles in [0, 2 pi) where A + B cos phi + C sin phi = level; (..., 2).

    Where there is no root the result repeats 0 (a harmless extra cut).
    """
    A, B, C = coefficients[..., 0], coefficients[..., 1], coefficients[..., 2]
    amplitude = np.sqrt(B * B + C * C)
    safe = np.where(amplitude > 0.0, amplitude, 1.0)
    ratio = (level - A) / safe
    has = (amplitude > 0.0) & (np.abs(ratio) <= 1.0)
    phase = np.arctan2(C, B)
    spread = np.arccos(np.clip(ratio, -1.0, 1.0))
    roots = np.stack([phase - spread, phase + spread], axis=-1)
    return np.where(has[..., None], np.mod(roots, TWO_PI), 0.0)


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


def best_swivel_ik(X_RE, *, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA):
    """See :meth:`Jaco2Model.best_swivel_ik` (default arm)."""
    return default_model().best_swivel_ik(X_RE, variant=variant, alpha=alpha)


def swivel_angle(q):
    """See :meth:`Jaco2Model.swivel_angle` (default arm)."""
    return default_model().swivel_angle(q)
