"""GrapeStems: each bunch of the dynamic station hangs from its stem until it is picked.

A stem (``grapes.stem`` of ``models/vineyard.yaml``) is an axial spring-damper from the
bunch's top P (a point of the bunch, ``grapes.radius`` above its centre in the bunch's
frame) to its hang point H on the cane (:func:`agriq_drake.world.stem_hang_point`, fixed
in {O}): a tension T = k (|PH| - l0) + c d|PH|/dt along PH, towards H, while the stem is
stretched and T > 0, and no force otherwise (a stem pulls, it never pushes). Its rest
length l0 = ``stem.length`` - m g / k puts the bunch, hanging still, at its target. Once
the elastic tension k (|PH| - l0) exceeds ``stem.break_tension`` the stem is broken, for
good: it applies nothing from then on and the bunch is a free body.

The pull enters the plant through its ``applied_generalized_force`` input (on a free
body's six generalized velocities, its angular and translational velocity in {O}: the
torque about its origin and the force, in {O}). Every plant step, one discrete update
computes the pulls from the plant's state, breaks the stems pulled past their strength
and holds the intact stems' pulls for the plant's next step: the force is explicit and
one step (2 ms) behind the bunch, which at sqrt(k/m) = 71 rad/s is a lag of 0.14 rad
(the stem's damping ratio 0.35 acts as about 0.28). One Python call per plant step
instead of three (the check, the force output, its cache) is what that buys: the
force output is the state itself. The intact flags and the held pulls are the system's
discrete state, so a Simulator, a cloned Context and the emulator carry them as they
carry the plant's state.
"""

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from agriq_drake.checks import check_time
from agriq_drake.world import GRAVITY, stem_hang_point

__all__ = ["GrapeStems"]


class GrapeStems(LeafSystem):
    """The bunches' stems, and the bunches' ground truth.

    .. pydrake_system::

        name: GrapeStems
        input_ports:
        - state
        output_ports:
        - applied_generalized_force
        - samples.stem_intact
        - samples.position
        - samples.velocity

    ``state``: the plant's state. ``applied_generalized_force`` (the plant's velocity
    count): the intact stems' pulls computed at the last plant step (to the plant's
    ``applied_generalized_force`` input; :meth:`pulls` gives them at the current state).
    ``samples.stem_intact`` (N): 1 while bunch k's stem holds, 0 once it broke.
    ``samples.position`` and ``samples.velocity`` (3N): bunch k's centre and its velocity
    in {O} at 3k..3k+2, from the plant's state. Bunch k is ``bunches[k]``, hanging as
    ``grapes.targets[k]``.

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
        nq, nv = plant.num_positions(), plant.num_velocities()
        self._nv = nv
        # Each free body's (qw, qx, qy, qz, x, y, z) and (w, v) in {O}, in the plant's state,
        # and where its generalized force (torque about its origin, force; in {O}) goes.
        self._q = np.array([body.floating_positions_start() + np.arange(7) for body in bunches])
        self._v = np.array([nq + body.floating_velocities_start_in_v() + np.arange(6) for body in bunches])
        self._dofs = self._v - nq  # (N, 6): the torque's three, then the force's
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._intact = self.DeclareDiscreteState(np.ones(self._count))
        self._pull = self.DeclareDiscreteState(np.zeros(nv))
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        # Per stem: its state indices (positions, velocities), its hang point, its first dof.
        self._layout = [(tuple(int(i) for i in q), tuple(int(i) for i in v), tuple(float(h) for h in H),
                         int(d[0])) for q, v, H, d in zip(self._q, self._v, self._H, self._dofs)]
        self.DeclareStateOutputPort("applied_generalized_force", self._pull)
        self.DeclareStateOutputPort("samples.stem_intact", self._intact)
        state = {self._state.ticket()}
        self.DeclareVectorOutputPort("samples.position", 3 * self._count, self._positions,
                                     prerequisites_of_calc=state)
        self.DeclareVectorOutputPort("samples.velocity", 3 * self._count, self._velocities,
                                     prerequisites_of_calc=state)

    @property
    def count(self):
        return self._count

    def _pulls(self, x, stems):
        """(largest elastic tension, elastic tension (N,), generalized force on the plant
        (nv,)) of the stems of index ``stems`` (the others' 0), as if intact, from the
        plant's state ``x``: each pull T u (u
        from the bunch's top P towards the hang point H, T the tension with the damping, 0
        when slack) on the bunch at P, as the force T u and the torque p_BoP x T u about
        its origin.

        In Python floats: for a handful of stems a numpy operation costs more in its call
        than in its arithmetic, and this runs at every plant step."""
        x = x.tolist()
        r, k, c, rest = self._p_BP[2], self._k, self._c, self._rest
        elastic = [0.0] * self._count
        tau = [0.0] * self._nv
        for n in stems:
            (iw, ix, iy, iz, ipx, ipy, ipz), (jwx, jwy, jwz, jvx, jvy, jvz), (hx, hy, hz), start = self._layout[n]
            w, qx, qy, qz = x[iw], x[ix], x[iy], x[iz]
            # p_BoP in {O}: the bunch's rotation applied to (0, 0, r), r times its third
            # column (the quaternion normalized: 2 / |q|^2 in place of 2).
            two = 2.0 * r / (w * w + qx * qx + qy * qy + qz * qz)
            px, py, pz = two * (qx * qz + w * qy), two * (qy * qz - w * qx), r - two * (qx * qx + qy * qy)
            dx, dy, dz = hx - x[ipx] - px, hy - x[ipy] - py, hz - x[ipz] - pz
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            ux, uy, uz = dx / length, dy / length, dz / length
            wx, wy, wz = x[jwx], x[jwy], x[jwz]
            # The speed of P towards H: (v_Bo + w x p_BoP) . u.
            rate = ((x[jvx] + wy * pz - wz * py) * ux + (x[jvy] + wz * px - wx * pz) * uy
                    + (x[jvz] + wx * py - wy * px) * uz)
            e = k * (length - rest)
            elastic[n] = e
            t = max(0.0, e - c * rate) if e > 0.0 else 0.0
            if t > 0.0:
                fx, fy, fz = t * ux, t * uy, t * uz
                tau[start:start + 6] = (py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx, fx, fy, fz)
        return max(elastic, default=0.0), np.array(elastic), np.array(tau)

    def pulls(self, context):
        """(elastic tension (N,), generalized force on the plant (nv,)) of every stem, as
        if intact, at the plant's state in ``context`` (this system's)."""
        _, elastic, tau = self._pulls(self._state.Eval(context), range(self._count))
        return elastic, tau

    def _update(self, context, discrete_state):
        """Break the stems pulled past their strength; hold the intact ones' pulls."""
        intact = context.get_discrete_state(self._intact).value()
        largest, elastic, tau = self._pulls(self._state.Eval(context), np.flatnonzero(intact > 0.0))
        if largest > self._break:
            breaking = (elastic > self._break) & (intact > 0.0)
            discrete_state.set_value(self._intact, np.where(breaking, 0.0, intact))
            tau[self._dofs[breaking]] = 0.0
        discrete_state.set_value(self._pull, tau)

    def _positions(self, context, output):
        output.SetFromVector(self._state.Eval(context)[self._q[:, 4:]].ravel())

    def _velocities(self, context, output):
        output.SetFromVector(self._state.Eval(context)[self._v[:, 3:]].ravel())
