"""The KG-3 hand's three fingers behind the ``hand.*`` ports of a simulated station.

Finger angles are Drake's finger convention (rad: 0 open, ``hand.closed_rad`` closed on
nothing; see docs/lcm_contract.md).

- :class:`KinematicFingers`, the hand of the kinematic station and of the LCM emulator of
  a kinematic station: each finger's angle follows its commanded velocity, within the
  speed limit and the range, every ``period``, and stops where it meets a bunch of
  :class:`~agriq_drake.stations.kinematic_samples.KinematicSamples` (:func:`add_kinematic_hand`).
- :class:`FingerDrive`, the hand of the dynamic station: the fingers are joints of the
  plant, driven by their actuators' PD controllers towards a desired angle that this
  system integrates from the commanded velocity, never more than a bounded lead ahead
  of (or behind) the measured angle, so that a finger stalled on an object presses with
  a bounded torque and opens at once when told to.
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from agriq_drake.checks import check_time
from agriq_drake.params import HAND_FINGER_COUNT
from agriq_drake.systems.port_reads import value_or
from agriq_drake.timing import TIMING

__all__ = ["KinematicFingers", "FingerDrive", "FINGER_LEAD", "add_kinematic_hand"]

# rad: the most the desired angle of a finger leads (or lags) its measured angle. With the
# actuators' kp (the dynamic station's FINGER_KP) it bounds a stalled finger's torque.
# [choice: ten times the tracking lag of a free finger at the speed limit, a tenth of a
# second of travel at it]
FINGER_LEAD = 0.1


def _initial_angles(initial, closed):
    """The fingers' angles at the start: ``initial`` (3, rad, within [0, closed]), or open."""
    start = np.zeros(HAND_FINGER_COUNT) if initial is None else np.asarray(initial, dtype=float)
    if start.shape != (HAND_FINGER_COUNT,) or not np.all((start >= 0.0) & (start <= closed)):
        raise ValueError(f"initial: expected {HAND_FINGER_COUNT} finger angles in [0, {closed:g}] rad, "
                         f"received {np.asarray(initial).tolist()}")
    return start


class KinematicFingers(LeafSystem):
    """Three fingers that move as commanded and stop where they meet an object.

    .. pydrake_system::

        name: KinematicFingers
        input_ports:
        - hand.finger_velocity_commanded
        - hand.finger_stop (optional)
        output_ports:
        - hand.finger_position_measured
        - hand.finger_velocity_measured

    Every ``period`` each finger's angle advances by its commanded velocity (rad/s,
    clipped to ``hand.speed_limit``; a non-finite command is 0) times the period, and is
    kept within [0, ``hand.closed_rad``]. ``hand.finger_stop`` (3, rad; NaN or
    unconnected: none) is the angle at which a finger meets an object: a closing finger
    stops there, an opening one moves freely. The fingers start open (0), or at
    ``initial``. ``hand.finger_velocity_measured`` is each finger's rate over the last
    period (0 on a finger stopped by its object or its range).
    """

    def __init__(self, *, parameters, period=TIMING.control_period, initial=None):
        super().__init__()
        self._period = check_time("period", period)
        self._closed = float(parameters.hand.closed_rad)
        self._speed = float(parameters.hand.speed_limit)
        start = _initial_angles(initial, self._closed)
        self._command = self.DeclareVectorInputPort("hand.finger_velocity_commanded", HAND_FINGER_COUNT)
        self._stop = self.DeclareVectorInputPort("hand.finger_stop", HAND_FINGER_COUNT)
        self._position = self.DeclareDiscreteState(start)
        self._velocity = self.DeclareDiscreteState(np.zeros(HAND_FINGER_COUNT))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._advance)
        self.DeclareStateOutputPort("hand.finger_position_measured", self._position)
        self.DeclareStateOutputPort("hand.finger_velocity_measured", self._velocity)

    def _advance(self, context, discrete_state):
        q = context.get_discrete_state(self._position).value()
        v = np.array(self._command.Eval(context), dtype=float)
        v[~np.isfinite(v)] = 0.0
        v = np.clip(v, -self._speed, self._speed)
        upper = np.full(HAND_FINGER_COUNT, self._closed)
        stop = value_or(self._stop, context)
        if stop is not None:
            stop = np.asarray(stop, dtype=float)
            met = np.isfinite(stop)
            # A finger already past its object stays where it is (it cannot be pushed open).
            upper[met] = np.clip(np.maximum(stop[met], q[met]), 0.0, self._closed)
        q_next = np.clip(q + v * self._period, 0.0, upper)
        discrete_state.get_mutable_vector(self._position).SetFromVector(q_next)
        discrete_state.get_mutable_vector(self._velocity).SetFromVector((q_next - q) / self._period)


# FingerDrive's discrete state: the desired angles where the current ramp started, their
# rates over it, and when it started.
_DESIRED = slice(0, HAND_FINGER_COUNT)
_RATE = slice(HAND_FINGER_COUNT, 2 * HAND_FINGER_COUNT)
_START = 2 * HAND_FINGER_COUNT


