"""Kinova Jaco2 (j2s7s300) kinematics: DH forward kinematics, geometric Jacobian,
closed-form swivel-angle IK over all eight branches, and the swivel angle of best
modified manipulability (paper sec. 3.1-3.2, eq. 21-26; its ref. [27]).

All functions are batched over leading axes; the arithmetic runs in the compiled
kernels of :mod:`agriq_drake.kinematics._core`, one pose at a time, on all cores.
Frames follow the Kinova DH convention of docs/frames.md: {R} is the arm base frame
b, DH frame 0 is {R} turned by pi about x, and the end effector {E} is DH frame 7.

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

from agriq_drake.kinematics import _checks, _core
from agriq_drake.kinematics import manipulability as _manip
from agriq_drake.kinematics._core import (BEST_GRID, BEST_LOCAL_MAXIMA, BRANCH_COUNT,  # noqa: F401
                                          JOINT_LIMITS, REACH_TOLERANCE, REACHABLE, SINGULAR_TOLERANCE,
                                          TOO_CLOSE, TOO_FAR, TWO_PI, ZOOM_POINTS, ZOOM_STAGES)

ORTHONORMAL_TOLERANCE = 1e-6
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
        X = _core.kernel_array(X)
        problem, error, determinant = _core.pose_problem(X, ORTHONORMAL_TOLERANCE)
        if problem == _core.POSE_NOT_FINITE:
            raise ValueError(f"{name}: expected finite entries, received {_checks.first_bad(X)}")
        if problem == _core.POSE_LAST_ROW:
            _raise_last_row(name, X[3].tolist(), ())
        if problem == _core.POSE_NOT_ROTATION:
            _raise_rotation(name, error, determinant, ())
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
# Vector helpers of the pose check.

def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)




def _flat(x, tail):
    """x as a C-contiguous float array (N, *tail) and its batch shape."""
    batch = x.shape[:x.ndim - len(tail)]
    return _core.kernel_array(x.reshape((-1,) + tail)), batch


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
        # Per branch, the interval of cos q2 and of cos q6 inside the limits.
        self._cos_bounds_2 = np.array([self._cos_bounds(1, b >> 2) for b in range(BRANCH_COUNT)])
        self._cos_bounds_6 = np.array([self._cos_bounds(5, b & 1) for b in range(BRANCH_COUNT)])
        self._packed = _core.pack_model(self)

    def _cos_bounds(self, j, flipped):
        """Interval of cos q_j that keeps joint j in its limits, q_j from the
        primary branch (in [0, pi]); the flipped branch has 2 pi - q_j."""
        lo, hi = (self.lower[j], self.upper[j]) if self.limited[j] else (0.0, TWO_PI)
        a, b = (TWO_PI - hi, TWO_PI - lo) if flipped else (lo, hi)
        a, b = max(a, 0.0), min(b, math.pi)
        if a > b:
            return (2.0, -2.0)  # empty
        return (math.cos(b), math.cos(a))

    # ------------------------------------------------------------------------------
    # Forward kinematics and Jacobian.

    def _frames(self, q):
        """Rotations (8, 3, 3) and origins (8, 3) of DH frames 0..7 in {R}, one q (7,)."""
        R, p = np.empty((8, 3, 3)), np.empty((8, 3))
        _core.arm_frames(self._packed, _core.kernel_array(q), R, p)
        return R, p

    def _forward(self, q, jacobian):
        if q.ndim == 1:
            X, J = np.empty((4, 4)), np.empty((6, 7))
            _core.forward_kinematics_pose(self._packed, _core.kernel_array(q), X, J, jacobian)
            return J if jacobian else X
        flat, batch = _flat(q, (7,))
        count = flat.shape[0]
        X = np.empty((1 if jacobian else count, 4, 4))
        J = np.empty((count if jacobian else 1, 6, 7))
        _core.run(_core.forward_kinematics_batch, count, _core.FAST_ROWS, self._packed, flat, X, J, jacobian)
        return (J if jacobian else X).reshape(batch + ((6, 7) if jacobian else (4, 4)))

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
        return self._forward(check_joint_positions(q), False)

    def geometric_jacobian(self, q):
        """Geometric Jacobian of DH frame 7, expressed in {R}.

        Returns
        -------
        J : ndarray, shape (..., 6, 7)
            Rows [linear velocity of the frame-7 origin; angular velocity].
        """
        return self._forward(check_joint_positions(q), True)

    # ------------------------------------------------------------------------------
    # Swivel IK.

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
        paper = variant == "paper"
        batch = X_RE.shape[:-2]
        phi = _check_swivel(swivel, batch)
        if batch == ():
            q, valid, c_mod = np.empty((8, 7)), np.empty(8, bool), np.empty(8)
            reason = _core.swivel_ik_pose(self._packed, X_RE, float(phi), alpha, paper, q, valid, c_mod)
            return SwivelIkResult(q=q, valid=valid, c_mod=c_mod, swivel=np.array(float(phi)),
                                  reason=np.array(reason))
        X, _ = _flat(X_RE, (4, 4))
        count = X.shape[0]
        phi = _core.kernel_array(np.broadcast_to(phi, batch).reshape(-1))
        q, valid, c_mod = np.empty((count, 8, 7)), np.empty((count, 8), bool), np.empty((count, 8))
        reason = np.empty(count, np.int64)
        _core.run(_core.swivel_ik_batch, count, _core.IK_ROWS, self._packed, X, phi, alpha, paper, q, valid, c_mod,
                  reason)
        return SwivelIkResult(q=q.reshape(batch + (8, 7)), valid=valid.reshape(batch + (8,)),
                              c_mod=c_mod.reshape(batch + (8,)), swivel=phi.reshape(batch).copy(),
                              reason=reason.reshape(batch))

    def swivel_angle(self, q):
        """Swivel angle (rad, in [0, 2 pi)) of a configuration, the inverse of the IK's phi."""
        flat, batch = _flat(check_joint_positions(q), (7,))
        out = np.empty(flat.shape[0])
        _core.run(_core.swivel_angle_batch, flat.shape[0], _core.FAST_ROWS, self._packed, flat, out)
        return out.reshape(batch) if batch else out[0]

    # ------------------------------------------------------------------------------
    # Feasible swivel set and best swivel.

    def best_swivel_ik(self, X_RE, *, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA,
                       objective="c_mod"):
        """The solution of highest c_mod over all branches and feasible swivel angles.

        The feasible swivel set is exact: over the swivel circle cos q2 and cos q6
        are sinusoids of the swivel angle and q4 does not change, so each joint
        limit cuts the circle at the roots of a sinusoid. Each distinct branch is
        sampled at BEST_GRID swivel angles, the middle of every feasible segment
        and the angles nearest the shoulder and wrist singularities, and just
        inside both ends of every feasible segment; per branch its two best grid
        peaks, the best middle of a segment too narrow for the grid, the best
        near-singular sample and the best segment end (those on a valid sample)
        are refined by ZOOM_STAGES nested grids of ZOOM_POINTS down to a bracket
        below 1e-6 rad. The maximum can lie on a segment's end: a penalty p_j -> 0
        at a joint limit zeroes one column of seven, which need not make the
        Jacobian ill-conditioned. Among equal maxima the lowest branch index wins.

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
        return self._best_swivel(X_RE, variant, alpha, objective)

    def _best_swivel(self, X_RE, variant, alpha, objective, threads=None):
        """best_swivel_ik on checked arguments, shared between ``threads``."""
        if objective not in ("c_mod", "c"):
            raise ValueError(f"objective: expected 'c_mod' or 'c', received {objective!r}")
        if objective == "c":
            alpha = math.inf  # the penalty's gradient vanishes: p_j = 1 inside the limits
        paper = variant == "paper"
        if X_RE.ndim == 2:
            q, breaks = np.empty(7), np.empty((BRANCH_COUNT, 10))
            segment_valid = np.empty((BRANCH_COUNT, 9), bool)
            swivel, branch, c_mod, success, reason = _core.best_swivel_pose(
                self._packed, _core.kernel_array(X_RE), alpha, paper, q, breaks, segment_valid)
            return BestSwivelResult(q=q, swivel=np.array(swivel), branch=np.array(branch), c_mod=np.array(c_mod),
                                    success=np.array(success), reason=np.array(reason), swivel_breaks=breaks,
                                    swivel_segment_valid=segment_valid)
        X, batch = _flat(X_RE, (4, 4))
        count = X.shape[0]
        q, breaks = np.empty((count, 7)), np.empty((count, BRANCH_COUNT, 10))
        segment_valid = np.empty((count, BRANCH_COUNT, 9), bool)
        swivel, branch, c_mod = np.empty(count), np.empty(count, np.int64), np.empty(count)
        success, reason = np.empty(count, bool), np.empty(count, np.int64)
        _core.run(_core.best_swivel_batch, count, _core.BEST_ROWS, self._packed, X, alpha, paper, q, swivel, branch,
                  c_mod, success, reason, breaks, segment_valid, threads=threads)
        return BestSwivelResult(q=q.reshape(batch + (7,)), swivel=swivel.reshape(batch),
                                branch=branch.reshape(batch), c_mod=c_mod.reshape(batch),
                                success=success.reshape(batch), reason=reason.reshape(batch),
                                swivel_breaks=breaks.reshape(batch + (BRANCH_COUNT, 10)),
                                swivel_segment_valid=segment_valid.reshape(batch + (BRANCH_COUNT, 9)))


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
