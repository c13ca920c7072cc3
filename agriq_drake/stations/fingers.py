"""KinematicFingers: the KG-3 hand's three fingers as integrators of their velocity command.

The hand of the kinematic station and of the LCM emulator: each finger's angle (Drake's
finger convention, rad: 0 open, ``hand.closed_rad`` closed on nothing; see
docs/lcm_contract.md) follows its commanded velocity, within the speed limit and the
range, every ``period``.
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from agriq_drake.checks import check_time
from agriq_drake.params import HAND_FINGER_COUNT
from agriq_drake.timing import TIMING

__all__ = ["KinematicFingers", "add_kinematic_hand"]


class KinematicFingers(LeafSystem):
    """Three fingers that move as commanded and stop where they meet an object.

    .. pydrake_system::

        name: KinematicFingers
        input_ports:
        - hand.finger_velocity_commanded
        - hand.finger_stop (optional)
        output_ports:
        - hand.finger_position_measured

    Every ``period`` each finger's angle advances by its commanded velocity (rad/s,
    clipped to ``hand.speed_limit``; a non-finite command is 0) times the period, and is
    kept within [0, ``hand.closed_rad``]. ``hand.finger_stop`` (3, rad; NaN or
    unconnected: none) is the angle at which a finger meets an object: a closing finger
    stops there, an opening one moves freely. The fingers start open (0), or at
    ``initial``.
    """

    def __init__(self, *, parameters, period=TIMING.control_period, initial=None):
        super().__init__()
        self._period = check_time("period", period)
        self._closed = float(parameters.hand.closed_rad)
        self._speed = float(parameters.hand.speed_limit)
        start = np.zeros(HAND_FINGER_COUNT) if initial is None else np.asarray(initial, dtype=float)
        if start.shape != (HAND_FINGER_COUNT,) or not np.all((start >= 0.0) & (start <= self._closed)):
            raise ValueError(f"initial: expected {HAND_FINGER_COUNT} finger angles in [0, {self._closed:g}] rad, "
                             f"received {np.asarray(initial).tolist()}")
        self._command = self.DeclareVectorInputPort("hand.finger_velocity_commanded", HAND_FINGER_COUNT)
        self._stop = self.DeclareVectorInputPort("hand.finger_stop", HAND_FINGER_COUNT)
        self._position = self.DeclareDiscreteState(start)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._advance)
        self.DeclareStateOutputPort("hand.finger_position_measured", self._position)

    def _advance(self, context, discrete_state):
        q = context.get_discrete_state(self._position).value()
        v = np.array(self._command.Eval(context), dtype=float)
        v[~np.isfinite(v)] = 0.0
        v = np.clip(v, -self._speed, self._speed)
        upper = np.full(HAND_FINGER_COUNT, self._closed)
        if self._stop.HasValue(context):
            stop = np.asarray(self._stop.Eval(context), dtype=float)
            met = np.isfinite(stop)
            # A finger already past its object stays where it is (it cannot be pushed open).
            upper[met] = np.clip(np.maximum(stop[met], q[met]), 0.0, self._closed)
        discrete_state.get_mutable_vector(self._position).SetFromVector(
            np.clip(q + v * self._period, 0.0, upper))


def add_kinematic_hand(builder, target_poses, sample_radius, *, kinematics, parameters, period):
    """Add :class:`KinematicFingers` (``"hand"``) and the bunches at ``target_poses``' origins as
    :class:`~agriq_drake.stations.kinematic_samples.KinematicSamples` (``"samples"``) to
    ``builder``, the fingers stopping where the samples say; returns (hand, samples). The
    samples' ``state.q`` input is left for the station to connect. ``sample_radius`` None:
    the shipped vineyard's grape radius."""
    from agriq_drake.stations.kinematic_samples import KinematicSamples
    from agriq_drake.world import load_vineyard

    if sample_radius is None:
        sample_radius = load_vineyard().grapes.radius
    centres = np.asarray(target_poses, dtype=float).reshape(-1, 4, 4)[:, :3, 3]
    hand = builder.AddNamedSystem("hand", KinematicFingers(parameters=parameters, period=period))
    samples = builder.AddNamedSystem("samples", KinematicSamples(centres, sample_radius, kinematics=kinematics,
                                                                 parameters=parameters, period=period))
    builder.Connect(samples.GetOutputPort("hand.finger_stop"), hand.GetInputPort("hand.finger_stop"))
    builder.Connect(hand.GetOutputPort("hand.finger_position_measured"),
                    samples.GetInputPort("hand.finger_position_measured"))
    return hand, samples
