"""Synchronized joint-space moves under per-joint speed and acceleration limits.

The arm move of the pick pipeline (paper sec. 3, last phase) goes from the measured
joint position to the IK solution of the target. :class:`JointMove` is a straight
line in joint space, ``q(t) = q_start + delta * s(t)``, with one trapezoidal (or,
for short moves, triangular) time scaling ``s(t)`` from 0 to 1 shared by all joints:

- every joint starts and stops at the same instants (synchronized);
- ``|qdot_i| = |delta_i| sdot <= speed_limits[i]`` and
  ``|qddot_i| = |delta_i| sddot <= acceleration_limits[i]``, because ``s`` runs at
  the largest speed and acceleration that the most constrained joint allows;
- a limited joint stays inside its position limits when both ends are inside them
  (a straight segment stays in the box that holds its ends).

The duration is time-optimal for a straight-line move. It equals the slowest joint's
own time-optimal (independent) duration when one joint is the bottleneck for both
speed and acceleration, and is a little longer otherwise ("time-optimal-ish").

Continuous joints (``continuous_mask``) move the short way round: their
displacement is wrapped to (-pi, pi], so the move ends at the equivalent of
``q_goal`` nearest to ``q_start`` (:attr:`JointMove.q_end`), which differs from
``q_goal`` by a multiple of 2 pi when the wrap applies.

Example: one joint, 1 rad at 0.5 rad/s and 1 rad/s^2 accelerates for 0.5 s,
cruises for 1.5 s and brakes for 0.5 s.

>>> move = JointMove([0.0], [1.0], [0.5], [1.0])
>>> float(move.duration)
2.5
>>> move.position(1.25).round(6).tolist()
[0.5]
"""

import math

import numpy as np

__all__ = ["JointMove", "wrap_to_pi"]


def wrap_to_pi(angle):
    """``angle`` plus the multiple of 2 pi that brings it into (-pi, pi].

    >>> wrap_to_pi([3 * np.pi / 2, -np.pi, np.pi]).round(6).tolist()
    [-1.570796, 3.141593, 3.141593]
    """
    angle = np.asarray(angle, dtype=float)
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def _check_vector(value, name, size=None):
    try:
        x = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a numeric array of shape (n,), received {value!r}") from None
    if x.ndim != 1 or x.size == 0 or (size is not None and x.shape != (size,)):
        expected = "(n,) with n >= 1" if size is None else f"({size},)"
        raise ValueError(f"{name}: expected shape {expected}, received shape {x.shape}")
    if not np.all(np.isfinite(x)):
        index = int(np.argmax(~np.isfinite(x)))
        raise ValueError(f"{name}: expected finite values, received {x[index]} at index {index}")
    return x


def _check_limits(value, name, size):
    x = _check_vector(value, name, size)
    if np.any(x <= 0.0):
        index = int(np.argmax(x <= 0.0))
        raise ValueError(f"{name}: expected limits > 0, received {x[index]} at index {index}")
    return x


# rad: a displacement below this binds no limit (far under any joint encoder's resolution).
_NEGLIGIBLE_DISTANCE = 1e-12


