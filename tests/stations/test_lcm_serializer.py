"""The tolerant serializer's value is a batch of the decodable datagrams since the last one."""

from pydrake.common.value import AbstractValue

from agriq_drake.lcmtypes import lcmt_agriq_target
from agriq_drake.stations.lcm.messages import Datagrams, TolerantSerializer


def target(utime):
    message = lcmt_agriq_target()
    message.utime, message.frame_name, message.quaternion = utime, "world", [1.0, 0.0, 0.0, 0.0]
    return message.encode()


def test_driven_directly_the_serializer_keeps_each_good_datagram_and_leaves_its_value_on_a_bad_one():
    serializer = TolerantSerializer(lcmt_agriq_target)
    value = serializer.CreateDefaultValue()
    assert value.get_value() == Datagrams(0, ())  # before any: nothing
    serializer.Deserialize(target(7), value)
    stored = value.get_value()
    assert stored[:2] == (1, (target(7),)) and lcmt_agriq_target.decode(stored.items[0]).utime == 7
    assert [m.utime for m in stored.decoded] == [7]  # each item decoded once, by the serializer
    assert value.Clone().get_value() is stored  # a state copy holds the same, immutable batch
    serializer.Deserialize(b"not a message", value)
    assert value.get_value() is stored and serializer.failures() == 1
    serializer.Deserialize(target(7), value)
    assert serializer.duplicates() == 1 and value.get_value().serial == 3
    assert isinstance(AbstractValue.Make(stored).get_value(), Datagrams)


def test_heard_datagrams_make_one_batch_in_order_without_the_undecodable_ones():
    serializer = TolerantSerializer(lcmt_agriq_target)
    value = serializer.CreateDefaultValue()
    for data in (target(1), b"garbage", target(2), target(3)):
        serializer.hear(data)
    serializer.Deserialize(target(3), value)  # the subscriber's newest: the last one heard
    batch = value.get_value()
    assert batch[:2] == (4, (target(1), target(2), target(3))) and [m.utime for m in batch.decoded] == [1, 2, 3]
    assert serializer.failures() == 1
    serializer.hear(b"garbage again")
    serializer.Deserialize(b"garbage again", value)
    assert value.get_value() is batch and serializer.failures() == 2
