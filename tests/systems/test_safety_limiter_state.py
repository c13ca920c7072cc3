"""State held as values: a cloned Context evolves independently of the Context it was cloned from.

Each system that keeps a memory between ticks is run, its Context cloned, and the two
driven apart: what one commits must never show in the other.
"""

import numpy as np
from pydrake.systems.analysis import Simulator

from agriq_drake.params import load_robot_parameters
from agriq_drake.systems.safety_limiter import ESTOP_STOP, SafetyLimiter

PARAMS = load_robot_parameters()
Q_HOME = np.radians([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])


def _fix(system, context, **values):
    for name, value in values.items():
        system.GetInputPort(name).FixValue(context, value)


def test_a_cloned_safety_limiter_context_evolves_on_its_own():
    limiter = SafetyLimiter(parameters=PARAMS, period=0.01)
    context = limiter.CreateDefaultContext()
    _fix(limiter, context, **{"base.wheel_velocity_requested": [1.0, 1.0], "base.pitch_rate_requested": [0.0],
                              "arm.position_requested": Q_HOME, "arm.velocity_requested": np.full(7, 0.5),
                              "arm.position_measured": Q_HOME, "base.pitch_measured": [0.1],
                              "arm.status_valid": [1.0], "base.status_valid": [1.0], "safety.estop": [0.0]})
    simulator = Simulator(limiter, context)
    simulator.AdvanceTo(0.05)
    before = limiter.committed(context)
    assert not before.stopped and np.any(before.wheels)
    clone = context.Clone()
    _fix(limiter, clone, **{"safety.estop": [float(ESTOP_STOP)]})
    Simulator(limiter, clone).AdvanceTo(0.1)
    stopped = limiter.committed(clone)
    assert stopped.stopped and stopped.estop_latched and not np.any(stopped.wheels) and stopped.stops == 1
    # The source did not move with its clone, and moves on from where it was.
    again = limiter.committed(context)
    assert not again.stopped and not again.estop_latched and again.stops == before.stops
    np.testing.assert_array_equal(again.wheels, before.wheels)
    simulator.AdvanceTo(0.1)
    assert not limiter.committed(context).stopped and limiter.committed(clone).estop_latched
    assert limiter.GetOutputPort("safety.reasons").Eval(clone) != limiter.GetOutputPort("safety.reasons").Eval(context)
