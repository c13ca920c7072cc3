"""BaseOdometry: the base's pose by dead reckoning with the kinematic model (paper eq. 11)."""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from agriq_drake.checks import check_time
from agriq_drake.kinematics.base import PLATFORM_COUNT
from agriq_drake.systems.faults import GuardedLeafSystem


class BaseOdometry(GuardedLeafSystem):
    """Integrates the front module's pose from the measured wheel speeds and takes the
    articulation and pitch angles from their sensors.

    .. pydrake_system::

        name: BaseOdometry
        input_ports:
        - base.wheel_velocity_measured
        - base.articulation_measured
        - base.pitch_measured
        output_ports:
        - q_P_estimated
        - X_OR_estimated

    ``base.wheel_velocity_measured`` is (omega_L, omega_R), rad/s; the two angle
    inputs are delta and gamma, rad. Every ``period`` the front module advances
    along the exact arc of eq. 9-10 for the wheel speeds held over the period
    (``BaseModel.step``), and delta and gamma are replaced by their measurements
    (clipped to their ranges). ``q_P_estimated`` is (x1, y1, phi1, delta, gamma);
    ``X_OR_estimated`` the arm base {R} in {O}. The angles are latched from the
    sensors at initialization, never from a default of zeros; a sample with a
    non-finite value is skipped (the estimate holds) and counted (:meth:`skipped`).
    Measured wheel speeds are integrated as they are, beyond the command limits too.

    The outputs give the pose dead-reckoned to the current tick and the angles as
    measured now (direct feedthrough of the two angle inputs, clipped; the
    state's angles while a sample is not finite): a controller updating at this
    tick sees the pitch of the status just taken in, not the one of a tick ago.
    The position cannot do the same: the wheel speeds measured now move the base
    over the coming period.
    """

    def __init__(self, *, kinematics, initial_pose=(0.0, 0.0, 0.0), period=None):
        super().__init__()
        self._kinematics = kinematics
        self._base = self._kinematics.base
        self._period = check_time("period", period if period is not None else self._base.control_period)
        initial_pose = np.asarray(initial_pose, dtype=float)
        if initial_pose.shape != (3,) or not np.all(np.isfinite(initial_pose)):
            raise ValueError(f"initial_pose: expected (x1, y1, phi1) finite, received {initial_pose.tolist()}")
        self._wheels = self.DeclareVectorInputPort("base.wheel_velocity_measured", 2)
        self._articulation = self.DeclareVectorInputPort("base.articulation_measured", 1)
        self._pitch = self.DeclareVectorInputPort("base.pitch_measured", 1)
        # state: q_P (5) and the count of skipped samples (1)
        self._state = self.DeclareDiscreteState(np.concatenate([initial_pose, [0.0, 0.0, 0.0]]))
        self.DeclareInitializationDiscreteUpdateEvent(self._latch_angles)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._advance)
        tickets = {self.xd_ticket(), self._articulation.ticket(), self._pitch.ticket()}
        self.DeclareVectorOutputPort("q_P_estimated", PLATFORM_COUNT, self._output_q_P,
                                     prerequisites_of_calc=tickets)
        self.DeclareAbstractOutputPort("X_OR_estimated", lambda: AbstractValue.Make(RigidTransform()),
                                       self._output_X_OR, prerequisites_of_calc=tickets)

    def skipped(self, context):
        """How many samples were skipped because a measurement was not finite."""
        return int(context.get_discrete_state(self._state).value()[PLATFORM_COUNT])

    def _measured_angles(self, context):
        delta = float(self._articulation.Eval(context)[0])
        gamma = float(self._pitch.Eval(context)[0])
        if not (math.isfinite(delta) and math.isfinite(gamma)):
            return delta, gamma, False
        limit, lower, upper = self._base.articulation_limit, self._base.pitch_lower, self._base.pitch_upper
        # np.clip's numbers, on floats
        return min(max(delta, -limit), limit), min(max(gamma, lower), upper), True

    def _latch_angles(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value().copy()
        delta, gamma, finite = self._measured_angles(context)
        if finite:
            x[3:5] = delta, gamma
        else:
            x[PLATFORM_COUNT] += 1.0
        discrete_state.set_value(self._state, x)

    def _advance(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value().copy()
        wheels = self._wheels.Eval(context)
        delta, gamma, finite = self._measured_angles(context)
        if not (finite and math.isfinite(wheels[0]) and math.isfinite(wheels[1])):
            x[PLATFORM_COUNT] += 1.0
            discrete_state.set_value(self._state, x)
            return
        step = self._base.step(x[:PLATFORM_COUNT], [wheels[0], wheels[1], 0.0], self._period, saturate=False)
        x[:3] = step.q_P[:3]
        x[3:5] = delta, gamma
        discrete_state.set_value(self._state, x)

    def _estimate(self, context):
        q_P = context.get_discrete_state(self._state).value()[:PLATFORM_COUNT].copy()
        delta, gamma, finite = self._measured_angles(context)
        if finite:
            q_P[3:5] = delta, gamma
        return q_P

    def _output_q_P(self, context, output):
        output.SetFromVector(self._estimate(context))

    def _output_X_OR(self, context, output):
        output.set_value(RigidTransform(self._kinematics.X_OR(self._estimate(context))))
