"""SwivelIkSystem: a target pose in {R} to the arm's pick configurations of best c_mod (paper sec. 3.2)."""

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from agriq_drake.checks import check_time
from agriq_drake.kinematics.base import PLATFORM_COUNT
from agriq_drake.kinematics.jaco2 import default_model
from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.planning.pick import DEFAULT_APPROACH_DISTANCE, check_places, place_cell, plan_pick
from agriq_drake.systems.faults import GuardedLeafSystem
from agriq_drake.systems.planning_worker import InFlight, InlinePlanning
from agriq_drake.systems.port_reads import value_or
from agriq_drake.values import FrozenValue
from agriq_drake.timing import TIMING


@dataclasses.dataclass(frozen=True)
class PickJob:
    """One pick solve (picklable: it may run in the planning worker, which then builds its
    own copy of ``checker``, once). Returns the PickPlan, or the reason (str) a malformed
    pose or state was refused."""

    arm: object
    checker: object = None  # RobotCollisionChecker, or None: nothing is collision-checked
    q_place: object = None
    approach_distance: float = DEFAULT_APPROACH_DISTANCE
    options: tuple = ()  # (name, value) pairs of plan_pick's IK keyword arguments

    def __call__(self, pose, q_P, q_start, cell=None):
        """``cell``: the container cell (a row of ``q_place``) whose moves are checked; None: every cell."""
        try:
            checks = {}
            if self.checker is not None:
                is_free, is_path_free = self.checker.arm_checks(q_P)
                checks = {"is_free": is_free, "is_path_free": is_path_free}
            q_place = self.q_place if self.q_place is None or cell is None else self.q_place[cell:cell + 1]
            return plan_pick(self.arm, pose, q_start, q_place=q_place, approach_distance=self.approach_distance,
                             **checks, **dict(self.options))
        except ValueError as error:
            return str(error)

    def warm(self):
        """Nothing to do: unpickling the job built the checker (collision.shared_checker)."""


@dataclasses.dataclass(frozen=True)
class _Solution(FrozenValue):
    """What the last solve found (held in abstract state); ``q`` defaults to zeros and
    ``q_approach`` to ``q``."""

    pose: object = None  # the target solved (or, with a key, being solved) for
    cell: object = None  # the container cell whose moves were checked (None: every cell, or no container)
    q: np.ndarray = None
    q_approach: np.ndarray = None
    feasible: bool = False
    c_mod: float = 0.0
    branch: int = -1
    swivel: float = 0.0
    reason: str = ""
    candidates: int = 0
    collisions: int = 0
    key: object = None  # of the solve in flight (its handle is in the system's InFlight), or None

    def __post_init__(self):
        if self.q is None:
            object.__setattr__(self, "q", np.zeros(ARM_JOINT_COUNT))
        if self.q_approach is None:
            object.__setattr__(self, "q_approach", self.q)
        super().__post_init__()


