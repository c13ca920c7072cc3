"""Kinematic model of the Agri.Q's articulated base (paper sec. 2.2, eq. 1-11).

Platform coordinates q_P = (x1, y1, phi1, delta, gamma) (eq. 1): the pose of the
front module {F} in the ground plane, the articulation angle delta = phi1 - phi2
(eq. 2) and the panel pitch gamma. Commands u_P = (omega_L, omega_R, gamma_dot):
the wheel speeds of the left and right sides of the front module (each side's two
wheels share one motor) and the pitch rate.

The front module is a differential drive (eq. 9-10):
    v1 = R (omega_L + omega_R) / 2,   phi1_dot = R (omega_R - omega_L) / i,
and the back module is towed without lateral slip (eq. 6), which gives eq. 7:
    delta_dot = phi1_dot - v1 sin(delta) / b,
with v1 signed (the paper writes |v1| for forward driving; the derivation holds
for either sign). Together, q_P_dot = G(q_P) u_P with G of eq. 11.

:meth:`BaseModel.step` integrates the model over a step with u_P held constant:
the front module's arc in closed form and delta by fourth-order Runge-Kutta on
substeps of at most STEP_SUBSTEP (the only equation without a simple closed
form), gamma exactly. It saturates commands to the parameter file's limits and
reports what it saturated, so a control loop never sees an exception from it.
"""

import dataclasses
import functools
import math

import numpy as np

from agriq_drake.kinematics import _checks

PLATFORM_COUNT = 5
COMMAND_COUNT = 3
# Largest Runge-Kutta substep for delta: global error about 1e-12 rad over 10 s.
STEP_SUBSTEP = 1e-3  # s
# numpy's sinc puts its machine epsilon in place of a zero argument.
_EPS = float(np.finfo(float).eps)


@dataclasses.dataclass
class WheelSpeeds:
    """Wheel speeds for a desired front-module motion.

    Attributes
    ----------
    omega_L, omega_R : ndarray (...), rad/s
    scale : ndarray (...)
        1 when the request was within the limits; otherwise the factor (< 1) by
        which speed and yaw rate were both scaled, keeping the path's curvature.
    limited_by : ndarray of str (...)
        "" within the limits, else "wheel speed" or "yaw rate" (the binding one).
    """

    omega_L: np.ndarray
    omega_R: np.ndarray
    scale: np.ndarray
    limited_by: np.ndarray


@dataclasses.dataclass
class StepResult:
    """One integration step of the base model.

    Attributes
    ----------
    q_P : ndarray (..., 5)
        Platform coordinates at the end of the step.
    u_applied : ndarray (..., 3)
        The command actually integrated, after saturation to the limits.
    saturated : ndarray of bool (..., 3)
        Which components of u_P were outside their limits and clipped.
    at_limit : ndarray of bool (..., 2)
        delta or gamma reached the end of its range during the step and was held
        there (the real robot's mechanical stop).
    """

    q_P: np.ndarray
    u_applied: np.ndarray
    saturated: np.ndarray
    at_limit: np.ndarray


