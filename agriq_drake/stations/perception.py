"""SimulatedPerception: the grasp pose of a requested target, seen from the arm base {R}.

Stands in for the camera and detector of the pick pipeline (paper sec. 3: perceive
before the base moves, perceive again before the arm moves). The targets' grasp
poses X_OT are given in {O}; an observation is X_RT = X_OR^-1 X_OT, with an optional
Gaussian error on the position. :func:`grasp_pose` builds the grasp pose used for
the vineyard's bunches and :func:`vineyard_grasp_poses` lists them for the world of
:mod:`agriq_drake.world`.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from agriq_drake.checks import check_time
from agriq_drake.timing import TIMING
from agriq_drake.world import load_vineyard

NO_TARGET = -1
# Gripper approach across the row (toward +i_O) with x_E pointing down: the columns
# of R_OE are x_E, y_E, z_E.
_R_OE_ACROSS_ROW = np.array([[0.0, 0.0, 1.0],
                             [0.0, 1.0, 0.0],
                             [-1.0, 0.0, 0.0]])


def grasp_pose(position, approach_yaw=0.0):
    """Grasp pose X_OT (4, 4) of a bunch at ``position`` (3, in {O}, m).

    The gripper points across the row toward +i_O (z_E = i_O) with x_E down
    (x_E = -k_O, y_E = j_O); with ``approach_yaw`` (rad), that approach turned about k_O.

    >>> grasp_pose([1.0, 2.0, 0.8])[:3].tolist()
    [[0.0, 0.0, 1.0, 1.0], [0.0, 1.0, 0.0, 2.0], [-1.0, 0.0, 0.0, 0.8]]
    """
    position = np.asarray(position, dtype=float)
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise ValueError(f"position: expected 3 finite numbers (m, in {{O}}), received {position.tolist()}")
    approach_yaw = float(approach_yaw)
    if not np.isfinite(approach_yaw):
        raise ValueError(f"approach_yaw: expected a finite angle (rad), received {approach_yaw!r}")
    c, s = np.cos(approach_yaw), np.sin(approach_yaw)
    X_OT = np.eye(4)
    X_OT[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ _R_OE_ACROSS_ROW if approach_yaw \
        else _R_OE_ACROSS_ROW
    X_OT[:3, 3] = position
    return X_OT


def vineyard_grasp_poses(vineyard=None):
    """(names, X_OT (N, 4, 4)) of the grape targets of ``vineyard`` (by default
    :func:`agriq_drake.world.load_vineyard`), in the order of the parameter file."""
    vineyard = vineyard if vineyard is not None else load_vineyard()
    targets = vineyard.grapes.targets
    return [t.name for t in targets], np.array([grasp_pose(t.position) for t in targets])


class SimulatedPerception(LeafSystem):
    """Observes the requested target's grasp pose in the arm base frame {R}.

    .. pydrake_system::

        name: SimulatedPerception
        input_ports:
        - state.X_OR
        - perception.request
        output_ports:
        - perception.X_RT
        - perception.target_id

    ``state.X_OR`` (RigidTransform) is the true arm base pose of the kinematic
    station (sim-only). ``perception.request`` is one number k: k in 1..N asks for
    target k - 1 (the index into ``target_poses``). Every ``period`` an unrestricted
    update compares k with the request of the last observation; when it changed, a
    new observation is taken: ``perception.X_RT`` = X_OR^-1 X_OT of that target, its
    position (expressed in {R}) plus a Gaussian error whose root-mean-square length
    is ``noise`` (independent on each axis, standard deviation noise / sqrt(3): "5 mm
    of noise" is an error of 5 mm RMS, as a camera's accuracy is quoted), the
    orientation exact, and
    ``perception.target_id`` = k - 1. Any other k (0, out of range, not an integer,
    not finite) clears the observation: identity and id -1. Between changes the
    outputs hold the last observation even while the robot moves, as a camera's
    last detection would; to look at the same target again, request 0 for one
    period, then k again.

    The error of the n-th observation of a context is drawn from a generator seeded
    with (``seed``, n), so a simulation is reproducible and contexts do not share a
    random stream. The outputs copy state (no direct feedthrough).
    """

    def __init__(self, target_poses, *, noise=0.0, seed=0, period=TIMING.control_period):
        super().__init__()
        X_OT = np.asarray(target_poses, dtype=float)
        if X_OT.ndim != 3 or X_OT.shape[1:] != (4, 4) or not np.all(np.isfinite(X_OT)):
            raise ValueError(f"target_poses: expected a list of finite 4 x 4 poses, received shape {X_OT.shape}")
        noise = float(noise)
        if not (np.isfinite(noise) and noise >= 0.0):
            raise ValueError(f"noise: expected a finite RMS error >= 0 m, received {noise!r}")
        period = check_time("period", period)
        self._targets = [RigidTransform(X) for X in X_OT]  # validates the rotations
        self._noise = noise
        self._seed = int(seed)
        self._X_OR = self.DeclareAbstractInputPort("state.X_OR", AbstractValue.Make(RigidTransform()))
        self._request = self.DeclareVectorInputPort("perception.request", 1)
        self._X_RT = self.DeclareAbstractState(AbstractValue.Make(RigidTransform()))
        # (request of the last observation, target id, observations taken)
        self._status = self.DeclareDiscreteState(np.array([0.0, float(NO_TARGET), 0.0]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._observe)
        self.DeclareAbstractOutputPort("perception.X_RT", lambda: AbstractValue.Make(RigidTransform()),
                                       self._output_X_RT, prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareVectorOutputPort("perception.target_id", 1, self._output_target_id,
                                     prerequisites_of_calc={self.all_state_ticket()})

    @property
    def target_count(self):
        return len(self._targets)

    def observations(self, context):
        """How many observations (or clears) this context has taken."""
        return int(context.get_discrete_state(self._status).value()[2])

    def _observe(self, context, state):
        request = float(self._request.Eval(context)[0])
        last, _, count = context.get_discrete_state(self._status).value()
        if request == last or (np.isnan(request) and np.isnan(last)):
            return
        index = int(request) - 1 if np.isfinite(request) and request == round(request) else NO_TARGET
        if not 0 <= index < len(self._targets):
            X_RT, index = RigidTransform(), NO_TARGET
        else:
            X_OR = self._X_OR.Eval(context)
            X_RT = X_OR.InvertAndCompose(self._targets[index])
            if self._noise > 0.0:
                error = np.random.default_rng([self._seed, int(count)]).normal(0.0, self._noise / np.sqrt(3.0), 3)
                X_RT = RigidTransform(X_RT.rotation(), X_RT.translation() + error)
        state.get_mutable_abstract_state(int(self._X_RT)).set_value(X_RT)
        state.get_mutable_discrete_state(self._status).set_value([request, float(index), count + 1.0])

    def _output_X_RT(self, context, output):
        output.set_value(context.get_abstract_state(int(self._X_RT)).get_value())

    def _output_target_id(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._status).value()[1:2])
