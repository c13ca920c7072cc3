"""SafetyLimiter: the last system before the station; what leaves the controller is within limits.

docs/safety.md rules 1-4, 6, 9 and 10, applied to the values actually handed to the
station (and so published on LCM by the hardware station):

- limits: wheel speeds and wheel acceleration, pitch rate and the pitch range,
  arm joint speeds, per-tick velocity steps (acceleration), the arm's position
  reference inside its limits minus a margin and moving at most one tick of the
  speed limit, and no velocity that pushes a joint (or the panel) past its
  limit minus the margin; finger speeds, and no finger velocity that closes a
  finger already closed or opens one already open (the fingers are part of the
  arm: the same request, watchdog and stops);
- a request that is not finite is not a command: the last valid one is held
  until the watchdog (100 ms for the base and pitch, 50 ms for the arm), then
  that part stops;
- a safe stop sets every velocity to zero at once (not ramped by the
  acceleration limit) and holds the arm at its measured pose of that instant:
  while either status is not valid (start-up, and a status older than its
  timeout on the hardware station; the pose held is the last one measured with
  a valid status, never a placeholder), while the e-stop is latched (``safety.estop``
  1 latches, 2 resets; nothing else does), and for good once a controller system
  has raised (a :class:`~agriq_drake.systems.faults.FaultLog` with a fault).

The outputs are direct feedthrough of the requests, so a stop reaches the
station in the same tick; the periodic update (every ``period``) remembers what
was handed over, which the next tick's step and acceleration limits start from,
and the station executes that very command (one decision per tick).
"""

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from agriq_drake.checks import check_time
from agriq_drake.params import ARM_JOINT_COUNT, HAND_FINGER_COUNT
from agriq_drake.planning.base_placement import PITCH_MARGIN as PLANNER_PITCH_MARGIN
from agriq_drake.planning.pick import LIMIT_MARGIN
from agriq_drake.systems.port_reads import value_or
from agriq_drake.timing import TIMING
from agriq_drake.values import FrozenValue, sealed

__all__ = ["SafetyLimiter", "ESTOP_NONE", "ESTOP_STOP", "ESTOP_RESET", "ARM_ACCELERATION_LIMIT",
           "WHEEL_ACCELERATION_LIMIT", "ARM_WATCHDOG", "BASE_WATCHDOG", "JOINT_MARGIN", "PITCH_MARGIN"]

# safety.estop: what the last e-stop message said.
ESTOP_NONE, ESTOP_STOP, ESTOP_RESET = 0, 1, 2
# s without a valid request before that part stops (docs/safety.md rules 1-2; agriq_drake.timing).
BASE_WATCHDOG = TIMING.base_watchdog
ARM_WATCHDOG = TIMING.arm_watchdog
# rad/s^2 per joint: twice ArmTrajectory's profile (1 rad/s^2), so that a planned
# move passes untouched and a jump in the request does not. [choice]
ARM_ACCELERATION_LIMIT = 2.0
# rad/s^2 per wheel side: 0.6 m/s^2 at the 0.2032 m wheel, twice the base
# motion's along-row acceleration. [choice]
WHEEL_ACCELERATION_LIMIT = 3.0
# Margins inside the position limits (docs/safety.md rule 6; drake-iiwa-driver clamps at
# limit - 1 deg). The arm's: the planner's LIMIT_MARGIN, so that every planned goal
# is one the limiter lets the arm reach; the pitch's, the base planner's.
JOINT_MARGIN = LIMIT_MARGIN
PITCH_MARGIN = PLANNER_PITCH_MARGIN
# Slack on the per-tick position step, for rounding.
_STEP_SLACK = 1e-12


@dataclasses.dataclass(frozen=True)
class _Memory(FrozenValue):
    """What was handed to the station at the last tick, and the watchdogs' clocks."""

    wheels: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    pitch_rate: float = 0.0
    arm_velocity: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(ARM_JOINT_COUNT))
    arm_position: np.ndarray | None = None  # None until a valid status gave a pose
    finger_velocity: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(HAND_FINGER_COUNT))
    base_request: tuple | None = None  # (wheels, pitch_rate) of the last valid request
    base_request_time: float = -math.inf
    arm_request: tuple | None = None  # (position, velocity, finger velocity) of the last valid request
    arm_request_time: float = -math.inf
    estop_latched: bool = False
    stopped: bool = True  # the last tick was a safe stop (the start is one)
    hold: np.ndarray | None = None  # the arm pose held while stopped
    last_measured: np.ndarray | None = None  # the last arm pose measured with a valid status
    reasons: tuple = ("waiting for the first valid status",)
    stops: int = 0  # safe stops entered
    time: float = -math.inf  # the instant these commands were decided for (and committed at)


