"""PickSupervisor: the crop-sampling task of paper sec. 3 (:mod:`agriq_drake.planning.pick_sequence`) as a LeafSystem."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import ValueProducer

from agriq_drake.checks import check_time
from agriq_drake.kinematics.base import PLATFORM_COUNT
from agriq_drake.kinematics.jaco2 import default_model
from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.planning import pick_sequence
from agriq_drake.planning.pick import check_places
from agriq_drake.planning.pick_sequence import ARM_MOVES, Inputs, Phase, TargetOutcome, Task
from agriq_drake.systems.faults import GuardedLeafSystem
from agriq_drake.systems.port_reads import PortReads, value_or
from agriq_drake.timing import TIMING
from agriq_drake.values import sealed

# Phase, ARM_MOVES and TargetOutcome are what the phase and report outputs carry.
__all__ = ["PickSupervisor", "Phase", "ARM_MOVES", "TargetOutcome"]

# What an unconnected optional flag reads as (value_or): true.
_ONE = sealed(np.ones(1))


class PickSupervisor(GuardedLeafSystem):
    """The crop-sampling task over ``target_count`` targets.

    .. pydrake_system::

        name: PickSupervisor
        input_ports:
        - perception.X_RT
        - perception.target_id
        - X_OR_estimated
        - q_P_estimated
        - arm.position_measured
        - placement
        - base.arrived
        - grasp.q_goal
        - grasp.q_approach
        - grasp.feasible
        - grasp.c_mod
        - arm.arrived
        - hand.verdict
        - placement.ready (optional)
        - grasp.ready (optional)
        - arm.status_valid (optional)
        - base.status_valid (optional)
        output_ports:
        - perception.request
        - target.X_OT
        - base.goal
        - target.X_RT
        - arm.goal
        - arm.goal_valid
        - hand.command
        - phase
        - target
        - report

    The abstract state is a :class:`~agriq_drake.planning.pick_sequence.State`.
    Every ``period`` seconds an unrestricted update reads the inputs into an
    :class:`~agriq_drake.planning.pick_sequence.Inputs` and stores
    :func:`~agriq_drake.planning.pick_sequence.step`'s new state; the outputs
    are :func:`~agriq_drake.planning.pick_sequence.outputs` of the state
    (``report``: the list of :class:`TargetOutcome`, a copy). The module says
    what the task does; here, what the ports carry.

    Each port meets the port of the same name: ``perception.*`` from the
    station; ``X_OR_estimated`` and ``q_P_estimated`` from BaseOdometry;
    ``target.X_OT`` to and ``placement*`` from BasePlacementPlanner;
    ``base.goal`` to and ``base.arrived`` from BaseMotionController;
    ``target.X_RT`` to and ``grasp.*`` from SwivelIkSystem; ``arm.goal`` and
    ``arm.goal_valid`` to and ``arm.arrived`` from ArmTrajectory; ``hand.command``
    to and ``hand.verdict`` from HandController. Perception
    requests follow the station's contract: k asks for target k - 1; to look
    again, 0 for one period and then k. An unconnected ``*.ready`` counts as
    ready, an unconnected ``*.status_valid`` as valid. Until both statuses are
    valid the task stays in START: ``base.goal`` is NaN (no goal) and
    ``arm.goal_valid`` 0. ``phase`` is the current :class:`Phase`, ``target``
    the index of the target being worked on. With ``q_place`` (cells, 7: the release
    configuration over each cell of the container) the sample is placed after the
    retreat, the k-th released into cell k modulo their number
    (:func:`~agriq_drake.planning.pick.place_cell`); ``place.released`` is the count
    released so far, for SwivelIkSystem to check the moves to the next one's cell;
    after the base motion each target is observed ``samples`` times.
    """

    def __init__(self, target_count, *, period=TIMING.control_period, arm=None, q_place=None, samples=1):
        super().__init__()
        if not (isinstance(target_count, (int, np.integer)) and target_count >= 0):
            raise ValueError(f"target_count: expected an integer >= 0, received {target_count!r}")
        period = check_time("period", period)
        if not (isinstance(samples, (int, np.integer)) and samples >= 1):
            raise ValueError(f"samples: expected an integer >= 1, received {samples!r}")
        if q_place is not None:
            q_place = check_places(q_place)
        self._task = Task(int(target_count), arm or default_model(), q_place, int(samples))
        self._perceived = self.DeclareAbstractInputPort("perception.X_RT", AbstractValue.Make(RigidTransform()))
        self._perceived_id = self.DeclareVectorInputPort("perception.target_id", 1)
        self._X_OR = self.DeclareAbstractInputPort("X_OR_estimated", AbstractValue.Make(RigidTransform()))
        self._q_P = self.DeclareVectorInputPort("q_P_estimated", PLATFORM_COUNT)
        self._q_arm = self.DeclareVectorInputPort("arm.position_measured", ARM_JOINT_COUNT)
        self._placement = self.DeclareAbstractInputPort("placement", AbstractValue.Make(None))
        self._base_arrived = self.DeclareVectorInputPort("base.arrived", 1)
        self._q_goal = self.DeclareVectorInputPort("grasp.q_goal", ARM_JOINT_COUNT)
        self._q_approach = self.DeclareVectorInputPort("grasp.q_approach", ARM_JOINT_COUNT)
        self._grasp_feasible = self.DeclareVectorInputPort("grasp.feasible", 1)
        self._c_mod = self.DeclareVectorInputPort("grasp.c_mod", 1)
        self._arm_arrived = self.DeclareVectorInputPort("arm.arrived", 1)
        self._hand_verdict = self.DeclareVectorInputPort("hand.verdict", 1)
        self._placement_ready = self.DeclareVectorInputPort("placement.ready", 1)
        self._grasp_ready = self.DeclareVectorInputPort("grasp.ready", 1)
        self._arm_valid = self.DeclareVectorInputPort("arm.status_valid", 1)
        self._base_valid = self.DeclareVectorInputPort("base.status_valid", 1)
        self._readers = self._make_readers()
        self._state = self.DeclareAbstractState(AbstractValue.Make(pick_sequence.State()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._tick)
        # The commands of the state, computed once per state for every output port.
        self._commands = self.DeclareCacheEntry(
            "commands", ValueProducer(allocate=AbstractValue.Make(pick_sequence.outputs(pick_sequence.State())).Clone,
                                      calc=lambda c, v: v.set_value(pick_sequence.outputs(self._get(c)))),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        commanded = {self._commands.ticket()}

        def vector(name, size, calc):
            self.DeclareVectorOutputPort(name, size, lambda c, o: o.SetFromVector(calc(self._outputs(c))),
                                         prerequisites_of_calc=commanded)

        def pose(name, calc):
            self.DeclareAbstractOutputPort(name, lambda: AbstractValue.Make(RigidTransform()),
                                           lambda c, o: o.set_value(RigidTransform(calc(self._outputs(c)))),
                                           prerequisites_of_calc=commanded)

        vector("perception.request", 1, lambda out: [out.perception_request])
        pose("target.X_OT", lambda out: out.X_OT)
        vector("base.goal", 3, lambda out: out.base_goal)
        pose("target.X_RT", lambda out: out.X_RT)
        vector("arm.goal", ARM_JOINT_COUNT, lambda out: out.arm_goal)  # with arm.goal_valid = 0: not a goal
        vector("arm.goal_valid", 1, lambda out: [out.arm_goal_valid])
        vector("hand.command", 1, lambda out: [out.hand_command])
        vector("phase", 1, lambda out: [out.phase])
        vector("target", 1, lambda out: [out.target])
        vector("place.released", 1, lambda out: [out.released])
        self.DeclareAbstractOutputPort("report", lambda: AbstractValue.Make([]),
                                       lambda c, o: o.set_value(pick_sequence.report(self._get(c))),
                                       prerequisites_of_calc={self.abstract_state_ticket(self._state)})

    def _get(self, context):
        return context.get_abstract_state(self._state).get_value()

    def _outputs(self, context):
        return self._commands.Eval(context)

    @staticmethod
    def _flag(port, context):
        return port.Eval(context)[0] > 0.5

    @staticmethod
    def _optional_flag(port, context):
        return value_or(port, context, _ONE)[0] > 0.5  # unconnected: true

    def _inputs(self, context):
        """The tick's :class:`~agriq_drake.planning.pick_sequence.Inputs`, each port read when the
        sequence first asks for it: a phase reads only what it needs (the pose estimate's
        transform, the IK's answer), as a tick on the robot should."""
        return PortReads(self._readers, context)

    def _make_readers(self):
        flag, optional = self._flag, self._optional_flag
        readers = dict(
            perceived_X_RT=lambda c: self._perceived.Eval(c).GetAsMatrix4(),
            perceived_id=lambda c: self._perceived_id.Eval(c)[0],
            X_OR=lambda c: self._X_OR.Eval(c).GetAsMatrix4(),
            q_P=lambda c: np.array(self._q_P.Eval(c)),
            q_arm=lambda c: np.array(self._q_arm.Eval(c)),
            placement=lambda c: self._placement.Eval(c),
            placement_ready=lambda c: optional(self._placement_ready, c),
            base_arrived=lambda c: flag(self._base_arrived, c),
            q_goal=lambda c: np.array(self._q_goal.Eval(c)),
            q_approach=lambda c: np.array(self._q_approach.Eval(c)),
            grasp_feasible=lambda c: flag(self._grasp_feasible, c),
            c_mod=lambda c: self._c_mod.Eval(c)[0],
            grasp_ready=lambda c: optional(self._grasp_ready, c),
            arm_arrived=lambda c: flag(self._arm_arrived, c),
            hand_verdict=lambda c: self._hand_verdict.Eval(c)[0],
            status_valid=lambda c: optional(self._arm_valid, c) and optional(self._base_valid, c))
        assert tuple(readers) == Inputs._fields
        return readers

    def _initialize(self, context, state):
        """Wait in START: the latch happens at the first tick (the odometry's own
        initialization, which latches the measured angles, runs at the same
        instant as this one and is not visible to it)."""
        state.get_mutable_abstract_state(self._state).set_value(pick_sequence.initial(self._task, context.get_time()))

    def _tick(self, context, state):
        current = self._get(context)
        if current.phase == Phase.DONE:  # nothing left to read or to change
            return
        new = pick_sequence.step(self._task, current, self._inputs(context), context.get_time())
        if new is not current:  # ``state`` starts as a copy of the context's
            state.get_mutable_abstract_state(self._state).set_value(new)
