"""The tolerant serializer's value is a batch of the decodable datagrams since the last one."""

import pytest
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


def test_a_receiver_on_a_queue_takes_its_batches_itself_at_a_take_in_or_a_commit():
    from pydrake.lcm import DrakeLcm

    from agriq_drake.lcmtypes import AGRIQ_TARGET
    from agriq_drake.stations.lcm import TargetReceiver
    from agriq_drake.stations.lcm.messages import DatagramQueue

    lcm = DrakeLcm("memq://")
    queue = DatagramQueue(lcmt_agriq_target)
    queue.subscription = lcm.Subscribe(AGRIQ_TARGET, queue.hear)
    receiver = TargetReceiver(frame_name="world", queue=queue)  # target() is in "world"
    assert receiver.num_input_ports() == 0  # nothing to feed that it would not read
    context = receiver.CreateDefaultContext()
    assert not receiver.take_in(context)  # nothing heard
    for data in (target(1), b"garbage", target(2)):
        lcm.Publish(AGRIQ_TARGET, data)
    lcm.HandleSubscriptions(0)
    assert receiver.take_in(context)  # both good ones examined in order, the bad one counted by the queue
    assert receiver.accepted(context) == 2 and receiver.committed(context).utime == 2 and queue.failures() == 1
    assert receiver.GetOutputPort("time_measured").Eval(context)[0] == 2e-6
    lcm.Publish(AGRIQ_TARGET, target(3))
    lcm.HandleSubscriptions(0)
    context.SetTime(0.01)
    receiver.ExecuteForcedEvents(context)  # a step's commit takes in what came since, and stamps its time
    assert receiver.committed(context).utime == 3 and receiver.committed(context).examined_time == 0.01
    assert receiver.GetOutputPort("time_measured").Eval(context)[0] == 3e-6
    with pytest.raises(ValueError, match="queue: expected a DatagramQueue of lcmt_agriq_target"):
        TargetReceiver(queue=DatagramQueue(bytes))
    plain = TargetReceiver()
    with pytest.raises(ValueError, match="expected a receiver built with a queue to take in"):
        plain.take_in(plain.CreateDefaultContext())


def test_a_receiver_taken_in_by_a_loop_commits_at_each_take_in_and_never_on_its_own():
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator

    from agriq_drake.lcmtypes import AGRIQ_TARGET
    from agriq_drake.stations.lcm import TargetReceiver
    from agriq_drake.stations.lcm.messages import DatagramQueue

    lcm = DrakeLcm("memq://")
    queue = DatagramQueue(lcmt_agriq_target)
    queue.subscription = lcm.Subscribe(AGRIQ_TARGET, queue.hear)
    receiver = TargetReceiver(frame_name="world", queue=queue, commit_each_step=False)
    simulator = Simulator(receiver)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    lcm.Publish(AGRIQ_TARGET, target(1))
    lcm.HandleSubscriptions(0)
    simulator.AdvanceTo(0.05)  # steps, but no commit of its own: the datagram waits in the queue
    assert receiver.committed(context).utime is None
    assert receiver.take_in(context) and receiver.committed(context).utime == 1
    assert receiver.committed(context).examined_time == 0.05
    context.SetTime(0.06)
    assert not receiver.take_in(context)  # nothing new, and still a commit: absent at 0.06
    assert receiver.committed(context).examined_time == 0.06 and receiver.accepted(context) == 1
    with pytest.raises(ValueError, match="commit_each_step: expected True for a receiver that reads its input"):
        TargetReceiver(commit_each_step=False)


def test_a_queue_checks_each_status_as_it_arrives_and_the_take_in_only_orders_and_commits():
    """The queue runs its receiver's check in the bus's handler (while the loop still waits for
    the period's other status); the take-in uses that verdict and never checks again, and a
    message the check rejects reads the same reason either way."""
    from pydrake.lcm import DrakeLcm

    from agriq_drake.lcmtypes import AGRIQ_TARGET
    from agriq_drake.stations.lcm import TargetReceiver
    from agriq_drake.stations.lcm.messages import DatagramQueue
    from agriq_drake.stations.lcm.receiver import ReceiverMemory

    class Counting(TargetReceiver):
        checks = 0

        def _check(self, message):
            Counting.checks += 1
            return super()._check(message)

    lcm = DrakeLcm("memq://")
    queue = DatagramQueue(lcmt_agriq_target)
    queue.subscription = lcm.Subscribe(AGRIQ_TARGET, queue.hear)
    receiver = Counting(frame_name="world", queue=queue, commit_each_step=False)
    context = receiver.CreateDefaultContext()
    wrong_frame = lcmt_agriq_target.decode(target(2))
    wrong_frame.frame_name = "camera"
    for data in (target(1), target(0), wrong_frame.encode()):  # the second older: rejected
        lcm.Publish(AGRIQ_TARGET, data)
    lcm.HandleSubscriptions(0)
    assert Counting.checks == 3  # each checked in the handler, as it was heard
    assert receiver.take_in(context)
    assert Counting.checks == 3  # ... and not again at the take-in
    assert receiver.accepted(context) == 1 and receiver.rejections(context) == 2
    # The wrong frame's reason, from the queue's verdict, is the one a receiver gives the datagram itself.
    reason = "frame_name: expected 'world', received 'camera'"
    assert receiver.committed(context).last_rejection == reason
    direct = TargetReceiver(frame_name="world")
    assert direct._examine(ReceiverMemory(), wrong_frame.encode(), 0.0).last_rejection == reason