class FingerDrive(LeafSystem):
    """The dynamic station's fingers: desired finger states for the plant's PD actuators.

    .. pydrake_system::

        name: FingerDrive
        input_ports:
        - hand.finger_velocity_commanded
        - state
        output_ports:
        - hand.finger_position_measured
        - hand.finger_velocity_measured
        - x_desired
        - ramp

    ``state`` is the plant's state; ``hand.finger_position_measured`` (3, rad) its finger
    joints' angles, ``hand.finger_velocity_measured`` (3, rad/s) their rates. Every
    ``period`` the command (rad/s; clipped to ``hand.speed_limit``; non-finite as 0) is
    read and held: over the period the desired angle ramps at that
    rate from where the last ramp ended, its end point kept within [0,
    ``hand.closed_rad``] and within ``lead`` of the measured angle; a command that turns
    a finger back (opening while the desired angle leads, closing while it lags, after a
    ramp that had stopped or ran the other way) ramps from the measured angle. So a
    finger stalled on an object is asked for at most ``lead`` more than where it is (its
    PD presses with kp * lead), and one told to open starts opening at the next period.
    ``x_desired`` (6): the desired angles, then the ramps' rates (the desired
    velocities). ``ramp`` (7): the ramp itself, as the discrete state holds it (the
    desired angles at its start, the rates, its start time; DriveCommand's input,
    which evaluates the ramp at the plant's steps without a call into this system).
    The fingers start at ``initial`` (default open), as the plant's.

    Parameters
    ----------
    plant : MultibodyPlant (finalized)
        Whose state ``state`` is; ``finger_joints`` are its finger joints in the order of
        the ports.
    parameters : RobotParameters
        The hand's range and speed limit.
    period : float
        s, the command's period.
    lead : float
        rad, > 0, the bound on the desired angle's lead.
    initial : array-like (3,), optional
        rad, the fingers' desired angles at t = 0 (the plant's default finger angles).
    """

    def __init__(self, plant, finger_joints, *, parameters, period=TIMING.control_period, lead=FINGER_LEAD,
                 initial=None):
        super().__init__()
        self._period = check_time("period", period)
        lead = float(lead)
        if not (np.isfinite(lead) and lead > 0.0):
            raise ValueError(f"lead: expected a finite angle > 0 rad, received {lead!r}")
        if len(finger_joints) != HAND_FINGER_COUNT:
            raise ValueError(f"finger_joints: expected {HAND_FINGER_COUNT} joints, received {len(finger_joints)}")
        self._lead = lead
        self._closed = float(parameters.hand.closed_rad)
        self._speed = float(parameters.hand.speed_limit)
        start = _initial_angles(initial, self._closed)
        self._q_index = np.array([joint.position_start() for joint in finger_joints])
        self._v_index = plant.num_positions() + np.array([joint.velocity_start() for joint in finger_joints])
        self._command = self.DeclareVectorInputPort("hand.finger_velocity_commanded", HAND_FINGER_COUNT)
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        x0 = np.zeros(2 * HAND_FINGER_COUNT + 1)
        x0[_DESIRED] = start
        self._drive = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._step)
        self.DeclareVectorOutputPort("hand.finger_position_measured", HAND_FINGER_COUNT, self._measured,
                                     prerequisites_of_calc={self._state.ticket()})
        self.DeclareVectorOutputPort(
            "hand.finger_velocity_measured", HAND_FINGER_COUNT,
            lambda context, output: output.SetFromVector(self._state.Eval(context)[self._v_index]),
            prerequisites_of_calc={self._state.ticket()})
        self.DeclareVectorOutputPort("x_desired", 2 * HAND_FINGER_COUNT, self._desired,
                                     prerequisites_of_calc={self.xd_ticket(), self.time_ticket()})
        self.DeclareStateOutputPort("ramp", self._drive)

    def _measured(self, context, output):
        output.SetFromVector(self._state.Eval(context)[self._q_index])

    def _step(self, context, discrete_state):
        x = context.get_discrete_state(self._drive).value()
        measured = self._state.Eval(context)[self._q_index]
        v = np.array(self._command.Eval(context), dtype=float)
        v = np.clip(np.where(np.isfinite(v), v, 0.0), -self._speed, self._speed)
        now = x[_DESIRED] + x[_RATE] * self._period  # where the last ramp ended
        # Turning back: the command is against the desired angle's lead (or lag) while the
        # last ramp had stopped or ran the other way (a stalled finger told to open).
        turning_back = (v * (now - measured) < 0.0) & (v * x[_RATE] <= 0.0)
        now = np.clip(np.where(turning_back, measured, now), measured - self._lead, measured + self._lead)
        end = np.clip(now + v * self._period, 0.0, self._closed)
        end = np.clip(end, measured - self._lead, measured + self._lead)
        x_next = np.empty_like(x)
        x_next[_DESIRED] = now
        x_next[_RATE] = (end - now) / self._period
        x_next[_START] = context.get_time()
        discrete_state.set_value(self._drive, x_next)

    def _desired(self, context, output):
        x = context.get_discrete_state(self._drive).value()
        elapsed = min(max(context.get_time() - x[_START], 0.0), self._period)
        value = x[:_START].copy()  # the desired angles, then the rates
        value[_DESIRED] += x[_RATE] * elapsed
        output.SetFromVector(value)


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
