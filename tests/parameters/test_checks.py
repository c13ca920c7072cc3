"""agriq_drake.checks and agriq_drake.timing: the one period check, and the values every system takes."""

import math
import re

import numpy as np
import pytest

from agriq_drake import checks as mut
from agriq_drake.timing import TIMING


@pytest.mark.parametrize("value", [0.01, 1, np.float64(0.5), np.int64(2)])
def test_a_finite_positive_time_is_returned_as_a_float(value):
    result = mut.check_time("period", value)
    assert type(result) is float and result == float(value)


@pytest.mark.parametrize("value", [0.0, -0.01, math.inf, math.nan, True, False, "0.01", None, [0.01]])
def test_anything_else_is_refused_with_the_argument_named(value):
    with pytest.raises(ValueError, match=rf"^period: expected a finite time > 0 s, received {re.escape(repr(value))}$"):
        mut.check_time("period", value)


def test_the_systems_take_their_period_check_from_it():
    import functools

    from agriq_drake.params import load_robot_parameters
    from agriq_drake.stations.lcm.drivers import BaseStatusSender
    from agriq_drake.systems.safety_limiter import SafetyLimiter

    for system in (functools.partial(SafetyLimiter, parameters=load_robot_parameters()), BaseStatusSender):
        with pytest.raises(ValueError, match=r"^period: expected a finite time > 0 s, received True$"):
            system(period=True)


def test_the_timing_rules_are_those_of_the_safety_contract():
    # docs/safety.md rules 1-3 and docs/lcm_contract.md section 5
    assert TIMING.control_period == 0.01
    assert TIMING.status_timeout == TIMING.arm_watchdog == TIMING.arm_command_expiry == 0.05
    assert TIMING.base_watchdog == TIMING.base_command_expiry == 0.1
    with pytest.raises(AttributeError):
        TIMING.control_period = 0.02  # frozen: one set of values in force
