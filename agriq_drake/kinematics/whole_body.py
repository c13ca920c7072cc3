"""Whole-body kinematics of the Agri.Q: base, pitch mechanism and arm (paper eq. 12-20).

Generalized coordinates q = (x1, y1, phi1, delta, gamma, q1..q7) (eq. 12): the
front module's pose in the ground plane, the articulation angle delta =
phi1 - phi2 (eq. 2), the panel pitch gamma and the raw Kinova joint angles.

Frames (docs/frames.md): {O} world, z up; {F} front module, origin at the
articulation joint on the ground plane; {B} back module, a distance b behind {F}
along -i_B and turned by -delta about k; the panel turns about j_B through the
hinge point p_BH by gamma (right-hand rule: positive gamma takes i_B towards
-k_B); {R}, the Kinova base frame, sits on the panel at the mount offset with
axes parallel to the panel's; {E} is DH frame 7.

    X_OE(q) = X_OF(x1, y1, phi1) X_FR(delta, gamma) X_RE(q1..q7)     (eq. 14)
    X_FR = X_FB(delta) X_BR(gamma)

``X_BR`` is one function so that a model of the real pitch linkage can replace
the hinge. The Jacobian J (eq. 15-18) maps qdot to the twist of {E} in {O}: rows
[linear velocity of the origin of {E}; angular velocity]. Its first five
columns are J_P, the last seven J_R; the command form of eq. 20 is
[J_P G(q_P), J_R], with G from :mod:`agriq_drake.kinematics.base`.
"""

import functools

import numpy as np

from agriq_drake.kinematics import _checks, _core
from agriq_drake.kinematics.base import BaseModel
from agriq_drake.kinematics.jaco2 import Jaco2Model

COORDINATE_COUNT = 12  # q = (x1, y1, phi1, delta, gamma, q1..q7)
PLATFORM_COUNT = 5


def _one_q(q):
    """Whether q is one contiguous, writable float64 q (12,), which the compiled check takes."""
    return (type(q) is np.ndarray and q.shape == (COORDINATE_COUNT,) and q.dtype == np.float64
            and q.flags.c_contiguous and q.flags.writeable)


def _rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(angle) + (3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def _rotation_y(angle):
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(angle) + (3, 3))
    R[..., 0, 0] = c
    R[..., 0, 2] = s
    R[..., 1, 1] = 1.0
    R[..., 2, 0] = -s
    R[..., 2, 2] = c
    return R


def _transform(R, p):
    X = np.zeros(R.shape[:-2] + (4, 4))
    X[..., :3, :3] = R
    X[..., :3, 3] = p
    X[..., 3, 3] = 1.0
    return X