class SwivelIkSystem(GuardedLeafSystem):
    """Closed-form swivel IK with the best modified manipulability, collision-checked.

    .. pydrake_system::

        name: SwivelIkSystem
        input_ports:
        - target.X_RT
        - q_P_estimated
        - arm.position_measured
        - place.released
        output_ports:
        - grasp.q_goal
        - grasp.q_approach
        - grasp.feasible
        - grasp.c_mod
        - grasp.branch
        - grasp.swivel
        - grasp.ready

    ``target.X_RT`` (a RigidTransform) is the target pose of the end effector (DH frame
    7) in the arm base {R}; ``q_P_estimated`` (5) the estimated base state and
    ``arm.position_measured`` (7) where the arm is, which is where its pick
    starts and ends. At initialization and every ``period`` seconds, if the
    target changed, :func:`agriq_drake.planning.pick.plan_pick` is solved in an
    unrestricted update (the heavy work stays out of the output calculations,
    which copy state): the grasp of best c_mod whose configurations and moves
    (out to the pre-grasp ``approach_distance`` behind the target, in, back, to
    the container and home) are collision-free on ``checker``'s plant with the base
    at ``q_P_estimated``. The container's cell is the one this sample goes to, from
    ``place.released`` (the samples released before it, PickSupervisor's;
    :func:`~agriq_drake.planning.pick.place_cell`): the target is solved again if it
    changes. With ``place.released`` unconnected the moves to and from every cell of
    ``q_place`` are checked. Without a ``checker`` nothing is collision-checked and
    ``q_P_estimated`` is not read.

    ``grasp.feasible`` is 1 when a pick was found; ``grasp.q_goal`` (the grasp) and
    ``grasp.q_approach`` (the pre-grasp) are then raw Kinova angles, rad, continuous
    joints unwrapped so that each move goes the short way round. When the target
    is infeasible or blocked, both keep the last feasible goal (zeros before
    any), so a consumer never sees NaN; :meth:`reason` says why.

    ``planning`` (:mod:`~agriq_drake.systems.planning_worker`; default inline)
    is where the solve runs; in the background the outputs hold the last result
    until the worker's arrives (checked at each update). ``grasp.ready`` is 1 when the
    outputs answer the current ``target.X_RT``: no solve in flight and the target
    (and cell) solved for is that one.

    Parameters
    ----------
    checker : RobotCollisionChecker, optional
    q_place : array-like (cells, 7), optional
        The release configurations over the container's cells (``plan_place``).
    approach_distance : float
        m behind the target along z_E of the pre-grasp.
    """

    def __init__(self, *, period=TIMING.planning_period, variant=None, alpha=None, arm=None, checker=None, q_place=None,
                 approach_distance=DEFAULT_APPROACH_DISTANCE, planning=None):
        super().__init__()
        self._arm = arm or default_model()
        self._options = {k: v for k, v in (("variant", variant), ("alpha", alpha)) if v is not None}
        period = check_time("period", period)
        approach_distance = float(approach_distance)
        if not (np.isfinite(approach_distance) and approach_distance >= 0.0):
            raise ValueError(f"approach_distance: expected a finite length >= 0 m, received {approach_distance!r}")
        if q_place is not None:
            q_place = check_places(q_place)
        self._checker, self._q_place, self._approach_distance = checker, q_place, approach_distance
        self._job = PickJob(self._arm, checker, q_place, approach_distance, tuple(sorted(self._options.items())))
        planning = planning if planning is not None else InlinePlanning()
        planning.warm(self._job)
        self._in_flight = InFlight(planning)
        self._target = self.DeclareAbstractInputPort("target.X_RT", AbstractValue.Make(RigidTransform()))
        self._q_P = self.DeclareVectorInputPort("q_P_estimated", PLATFORM_COUNT)
        self._start = self.DeclareVectorInputPort("arm.position_measured", 7)
        self._released = self.DeclareVectorInputPort("place.released", 1)
        self._solution = self.DeclareAbstractState(AbstractValue.Make(_Solution()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._solve)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._solve)
        state = {self.abstract_state_ticket(self._solution)}
        self.DeclareVectorOutputPort("grasp.q_goal", 7, lambda c, o: o.SetFromVector(self._get(c).q),
                                     prerequisites_of_calc=state)
        self.DeclareVectorOutputPort("grasp.q_approach", 7, lambda c, o: o.SetFromVector(self._get(c).q_approach),
                                     prerequisites_of_calc=state)
        for name in ("feasible", "c_mod", "branch", "swivel"):
            self.DeclareVectorOutputPort(f"grasp.{name}", 1, self._scalar_output(name), prerequisites_of_calc=state)
        self.DeclareVectorOutputPort("grasp.ready", 1, lambda c, o: o.SetAtIndex(0, float(self._ready(c))),
                                     prerequisites_of_calc=state | {self.input_port_ticket(self._target.get_index()),
                                                                    self.input_port_ticket(self._released.get_index())})

    def _get(self, context):
        return context.get_abstract_state(self._solution).get_value()

    def _ready(self, context):
        solution = self._get(context)
        return (solution.key is None and solution.pose is not None
                and np.array_equal(self._target.Eval(context).GetAsMatrix4(), solution.pose)
                and self._cell(context) == solution.cell)

    def reason(self, context):
        """Why the last target is (or is not) feasible."""
        return self._get(context).reason

    def solution(self, context):
        """The last solve: q, q_approach, c_mod, branch, swivel, candidates and collisions examined."""
        return self._get(context)

    def _scalar_output(self, name):
        def calc(context, output):
            output.SetAtIndex(0, float(getattr(self._get(context), name)))
        return calc

    def _solve(self, context, state):
        previous = self._get(context)
        found, taken = previous, None
        if previous.key is not None:  # a solve in flight: take it in once done (a job's error raises here: a fault)
            if not self._in_flight.done(previous.key):
                return
            found = self._taken_in(previous, previous.pose, self._in_flight.result(previous.key), previous.cell)
            taken = previous.key
        pose = self._target.Eval(context).GetAsMatrix4()
        cell = self._cell(context)
        if found.pose is None or not np.array_equal(pose, found.pose) or cell != found.cell:  # solve for it
            key, result = self._in_flight.submit(self._job, pose, np.array(self._q_P.Eval(context)),
                                                 np.array(self._start.Eval(context)), cell)
            if key is None:  # inline: the result is in this update's outputs
                found = self._taken_in(found, pose, result, cell)
            else:  # the last goal holds meanwhile
                found = _Solution(pose=pose, cell=cell, q=found.q, q_approach=found.q_approach, reason="solving",
                                  key=key)
        state.get_mutable_abstract_state(self._solution).set_value(found)
        self._in_flight.forget(taken)

    def _cell(self, context):
        """The container cell the target's sample goes to; None: every cell (or no container)."""
        released = None if self._q_place is None else value_or(self._released, context)
        if released is None:
            return None
        released = released[0]
        if not (np.isfinite(released) and released >= 0.0):
            raise ValueError(f"place.released: expected a count >= 0, received {released!r}")
        return place_cell(released, len(self._q_place))

    @staticmethod
    def _taken_in(previous, pose, plan, cell):
        """The solution for ``pose`` (its moves to ``cell``) from a PickJob's result; the last goal
        (``previous``'s) held if none."""
        if isinstance(plan, str):  # a malformed pose or base state: refused
            return _Solution(pose=pose, cell=cell, q=previous.q, q_approach=previous.q_approach, reason=plan)
        if plan.feasible:
            return _Solution(pose, cell, plan.q_grasp, plan.q_approach, True, plan.c_mod, plan.branch, plan.swivel,
                             "reachable", plan.candidates, plan.collisions)
        return _Solution(pose=pose, cell=cell, q=previous.q, q_approach=previous.q_approach, reason=plan.reason,
                         candidates=plan.candidates, collisions=plan.collisions)
