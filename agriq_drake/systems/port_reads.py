"""PortReads: the inputs of one tick, each read from its port when first asked for; value_or:
an optional input's value in one read."""

__all__ = ["PortReads", "value_or"]


def value_or(port, context, default=None):
    """``port.Eval(context)``, or ``default`` if the input has no value (not connected, not fixed).

    One crossing into Drake where ``HasValue`` then ``Eval`` make two: an input with no value
    makes Eval raise RuntimeError, and only then is HasValue asked (it evaluates the same
    upstream, so any other error raises again from it)."""
    try:
        return port.Eval(context)
    except RuntimeError:
        if port.HasValue(context):
            raise
        return default


class PortReads:
    """The inputs of one tick as attributes: ``readers`` maps each name to a function of the
    Context that reads it; a name is read on first use and kept for the rest of the tick.

    A transition function given one reads only what its branch needs, so a port whose value
    this tick does not use is never evaluated (nor is what feeds it).
    """

    def __init__(self, readers, context):
        self._readers, self._context = readers, context

    def __getattr__(self, name):
        try:
            read = self._readers[name]
        except KeyError:
            raise AttributeError(name) from None
        value = read(self._context)
        setattr(self, name, value)
        return value