@dataclasses.dataclass(frozen=True)
class _Decision(FrozenValue):
    """One tick's outputs and the memory they leave."""

    wheels: np.ndarray
    pitch_rate: float
    arm_position: np.ndarray
    arm_velocity: np.ndarray
    finger_velocity: np.ndarray
    memory: _Memory


_NO_FINGER_MOTION = sealed(np.zeros(HAND_FINGER_COUNT))


def _decision(memory, wheels, pitch_rate, arm_position, arm_velocity, finger_velocity, **changes):
    """The _Decision of these commands, whose memory is ``memory`` with ``changes`` and the
    commands themselves (what the tick hands over is what the next one starts from)."""
    return _handed_over(memory.replace(wheels=wheels, pitch_rate=pitch_rate, arm_position=arm_position,
                                       arm_velocity=arm_velocity, finger_velocity=finger_velocity, **changes))


def _handed_over(memory):
    """The _Decision whose commands are the ones ``memory`` holds (it shares their frozen arrays)."""
    return _Decision(memory.wheels, memory.pitch_rate, memory.arm_position, memory.arm_velocity,
                     memory.finger_velocity, memory)


def _finite(x):
    """Whether every value of the float array ``x`` is finite (on floats: a fifth of numpy's time on 7)."""
    return all(map(math.isfinite, x.tolist()))


def _clip(x, lower, upper):
    """``np.clip(x, lower, upper)``, the same numbers (NaN and signed zeros included), in two
    ufunc calls instead of numpy's Python wrapper: several µs less on the arrays of one tick."""
    return np.minimum(np.maximum(x, lower), upper)


