"""Elementwise operations for code that runs on Python floats and on numpy arrays.

The IK core is written once, on components, and given one of these: ``ARRAY``
for batches (numpy ufuncs) or ``FLOAT`` for one pose (the math module, which is
an order of magnitude faster than numpy on single numbers).
"""

import math

import numpy as np


class ARRAY:
    atan2 = staticmethod(np.arctan2)
    sqrt = staticmethod(np.sqrt)
    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)
    acos = staticmethod(np.arccos)
    floor = staticmethod(np.floor)
    select = staticmethod(np.where)

    @staticmethod
    def clip(x, lo, hi):
        return np.clip(x, lo, hi)

    @staticmethod
    def nonnegative(x):
        return np.maximum(x, 0.0)


def _select(condition, if_true, if_false):
    return if_true if condition else if_false


def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


def _nonnegative(x):
    return x if x > 0.0 else 0.0


class FLOAT:
    atan2 = staticmethod(math.atan2)
    sqrt = staticmethod(math.sqrt)
    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)
    acos = staticmethod(math.acos)
    floor = staticmethod(math.floor)
    select = staticmethod(_select)
    clip = staticmethod(_clip)
    nonnegative = staticmethod(_nonnegative)
