"""ArmTrajectory: stream a limited, synchronized joint move to the arm at 100 Hz (paper sec. 3, arm move).

A thin LeafSystem over :mod:`agriq_drake.planning.arm_moves`, whose moves are
:class:`agriq_drake.planning.trajectories.JointMove`.
"""

import numpy as np
from pydrake.common.value import AbstractValue

from agriq_drake.checks import check_time
from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.planning import arm_moves
from agriq_drake.planning.arm_moves import ARRIVAL_TOLERANCE, ArmInputs, ArmLimits, Reference
from agriq_drake.systems.faults import GuardedLeafSystem
from agriq_drake.systems.port_reads import PortReads, value_or
from agriq_drake.timing import TIMING
from agriq_drake.values import sealed

__all__ = ["ArmTrajectory", "ARRIVAL_TOLERANCE", "DEFAULT_ACCELERATION_LIMIT", "DEFAULT_PERIOD"]

# rad/s^2 for every joint. The parameter file has no acceleration limit for the
# Jaco2: this is our choice, gentle enough for a sampling task (full speed, 0.63-0.84
# rad/s, is reached in under a second).
DEFAULT_ACCELERATION_LIMIT = 1.0
# s; the Jaco2 expects joint commands streamed at 100 Hz.
DEFAULT_PERIOD = TIMING.control_period
# What an unconnected flag reads as (value_or): status valid, not stopped.
_ONE, _ZERO = sealed(np.ones(1)), sealed(np.zeros(1))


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

    The discrete state is the :class:`~agriq_drake.planning.arm_moves.Reference`
    (position, velocity, arrived, closing), the abstract state the
    :class:`~agriq_drake.planning.arm_moves.Activity`; the initialization event
    is :func:`~agriq_drake.planning.arm_moves.latch`, the periodic update
    :func:`~agriq_drake.planning.arm_moves.update` and ``arm.velocity_requested``
    :func:`~agriq_drake.planning.arm_moves.velocity_command`. Every ``period``
    seconds (an unrestricted update; ``arm.position_requested`` and
    ``arm.arrived`` copy state):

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
    parameters : RobotParameters
        Source of the speed and position limits (agriq_drake.params).
    """

    def __init__(self, *, parameters, period=DEFAULT_PERIOD, acceleration_limits=DEFAULT_ACCELERATION_LIMIT,
                 position_gain=0.0):
        super().__init__()
        period = check_time("period", period)
        self._period = period
        arm = parameters.arm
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
        self._limits = ArmLimits(self._speed_limits, self._acceleration_limits, lower, upper, ~np.isfinite(lower),
                                 position_gain)

        self._position_measured = self.DeclareVectorInputPort("arm.position_measured", ARM_JOINT_COUNT)
        self._goal = self.DeclareVectorInputPort("arm.goal", ARM_JOINT_COUNT)
        self._goal_valid = self.DeclareVectorInputPort("arm.goal_valid", 1)
        self._status_valid = self.DeclareVectorInputPort("arm.status_valid", 1)
        self._stopped = self.DeclareVectorInputPort("safety.stopped_last_tick", 1)

        self._position = self.DeclareDiscreteState(ARM_JOINT_COUNT)
        self._velocity = self.DeclareDiscreteState(ARM_JOINT_COUNT)
        self._arrived = self.DeclareDiscreteState(np.ones(1))
        # 1 while the velocity command closes on the reference (position_gain), 0 for a bare profile
        self._closing = self.DeclareDiscreteState(np.zeros(1))
        self._activity = self.DeclareAbstractState(AbstractValue.Make(arm_moves.Activity()))
        self._readers = self._make_readers()
        self.DeclareInitializationUnrestrictedUpdateEvent(self._latch)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

        self.DeclareStateOutputPort("arm.position_requested", self._position)
        self.DeclareVectorOutputPort("arm.velocity_requested", ARM_JOINT_COUNT, self._velocity_requested,
                                     prerequisites_of_calc={self.xd_ticket(), self._position_measured.ticket()})
        self.DeclareStateOutputPort("arm.arrived", self._arrived)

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
        return self._get_activity(context).refusal

    def move(self, context):
        """The JointMove in progress or last finished (None before any goal)."""
        return self._get_activity(context).move

    def _get_activity(self, context):
        return context.get_abstract_state(self._activity).get_value()

    def _reference(self, context):
        """The reference held in ``context`` (its arrays are views of the state: read, never write)."""
        x = context.get_discrete_state
        return Reference(x(self._position).value(), x(self._velocity).value(),
                         x(self._arrived).value()[0] > 0.5, x(self._closing).value()[0] >= 0.5)

    def _velocity_requested(self, context, output):
        x = context.get_discrete_state
        velocity = x(self._velocity).value()
        if self._limits.position_gain == 0.0 or x(self._closing).value()[0] < 0.5:  # the bare profile
            output.SetFromVector(velocity)
        else:
            output.SetFromVector(arm_moves.closing_velocity(self._limits, velocity, x(self._position).value(),
                                                            self._position_measured.Eval(context)))

    def _make_readers(self):
        valid, stopped = self._status_valid, self._stopped
        readers = dict(measured=lambda c: np.array(self._position_measured.Eval(c)),
                       goal=lambda c: np.array(self._goal.Eval(c)),
                       goal_valid=lambda c: self._goal_valid.Eval(c)[0] > 0.5,
                       status_valid=lambda c: value_or(valid, c, _ONE)[0] > 0.5,  # unconnected: valid
                       stopped=lambda c: value_or(stopped, c, _ZERO)[0] > 0.5)  # unconnected: never
        assert tuple(readers) == ArmInputs._fields
        return readers

    def _store(self, state, old, old_activity, reference, activity):
        """Write what changed from (``old``, ``old_activity``): ``state`` starts as a copy of the context's."""
        discrete = state.get_mutable_discrete_state
        if reference.position is not old.position:
            discrete(self._position).SetFromVector(reference.position)
        if reference.velocity is not old.velocity:
            discrete(self._velocity).SetFromVector(reference.velocity)
        if reference.done != old.done:
            discrete(self._arrived).SetAtIndex(0, 1.0 if reference.done else 0.0)
        if reference.closing != old.closing:
            discrete(self._closing).SetAtIndex(0, 1.0 if reference.closing else 0.0)
        if activity is not old_activity:
            state.get_mutable_abstract_state(self._activity).set_value(activity)

    def _latch(self, context, state):
        reference, activity = self._reference(context), self._get_activity(context)
        self._store(state, reference, activity,
                    *arm_moves.latch(reference, activity, PortReads(self._readers, context)))

    def _update(self, context, state):
        reference, activity = self._reference(context), self._get_activity(context)
        self._store(state, reference, activity,
                    *arm_moves.update(self._limits, reference, activity, PortReads(self._readers, context),
                                      context.get_time()))
