"""LCM adapters of the stations: senders, validating receivers, datagram queues and a tolerant subscriber.

Wiring, for each channel of docs/lcm_contract.md::

    command:  controller -> JacoCommandSender / BaseCommandSender
              -> GatedLcmPublisher (wiring.publish): sent once there is a status to answer
    status:   DatagramQueue(type) heard on the bus (lcm.Subscribe(channel, queue.hear))
              -> JacoStatusReceiver / BaseStatusReceiver / TargetReceiver(queue=queue) -> controller
    driver:   MakeTolerantLcmSubscriber(channel, type, lcm) -> a driver's receiver (the emulator)

The senders give decoded message objects, like Drake's C++ Jaco systems. A receiver takes a
:class:`~agriq_drake.stations.lcm.messages.Datagrams` batch (from its queue, or a tolerant
subscriber's output), a datagram (``bytes``) or a decoded message.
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
    DatagramQueue,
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
    "DatagramQueue",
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