class AgriQKinematics:
    """Pose and Jacobian of the whole robot, from a :class:`~agriq_drake.params.RobotParameters`."""

    def __init__(self, params):
        self.arm = Jaco2Model(params.arm)
        self.base = BaseModel(params.base, params.pitch)
        self.module_distance = params.base.module_distance
        self.hinge = np.array(params.pitch.hinge_position, dtype=float)  # p_BH in {B}
        self.mount = np.array(params.mount.offset, dtype=float)  # {R} from the hinge, panel frame
        self._packed = _core.pack_model(self.arm, (self.module_distance, self.hinge, self.mount,
                                                   self.base.articulation_limit,
                                                   (self.base.pitch_lower, self.base.pitch_upper)))

    # ------------------------------------------------------------------------------
    # Validation.

    def check_coordinates(self, q, name="q"):
        """q as (..., 12) floats with delta and gamma inside their ranges."""
        if _one_q(q) and _core.coordinates_ok(q, self.base.articulation_limit, self.base.pitch_lower,
                                              self.base.pitch_upper):
            return q  # one valid q: checked in compiled code; otherwise the messages below
        q = _checks.check_vectors(q, name, COORDINATE_COUNT, "coordinates")
        self.base.check_articulation(q[..., 3], f"{name}[3] (delta)")
        self.base.check_pitch(q[..., 4], f"{name}[4] (gamma)")
        return q

    # ------------------------------------------------------------------------------
    # Frames.

    def X_OF(self, x1, y1, phi1):
        """Front module {F} in {O}: (..., 4, 4)."""
        x1, y1, phi1 = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x1, y1, phi1)))
        for name, value in (("x1", x1), ("y1", y1), ("phi1", phi1)):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name}: expected finite values, received "
                                 f"{_checks.first_bad(np.atleast_1d(value))}")
        p = np.stack([x1, y1, np.zeros_like(x1)], axis=-1)
        return _transform(_rotation_z(phi1), p)

    def X_FB(self, delta):
        """Back module {B} in {F}: turned by -delta, origin b behind along -i_B."""
        return self._X_FB(self._articulation(delta))

    def X_BR(self, gamma):
        """Arm base {R} in {B}: the hinge about j_B at p_BH, then the mount offset.

        Replace this one function to model the real pitch linkage.
        """
        return self._X_BR(self._pitch(gamma))

    def X_FR(self, delta, gamma):
        """Arm base {R} in {F}."""
        return self._X_FB(self._articulation(delta)) @ self._X_BR(self._pitch(gamma))

    def _articulation(self, delta):
        delta = _checks.check_vectors(np.asarray(delta, dtype=float)[..., None], "delta", 1, "angles")[..., 0]
        self.base.check_articulation(delta)
        return delta

    def _pitch(self, gamma):
        gamma = _checks.check_vectors(np.asarray(gamma, dtype=float)[..., None], "gamma", 1, "angles")[..., 0]
        self.base.check_pitch(gamma)
        return gamma

    def _X_FB(self, delta):
        R = _rotation_z(-delta)
        return _transform(R, R @ np.array([-self.module_distance, 0.0, 0.0]))

    def _X_BR(self, gamma):
        R = _rotation_y(gamma)
        return _transform(R, self.hinge + R @ self.mount)

    def X_OR(self, q_P):
        """Arm base {R} in {O} from the platform coordinates q_P (..., 5)."""
        return self._X_OR(self.base.check_platform(q_P))

    def _X_OR(self, q_P):
        return (self.X_OF(q_P[..., 0], q_P[..., 1], q_P[..., 2]) @ self._X_FB(q_P[..., 3])
                @ self._X_BR(q_P[..., 4]))

    def X_OE(self, q):
        """End effector {E} in {O} (eq. 14): (..., 4, 4)."""
        if _one_q(q):  # one q: checked and computed in one compiled call
            X, J = np.empty((4, 4)), np.empty((1, 1))
            if _core.whole_body_checked(self._packed, q, X, J, False):
                return X
        return self._chain(self.check_coordinates(q))

    # ------------------------------------------------------------------------------
    # Jacobians.

    def jacobian(self, q):
        """Whole-body Jacobian (eq. 15-18), (..., 6, 12), in {O}.

        Rows [linear velocity of the origin of {E}; angular velocity of {E}],
        columns d/d(x1, y1, phi1, delta, gamma, q1..q7).
        """
        if _one_q(q):  # one q: checked and computed in one compiled call
            X, J = np.empty((4, 4)), np.empty((6, COORDINATE_COUNT))
            if _core.whole_body_checked(self._packed, q, X, J, True):
                return J
        return self._jacobian(self.check_coordinates(q))

    def _jacobian(self, q):
        return self._chain(q, jacobian=True)[1]

    def _chain(self, q, jacobian=False):
        """X_OE (..., 4, 4) and, with ``jacobian``, (X_OE, J (..., 6, 12)).

        One pass per q over the base, the hinge and the seven DH frames, already
        expressed in {O} (``_core.whole_body_pose``, compiled).
        """
        if q.ndim == 1:
            X, J = np.empty((4, 4)), np.empty((6, COORDINATE_COUNT))
            _core.whole_body_pose(self._packed, _core.kernel_array(q), X, J, jacobian)
            return (X, J) if jacobian else X
        batch = q.shape[:-1]
        flat = _core.kernel_array(q.reshape(-1, COORDINATE_COUNT))
        count = flat.shape[0]
        X = np.empty((count, 4, 4))
        J = np.empty((count if jacobian else 1, 6, COORDINATE_COUNT))
        _core.run(_core.whole_body_batch, count, _core.FAST_ROWS, self._packed, flat, X, J, jacobian)
        X = X.reshape(batch + (4, 4))
        return (X, J.reshape(batch + (6, COORDINATE_COUNT))) if jacobian else X

    def jacobian_split(self, q):
        """(J_P (..., 6, 5), J_R (..., 6, 7)) of eq. 20."""
        J = self.jacobian(q)
        return J[..., :PLATFORM_COUNT], J[..., PLATFORM_COUNT:]

    def command_jacobian(self, q):
        """[J_P G(q_P), J_R] (..., 6, 10) of eq. 20: maps (omega_L, omega_R, gamma_dot,
        qdot_1..7) to the twist of {E} in {O}."""
        q = self.check_coordinates(q)
        J = self._jacobian(q)
        G = self.base._G(q[..., :PLATFORM_COUNT])
        return np.concatenate([J[..., :PLATFORM_COUNT] @ G, J[..., PLATFORM_COUNT:]], axis=-1)


@functools.lru_cache(maxsize=1)
def default_kinematics():
    """The Agri.Q of ``models/agriq_parameters.yaml``, loaded once."""
    from agriq_drake.params import load_robot_parameters

    return AgriQKinematics(load_robot_parameters())


def X_OF(x1, y1, phi1):
    return default_kinematics().X_OF(x1, y1, phi1)


def X_FR(delta, gamma):
    return default_kinematics().X_FR(delta, gamma)


def X_BR(gamma):
    return default_kinematics().X_BR(gamma)


def X_OE(q):
    return default_kinematics().X_OE(q)


def jacobian(q):
    return default_kinematics().jacobian(q)


def jacobian_split(q):
    return default_kinematics().jacobian_split(q)


def command_jacobian(q):
    return default_kinematics().command_jacobian(q)
