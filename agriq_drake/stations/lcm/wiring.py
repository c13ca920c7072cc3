"""Wiring one LCM channel into a Diagram: subscriber -> receiver, or sender -> publisher."""

import copy
import typing

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem, TriggerType
from pydrake.systems.lcm import LcmPublisherSystem

from agriq_drake.stations.lcm.messages import MakeTolerantLcmSubscriber
from agriq_drake.systems.port_reads import value_or

__all__ = ["GatedLcmPublisher", "publish", "subscribe", "Subscription", "Publication"]


class Subscription(typing.NamedTuple):
    """One channel taken in: the receiver (its ports are the signals), the subscriber feeding it,
    and the subscriber's :class:`~agriq_drake.stations.lcm.messages.TolerantSerializer` (its
    decode-failure and duplicate counts)."""

    receiver: LeafSystem
    subscriber: LeafSystem
    serializer: typing.Any


class Publication(typing.NamedTuple):
    """One channel sent: the sender (its ports are the signals) and the publisher it feeds."""

    sender: LeafSystem
    publisher: LeafSystem


def subscribe(builder, lcm, channel, lcm_type, receiver, *, name):
    """Add a tolerant subscriber of ``channel`` feeding ``receiver`` (a ValidatingReceiver);
    returns both as added to ``builder``, with the subscriber's serializer (a :class:`Subscription`)."""
    subscriber, serializer = MakeTolerantLcmSubscriber(channel, lcm_type, lcm)
    subscriber = builder.AddNamedSystem(f"{name}_subscriber", subscriber)
    receiver = builder.AddNamedSystem(f"{name}_receiver", receiver)
    builder.Connect(subscriber.get_output_port(), receiver.get_input_port(0))
    return Subscription(receiver, subscriber, serializer)


class GatedLcmPublisher(LeafSystem):
    """Publishes the message on its input on ``channel`` every ``period`` s (or only when
    forced, with ``forced_only``), as ``LcmPublisherSystem`` does, but only while the input
    ``send`` is 1: a command with nothing to answer yet is not sent at all. Each message it
    sends is newer on the wire than the one before, unless the status stream it answers
    restarted: the input ``stream`` (the status receiver's ``restarts``) counts the new
    streams, and while it holds, a message whose ``utime`` is not greater than the last
    sent goes 1 us after it (a command stamped in its status's clock that the status, late
    behind the controller's estimate of that clock, would put behind the one before); once
    it changes, the message goes as stamped, in the new stream's clock. The last ``utime``
    sent is the publisher's, as the wire is, not a Context's.

    .. pydrake_system::

        name: GatedLcmPublisher
        input_ports:
        - lcm_message
        - send
        - stream
    """

    def __init__(self, channel, lcm_type, lcm, *, period=None, forced_only=False):
        super().__init__()
        self._channel, self._lcm = channel, lcm
        self._message = self.DeclareAbstractInputPort("lcm_message", AbstractValue.Make(lcm_type()))
        self._send = self.DeclareVectorInputPort("send", 1)
        self._stream = self.DeclareVectorInputPort("stream", 1)
        self._last_utime, self._last_stream = None, None
        if not forced_only:
            self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    @property
    def channel(self):
        return self._channel

    @property
    def last_utime(self):
        """The utime of the last message sent (None before one)."""
        return self._last_utime

    def get_input_port(self, index=0):  # the message, as LcmPublisherSystem's only port
        return LeafSystem.get_input_port(self, index)

    def _publish(self, context):
        if self._send.Eval(context)[0] > 0.5:
            message = self._message.Eval(context)
            stream = value_or(self._stream, context)
            stream = None if stream is None else float(stream[0])
            if self._last_utime is not None and stream == self._last_stream and message.utime <= self._last_utime:
                message = copy.copy(message)
                message.utime = self._last_utime + 1
            self._last_utime, self._last_stream = message.utime, stream
            self._lcm.Publish(self._channel, message.encode())
        return EventStatus.Succeeded()


def publish(builder, lcm, channel, lcm_type, sender, *, name, period, forced_only=False, gate=None, stream=None):
    """Add ``sender`` and a publisher of its message on ``channel`` every ``period`` s (with
    ``forced_only``: only when the caller forces a publish, ``ForcedPublish``); returns both
    as added to ``builder`` (a :class:`Publication`). The publisher is named ``{name}_publisher``.
    With ``gate`` (an output port of 1) the publisher is a :class:`GatedLcmPublisher` that
    sends only while the gate is 1, its ``stream`` input connected to ``stream`` if given."""
    sender = builder.AddNamedSystem(f"{name}_sender", sender)
    if gate is not None:
        publisher = builder.AddNamedSystem(f"{name}_publisher", GatedLcmPublisher(
            channel, lcm_type, lcm, period=period, forced_only=forced_only))
        builder.Connect(sender.get_output_port(0), publisher.get_input_port())
        builder.Connect(gate, publisher.GetInputPort("send"))
        if stream is not None:
            builder.Connect(stream, publisher.GetInputPort("stream"))
        return Publication(sender, publisher)
    if forced_only:
        made = LcmPublisherSystem.Make(channel, lcm_type, lcm, use_cpp_serializer=False,
                                       publish_triggers={TriggerType.kForced})
    else:
        made = LcmPublisherSystem.Make(channel, lcm_type, lcm, publish_period=period, use_cpp_serializer=False)
    publisher = builder.AddNamedSystem(f"{name}_publisher", made)
    builder.Connect(sender.get_output_port(0), publisher.get_input_port())
    return Publication(sender, publisher)
