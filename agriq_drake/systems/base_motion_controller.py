"""BaseMotionController: drive along the row to a goal and pitch the panel (paper sec. 3, base motion)."""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer

from agriq_drake.checks import check_time
from agriq_drake.kinematics.base import PLATFORM_COUNT
from agriq_drake.systems.faults import GuardedLeafSystem

# Along-row motion: a task choice, below the base's 1.285 m/s wheel-speed cap.
DEFAULT_SPEED = 0.3  # m/s
DEFAULT_ACCELERATION = 0.3  # m/s^2
# Row keeping: heading and lateral gains of the steering law (1/s, 1/m^2).
HEADING_GAIN = 2.0
LATERAL_GAIN = 10.0
PITCH_GAIN = 2.0  # 1/s, before the pitch-rate limit
POSITION_TOLERANCE = 0.005  # m
PITCH_TOLERANCE = math.radians(0.2)
# Ticks the base must stay within tolerance, commanded to rest, before it is done:
# with measurements that arrive late (the hardware station, about two ticks) the
# base would otherwise be declared done while it still rolls.
SETTLE_TICKS = 20


class BaseMotionController(GuardedLeafSystem):
    """Drives the front module along the row line to a goal and pitches the panel.

    .. pydrake_system::

        name: BaseMotionController
        input_ports:
        - q_P_estimated
        - base.goal
        output_ports:
        - base.wheel_velocity_requested
        - base.pitch_rate_requested
        - base.arrived

    ``base.goal`` is (x_row, y1_goal, gamma_goal): the row line x = x_row that the
    front module keeps to, heading along +j_O or -j_O (whichever it faces), the
    y1 to stop at, and the pitch. Every ``period`` the speed along the row follows
    a braking curve v = min(speed, sqrt(2 a |y1_goal - y1|)) whose changes are
    limited to ``acceleration``; the yaw rate steers back onto the row,
    omega = -k_h e_heading - k_l v e_lateral; both become wheel speeds within the
    wheel-speed and yaw-rate limits (scaled together, keeping the curvature), and
    the pitch rate is k (gamma_goal - gamma) within its limit. Within tolerance
    of y1_goal the speed asked for is zero. ``base.arrived`` is 1 once y1, the row line
    and gamma have been within tolerance with the base commanded to rest for
    SETTLE_TICKS ticks in a row. A non-finite input commands zero motion for
    that tick.

    The wheel speeds and the pitch rate (``*_requested``: the SafetyLimiter
    turns them into the station's commands) are the law evaluated on the inputs as
    they are when the outputs are read (direct feedthrough of ``q_P_estimated``
    and ``base.goal``; the speed ramp starts from the state's last speed), so a
    command sent right after a status is taken in answers that status. The
    periodic update stores what the law gave at the tick (the speed, the
    settled count and ``base.arrived``, which is state): the evaluation the tick's
    commands were computed from, before any system's update of that tick.
    """

    def __init__(self, *, kinematics, speed=DEFAULT_SPEED, acceleration=DEFAULT_ACCELERATION, period=None):
        super().__init__()
        self._base = kinematics.base
        self._period = check_time("period", period if period is not None else self._base.control_period)
        for name, value in (("speed", speed), ("acceleration", acceleration)):
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: expected a finite number > 0, received {value!r}")
        self._speed, self._acceleration = float(speed), float(acceleration)
        self._q_P = self.DeclareVectorInputPort("q_P_estimated", PLATFORM_COUNT)
        self._goal = self.DeclareVectorInputPort("base.goal", 3)
        # state: omega_L, omega_R, gamma_dot, done, v (the last speed along the heading),
        # ticks settled
        self._state = self.DeclareDiscreteState(np.zeros(6))
        # Unrestricted: the update reads the context as it is before any update of the tick, so it
        # stores the very law evaluation that the tick's commands were computed from (cached).
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        law = {self.xd_ticket(), self._q_P.ticket(), self._goal.ticket()}
        # One evaluation of the law per tick, shared by both command outputs and the update.
        self._law_entry = self.DeclareCacheEntry(
            "the law at this instant", ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(6)),
                                                     calc=lambda c, v: v.set_value(self._law(c))),
            prerequisites_of_calc=law)
        self.DeclareVectorOutputPort("base.wheel_velocity_requested", 2,
                                     lambda c, o: o.SetFromVector(self._law_now(c)[:2]), prerequisites_of_calc=law)
        self.DeclareVectorOutputPort("base.pitch_rate_requested", 1,
                                     lambda c, o: o.SetFromVector(self._law_now(c)[2:3]), prerequisites_of_calc=law)
        self.DeclareVectorOutputPort("base.arrived", 1, lambda c, o: o.SetFromVector(self._x(c)[3:4]),
                                     prerequisites_of_calc={self.xd_ticket()})

    def _x(self, context):
        return context.get_discrete_state(self._state).value()

    def _law_now(self, context):
        return self._law_entry.Eval(context)

    def _update(self, context, state):
        state.get_mutable_discrete_state(self._state).SetFromVector(self._law_now(context))

    def _law(self, context):
        """(omega_L, omega_R, gamma_dot, done, v, settled) from the inputs now and the last tick's state."""
        q_P = self._q_P.Eval(context).tolist()
        goal = self._goal.Eval(context).tolist()
        previous_speed, settled = self._x(context)[4:6].tolist()
        if not (all(map(math.isfinite, q_P)) and all(map(math.isfinite, goal))):
            return np.zeros(6)
        x1, y1, phi1, _, gamma = q_P
        x_row, y_goal, gamma_goal = goal
        forward = 1.0 if math.sin(phi1) >= 0.0 else -1.0  # the heading's direction along j_O
        heading_error = math.remainder(phi1 - forward * math.pi / 2, 2 * math.pi)
        lateral = -(x1 - x_row) * forward  # offset to the left of the direction of travel
        along = (y_goal - y1) * forward  # distance still to go, along the heading
        wanted = math.copysign(min(self._speed, math.sqrt(2.0 * self._acceleration * abs(along))), along)
        if abs(along) < POSITION_TOLERANCE:
            wanted = 0.0
        step = self._acceleration * self._period
        speed = min(max(wanted, previous_speed - step), previous_speed + step)
        yaw_rate = -HEADING_GAIN * heading_error - LATERAL_GAIN * speed * lateral
        omega_L, omega_R, scale = self._base.wheel_speed_pair(speed, yaw_rate)
        speed *= scale
        limit = self._base.pitch_rate_limit
        pitch_rate = min(max(PITCH_GAIN * (gamma_goal - gamma), -limit), limit)  # np.clip's numbers, on floats
        at_rest = (abs(along) < POSITION_TOLERANCE and abs(lateral) < POSITION_TOLERANCE
                   and abs(gamma_goal - gamma) < PITCH_TOLERANCE and speed == 0.0)
        settled = settled + 1.0 if at_rest else 0.0
        done = settled >= SETTLE_TICKS
        return np.array([omega_L, omega_R, pitch_rate, float(done), speed, settled])
