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

from agriq_drake.kinematics import _checks
from agriq_drake.kinematics.base import BaseModel
from agriq_drake.kinematics.jaco2 import Jaco2Model

COORDINATE_COUNT = 12  # q = (x1, y1, phi1, delta, gamma, q1..q7)
PLATFORM_COUNT = 5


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

    # ------------------------------------------------------------------------------
    # Validation.

    def check_coordinates(self, q, name="q"):
        """q as (..., 12) floats with delta and gamma inside their ranges."""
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
        return self._chain(self.check_coordinates(q))

    # ------------------------------------------------------------------------------
    # Jacobians.

    def jacobian(self, q):
        """Whole-body Jacobian (eq. 15-18), (..., 6, 12), in {O}.

        Rows [linear velocity of the origin of {E}; angular velocity of {E}],
        columns d/d(x1, y1, phi1, delta, gamma, q1..q7).
        """
        q = self.check_coordinates(q)
        return self._jacobian(q)

    def _jacobian(self, q):
        return self._chain(q, jacobian=True)[1]

    def _chain(self, q, jacobian=False):
        """X_OE (..., 4, 4) and, with ``jacobian``, (X_OE, J (..., 6, 12)).

        Works on components (each an array of the batch shape, contiguous): one
        pass over the base, the hinge and the seven DH frames, already expressed
        in {O}, with no per-pose matrix products. The outputs are filled with the
        batch axes last and returned as views with the batch axes first.
        """
        batch = q.shape[:-1]
        q = np.ascontiguousarray(np.moveaxis(q, -1, 0))  # (12, ...)
        x1, y1, phi1, delta, gamma = q[:PLATFORM_COUNT]
        b = self.module_distance
        hx, hy, hz = self.hinge
        mx, my, mz = self.mount
        c2, s2 = np.cos(phi1 - delta), np.sin(phi1 - delta)  # phi2 = phi1 - delta (eq. 2)
        cos, sin = np.cos(q[4:]), np.sin(q[4:])  # gamma, q1..q7: one call each
        cg, sg = cos[0], sin[0]
        # Hinge point H and the panel axes (= axes of {R}) in {O}.
        Hx = x1 - b * c2 + c2 * hx - s2 * hy
        Hy = y1 - b * s2 + s2 * hx + c2 * hy
        xR = (c2 * cg, s2 * cg, -sg)
        yR = (-s2, c2, 0.0)  # the hinge axis j_B
        zR = (c2 * sg, s2 * sg, cg)
        pR = (Hx + mx * xR[0] + my * yR[0] + mz * zR[0],
              Hy + mx * xR[1] + my * yR[1] + mz * zR[1],
              hz + mx * xR[2] + mz * zR[2])
        # DH frame 0 = {R} turned by pi about x; then frames 1..7.
        x, y, z = xR, (-yR[0], -yR[1], 0.0), (-zR[0], -zR[1], -zR[2])
        d = self.arm.d
        axes, origins = [z], [pR]
        o = pR
        for i in range(6):  # alpha_i = -pi/2
            o = (o[0] + d[i] * z[0], o[1] + d[i] * z[1], o[2] + d[i] * z[2])
            c, s = cos[1 + i], sin[1 + i]
            x, y, z = (c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2]), \
                (-z[0], -z[1], -z[2]), (c * y[0] - s * x[0], c * y[1] - s * x[1], c * y[2] - s * x[2])
            axes.append(z)
            origins.append(o)
        pE = (o[0] + d[6] * z[0], o[1] + d[6] * z[1], o[2] + d[6] * z[2])
        c, s = cos[7], sin[7]  # alpha_7 = -pi
        xE = (c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2])
        yE = (s * x[0] - c * y[0], s * x[1] - c * y[1], s * x[2] - c * y[2])
        zE = (-z[0], -z[1], -z[2])
        X = np.zeros((4, 4) + batch)
        for r in range(3):
            X[r, 0], X[r, 1], X[r, 2], X[r, 3] = xE[r], yE[r], zE[r], pE[r]
        X[3, 3] = 1.0
        X = np.moveaxis(X, (0, 1), (-2, -1))
        if not jacobian:
            return X
        J = np.zeros((6, COORDINATE_COUNT) + batch)
        # x1, y1: translation in the ground plane. phi1 turns everything about k
        # through the origin of {F}; delta turns the back module the other way.
        J[0, 0] = 1.0
        J[1, 1] = 1.0
        rx, ry = pE[0] - x1, pE[1] - y1
        J[0, 2], J[1, 2], J[5, 2] = -ry, rx, 1.0
        J[0, 3], J[1, 3], J[5, 3] = ry, -rx, -1.0
        # gamma turns the panel about j_B through the hinge.
        columns = [(yR, (pE[0] - Hx, pE[1] - Hy, pE[2] - hz))]
        columns += [(axes[j], (pE[0] - origins[j][0], pE[1] - origins[j][1], pE[2] - origins[j][2]))
                    for j in range(6)]  # the arm's joints 1..6 (joint 7 moves no point of z6)
        for k, (a, r) in enumerate(columns):
            col = PLATFORM_COUNT - 1 + k
            J[0, col] = a[1] * r[2] - a[2] * r[1]
            J[1, col] = a[2] * r[0] - a[0] * r[2]
            J[2, col] = a[0] * r[1] - a[1] * r[0]
            J[3, col], J[4, col], J[5, col] = a[0], a[1], a[2]
        J[3, -1], J[4, -1], J[5, -1] = axes[6][0], axes[6][1], axes[6][2]
        return X, np.moveaxis(J, (0, 1), (-2, -1))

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
