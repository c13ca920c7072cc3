"""Wiring one LCM channel into a Diagram: subscriber -> receiver, or sender -> publisher."""

import typing

from pydrake.systems.framework import LeafSystem, TriggerType
from pydrake.systems.lcm import LcmPublisherSystem

from agriq_drake.stations.lcm.messages import MakeTolerantLcmSubscriber

__all__ = ["publish", "subscribe", "Subscription", "Publication"]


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


def publish(builder, lcm, channel, lcm_type, sender, *, name, period, forced_only=False):
    """Add ``sender`` and a publisher of its message on ``channel`` every ``period`` s (with
    ``forced_only``: only when the caller forces a publish, ``ForcedPublish``); returns both
    as added to ``builder`` (a :class:`Publication`). The publisher is named ``{name}_publisher``."""
    sender = builder.AddNamedSystem(f"{name}_sender", sender)
    if forced_only:
        made = LcmPublisherSystem.Make(channel, lcm_type, lcm, use_cpp_serializer=False,
                                       publish_triggers={TriggerType.kForced})
    else:
        made = LcmPublisherSystem.Make(channel, lcm_type, lcm, publish_period=period, use_cpp_serializer=False)
    publisher = builder.AddNamedSystem(f"{name}_publisher", made)
    builder.Connect(sender.get_output_port(0), publisher.get_input_port())
    return Publication(sender, publisher)