class BaseModel:
    """The base model of one Agri.Q, from its :class:`~agriq_drake.params.BaseParameters`
    and :class:`~agriq_drake.params.PitchParameters`."""

    def __init__(self, base, pitch):
        self.wheel_radius = base.wheel_radius
        self.track_width = base.track_width
        self.module_distance = base.module_distance
        self.articulation_limit = base.articulation_limit
        self.wheel_speed_limit = base.wheel_speed_limit
        self.yaw_rate_limit = base.yaw_rate_limit
        self.control_period = base.control_period
        self.pitch_lower, self.pitch_upper = pitch.limits
        self.pitch_rate_limit = pitch.rate_limit

    # ------------------------------------------------------------------------------
    # Validation.

    def check_articulation(self, delta, name="delta"):
        _checks.check_within(delta, name, -self.articulation_limit, self.articulation_limit)

    def check_pitch(self, gamma, name="gamma"):
        _checks.check_within(gamma, name, self.pitch_lower, self.pitch_upper)

    def check_platform(self, q_P, name="q_P"):
        q_P = _checks.check_vectors(q_P, name, PLATFORM_COUNT, "coordinates")
        self.check_articulation(q_P[..., 3], f"{name}[3] (delta)")
        self.check_pitch(q_P[..., 4], f"{name}[4] (gamma)")
        return q_P

    # ------------------------------------------------------------------------------
    # The model.

    def G(self, q_P):
        """The 5 x 3 matrix of eq. 11, (..., 5, 3)."""
        return self._G(self.check_platform(q_P))

    def _G(self, q_P):
        R, i, b = self.wheel_radius, self.track_width, self.module_distance
        phi1, delta = q_P[..., 2], q_P[..., 3]
        G = np.zeros(q_P.shape[:-1] + (PLATFORM_COUNT, COMMAND_COUNT))
        G[..., 0, 0] = G[..., 0, 1] = 0.5 * R * np.cos(phi1)
        G[..., 1, 0] = G[..., 1, 1] = 0.5 * R * np.sin(phi1)
        G[..., 2, 0] = -R / i
        G[..., 2, 1] = R / i
        tow = 0.5 * R * np.sin(delta) / b
        G[..., 3, 0] = -R / i - tow
        G[..., 3, 1] = R / i - tow
        G[..., 4, 2] = 1.0
        return G

    def q_P_dot(self, q_P, u_P):
        """q_P_dot = G(q_P) u_P (eq. 3), (..., 5)."""
        q_P = self.check_platform(q_P)
        u_P = _checks.check_vectors(u_P, "u_P", COMMAND_COUNT, "commands")
        return np.einsum("...ij,...j->...i", self._G(q_P), u_P)

    def front_motion(self, u_P):
        """(v1, phi1_dot) of the front module for commands u_P (eq. 9-10)."""
        u_P = np.asarray(u_P, dtype=float)
        R, i = self.wheel_radius, self.track_width
        return 0.5 * R * (u_P[..., 0] + u_P[..., 1]), R * (u_P[..., 1] - u_P[..., 0]) / i

    def saturate(self, u_P):
        """Clip u_P to the wheel-speed and pitch-rate limits; (u, saturated (..., 3))."""
        limit = np.array([self.wheel_speed_limit, self.wheel_speed_limit, self.pitch_rate_limit])
        clipped = np.clip(u_P, -limit, limit)
        return clipped, clipped != u_P

    def step(self, q_P, u_P, dt, *, saturate=True):
        """Integrate the model over ``dt`` seconds with u_P held constant.

        Parameters
        ----------
        q_P : array-like (..., 5)
        u_P : array-like (..., 3)
            Out-of-limit components are clipped and reported in the result.
        dt : float > 0
        saturate : bool
            False integrates u_P as given (odometry of measured wheel speeds).

        Returns
        -------
        StepResult
        """
        one = self._valid_one(q_P, u_P, dt)
        if one is not None:  # one state and one command, valid: checked on floats
            return self._step_one(*one, saturate)
        q_P = self.check_platform(q_P)
        u_P = _checks.check_vectors(u_P, "u_P", COMMAND_COUNT, "commands")
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt: expected a finite duration > 0 s, received {dt!r}")
        if q_P.ndim == 1 and u_P.ndim == 1:
            return self._step_one(q_P, u_P, dt, saturate)
        q_P, u_P = _broadcast_pair(q_P, u_P)
        u, saturated = self.saturate(u_P) if saturate else (u_P, np.zeros(u_P.shape, bool))
        v, w = self.front_motion(u)
        x1, y1, phi1, delta, gamma = (q_P[..., k] for k in range(PLATFORM_COUNT))
        # Front module: an exact circular arc (a segment when w = 0).
        half = 0.5 * w * dt
        chord = v * dt * np.sinc(half / np.pi)  # numpy's sinc is sin(pi x) / (pi x)
        heading = phi1 + half
        x1 = x1 + chord * np.cos(heading)
        y1 = y1 + chord * np.sin(heading)
        phi1 = phi1 + w * dt
        # Back module: delta_dot = w - (v / b) sin(delta), v and w constant.
        delta = _articulation_rk4(np.sin, delta, v / self.module_distance, w, dt)
        gamma = gamma + u[..., 2] * dt
        delta_stop = np.abs(delta) > self.articulation_limit
        delta = np.clip(delta, -self.articulation_limit, self.articulation_limit)
        gamma_stop = (gamma < self.pitch_lower) | (gamma > self.pitch_upper)
        gamma = np.clip(gamma, self.pitch_lower, self.pitch_upper)
        q_next = np.stack([x1, y1, phi1, delta, gamma], axis=-1)
        return StepResult(q_P=q_next, u_applied=u, saturated=saturated,
                          at_limit=np.stack([delta_stop, gamma_stop], axis=-1))

    def _valid_one(self, q_P, u_P, dt):
        """(q_P, u_P, dt) as floats when they are one state and one command that pass
        :meth:`step`'s checks, else None (the checked path then raises, naming the argument)."""
        if not (_is_flat(q_P, PLATFORM_COUNT) and _is_flat(u_P, COMMAND_COUNT) and isinstance(dt, (float, int))):
            return None
        try:
            q = [float(value) for value in q_P]
            u = [float(value) for value in u_P]
        except (TypeError, ValueError):
            return None
        dt = float(dt)
        finite = math.isfinite
        if not (all(map(finite, q)) and all(map(finite, u)) and finite(dt) and dt > 0.0
                and -self.articulation_limit <= q[3] <= self.articulation_limit
                and self.pitch_lower <= q[4] <= self.pitch_upper):
            return None
        return q, u, dt

    def _step_one(self, q_P, u_P, dt, saturate):
        """:meth:`step` for one state and one command, on Python floats: the same operations in
        the same order as the batched path, so the same numbers to the last bit (a control loop
        steps one state at a time, where numpy's per-call cost would dominate)."""
        x1, y1, phi1, delta, gamma = (float(value) for value in q_P)
        requested = [float(value) for value in u_P]
        if saturate:
            limits = (self.wheel_speed_limit, self.wheel_speed_limit, self.pitch_rate_limit)
            u = [-limit if value < -limit else (limit if value > limit else value)
                 for value, limit in zip(requested, limits)]
        else:
            u = requested
        R, i = self.wheel_radius, self.track_width
        v, w = 0.5 * R * (u[0] + u[1]), R * (u[1] - u[0]) / i
        half = 0.5 * w * dt
        angle = math.pi * (half / math.pi)  # numpy's sinc, as the batched path computes it
        angle = angle if angle != 0.0 else _EPS
        chord = v * dt * (math.sin(angle) / angle)
        heading = phi1 + half
        x1 = x1 + chord * math.cos(heading)
        y1 = y1 + chord * math.sin(heading)
        phi1 = phi1 + w * dt
        delta = _articulation_rk4(math.sin, delta, v / self.module_distance, w, dt)
        gamma = gamma + u[2] * dt
        limit = self.articulation_limit
        delta_stop = abs(delta) > limit
        delta = -limit if delta < -limit else (limit if delta > limit else delta)
        gamma_stop = gamma < self.pitch_lower or gamma > self.pitch_upper
        gamma = self.pitch_lower if gamma < self.pitch_lower else (self.pitch_upper if gamma > self.pitch_upper
                                                                   else gamma)
        return StepResult(q_P=np.array([x1, y1, phi1, delta, gamma]), u_applied=np.array(u),
                          saturated=np.array([a != b for a, b in zip(u, requested)]),
                          at_limit=np.array([delta_stop, gamma_stop]))

    def integrate(self, q_P0, u_sequence, dt):
        """Apply each row of ``u_sequence`` (N, 3) for ``dt``; returns (N + 1, 5) states
        and the N step results' ``saturated`` (N, 3) and ``at_limit`` (N, 2)."""
        u_sequence = _checks.check_vectors(u_sequence, "u_sequence", COMMAND_COUNT, "commands")
        if u_sequence.ndim != 2:
            raise ValueError(f"u_sequence: expected shape (N, 3), received shape {u_sequence.shape}")
        states = [self.check_platform(q_P0, "q_P0")]
        saturated, at_limit = [], []
        for u in u_sequence:
            result = self.step(states[-1], u, dt)
            states.append(result.q_P)
            saturated.append(result.saturated)
            at_limit.append(result.at_limit)
        return np.array(states), np.array(saturated), np.array(at_limit)

    def wheel_speeds(self, speed, yaw_rate):
        """Wheel speeds giving front-module speed ``speed`` (m/s) and ``yaw_rate`` (rad/s).

        The inverse of eq. 9-10. A request beyond the wheel-speed or yaw-rate
        limit is scaled down, speed and yaw rate by the same factor so that the
        path keeps its curvature, and the result says so.
        """
        speed = np.asarray(speed, dtype=float)
        yaw_rate = np.asarray(yaw_rate, dtype=float)
        for name, value in (("speed", speed), ("yaw_rate", yaw_rate)):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name}: expected finite values, received {_checks.first_bad(np.atleast_1d(value))}")
        speed, yaw_rate = np.broadcast_arrays(speed, yaw_rate)
        R, i = self.wheel_radius, self.track_width
        omega_L = (speed - 0.5 * i * yaw_rate) / R
        omega_R = (speed + 0.5 * i * yaw_rate) / R
        largest = np.maximum(np.abs(omega_L), np.abs(omega_R))
        with np.errstate(divide="ignore"):
            by_wheels = np.where(largest > self.wheel_speed_limit, self.wheel_speed_limit / largest, 1.0)
            by_yaw = np.where(np.abs(yaw_rate) > self.yaw_rate_limit, self.yaw_rate_limit / np.abs(yaw_rate), 1.0)
        scale = np.minimum(by_wheels, by_yaw)
        limited_by = np.where(scale >= 1.0, "", np.where(by_wheels <= by_yaw, "wheel speed", "yaw rate"))
        return WheelSpeeds(omega_L=omega_L * scale, omega_R=omega_R * scale, scale=scale, limited_by=limited_by)

    def wheel_speed_pair(self, speed, yaw_rate):
        """:meth:`wheel_speeds` of one request on floats: (omega_L, omega_R, scale), the same
        numbers as its arrays' (the same operations in the same order), for a control tick."""
        speed, yaw_rate = float(speed), float(yaw_rate)
        if not (math.isfinite(speed) and math.isfinite(yaw_rate)):
            self.wheel_speeds(speed, yaw_rate)  # raises, naming the argument
        R, i = self.wheel_radius, self.track_width
        omega_L = (speed - 0.5 * i * yaw_rate) / R
        omega_R = (speed + 0.5 * i * yaw_rate) / R
        largest = max(abs(omega_L), abs(omega_R))
        by_wheels = self.wheel_speed_limit / largest if largest > self.wheel_speed_limit else 1.0
        by_yaw = self.yaw_rate_limit / abs(yaw_rate) if abs(yaw_rate) > self.yaw_rate_limit else 1.0
        scale = min(by_wheels, by_yaw)
        return omega_L * scale, omega_R * scale, scale

    def drive_straight(self, q_P, distance):
        """The base state after the front module drives ``distance`` metres straight
        ahead (negative: backwards) with the wheels turning together.

        Closed form: with phi1_dot = 0, eq. 7 gives d delta / d s = -sin(delta) / b,
        so tan(delta / 2) decays as exp(-s / b); gamma is unchanged. Raises
        ValueError if delta would leave its range (reversing can fold the base).
        """
        q_P = self.check_platform(q_P)
        distance = np.asarray(distance, dtype=float)
        if not np.all(np.isfinite(distance)):
            raise ValueError(f"distance: expected finite lengths (m), received {distance!r}")
        x1, y1, phi1, delta, gamma = np.broadcast_arrays(*(q_P[..., k] for k in range(PLATFORM_COUNT)), distance)[:5]
        distance = np.broadcast_to(distance, x1.shape)
        delta = 2.0 * np.arctan(np.tan(0.5 * delta) * np.exp(-distance / self.module_distance))
        self.check_articulation(delta, "delta after the drive")
        return np.stack([x1 + distance * np.cos(phi1), y1 + distance * np.sin(phi1), phi1, delta, gamma], axis=-1)

    def back_module_pose(self, q_P):
        """(x2, y2, phi2) of the back module (eq. 2, 4, 5), (..., 3)."""
        q_P = self.check_platform(q_P)
        phi2 = q_P[..., 2] - q_P[..., 3]
        b = self.module_distance
        return np.stack([q_P[..., 0] - b * np.cos(phi2), q_P[..., 1] - b * np.sin(phi2), phi2], axis=-1)


