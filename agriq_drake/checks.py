"""Validation of the scalar arguments every system and station takes (a period, a timeout).

Each check returns the value it validated, as the type the caller uses, or raises a
ValueError whose message names the argument, what was expected and what was received.
"""

import math
import numbers

__all__ = ["check_time"]


def check_time(name, value):
    """``value`` as a float, if it is a finite number of seconds > 0; ValueError otherwise.

    >>> check_time("period", 0.01)
    0.01
    >>> check_time("period", 0)
    Traceback (most recent call last):
    ...
    ValueError: period: expected a finite time > 0 s, received 0
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (
            math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: expected a finite time > 0 s, received {value!r}")
    return float(value)