def test_a_queue_counts_each_datagram_once_whatever_path_it_came_by():
    """take(newest) adds a subscriber's datagram only if it is not the last one heard; one heard
    before the inspector was set is checked at the take-in instead; an inspector that raises makes
    a failure of that datagram; a queue has one inspector."""
    from agriq_drake.stations.lcm import TargetReceiver
    from agriq_drake.stations.lcm.messages import DatagramQueue

    queue = DatagramQueue(lcmt_agriq_target)
    queue.hear(target(1))  # before any inspector
    receiver = TargetReceiver(frame_name="world", queue=queue, commit_each_step=False)
    queue.hear(target(2))
    batch = queue.take(target(2))  # the last one heard: not added again
    assert batch.serial == 2 and batch.items == (target(1), target(2)) and batch.inspected == ()
    context = receiver.CreateDefaultContext()
    queue.hear(target(1))
    queue.hear(b"garbage")
    batch = queue.take(b"garbage")  # the last heard, a bad one: counted once, not twice
    assert batch.serial == 4 and batch.items == (target(1),) and queue.failures() == 1
    assert len(batch.inspected) == 1 and batch.inspected[0][0] == 1  # (utime, values): inspected as heard
    batch = queue.take(target(3))  # a subscriber's datagram the queue never heard: decoded and inspected
    assert batch.serial == 5 and batch.items == (target(3),) and batch.inspected[0][0] == 3
    assert receiver.take_in(context) is False  # everything was taken above, outside the receiver

    def raising(message):
        raise RuntimeError("a fault of the check")

    other = DatagramQueue(lcmt_agriq_target)
    other.inspect_with(raising)
    other.hear(target(4))
    assert other.take() is None and other.failures() == 1 and "a fault of the check" in other.last_failure()
    with pytest.raises(ValueError, match="a queue feeds one receiver"):
        TargetReceiver(frame_name="world", queue=other)


def test_a_deferred_queue_examines_its_datagrams_when_taken_with_the_same_batch_and_counts():
    """A deferred queue's handler only keeps the bytes: nothing is decoded, checked or counted
    until the take, which then gives what an ordinary queue would have (the same items,
    verdicts, failures and duplicates, in arrival order); drop_backlog examines first."""
    from agriq_drake.stations.lcm import TargetReceiver
    from agriq_drake.stations.lcm.messages import DatagramQueue

    class Counting(TargetReceiver):
        checks = 0

        def _check(self, message):
            type(self).checks += 1
            return super()._check(message)

    queues = {"heard": DatagramQueue(lcmt_agriq_target), "deferred": DatagramQueue(lcmt_agriq_target, deferred=True)}
    assert not queues["heard"].deferred and queues["deferred"].deferred
    receivers = {name: type(f"Counting_{name}", (Counting,), {})(frame_name="world", queue=queue,
                                                                commit_each_step=False)
                 for name, queue in queues.items()}
    for queue in queues.values():
        for data in (target(1), b"garbage", target(2), target(2)):
            queue.hear(data)
    assert type(receivers["heard"]).checks == 3 and queues["heard"].failures() == 1
    assert type(receivers["deferred"]).checks == 0 and queues["deferred"].failures() == 0  # bytes only
    assert queues["deferred"].duplicates() == 0
    batches = {name: queue.take() for name, queue in queues.items()}
    assert type(receivers["deferred"]).checks == 3  # examined at the take, each once
    for batch in batches.values():
        assert batch.serial == 4 and batch.items == (target(1), target(2), target(2))
        assert [message.utime for message in batch.decoded] == [1, 2, 2]
        assert [(utime, values[0]) for utime, values in batch.inspected] == [(1, 0), (2, 0), (2, 0)]
    assert queues["deferred"].failures() == 1 and queues["deferred"].duplicates() == 1
    assert "datagram" in queues["deferred"].last_failure()
    assert queues["deferred"].take() is None
    for data in (target(3), target(4), b"garbage"):
        queues["deferred"].hear(data)
    queues["deferred"].drop_backlog()  # the newest good one stays, the bad one is counted
    assert queues["deferred"].take().items == (target(4),) and queues["deferred"].failures() == 2


def test_the_hardware_station_defers_only_the_target_which_no_command_reads():
    from pydrake.lcm import DrakeLcm

    from agriq_drake.lcmtypes import AGRIQ_BASE_STATUS, AGRIQ_ESTOP, AGRIQ_TARGET, KINOVA_JACO_STATUS
    from agriq_drake.scenario import Hardware, Scenario
    from agriq_drake.stations.hardware_station import MakeHardwareStation

    station = MakeHardwareStation(Scenario(station=Hardware()), DrakeLcm("memq://"), publish_commands="forced")
    deferred = {channel: queue.deferred for channel, queue in station.queues.items()}
    assert deferred == {KINOVA_JACO_STATUS: False, AGRIQ_BASE_STATUS: False, AGRIQ_ESTOP: False, AGRIQ_TARGET: True}
