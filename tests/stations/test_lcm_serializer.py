"""The tolerant serializer keeps the last good datagram itself as the subscriber's value."""

from pydrake.common.value import AbstractValue

from agriq_drake.lcmtypes import lcmt_agriq_target
from agriq_drake.stations.lcm.messages import TolerantSerializer


def test_the_tolerant_serializer_stores_the_last_good_datagram_and_keeps_it_on_a_bad_one():
    serializer = TolerantSerializer(lcmt_agriq_target)
    value = serializer.CreateDefaultValue()
    assert value.get_value() == lcmt_agriq_target().encode()  # before any: a default message's encoding
    good = lcmt_agriq_target()
    good.utime, good.frame_name, good.quaternion = 7, "world", [1.0, 0.0, 0.0, 0.0]
    serializer.Deserialize(good.encode(), value)
    stored = value.get_value()
    assert type(stored) is bytes and stored == good.encode() and lcmt_agriq_target.decode(stored).utime == 7
    assert value.Clone().get_value() == stored  # a state copy holds the same, immutable bytes
    serializer.Deserialize(b"not a message", value)
    assert value.get_value() is stored and serializer.failures() == 1
    serializer.Deserialize(good.encode(), value)
    assert serializer.duplicates() == 1
    assert isinstance(AbstractValue.Make(stored).get_value(), bytes)
