"""FrozenValue: the base of every Python value a system holds as Drake abstract state.

Drake clones a Python abstract-state value with ``copy.deepcopy`` at every unrestricted
update and every Context clone. A real deep copy of the controller's memories (arrays,
tuples of arrays, outcomes) was a third of a control tick; a value that cannot change
needs no copy, as ``copy.deepcopy`` of a tuple of numbers is that tuple.

A FrozenValue is that value, and the immutability is enforced, not promised:

- a subclass is a ``@dataclasses.dataclass(frozen=True)``: assigning a field raises;
- when it is made, every numpy array among its fields becomes a read-only copy (an array
  already read-only is kept), every list a tuple and every dict a read-only mapping over
  a copy, their items frozen the same way; writing into one raises;
- so a copy of it, shallow or deep, is the value itself.

A callback that wants a different memory builds a new value (``dataclasses.replace``).
A value held in a field must itself be immutable (a number, a str, bytes, a RigidTransform
never changed in place, another FrozenValue); ``tests/parameters/test_values.py`` checks
the rules.
"""

import dataclasses
import types

import numpy as np

__all__ = ["FrozenValue", "freeze"]


def freeze(value):
    """``value`` as an immutable one: a read-only array, a tuple, a read-only mapping
    (their items frozen too), or ``value`` itself."""
    if isinstance(value, np.ndarray):
        if not value.flags.writeable:
            return value
        frozen = value.copy()
        frozen.setflags(write=False)
        return frozen
    if isinstance(value, (list, tuple)) and not hasattr(value, "_fields"):  # a NamedTuple keeps its type
        return tuple(freeze(item) for item in value)
    if isinstance(value, dict):
        return types.MappingProxyType({key: freeze(item) for key, item in value.items()})
    return value


class FrozenValue:
    """Base of the frozen dataclasses held as abstract state (module docstring)."""

    def __post_init__(self):
        params = getattr(type(self), "__dataclass_params__", None)
        if params is None or not params.frozen:
            raise TypeError(f"{type(self).__name__}: expected a @dataclasses.dataclass(frozen=True) subclass of "
                            f"FrozenValue, received a class that is not frozen")
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            frozen = freeze(value)
            if frozen is not value:
                object.__setattr__(self, field.name, frozen)

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self