def _is_flat(x, size):
    """Whether ``x`` is one vector of ``size`` values (a 1-D array, a list or a tuple)."""
    if isinstance(x, np.ndarray):
        return x.shape == (size,)
    return isinstance(x, (list, tuple)) and len(x) == size


def _articulation_rk4(sin, delta, k, w, dt):
    """delta after ``dt`` of delta_dot = w - k sin(delta) (eq. 7, k = v / b; v and w constant), by
    fourth-order Runge-Kutta on substeps of at most STEP_SUBSTEP; ``sin`` is numpy's (arrays) or
    math's (floats), the same operations either way."""
    substeps = max(1, math.ceil(dt / STEP_SUBSTEP - 1e-9))
    h = dt / substeps
    for _ in range(substeps):
        k1 = w - k * sin(delta)
        k2 = w - k * sin(delta + 0.5 * h * k1)
        k3 = w - k * sin(delta + 0.5 * h * k2)
        k4 = w - k * sin(delta + h * k3)
        delta = delta + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return delta


def _broadcast_pair(q_P, u_P):
    shape = np.broadcast_shapes(q_P.shape[:-1], u_P.shape[:-1])
    return np.broadcast_to(q_P, shape + (PLATFORM_COUNT,)), np.broadcast_to(u_P, shape + (COMMAND_COUNT,))


@functools.lru_cache(maxsize=1)
def default_base():
    """The base of ``models/agriq_parameters.yaml``, loaded once."""
    from agriq_drake.params import load_robot_parameters

    params = load_robot_parameters()
    return BaseModel(params.base, params.pitch)
