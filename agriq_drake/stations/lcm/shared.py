"""Decoded LCM messages that a Diagram's state copies can share instead of deep-copying.

An ``LcmSubscriberSystem`` keeps the last message it received as abstract state.
Drake clones a Python abstract value with ``copy.deepcopy`` whenever it clones
state: every unrestricted update, and every forced event. For a Jaco status
(thirteen lists) that was about 20 deep copies per control tick on the hardware
station, a large part of the tick. The subscriber never changes a message in
place (each datagram is decoded into a new object), so the copies can be the
object itself.

:func:`shared_message` returns the message as an instance of a subclass of its
lcm-gen class (same name, same fields, ``isinstance`` still true) that copies
to itself and carries its own datagram in ``wire``, so a receiver can tell a new
message from the one it already examined without encoding it again. The promise
that makes this safe: nobody changes a shared message in place (decode its
``wire`` again for a copy of its own).
"""

__all__ = ["SharedMessage", "shared_message"]


class SharedMessage:
    """Mixin of the shared message classes. ``wire``: the datagram the message was decoded from."""

    __slots__ = ()

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


_CLASSES = {}


def _shared_class(lcm_type):
    shared = _CLASSES.get(lcm_type)
    if shared is None:
        shared = type(lcm_type.__name__, (lcm_type, SharedMessage),
                      {"__slots__": ("wire",), "__module__": lcm_type.__module__,
                       "__qualname__": lcm_type.__qualname__, "__doc__": lcm_type.__doc__})
        _CLASSES[lcm_type] = shared
    return shared


def shared_message(message, wire=None):
    """``message`` (an lcm-gen message, not to be changed afterwards) as a SharedMessage.

    ``wire`` is its encoding, if the caller has it (a datagram that decodes and
    re-encodes to itself); otherwise the message is encoded here."""
    if isinstance(message, SharedMessage):
        return message
    lcm_type = type(message)
    cls = _shared_class(lcm_type)
    shared = cls.__new__(cls)
    for slot in lcm_type.__slots__:
        setattr(shared, slot, getattr(message, slot))
    shared.wire = bytes(wire) if wire is not None else message.encode()
    return shared

