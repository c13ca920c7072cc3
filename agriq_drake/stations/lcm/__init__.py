"""LCM adapters of the hardware station: senders, validating receivers and a tolerant subscriber.

Wiring (the station's job), for each channel of docs/lcm_contract.md::

    command:  controller -> JacoCommandSender / BaseCommandSender
              -> LcmPublisherSystem.Make(channel, type, lcm, use_cpp_serializer=False)
    status:   MakeTolerantLcmSubscriber(channel, type, lcm)
              -> JacoStatusReceiver / BaseStatusReceiver / TargetReceiver -> controller

The senders give decoded message objects, like Drake's C++ Jaco systems. The tolerant
subscriber outputs the last good datagram itself (``bytes``), which the receivers take, as
they take decoded message objects.
"""

from agriq_drake.stations.lcm.base import BaseCommandSender, BaseStatusReceiver, check_base_status
from agriq_drake.stations.lcm.jaco import (
    FINGER_SDK_TO_URDF,
    FINGER_URDF_TO_SDK,
    JACO_FINGER_COUNT,
    JACO_JOINT_COUNT,
    JacoCommandSender,
    JacoStatusReceiver,
    check_jaco_status,
)
from agriq_drake.stations.lcm.messages import (
    MakeTolerantLcmSubscriber,
    MessageRejected,
    TolerantSerializer,
    decode_message,
)
from agriq_drake.stations.lcm.receiver import ReceiverMemory, ValidatingReceiver
from agriq_drake.stations.lcm.target import TargetReceiver, check_target

__all__ = [
    "FINGER_SDK_TO_URDF",
    "FINGER_URDF_TO_SDK",
    "JACO_FINGER_COUNT",
    "JACO_JOINT_COUNT",
    "BaseCommandSender",
    "BaseStatusReceiver",
    "JacoCommandSender",
    "JacoStatusReceiver",
    "MakeTolerantLcmSubscriber",
    "MessageRejected",
    "ReceiverMemory",
    "TargetReceiver",
    "TolerantSerializer",
    "ValidatingReceiver",
    "check_base_status",
    "check_jaco_status",
    "check_target",
    "decode_message",
]
