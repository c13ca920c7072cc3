"""Shared decoded messages (stations/lcm/shared.py): what the subscribers keep as state."""

import copy

from drake import lcmt_jaco_status
from pydrake.common.value import AbstractValue

from agriq_drake.lcmtypes import lcmt_agriq_target
from agriq_drake.stations.lcm.messages import TolerantSerializer
from agriq_drake.stations.lcm.shared import SharedMessage, shared_message


def jaco_status(utime=5):
    message = lcmt_jaco_status()
    message.utime, message.num_joints = utime, 7
    for name in ("joint_position", "joint_velocity", "joint_torque", "joint_torque_external", "joint_current"):
        setattr(message, name, [0.1 * k for k in range(7)])
    return message


def test_a_shared_message_is_its_class_with_its_fields_and_datagram_and_copies_to_itself():
    plain = jaco_status()
    shared = shared_message(plain)
    assert isinstance(shared, lcmt_jaco_status) and isinstance(shared, SharedMessage)
    assert type(shared).__name__ == "lcmt_jaco_status"
    assert shared.wire == plain.encode() == shared.encode()
    assert shared.joint_position == plain.joint_position and shared.utime == 5
    assert copy.deepcopy(shared) is shared and copy.copy(shared) is shared
    assert shared_message(shared) is shared
    assert list(lcmt_jaco_status.decode(shared.wire).joint_position) == plain.joint_position  # a new copy


def test_the_tolerant_serializer_stores_shared_messages_and_keeps_the_last_good_one():
    serializer = TolerantSerializer(lcmt_agriq_target)
    value = serializer.CreateDefaultValue()
    assert isinstance(value.get_value(), SharedMessage)
    assert value.get_value().wire == lcmt_agriq_target().encode()
    good = lcmt_agriq_target()
    good.utime, good.frame_name, good.quaternion = 7, "world", [1.0, 0.0, 0.0, 0.0]
    serializer.Deserialize(good.encode(), value)
    stored = value.get_value()
    assert isinstance(stored, SharedMessage) and stored.wire == good.encode() and stored.utime == 7
    assert value.Clone().get_value() is stored  # Drake's state copies share it
    serializer.Deserialize(b"not a message", value)
    assert value.get_value() is stored and serializer.failures() == 1
    assert isinstance(AbstractValue.Make(stored).get_value(), lcmt_agriq_target)
