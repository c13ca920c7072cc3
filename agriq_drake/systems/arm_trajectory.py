"""ArmTrajectory: stream a limited, synchronized joint move to the arm at 100 Hz (paper sec. 3, arm move).

A thin LeafSystem over :class:`agriq_drake.planning.trajectories.JointMove`.
"""

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue

from agriq_drake.checks import check_time
from agriq_drake.params import ARM_JOINT_COUNT, load_robot_parameters
from agriq_drake.planning.trajectories import JointMove, wrap_to_pi
from agriq_drake.systems.faults import GuardedLeafSystem, SharedState
from agriq_drake.timing import TIMING

__all__ = ["ArmTrajectory", "DEFAULT_ACCELERATION_LIMIT", "DEFAULT_PERIOD"]

# rad/s^2 for every joint. The parameter file has no acceleration limit for the
# Jaco2: this is our choice, gentle enough for a sampling task (full speed, 0.63-0.84
# rad/s, is reached in under a second).
DEFAULT_ACCELERATION_LIMIT = 1.0
# s; the Jaco2 expects joint commands streamed at 100 Hz.
DEFAULT_PERIOD = TIMING.control_period
# rad per joint: with a position gain, a move is done only once the measured arm
# is this close to its end (0.3 deg: about 2 mm at the gripper). The profile's
# clock alone is not enough when the measurements lag (over LCM, under load).
ARRIVAL_TOLERANCE = math.radians(0.3)


@dataclasses.dataclass(frozen=True)
class _Activity(SharedState):
    """Abstract state: the last accepted goal, and the move towards it (None when holding)."""

    goal: np.ndarray | None = None
    move: JointMove | None = None
    start_time: float = 0.0
    refused: np.ndarray | None = None  # the last goal refused, not retried until it changes
    refusal: str = ""
    latched: bool = False  # the hold position was taken from a valid measurement
    interrupted: bool = False  # a safety stop came during the move: restart it from rest when the stop ends