class SafetyLimiter(LeafSystem):
    """Limits, watchdogs and safe stops on every command the controller hands to the station.

    .. pydrake_system::

        name: SafetyLimiter
        input_ports:
        - base.wheel_velocity_requested
        - base.pitch_rate_requested
        - arm.position_requested
        - arm.velocity_requested
        - hand.finger_velocity_requested (optional)
        - arm.position_measured
        - hand.finger_position_measured
        - base.pitch_measured
        - arm.status_valid
        - base.status_valid
        - safety.estop
        output_ports:
        - base.wheel_velocity_commanded
        - base.pitch_rate_commanded
        - arm.position_commanded
        - arm.velocity_commanded
        - hand.finger_velocity_commanded
        - safety.stopped
        - safety.reasons
        - safety.stopped_last_tick

    See the module docstring for the rules. ``safety.stopped`` is 1 during a safe
    stop; ``safety.reasons`` (abstract, a tuple of str) says why ("" parts
    omitted): the e-stop, a status, a watchdog, or each controller fault of
    ``fault_log``. A ``safety.estop`` left unconnected never stops; a
    ``hand.finger_velocity_requested`` left unconnected requests no finger motion.
    ``safety.stopped_last_tick`` is ``safety.stopped`` as last committed (the
    command handed over at the last tick): state only, so a system that reads it
    in its own update (ArmTrajectory) does not make the limiter decide again.

    The memory of "what was handed over last tick" (the base of the acceleration
    and step limits) is committed at each tick by a periodic update, from the
    outputs as they are at that instant, before any update of the tick. Once
    the tick of an instant has committed, the outputs at that instant are the
    committed commands, not a second decision: a station that updates after the
    commit at the same instant (the simulated stations) executes exactly what
    was committed, and the limiter decides once per tick. Before the commit,
    the outputs are the decision the commit then keeps: ``agriq deploy``'s loop
    takes the statuses in, publishes, and only then runs the updates, so what
    it sends is what is committed (the same inputs, the cached decision).

    Parameters
    ----------
    period : float
        s, the controller's tick (commands at 100 Hz).
    fault_log : FaultLog, optional
        The controller systems' exceptions; any fault stops for good.
    parameters : RobotParameters
        The robot's limits (agriq_drake.params).
    """

    def __init__(self, *, parameters, period=TIMING.control_period, fault_log=None):
        super().__init__()
        period = check_time("period", period)
        self._period = period
        self._fault_log = fault_log
        params = parameters
        lower, upper = (np.array(x, dtype=float) for x in params.arm.position_limits_rad())
        self._lower, self._upper = lower + JOINT_MARGIN, upper - JOINT_MARGIN  # +-inf stay infinite
        self._arm_speed = np.array(params.arm.speed_limits_rad_per_s(), dtype=float)
        self._wheel_speed = float(params.base.wheel_speed_limit)
        self._pitch_rate_limit = float(params.pitch.rate_limit)
        self._pitch_lower = math.radians(params.pitch.lower_deg) + PITCH_MARGIN
        self._pitch_upper = math.radians(params.pitch.upper_deg) - PITCH_MARGIN
        self._finger_speed = float(params.hand.speed_limit)
        self._finger_closed = float(params.hand.closed_rad)

        self._in = {name: self.DeclareVectorInputPort(name, size) for name, size in (
            ("base.wheel_velocity_requested", 2), ("base.pitch_rate_requested", 1),
            ("arm.position_requested", ARM_JOINT_COUNT), ("arm.velocity_requested", ARM_JOINT_COUNT),
            ("hand.finger_velocity_requested", HAND_FINGER_COUNT), ("arm.position_measured", ARM_JOINT_COUNT),
            ("hand.finger_position_measured", HAND_FINGER_COUNT),
            ("base.pitch_measured", 1), ("arm.status_valid", 1), ("base.status_valid", 1), ("safety.estop", 1))}
        self._memory_index = self.DeclareAbstractState(AbstractValue.Make(_Memory()))
        tickets = {self.all_input_ports_ticket(), self.abstract_state_ticket(self._memory_index), self.time_ticket()}
        blank = _Decision(np.zeros(2), 0.0, np.zeros(ARM_JOINT_COUNT), np.zeros(ARM_JOINT_COUNT),
                          np.zeros(HAND_FINGER_COUNT), _Memory())
        self._decision = self.DeclareCacheEntry(
            "this tick's commands", ValueProducer(allocate=AbstractValue.Make(blank).Clone, calc=self._calc_decision),
            prerequisites_of_calc=tickets)
        decided = {self._decision.ticket()}
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._commit)
        self.DeclareVectorOutputPort("base.wheel_velocity_commanded", 2,
                                     lambda c, o: o.SetFromVector(self._decided(c).wheels),
                                     prerequisites_of_calc=decided)
        self.DeclareVectorOutputPort("base.pitch_rate_commanded", 1,
                                     lambda c, o: o.SetAtIndex(0, self._decided(c).pitch_rate),
                                     prerequisites_of_calc=decided)
        self.DeclareVectorOutputPort("arm.position_commanded", ARM_JOINT_COUNT,
                                     lambda c, o: o.SetFromVector(self._decided(c).arm_position),
                                     prerequisites_of_calc=decided)
        self.DeclareVectorOutputPort("arm.velocity_commanded", ARM_JOINT_COUNT,
                                     lambda c, o: o.SetFromVector(self._decided(c).arm_velocity),
                                     prerequisites_of_calc=decided)
        self.DeclareVectorOutputPort("hand.finger_velocity_commanded", HAND_FINGER_COUNT,
                                     lambda c, o: o.SetFromVector(self._decided(c).finger_velocity),
                                     prerequisites_of_calc=decided)
        self.DeclareVectorOutputPort("safety.stopped", 1,
                                     lambda c, o: o.SetAtIndex(0, 1.0 if self._decided(c).memory.stopped else 0.0),
                                     prerequisites_of_calc=decided)
        self.DeclareAbstractOutputPort("safety.reasons", lambda: AbstractValue.Make(()),
                                       lambda c, o: o.set_value(self._decided(c).memory.reasons),
                                       prerequisites_of_calc=decided)
        self.DeclareVectorOutputPort(
            "safety.stopped_last_tick", 1,
            lambda c, o: o.SetAtIndex(0, 1.0 if c.get_abstract_state(self._memory_index).get_value().stopped else 0.0),
            prerequisites_of_calc={self.abstract_state_ticket(self._memory_index)})

    # --- queries ---------------------------------------------------------------------------
    def _decided(self, context):
        return self._decision.Eval(context)

    def stops(self, context):
        """How many safe stops this context has entered."""
        return self._decided(context).memory.stops

    def committed(self, context):
        """The memory as the last tick committed it (a :class:`_Memory`: what was handed over then)."""
        return context.get_abstract_state(self._memory_index).get_value()

    def estop_latched(self, context):
        """Whether the e-stop is latched, as the last tick committed it."""
        return self.committed(context).estop_latched

    def latch_estop(self, context):
        """Latch the e-stop in ``context`` as a STOP would (a latch carried over from an earlier
        run of the controller): only a reset clears it."""
        state = context.get_mutable_abstract_state(self._memory_index)
        state.set_value(state.get_value().replace(estop_latched=True))

    # --- the rules -------------------------------------------------------------------------
    def _value(self, context, name, default=None):
        return value_or(self._in[name], context, default)  # a fresh float array (pydrake copies a vector port's)

    def _kept(self, context, name):
        """:meth:`_value` of an input the memory may keep: a fresh array, frozen without a copy."""
        value = self._value(context, name)
        return None if value is None else sealed(value)

    def _calc_decision(self, context, value):
        memory = context.get_abstract_state(self._memory_index).get_value()
        if memory.time == context.get_time():
            # This instant's tick has committed: its commands are the ones handed over.
            value.set_value(_handed_over(memory))
            return
        try:
            decision = self._decide(context)
        except Exception as error:  # noqa: BLE001 - the limiter itself must fail safe
            hold = memory.hold if memory.hold is not None else memory.arm_position
            hold = hold if hold is not None else np.zeros(ARM_JOINT_COUNT)
            decision = _decision(memory, np.zeros(2), 0.0, hold, np.zeros(ARM_JOINT_COUNT), _NO_FINGER_MOTION,
                                 stopped=True, reasons=(f"safety limiter: {type(error).__name__}: {error}",),
                                 time=context.get_time())
        value.set_value(decision)

    def _decide(self, context):
        memory = context.get_abstract_state(self._memory_index).get_value()
        now = context.get_time()
        # A measurement counts only when the arm's status is valid: before the first
        # status the receivers' placeholders are zeros, which must never be held.
        measured = self._kept(context, "arm.position_measured")
        arm_valid = self._value(context, "arm.status_valid", np.ones(1))[0] > 0.5
        measured = measured if arm_valid and measured is not None and _finite(measured) else None
        last_measured = measured if measured is not None else memory.last_measured

        # The e-stop latches on "stop" and only "reset" clears it.
        estop = self._value(context, "safety.estop", np.array([ESTOP_NONE]))[0]
        latched = memory.estop_latched
        if estop == ESTOP_STOP:
            latched = True
        elif estop == ESTOP_RESET:
            latched = False
        reasons = []
        if latched:
            reasons.append("e-stop latched (send a reset to resume)")
        for name in ("arm.status_valid", "base.status_valid"):
            valid = self._value(context, name, np.ones(1))[0]
            if not valid > 0.5:
                reasons.append(f"{name.split('.')[0]} status not valid (none yet, or stale)")

        # Requests and their watchdogs. They are read before the fault log: a request computed
        # now (direct feedthrough) whose computation raised is a fault of this very tick.
        wheels = self._kept(context, "base.wheel_velocity_requested")
        pitch_rate = self._value(context, "base.pitch_rate_requested")
        arm_position = self._kept(context, "arm.position_requested")
        arm_velocity = self._kept(context, "arm.velocity_requested")
        fingers = self._kept(context, "hand.finger_velocity_requested")
        fingers = _NO_FINGER_MOTION if fingers is None else fingers
        if self._fault_log is not None and len(self._fault_log):
            reasons += [f"controller fault: {line}" for line in self._fault_log.describe()]
        base_request, base_time = memory.base_request, memory.base_request_time
        if _finite(wheels) and _finite(pitch_rate):
            base_request, base_time = (wheels, float(pitch_rate[0])), now
        arm_request, arm_time = memory.arm_request, memory.arm_request_time
        if _finite(arm_position) and _finite(arm_velocity) and _finite(fingers):
            arm_request, arm_time = (arm_position, arm_velocity, fingers), now
        # (a nanosecond of slack: ticks are sums of floats, and 0.1 s must read as 0.1 s)
        base_live = base_request is not None and now - base_time <= BASE_WATCHDOG + 1e-9
        arm_live = arm_request is not None and now - arm_time <= ARM_WATCHDOG + 1e-9
        if base_request is not None and not base_live:
            reasons.append(f"base watchdog: no valid command for {now - base_time:.3f} s")
        if arm_request is not None and not arm_live:
            reasons.append(f"arm watchdog: no valid command for {now - arm_time:.3f} s")

        stopped = bool(reasons) or not (base_live and arm_live)
        if not reasons and stopped:
            reasons.append("no valid command yet")
        # What every outcome of this tick remembers besides its commands.
        kept = dict(base_request=base_request, base_request_time=base_time, arm_request=arm_request,
                    arm_request_time=arm_time, estop_latched=latched, reasons=tuple(reasons),
                    last_measured=last_measured, time=now)
        if stopped:
            hold = memory.hold if memory.stopped and memory.hold is not None else last_measured
            # With no pose to hold yet, the reference is a placeholder (velocity 0 is the command).
            reference = hold if hold is not None else (
                memory.arm_position if memory.arm_position is not None else np.zeros(ARM_JOINT_COUNT))
            return _decision(memory, np.zeros(2), 0.0, reference, np.zeros(ARM_JOINT_COUNT), _NO_FINGER_MOTION,
                             stopped=True, hold=hold, stops=memory.stops + (0 if memory.stopped else 1), **kept)

        dt = self._period
        # Base: speed, acceleration (from what was handed over last tick), pitch rate and range.
        wheels = _clip(base_request[0], -self._wheel_speed, self._wheel_speed)
        step = WHEEL_ACCELERATION_LIMIT * dt
        wheels = _clip(wheels, memory.wheels - step, memory.wheels + step)
        pitch_rate = float(_clip(base_request[1], -self._pitch_rate_limit, self._pitch_rate_limit))
        pitch = self._value(context, "base.pitch_measured", np.full(1, np.nan))[0]
        if math.isfinite(pitch) and ((pitch >= self._pitch_upper and pitch_rate > 0.0)
                                     or (pitch <= self._pitch_lower and pitch_rate < 0.0)):
            pitch_rate = 0.0
        # Arm: speed, acceleration, no push past a limit, the reference in limits and one tick away.
        velocity = _clip(arm_request[1], -self._arm_speed, self._arm_speed)
        step = ARM_ACCELERATION_LIMIT * dt
        previous_velocity = np.zeros(ARM_JOINT_COUNT) if memory.stopped else memory.arm_velocity
        velocity = _clip(velocity, previous_velocity - step, previous_velocity + step)
        if measured is not None:
            velocity = np.where(((measured >= self._upper) & (velocity > 0.0))
                                | ((measured <= self._lower) & (velocity < 0.0)), 0.0, velocity)
        position = _clip(arm_request[0], self._lower, self._upper)
        if memory.stopped:  # resuming: from the pose held, or the first valid measurement
            previous_position = memory.hold if memory.hold is not None else measured
        else:
            previous_position = memory.arm_position
        if previous_position is None:
            previous_position = position
        reach = self._arm_speed * dt + _STEP_SLACK
        position = _clip(position, previous_position - reach, previous_position + reach)
        # Fingers: speed, and none pushed past closed or open.
        finger_velocity = _clip(arm_request[2], -self._finger_speed, self._finger_speed)
        fingers_measured = self._value(context, "hand.finger_position_measured")
        if fingers_measured is not None and arm_valid:
            finger_velocity = np.where(((fingers_measured >= self._finger_closed) & (finger_velocity > 0.0))
                                       | ((fingers_measured <= 0.0) & (finger_velocity < 0.0)), 0.0, finger_velocity)
        return _decision(memory, sealed(wheels), pitch_rate, sealed(position), sealed(velocity),
                         sealed(finger_velocity), stopped=False, hold=None, **kept)

    def _commit(self, context, state):
        state.get_mutable_abstract_state(self._memory_index).set_value(self._decided(context).memory)
