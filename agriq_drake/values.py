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

A callback that wants a different memory builds a new value: :meth:`FrozenValue.replace`
(what ``dataclasses.replace`` gives, without running ``__init__`` again: only the changed
fields are frozen, the others are the old value's own, already frozen).
A value held in a field must itself be immutable (a number, a str, bytes, a RigidTransform
never changed in place, another FrozenValue); ``tests/parameters/test_values.py`` checks
the rules.
"""

import dataclasses
import types

import numpy as np

__all__ = ["FrozenValue", "freeze", "sealed"]


def freeze(value):
    """``value`` as an immutable one: a read-only array, a tuple, a read-only mapping
    (their items frozen too), or ``value`` itself (already immutable: returned as it is)."""
    kind = type(value)
    if kind in _ATOMS:
        return value
    if kind is np.ndarray:
        if not value.flags.writeable:
            return value
        frozen = value.copy()
        frozen.flags.writeable = False
        return frozen
    if kind is tuple:
        # A tuple whose items are all frozen already is returned itself, without a new one.
        items = None
        for index, item in enumerate(value):
            frozen = item if type(item) in _ATOMS else freeze(item)
            if items is None and frozen is not item:
                items = list(value[:index])
            if items is not None:
                items.append(frozen)
        return value if items is None else tuple(items)
    if kind is list:
        return tuple(freeze(item) for item in value)
    if kind is dict:
        return types.MappingProxyType({key: freeze(item) for key, item in value.items()})
    return value


def sealed(array):
    """``array`` itself, made read-only in place (no copy): for an array just made by the
    caller and held by nobody else, so that :func:`freeze` keeps it as it is."""
    array.flags.writeable = False
    return array


# Types whose values cannot change: freeze returns them at once.
_ATOMS = frozenset({int, float, bool, str, bytes, type(None), complex, types.MappingProxyType})
# Each FrozenValue subclass's field names, checked once.
_FIELDS = {}


class FrozenValue:
    """Base of the frozen dataclasses held as abstract state (module docstring)."""

    def __post_init__(self):
        cls = type(self)
        names = _FIELDS.get(cls)
        if names is None:
            params = getattr(cls, "__dataclass_params__", None)
            if params is None or not params.frozen:
                raise TypeError(f"{cls.__name__}: expected a @dataclasses.dataclass(frozen=True) subclass of "
                                f"FrozenValue, received a class that is not frozen")
            names = _FIELDS[cls] = tuple(field.name for field in dataclasses.fields(cls))
        fields = self.__dict__
        for name in names:
            value = fields[name]
            if type(value) not in _ATOMS:
                frozen = freeze(value)
                if frozen is not value:
                    object.__setattr__(self, name, frozen)

    def replace(self, **changes):
        """A copy of this value with ``changes`` (field name -> value), each frozen as when made;
        for a subclass with a ``__post_init__`` of its own, ``dataclasses.replace`` (which runs it)."""
        cls = type(self)
        if cls.__post_init__ is not FrozenValue.__post_init__ or cls not in _FIELDS:
            return dataclasses.replace(self, **changes)
        fields = _FIELDS[cls]
        new = object.__new__(cls)
        held = new.__dict__
        held.update(self.__dict__)
        for name, value in changes.items():
            if name not in fields:
                raise TypeError(f"{cls.__name__}.replace: expected a field name of {fields}, received {name!r}")
            held[name] = value if type(value) in _ATOMS else freeze(value)
        return new

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self