class ArmTrajectory(GuardedLeafSystem):
    """Joint-space moves of the Jaco2 within its speed and acceleration limits.

    .. pydrake_system::

        name: ArmTrajectory
        input_ports:
        - arm.position_measured
        - arm.goal
        - arm.goal_valid
        - arm.status_valid (optional)
        - safety.stopped_last_tick (optional)
        output_ports:
        - arm.position_requested
        - arm.velocity_requested
        - arm.arrived

    ``arm.position_measured`` (7) and ``arm.goal`` (7) are raw Kinova joint angles,
    rad; ``arm.goal_valid`` (1) says whether ``arm.goal`` is a goal (> 0.5). All
    inputs are vector ports, so they can be fixed, logged and exported like any
    other signal. The outputs are the reference the SafetyLimiter takes in
    (``*_requested``) and, as ``arm.arrived``, whether the last move is over.

    Every ``period`` seconds (an unrestricted update; ``arm.position_requested``
    and ``arm.arrived`` copy state):

    - when ``arm.goal_valid`` is set and ``arm.goal`` differs from the last accepted goal, a
      :class:`JointMove` starts from the measured position of that instant to the
      goal (continuous joints the short way round) and the goal is accepted;
    - during a move the state is the move's position and velocity at the current
      time and ``arm.arrived`` is 0;
    - when it is over, the state holds the move's end (the goal, or for a continuous
      joint its equivalent nearest the start) with zero velocity and ``arm.arrived`` = 1,
      with a ``position_gain`` only once the measured arm is within
      ARRIVAL_TOLERANCE of it.

    Before any goal the system holds the measured position latched once, in the
    initialization event or, if ``arm.status_valid`` (1) was not yet 1 there, in
    the first update where it is: never from a placeholder of zeros. Until then
    it commands zero velocity, ignores goals and reports ``arm.arrived`` = 1. An
    unconnected ``arm.status_valid`` counts as valid (a simulated arm).

    While ``safety.stopped_last_tick`` (1) is 1 (the SafetyLimiter holds the robot), a move
    in progress is interrupted: the position stays where the move was and the
    velocity is zero. When the stop ends the move restarts from rest, from the
    measured position, to the same end (a new JointMove). The arm then picks up
    speed along one straight joint-space line within this system's acceleration
    limits, instead of being handed the old profile at full speed, which the
    SafetyLimiter would ramp up joint by joint and so bend the gripper's path
    (centimetres, with the status stops of a lossy link). A new goal during a
    move also restarts from the measured position at rest (the commanded
    velocity then drops to zero for that sample).

    A goal outside the joint position limits, or non-finite (or a non-finite
    measured position to start from), is refused: no move starts, the current
    hold or move goes on, and :meth:`refusal` says why; the control loop never
    sees an exception and never a partial move.

    Parameters
    ----------
    period : float
        Update period, s (default 0.01: the arm's 100 Hz).
    acceleration_limits : float or array-like, shape (7,)
        rad/s^2, default :data:`DEFAULT_ACCELERATION_LIMIT` (a choice: the
        parameter file has none).
    position_gain : float
        1/s. With a gain k > 0 the velocity command becomes v + k (q - q_measured),
        within the speed limits, during a move and while holding: an arm driven by
        velocity (the Kinova's mode) then closes on the commanded path instead of
        keeping whatever it lost. 0 (the default) streams the profile as it is.
        The correction is the one part of ``arm.velocity_requested`` with direct
        feedthrough: it reads ``arm.position_measured`` when the output is
        evaluated, so a command sent right after a status is taken in closes on
        that status (``agriq deploy``'s loop publishes at that moment).
    parameters : RobotParameters, optional
        Source of the speed and position limits; default the shipped file.
    """

    def __init__(self, *, period=DEFAULT_PERIOD, acceleration_limits=DEFAULT_ACCELERATION_LIMIT, position_gain=0.0,
                 parameters=None):
        super().__init__()
        period = check_time("period", period)
        self._period = period
        arm = (parameters or load_robot_parameters()).arm
        self._speed_limits = np.asarray(arm.speed_limits_rad_per_s(), dtype=float)
        lower, upper = (np.asarray(limit, dtype=float) for limit in arm.position_limits_rad())
        self._lower, self._upper = lower, upper
        self._continuous = ~np.isfinite(lower)
        acceleration = np.asarray(acceleration_limits, dtype=float)
        if acceleration.shape not in ((), (ARM_JOINT_COUNT,)):
            raise ValueError(f"acceleration_limits: expected a scalar or shape ({ARM_JOINT_COUNT},), "
                             f"received shape {acceleration.shape}")
        acceleration = np.broadcast_to(acceleration, (ARM_JOINT_COUNT,))
        if not np.all(np.isfinite(acceleration) & (acceleration > 0.0)):
            raise ValueError(f"acceleration_limits: expected finite limits > 0 rad/s^2 (a scalar or "
                             f"{ARM_JOINT_COUNT} values), received {acceleration_limits!r}")
        self._acceleration_limits = acceleration.copy()
        position_gain = float(position_gain)
        if not (np.isfinite(position_gain) and position_gain >= 0.0):
            raise ValueError(f"position_gain: expected a finite gain >= 0 (1/s), received {position_gain!r}")
        self._position_gain = position_gain

        self._position_measured = self.DeclareVectorInputPort("arm.position_measured", ARM_JOINT_COUNT)
        self._goal = self.DeclareVectorInputPort("arm.goal", ARM_JOINT_COUNT)
        self._go = self.DeclareVectorInputPort("arm.goal_valid", 1)
        self._status_valid = self.DeclareVectorInputPort("arm.status_valid", 1)
        self._stopped = self.DeclareVectorInputPort("safety.stopped_last_tick", 1)

        self._position = self.DeclareDiscreteState(ARM_JOINT_COUNT)
        self._velocity = self.DeclareDiscreteState(ARM_JOINT_COUNT)
        self._done = self.DeclareDiscreteState(np.ones(1))
        # 1 while the velocity command closes on the reference (position_gain), 0 for a bare profile
        self._closing = self.DeclareDiscreteState(np.zeros(1))
        self._activity = self.DeclareAbstractState(AbstractValue.Make(_Activity()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._latch)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

        self.DeclareStateOutputPort("arm.position_requested", self._position)
        self.DeclareVectorOutputPort(
            "arm.velocity_requested", ARM_JOINT_COUNT, self._output_velocity,
            prerequisites_of_calc={self.xd_ticket(), self._position_measured.ticket()})
        self.DeclareStateOutputPort("arm.arrived", self._done)

    @property
    def acceleration_limits(self):
        """rad/s^2, shape (7,)."""
        return self._acceleration_limits.copy()

    @property
    def speed_limits(self):
        """rad/s, shape (7,), from the parameter file."""
        return self._speed_limits.copy()

    def refusal(self, context):
        """Why the last refused goal was refused ("" if none was)."""
        return context.get_abstract_state(self._activity).get_value().refusal

    def move(self, context):
        """The JointMove in progress or last finished (None before any goal)."""
        return context.get_abstract_state(self._activity).get_value().move

    def _arrived(self, goal, measured):
        """The measured arm is within ARRIVAL_TOLERANCE of ``goal`` on every joint (or, without
        a position gain, the arm is not being closed on: the profile's end is the answer)."""
        if self._position_gain == 0.0:
            return True
        if measured is None or not np.all(np.isfinite(measured)):
            return False
        error = measured - goal
        error = np.where(self._continuous, wrap_to_pi(error), error)
        return bool(np.all(np.abs(error) <= ARRIVAL_TOLERANCE))

    def _reference(self, state, position, velocity, closing):
        """The state's reference: position and profile velocity, and whether the command closes on it."""
        state.get_mutable_discrete_state(self._position).SetFromVector(position)
        state.get_mutable_discrete_state(self._velocity).SetFromVector(velocity)
        state.get_mutable_discrete_state(self._closing).SetAtIndex(0, 1.0 if closing else 0.0)

    def _hold(self, state, position, done=True, closing=False):
        self._reference(state, position, np.zeros(ARM_JOINT_COUNT), closing)
        state.get_mutable_discrete_state(self._done).SetAtIndex(0, 1.0 if done else 0.0)

    def _output_velocity(self, context, output):
        """The profile's velocity + position_gain (position - measured now), within the speed limits."""
        velocity = context.get_discrete_state(self._velocity).value()
        if self._position_gain == 0.0 or context.get_discrete_state(self._closing).value()[0] < 0.5:
            output.SetFromVector(velocity)
            return
        measured = self._position_measured.Eval(context)
        if not np.all(np.isfinite(measured)):
            output.SetFromVector(velocity)
            return
        position = context.get_discrete_state(self._position).value()
        output.SetFromVector(np.clip(velocity + self._position_gain * (position - measured),
                                     -self._speed_limits, self._speed_limits))

    def _valid(self, context):
        return not self._status_valid.HasValue(context) or self._status_valid.Eval(context)[0] > 0.5

    def _latch(self, context, state):
        measured = np.asarray(self._position_measured.Eval(context))
        if self._valid(context) and np.all(np.isfinite(measured)):
            self._hold(state, measured)
            state.get_mutable_abstract_state(self._activity).set_value(_Activity(latched=True))
        else:  # nothing to hold yet: stand still
            self._hold(state, context.get_discrete_state(self._position).value())

    def _restart(self, context, activity, time):
        """The interrupted move again, from rest at the measured position to its end, from ``time``."""
        measured = np.array(self._position_measured.Eval(context))
        try:
            move = JointMove(measured, activity.move.q_end, self._speed_limits, self._acceleration_limits,
                             self._continuous)
        except ValueError:  # no usable measurement: go on from where the reference was held
            held = context.get_discrete_state(self._position).value().copy()
            move = JointMove(held, activity.move.q_end, self._speed_limits, self._acceleration_limits,
                             self._continuous)
        return dataclasses.replace(activity, move=move, start_time=time, interrupted=False)

    def _check_goal(self, goal):
        if not np.all(np.isfinite(goal)):
            raise ValueError(f"arm.goal: expected finite joint angles, received {goal.tolist()}")
        outside = (goal < self._lower) | (goal > self._upper)
        if np.any(outside):
            k = int(np.argmax(outside))
            raise ValueError(f"arm.goal: joint {k + 1} at {goal[k]:.6g} rad is outside its limits "
                             f"[{self._lower[k]:.6g}, {self._upper[k]:.6g}] rad")

    def _update(self, context, state):
        activity = context.get_abstract_state(self._activity).get_value()
        if not activity.latched:
            self._latch(context, state)
            return
        time = context.get_time()
        if self._stopped.HasValue(context) and self._stopped.Eval(context)[0] > 0.5:
            if (activity.move is not None and not activity.interrupted
                    and time - activity.start_time < activity.move.duration):
                state.get_mutable_abstract_state(self._activity).set_value(
                    dataclasses.replace(activity, interrupted=True))
            self._reference(state, context.get_discrete_state(self._position).value(), np.zeros(ARM_JOINT_COUNT),
                            closing=False)
            return
        if activity.interrupted:
            activity = self._restart(context, activity, time)
            state.get_mutable_abstract_state(self._activity).set_value(activity)
        if self._go.Eval(context)[0] > 0.5:
            goal = np.array(self._goal.Eval(context))
            new = activity.goal is None or not np.array_equal(goal, activity.goal)
            if new and not (activity.refused is not None and np.array_equal(goal, activity.refused)):
                try:
                    self._check_goal(goal)
                    move = JointMove(self._position_measured.Eval(context), goal, self._speed_limits,
                                     self._acceleration_limits, self._continuous)
                except ValueError as error:
                    activity = dataclasses.replace(activity, refused=goal, refusal=str(error))
                else:
                    activity = _Activity(goal=goal, move=move, start_time=time, latched=True)
                state.get_mutable_abstract_state(self._activity).set_value(activity)
        if activity.move is None:  # holding the latched measurement
            self._reference(state, context.get_discrete_state(self._position).value(), np.zeros(ARM_JOINT_COUNT),
                            closing=True)
            return
        elapsed = time - activity.start_time
        if elapsed >= activity.move.duration:
            measured = np.asarray(self._position_measured.Eval(context))
            self._hold(state, activity.move.q_end, done=self._arrived(activity.move.q_end, measured), closing=True)
            return
        self._reference(state, activity.move.position(elapsed), activity.move.velocity(elapsed), closing=True)
        state.get_mutable_discrete_state(self._done).SetAtIndex(0, 0.0)
