"""HandController: the supervisor's "close" and "open" as finger velocities, and what the fingers found.

A thin LeafSystem over :mod:`agriq_drake.planning.hand`.
"""

from pydrake.common.value import AbstractValue

from agriq_drake.checks import check_time
from agriq_drake.params import HAND_FINGER_COUNT
from agriq_drake.planning import hand
from agriq_drake.planning.hand import HandCommand, HandLimits, Verdict
from agriq_drake.systems.faults import GuardedLeafSystem
from agriq_drake.timing import TIMING

__all__ = ["HandController", "HandCommand", "Verdict"]


class HandController(GuardedLeafSystem):
    """Closes and opens the KG-3 hand, and says whether it grasped, missed or lost an object.

    .. pydrake_system::

        name: HandController
        input_ports:
        - hand.command
        - hand.finger_position_measured
        output_ports:
        - hand.finger_velocity_requested
        - hand.verdict

    ``hand.command`` (1) is a :class:`HandCommand` (0 hold, 1 open, 2 close);
    ``hand.finger_position_measured`` (3) the finger angles, rad (Drake's finger
    convention). Every ``period`` an unrestricted update stores
    :func:`~agriq_drake.planning.hand.step`'s :class:`~agriq_drake.planning.hand.Grip`;
    ``hand.finger_velocity_requested`` (3, rad/s, to the SafetyLimiter) and
    ``hand.verdict`` (1, a :class:`Verdict`) are its velocity and verdict.

    Parameters
    ----------
    parameters : RobotParameters
        The hand's range and speed limit (agriq_drake.params).
    period : float
        s, the controller's tick.
    """

    def __init__(self, *, parameters, period=TIMING.control_period):
        super().__init__()
        period = check_time("period", period)
        self._limits = HandLimits(float(parameters.hand.closed_rad), float(parameters.hand.speed_limit))
        self._command = self.DeclareVectorInputPort("hand.command", 1)
        self._fingers = self.DeclareVectorInputPort("hand.finger_position_measured", HAND_FINGER_COUNT)
        self._grip = self.DeclareAbstractState(AbstractValue.Make(hand.Grip()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        grip = {self.abstract_state_ticket(self._grip)}
        self.DeclareVectorOutputPort("hand.finger_velocity_requested", HAND_FINGER_COUNT,
                                     lambda c, o: o.SetFromVector(self.grip(c).velocity), prerequisites_of_calc=grip)
        self.DeclareVectorOutputPort("hand.verdict", 1, lambda c, o: o.SetAtIndex(0, float(self.grip(c).verdict)),
                                     prerequisites_of_calc=grip)

    def grip(self, context):
        """The hand's :class:`~agriq_drake.planning.hand.Grip` in ``context``."""
        return context.get_abstract_state(self._grip).get_value()

    def _update(self, context, state):
        current = self.grip(context)
        command = int(round(self._command.Eval(context)[0]))
        if command not in HandCommand._value2member_map_:
            raise ValueError(f"hand.command: expected 0 (hold), 1 (open) or 2 (close), received {command}")
        new = hand.step(self._limits, current, command, self._fingers.Eval(context), context.get_time())
        if new is not current:  # ``state`` starts as a copy of the context's
            state.get_mutable_abstract_state(self._grip).set_value(new)
