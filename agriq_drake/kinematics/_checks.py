"""Validation of array arguments at the public boundary of the kinematics layer.

Every message names the argument, what was expected and what was received.
"""

import numpy as np


def first_bad(a):
    """The first non-finite entry of ``a`` and its index, as text."""
    index = np.unravel_index(np.argmax(~np.isfinite(a)), a.shape)
    return f"{a[index]} at index {tuple(int(i) for i in index)}"


def check_vectors(x, name, size, what="values"):
    """Return ``x`` as a float array of shape (..., size) with finite entries."""
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a numeric array of shape (..., {size}), received {x!r}") from None
    if x.ndim < 1 or x.shape[-1] != size:
        raise ValueError(f"{name}: expected shape (..., {size}), received shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: expected finite {what}, received {first_bad(x)}")
    return x


def check_within(x, name, lower, upper, unit="rad"):
    """Raise ValueError if any entry of ``x`` lies outside [lower, upper]."""
    outside = (x < lower) | (x > upper)
    if np.any(outside):
        index = np.unravel_index(np.argmax(outside), outside.shape)
        where = f" at index {tuple(int(i) for i in index)}" if outside.ndim else ""
        raise ValueError(f"{name}: expected within [{lower:.6g}, {upper:.6g}] {unit}, "
                         f"received {float(x[index]):.6g}{where}")
