"""SwivelIkSystem: a target pose in {R} to the arm's joint goal of best c_mod (paper sec. 3.2)."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from agriq_drake.kinematics.jaco2 import REASONS, default_model


class _Solution:
    """What the last solve found (held in abstract state)."""

    def __init__(self, pose=None, q=None, feasible=False, c_mod=0.0, branch=-1, swivel=0.0, reason=""):
        self.pose = pose
        self.q = np.zeros(7) if q is None else q
        self.feasible, self.c_mod, self.branch, self.swivel, self.reason = feasible, c_mod, branch, swivel, reason


class SwivelIkSystem(LeafSystem):
    """Closed-form swivel IK with the best modified manipulability over all branches.

    .. pydrake_system::

        name: SwivelIkSystem
        input_ports:
        - X_RT
        output_ports:
        - q_goal
        - feasible
        - c_mod
        - branch
        - swivel

    ``X_RT`` (a RigidTransform) is the target pose of the end effector (DH frame
    7) in the arm base {R}. At initialization and every ``period`` seconds, if
    the target changed, ``best_swivel_ik`` is solved in an unrestricted update
    (the heavy work stays out of the output calculations, which copy state).
    ``feasible`` is 1 when the target is reachable within the joint limits;
    ``q_goal`` is then the best-c_mod configuration (raw Kinova angles, rad).
    When the target is infeasible, ``q_goal`` keeps the last feasible goal (zeros
    before any), so a consumer never sees NaN; :meth:`reason` says why.
    """

    def __init__(self, *, period=0.1, variant=None, alpha=None, arm=None):
        super().__init__()
        self._arm = arm or default_model()
        self._options = {k: v for k, v in (("variant", variant), ("alpha", alpha)) if v is not None}
        period = float(period)
        if not (np.isfinite(period) and period > 0.0):
            raise ValueError(f"period: expected a finite time > 0 s, received {period!r}")
        self._target = self.DeclareAbstractInputPort("X_RT", AbstractValue.Make(RigidTransform()))
        self._solution = self.DeclareAbstractState(AbstractValue.Make(_Solution()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._solve)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._solve)
        state = {self.abstract_state_ticket(self._solution)}
        self.DeclareVectorOutputPort("q_goal", 7, lambda c, o: o.SetFromVector(self._get(c).q),
                                     prerequisites_of_calc=state)
        for name in ("feasible", "c_mod", "branch", "swivel"):
            self.DeclareVectorOutputPort(name, 1, self._scalar_output(name), prerequisites_of_calc=state)

    def _get(self, context):
        return context.get_abstract_state(self._solution).get_value()

    def reason(self, context):
        """Why the last target is (or is not) feasible."""
        return self._get(context).reason

    def _scalar_output(self, name):
        def calc(context, output):
            output.SetAtIndex(0, float(getattr(self._get(context), name)))
        return calc

    def _solve(self, context, state):
        previous = self._get(context)
        pose = self._target.Eval(context).GetAsMatrix4()
        if previous.pose is not None and np.array_equal(pose, previous.pose):
            return
        try:
            best = self._arm.best_swivel_ik(pose, **self._options)
        except ValueError as error:  # a malformed pose: refused, the last goal holds
            found = _Solution(pose=pose, q=previous.q, reason=str(error))
        else:
            if best.success:
                found = _Solution(pose, best.q.copy(), True, float(best.c_mod), int(best.branch),
                                  float(best.swivel), REASONS[int(best.reason)])
            else:
                found = _Solution(pose=pose, q=previous.q, reason=best.reason_text())
        state.get_mutable_abstract_state(self._solution).set_value(found)
