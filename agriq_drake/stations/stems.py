"""GrapeStems: each bunch of the dynamic station hangs from its stem until it is picked.

A stem (``grapes.stem`` of ``models/vineyard.yaml``) is an axial spring-damper from the
bunch's top P (a point of the bunch, ``grapes.radius`` above its centre in the bunch's
frame) to its hang point H on the cane (:func:`agriq_drake.world.stem_hang_point`, fixed
in {O}): a tension T = k (|PH| - l0) + c d|PH|/dt along PH, towards H, while the stem is
stretched and T > 0, and no force otherwise (a stem pulls, it never pushes). Its rest
length l0 = ``stem.length`` - m g / k puts the bunch, hanging still, at its target. Once
the elastic tension k (|PH| - l0) exceeds ``stem.break_tension`` the stem is broken, for
good: it applies nothing from then on and the bunch is a free body.

The force enters the plant through its ``applied_spatial_force`` input; the stems'
intact flags are the system's discrete state, updated every plant step, so a Simulator,
a cloned Context and the emulator carry them as they carry the plant's state.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem, ValueProducer

from agriq_drake.checks import check_time
from agriq_drake.world import GRAVITY, stem_hang_point

__all__ = ["GrapeStems"]


def _cross(a, b):
    """Row-wise a x b of (N, 3) arrays."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


class GrapeStems(LeafSystem):
    """The bunches' stems, and the bunches' ground truth.

    .. pydrake_system::

        name: GrapeStems
        input_ports:
        - state
        output_ports:
        - applied_spatial_force
        - samples.stem_intact
        - samples.position
        - samples.velocity

    ``state``: the plant's state. ``applied_spatial_force``: the intact stems' pulls (to
    the plant's ``applied_spatial_force`` input). ``samples.stem_intact`` (N): 1 while
    bunch k's stem holds, 0 once it broke. ``samples.position`` and ``samples.velocity``
    (3N): bunch k's centre and its velocity in {O} at 3k..3k+2, from the plant's state.
    Bunch k is ``bunches[k]``, hanging as ``grapes.targets[k]``.

    Parameters
    ----------
    plant : MultibodyPlant (finalized)
    bunches : list of RigidBody
        The free bodies of the bunches (:func:`agriq_drake.world.bunch_bodies`).
    grapes : GrapeParameters
        The world's ``grapes``: radius, mass, stem, targets.
    period : float
        s, how often the stems are checked for a break: the plant's time step.
    """

    def __init__(self, plant, bunches, grapes, *, period):
        super().__init__()
        self._period = check_time("period", period)
        if len(bunches) != len(grapes.targets):
            raise ValueError(f"bunches: expected one body per target ({len(grapes.targets)}), "
                             f"received {len(bunches)}")
        for body, target in zip(bunches, grapes.targets):
            if body.name() != target.name or not body.is_floating_base_body():
                raise ValueError(f"bunches: expected the free body {target.name!r}, received {body.name()!r}")
        stem = grapes.stem
        self._count = len(bunches)
        self._k, self._c, self._break = float(stem.stiffness), float(stem.damping), float(stem.break_tension)
        self._rest = float(stem.length - grapes.mass * GRAVITY / stem.stiffness)
        self._p_BP = np.array([0.0, 0.0, float(grapes.radius)])  # the bunch's top, in the bunch's frame
        self._H = np.array([stem_hang_point(grapes, target) for target in grapes.targets], dtype=float)
        self._bodies = [body.index() for body in bunches]
        self._scratch = []
        for body in bunches:
            force = ExternallyAppliedSpatialForce()
            force.body_index, force.p_BoBq_B = body.index(), self._p_BP
            self._scratch.append(force)
        self._no_torque = np.zeros(3)
        nq = plant.num_positions()
        # Each free body's (qw, qx, qy, qz, x, y, z) and (w, v) in {O}, in the plant's state.
        self._q = np.array([body.floating_positions_start() + np.arange(7) for body in bunches])
        self._v = np.array([nq + body.floating_velocities_start_in_v() + np.arange(6) for body in bunches])
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._intact = self.DeclareDiscreteState(np.ones(self._count))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._check)
        state = {self._state.ticket()}
        # The tensions, computed once per state for the break check and the forces.
        self._pull = self.DeclareCacheEntry(
            "stem tensions", ValueProducer(allocate=lambda: AbstractValue.Make(None),
                                           calc=lambda c, v: v.set_value(self._tensions(self._state.Eval(c)))),
            prerequisites_of_calc=state)
        self.DeclareAbstractOutputPort("applied_spatial_force",
                                       lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._forces,
                                       prerequisites_of_calc={self._state.ticket(), self.xd_ticket()})
        self.DeclareStateOutputPort("samples.stem_intact", self._intact)
        self.DeclareVectorOutputPort("samples.position", 3 * self._count, self._positions,
                                     prerequisites_of_calc=state)
        self.DeclareVectorOutputPort("samples.velocity", 3 * self._count, self._velocities,
                                     prerequisites_of_calc=state)

    @property
    def count(self):
        return self._count

    def _tensions(self, x):
        """Every stem's elastic tension (N), tension (N, with the damping; 0 when slack) and
        unit vector from the bunch's top P to the hang point H (N, 3), from the plant's state."""
        q, v = x[self._q], x[self._v]
        w, qx, qy, qz = q[:, :4].T
        # p_BoP in {O}: the bunch's rotation applied to (0, 0, r), r times its third column
        # (the quaternion normalized: 2 / |q|^2 in place of 2).
        two = (2.0 * self._p_BP[2]) / (w * w + qx * qx + qy * qy + qz * qz)
        p_BoP = np.column_stack([two * (qx * qz + w * qy), two * (qy * qz - w * qx),
                                 self._p_BP[2] - two * (qx * qx + qy * qy)])
        d = self._H - q[:, 4:] - p_BoP
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        u = d / length[:, None]
        rate = np.einsum("ij,ij->i", v[:, 3:] + _cross(v[:, :3], p_BoP), u)  # of P towards H
        elastic = self._k * (length - self._rest)
        tension = np.where(elastic > 0.0, np.maximum(0.0, elastic - self._c * rate), 0.0)
        return elastic, tension, u

    def _check(self, context, discrete_state):
        intact = context.get_discrete_state(self._intact).value()
        if not np.any(intact):
            return
        elastic, _, _ = self._pull.Eval(context)
        holds = (intact > 0.0) & (elastic <= self._break)
        if not np.array_equal(holds, intact > 0.0):
            discrete_state.set_value(self._intact, holds.astype(float))

    def _forces(self, context, output):
        intact = context.get_discrete_state(self._intact).value()
        forces = []
        if np.any(intact):
            _, tension, u = self._pull.Eval(context)
            f = tension[:, None] * u
            for k in np.flatnonzero(intact):
                # A scratch value per stem (not state): set here, copied by set_value.
                force = self._scratch[k]
                force.F_Bq_W = SpatialForce(self._no_torque, f[k])
                forces.append(force)
        output.set_value(forces)

    def _positions(self, context, output):
        output.SetFromVector(self._state.Eval(context)[self._q[:, 4:]].ravel())

    def _velocities(self, context, output):
        output.SetFromVector(self._state.Eval(context)[self._v[:, 3:]].ravel())
