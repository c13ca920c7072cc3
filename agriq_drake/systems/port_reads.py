"""PortReads: the inputs of one tick, each read from its port when first asked for."""

__all__ = ["PortReads"]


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