class JointMove:
    """A synchronized rest-to-rest joint move with a trapezoidal time scaling.

    Parameters
    ----------
    q_start, q_goal : array-like, shape (n,)
        Joint positions at the start and the goal, rad.
    speed_limits : array-like, shape (n,)
        Joint speed limits > 0, rad/s.
    acceleration_limits : array-like, shape (n,)
        Joint acceleration limits > 0, rad/s^2.
    continuous_mask : array-like of bool, shape (n,), optional
        True for continuous joints (no position limits). Default: none.
    short_way_round : bool
        When True (default) continuous joints travel the wrapped displacement in
        (-pi, pi]; when False every joint travels ``q_goal - q_start`` literally.

    Attributes
    ----------
    q_start, q_end : ndarray, shape (n,)
        Where the move starts and ends. ``q_end`` is ``q_goal`` exactly for every
        joint whose displacement was not wrapped.
    delta : ndarray, shape (n,)
        ``q_end - q_start``.
    duration : float
        Seconds; 0 for a zero-length move.
    """

    def __init__(self, q_start, q_goal, speed_limits, acceleration_limits, continuous_mask=None,
                 *, short_way_round=True):
        q_start = _check_vector(q_start, "q_start")
        n = q_start.size
        q_goal = _check_vector(q_goal, "q_goal", n)
        self.speed_limits = _check_limits(speed_limits, "speed_limits", n)
        self.acceleration_limits = _check_limits(acceleration_limits, "acceleration_limits", n)
        if continuous_mask is None:
            continuous = np.zeros(n, dtype=bool)
        else:
            continuous = np.asarray(continuous_mask)
            if continuous.shape != (n,) or continuous.dtype != bool:
                raise ValueError(f"continuous_mask: expected booleans of shape ({n},), "
                                 f"received dtype {continuous.dtype} and shape {continuous.shape}")
        difference = q_goal - q_start
        wrap = continuous & bool(short_way_round) & ((difference > np.pi) | (difference <= -np.pi))
        self.q_start = q_start
        self.q_end = np.where(wrap, q_start + wrap_to_pi(difference), q_goal)
        self.delta = self.q_end - q_start
        self.continuous_mask = continuous

        # Limits of the shared scaling s in [0, 1]: joints that do not move do not bind, nor does
        # one that moves less than _NEGLIGIBLE_DISTANCE (its limit over its distance would overflow).
        distance = np.abs(self.delta)
        moving = distance > _NEGLIGIBLE_DISTANCE
        if not np.any(moving):
            self._s_speed = self._s_acceleration = math.inf
            self._t_accelerate = self.duration = 0.0
            return
        s_speed_max = float(np.min(self.speed_limits[moving] / distance[moving]))
        self._s_acceleration = float(np.min(self.acceleration_limits[moving] / distance[moving]))
        # Triangular when the speed limit is not reached over the unit distance.
        self._s_speed = min(s_speed_max, math.sqrt(self._s_acceleration))
        self._t_accelerate = self._s_speed / self._s_acceleration
        self.duration = 1.0 / self._s_speed + self._t_accelerate

    def _times(self, t):
        t = np.asarray(t, dtype=float)
        if np.any(np.isnan(t)):
            raise ValueError(f"t: expected times (seconds), received NaN in {t!r}")
        return np.clip(t, 0.0, self.duration)

    def _scaling(self, t):
        """s, sdot and sddot at clamped times ``t``, each of t's shape."""
        if self.duration == 0.0:
            zero = np.zeros_like(t)
            return np.ones_like(t), zero, zero
        a, v, ta, T = self._s_acceleration, self._s_speed, self._t_accelerate, self.duration
        rising, falling = t < ta, t > T - ta
        to_go = T - t
        s = np.where(rising, 0.5 * a * t**2,
                     np.where(falling, 1.0 - 0.5 * a * to_go**2, 0.5 * a * ta**2 + v * (t - ta)))
        sdot = np.where(rising, a * t, np.where(falling, a * to_go, v))
        sddot = np.where(rising, a, np.where(falling, -a, 0.0))
        # End exactly on q_end (the piecewise formula can miss by an ulp).
        s = np.where(t >= T, 1.0, s)
        return s, sdot, sddot

    def _scaling_at(self, t):
        """:meth:`_scaling` of one time ``t`` (a float), as floats: the same operations in the
        same order, so the same numbers, without numpy's cost on 0-d arrays (the controller
        asks for one instant per tick)."""
        if math.isnan(t):
            raise ValueError(f"t: expected times (seconds), received NaN in {t!r}")
        if self.duration == 0.0:
            return 1.0, 0.0, 0.0
        a, v, ta, T = self._s_acceleration, self._s_speed, self._t_accelerate, self.duration
        t = min(max(t, 0.0), T)
        if t < ta:
            s, sdot, sddot = 0.5 * a * t**2, a * t, a
        elif t > T - ta:
            to_go = T - t
            s, sdot, sddot = 1.0 - 0.5 * a * to_go**2, a * to_go, -a
        else:
            s, sdot, sddot = 0.5 * a * ta**2 + v * (t - ta), v, 0.0
        return (1.0 if t >= T else s), sdot, sddot

    def position(self, t):
        """Joint positions at times ``t`` (scalar or array), shape t.shape + (n,), rad."""
        if isinstance(t, float):
            s = self._scaling_at(t)[0]
            return self.q_end.copy() if s >= 1.0 else self.q_start + s * self.delta
        s, _, _ = self._scaling(self._times(t))
        q = self.q_start + s[..., None] * self.delta
        return np.where(s[..., None] >= 1.0, self.q_end, q)

    def velocity(self, t):
        """Joint velocities at times ``t``, shape t.shape + (n,), rad/s."""
        if isinstance(t, float):
            return self._scaling_at(t)[1] * self.delta
        _, sdot, _ = self._scaling(self._times(t))
        return sdot[..., None] * self.delta

    def acceleration(self, t):
        """Joint accelerations at times ``t``, shape t.shape + (n,), rad/s^2.

        Piecewise constant; at a switching instant the value of the later piece.
        """
        _, _, sddot = self._scaling(self._times(t))
        return sddot[..., None] * self.delta

    def sample(self, period):
        """Sample the move every ``period`` seconds from 0, ending with the final instant.

        Returns
        -------
        times : ndarray, shape (m,)
            0, period, 2 period, ... and ``duration`` last (added when it is not
            already a multiple of the period); ``[0.0]`` for a zero-length move.
        positions, velocities : ndarray, shape (m, n)
        """
        if not (isinstance(period, (int, float, np.floating, np.integer))
                and math.isfinite(period) and period > 0.0):
            raise ValueError(f"period: expected a finite number of seconds > 0, received {period!r}")
        count = int(math.floor(self.duration / period + 1e-9)) + 1
        times = np.arange(count) * float(period)
        times = times[times <= self.duration]
        if times[-1] < self.duration:
            times = np.append(times, self.duration)
        return times, self.position(times), self.velocity(times)
