"""BasePlacementPlanner: a target pose in {O} and the base state to a base placement (paper sec. 3.3)."""

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from agriq_drake.checks import check_time
from agriq_drake.kinematics.base import PLATFORM_COUNT
from agriq_drake.planning.base_placement import MODES, plan_placement
from agriq_drake.systems.faults import GuardedLeafSystem
from agriq_drake.systems.planning_worker import InFlight, InlinePlanning
from agriq_drake.timing import TIMING


@dataclasses.dataclass(frozen=True)
class PlacementJob:
    """One placement solve (picklable: it may run in the planning worker). A malformed
    target or base state gives a refused Placement, not an exception."""

    mode: str
    options: tuple = ()  # (name, value) pairs of plan_placement's keyword arguments

    def __call__(self, pose, q_P):
        try:
            return plan_placement(pose, q_P, mode=self.mode, **dict(self.options))
        except ValueError as error:
            return _refused(q_P, self.mode, str(error))


class BasePlacementPlanner(GuardedLeafSystem):
    """Plans the row travel s and the pitch gamma for a target.

    .. pydrake_system::

        name: BasePlacementPlanner
        input_ports:
        - target.X_OT
        - q_P_estimated
        output_ports:
        - placement
        - placement.s
        - placement.gamma
        - placement.feasible
        - placement.ready

    ``target.X_OT`` (a RigidTransform) is the target in {O}; ``q_P_estimated`` the base state
    (x1, y1, phi1, delta, gamma). When the target changes (checked at
    initialization and every ``period`` seconds) the planner runs in an
    unrestricted update with the base state of that moment, and the outputs copy
    its result: ``placement`` is the whole
    :class:`~agriq_drake.planning.base_placement.Placement`, the other three its
    s (m), gamma (rad) and feasibility (0/1). An infeasible target gives s = 0,
    gamma unchanged and the reason in the placement, never an exception out of
    the simulation; a malformed target or base state is reported the same way.

    ``planning`` (:mod:`~agriq_drake.systems.planning_worker`; default inline)
    is where the solve runs. Inline, the result is in the outputs from the
    update that saw the new target on; in the background, the outputs hold the
    last result until the worker's arrives (checked at each update). ``placement.ready``
    is 1 when the outputs answer the current ``target.X_OT``: no solve in flight and
    the target solved for is that one.
    """

    def __init__(self, *, mode="exact", period=TIMING.planning_period, c_mod_min=None, travel=None, kinematics=None,
                 planning=None):
        super().__init__()
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {MODES}, received {mode!r}")
        period = check_time("period", period)
        self._options = {k: v for k, v in (("c_mod_min", c_mod_min), ("travel", travel), ("kinematics", kinematics))
                         if v is not None}
        self._mode = mode
        self._job = PlacementJob(mode, tuple(sorted(self._options.items())))
        planning = planning if planning is not None else InlinePlanning()
        planning.warm(self._job)
        self._in_flight = InFlight(planning)
        self._target = self.DeclareAbstractInputPort("target.X_OT", AbstractValue.Make(RigidTransform()))
        self._q_P = self.DeclareVectorInputPort("q_P_estimated", PLATFORM_COUNT)
        # (target solved or being solved for, Placement of the last finished solve, key of the one in flight)
        self._plan = self.DeclareAbstractState(AbstractValue.Make((None, None, None)))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        state = {self.abstract_state_ticket(self._plan)}
        self.DeclareAbstractOutputPort("placement", lambda: AbstractValue.Make(None),
                                       lambda c, o: o.set_value(self._placement(c)), prerequisites_of_calc=state)
        for name in ("s", "gamma", "feasible"):
            self.DeclareVectorOutputPort(f"placement.{name}", 1, self._scalar_output(name), prerequisites_of_calc=state)
        self.DeclareVectorOutputPort("placement.ready", 1, lambda c, o: o.SetAtIndex(0, float(self._ready(c))),
                                     prerequisites_of_calc=state | {self.input_port_ticket(self._target.get_index())})

    def _placement(self, context):
        return context.get_abstract_state(self._plan).get_value()[1]

    def _ready(self, context):
        target, _, key = context.get_abstract_state(self._plan).get_value()
        return key is None and target is not None and np.array_equal(self._target.Eval(context).GetAsMatrix4(),
                                                                      target)

    def _scalar_output(self, name):
        def calc(context, output):
            placement = self._placement(context)
            if placement is None:
                value = 0.0
            elif name == "gamma" and not placement.feasible:
                value = float(placement.q_P_initial[4])
            else:
                value = float(getattr(placement, name))
            output.SetAtIndex(0, value)
        return calc

    def _update(self, context, state):
        target, placement, key = context.get_abstract_state(self._plan).get_value()
        taken = None
        if key is not None:  # a solve in flight: take it in once it is done (a job's error raises here: a fault)
            if not self._in_flight.done(key):
                return
            placement, taken, key = self._in_flight.result(key), key, None
        pose = self._target.Eval(context).GetAsMatrix4()
        if target is None or not np.array_equal(pose, target):  # a new target: solve for it
            target = pose
            key, result = self._in_flight.submit(self._job, pose, np.array(self._q_P.Eval(context)))
            if key is None:  # inline: the result is in this update's outputs
                placement = result
        state.get_mutable_abstract_state(self._plan).set_value((target, placement, key))
        self._in_flight.forget(taken)


def _refused(q_P, mode, reason):
    from agriq_drake.planning.base_placement import Placement

    q_P = np.array(q_P, dtype=float)
    return Placement(feasible=False, mode=mode, reason=reason, s=0.0, gamma=float(q_P[4]) if q_P.size > 4 else 0.0,
                     q_P_initial=q_P, q_P_final=q_P, c_mod=0.0, branch=-1, swivel=0.0, q=np.zeros(7),
                     X_RT=np.eye(4))
