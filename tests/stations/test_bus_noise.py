"""Noise on the bus: a status that is rejected never displaces a valid one, and an impossible
status is never believed.

LcmSubscriberSystem keeps only the newest datagram of its channel; the station's queues
hand the receivers every datagram since the last tick (``Datagrams``), so a bad datagram
arriving right after a good status in the same tick costs nothing. And a status that decodes
but reads outside the robot's physical ranges (agriq_drake.stations.lcm.ranges) is rejected
with the field named.
"""

import math

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from agriq_drake.lcmtypes import AGRIQ_BASE_STATUS, KINOVA_JACO_STATUS, lcmt_agriq_base_status
from agriq_drake.params import load_robot_parameters
from agriq_drake.stations.lcm import BaseStatusReceiver
from agriq_drake.stations.lcm.messages import MessageRejected
from agriq_drake.stations.lcm.ranges import status_ranges
from agriq_drake.stations.lcm.wiring import subscribe
from helpers.lcm_controller import STOW, Bus, clock, run
from helpers.messages import base_status, jaco_status

RANGES = status_ranges(load_robot_parameters())


def noise(rng, channel, good_utime):
    """Five datagrams that must all be rejected, as a noisy bus delivers them after a status of
    ``channel`` stamped ``good_utime``: random bytes, random bytes behind the status's own
    fingerprint, a NaN reading, a truncated status, a replay of an older one."""
    if channel == AGRIQ_BASE_STATUS:
        make = lambda **kw: base_status(**kw)  # noqa: E731
        nan = make(utime=good_utime + 1, pitch_angle=math.nan)
    else:
        make = lambda **kw: jaco_status(position=STOW, velocity=np.zeros(7), finger_position=[0.0] * 3,  # noqa: E731
                                        **kw)
        nan = make(utime=good_utime + 1, joint_velocity=[math.nan] * 7)
    fingerprint = make().encode()[:8]
    full = make(utime=good_utime + 2).encode()
    return [rng.bytes(64), fingerprint + rng.bytes(56), nan.encode(), full[:len(full) // 2],
            make(utime=good_utime - 30_000).encode()]


def test_noise_after_each_status_never_stops_the_robot_and_never_displaces_a_status():
    rng = np.random.default_rng(7)

    def after_statuses(lcm, k, utime):  # 5 datagrams per channel per 10 ms: 500 Hz of noise each
        for channel in (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS):
            for data in noise(rng, channel, utime):
                lcm.Publish(channel, data)

    stamps = clock(150)
    bus = Bus()
    rows, receivers, station, context = run(stamps, bus, after_statuses=after_statuses)
    queues = bus.control.station.queues
    running = rows[3:]
    assert not running[:, 0].any(), f"safe stops at ticks {3 + np.flatnonzero(running[:, 0])}"
    assert running[:, 1:].all()
    # Of the five bad datagrams of a tick, the receiver rejects those that decode: the NaN
    # reading and the replay, and on the base's channel the random payload behind its
    # fingerprint (its 56 bytes are a whole base status; the arm's status is longer, so there
    # it is a truncated datagram); the serializer drops the rest.
    for channel, rejected in ((KINOVA_JACO_STATUS, 2), (AGRIQ_BASE_STATUS, 3)):
        receiver = receivers[channel]
        receiver_context = station.GetSubsystemContext(receiver, context)
        # Every status was taken in (the last one too, though the newest datagram was noise) ...
        assert receiver.GetOutputPort("time_measured").Eval(receiver_context)[0] == stamps[-1] / 1e6
        assert receiver.accepted(receiver_context) == len(stamps), channel
        assert receiver.restarts(receiver_context) == 0, channel
        # ... and every bad one was rejected, by the receiver or the serializer.
        assert receiver.rejections(receiver_context) == rejected * len(stamps), channel
        assert queues[channel].failures() == (5 - rejected) * len(stamps), channel


class BaseStatusRig:
    """The base status's subscriber and receiver on a memq bus, ticked by hand: :meth:`tick`
    publishes datagrams, pumps the bus and takes them in at the context's time."""

    def __init__(self):
        self.lcm = DrakeLcm("memq://")
        builder = DiagramBuilder()
        self.subscription = subscribe(builder, self.lcm, AGRIQ_BASE_STATUS, lcmt_agriq_base_status,
                                      BaseStatusReceiver(RANGES), name="base_status")
        self.context = builder.Build().CreateDefaultContext()
        self.receiver = self.subscription.receiver
        self.receiver_context = self.receiver.GetMyContextFromRoot(self.context)

    def tick(self, *datagrams, time_=None):
        if time_ is not None:
            self.context.SetTime(time_)
        for data in datagrams:
            self.lcm.Publish(AGRIQ_BASE_STATUS, data)
        self.lcm.HandleSubscriptions(0)
        subscriber = self.subscription.subscriber
        subscriber.ExecuteForcedEvents(subscriber.GetMyContextFromRoot(self.context), publish=False)
        self.receiver.ExecuteForcedEvents(self.receiver_context, publish=False)

    def memory(self):
        return self.receiver.memory(self.receiver_context)


def test_the_datagrams_of_one_tick_are_examined_in_order_and_only_once():
    rig = BaseStatusRig()
    rig.tick(base_status(utime=10_000).encode(), base_status(utime=20_000, pitch_angle=0.3).encode(),
             base_status(utime=30_000, pitch_angle=1000.0).encode(), b"\x00" * 9)
    assert rig.receiver.GetOutputPort("base.pitch_measured").Eval(rig.receiver_context)[0] == 0.3
    assert (rig.memory().accepted, rig.memory().rejections) == (2, 1)
    assert "pitch_angle: expected within" in rig.memory().last_rejection
    assert rig.subscription.serializer.failures() == 1
    rig.tick()  # nothing new: the batch is not examined again
    assert (rig.memory().accepted, rig.memory().rejections) == (2, 1)


def test_a_status_that_waited_out_a_stall_in_a_queue_is_not_the_stream_s_clock():
    """After the loop stalled 3 s, the first status taken in is one that waited in a queue (LCM
    keeps the first arrival while no one handles the bus): its stamp is 3 s behind the sender's
    clock. The live statuses after it are not a jump of that clock."""
    from helpers.lcm_controller import EPOCH_US

    rig = BaseStatusRig()
    status = lambda utime: base_status(utime=EPOCH_US + utime).encode()  # noqa: E731
    for k in range(10):
        rig.tick(status(10_000 * k), time_=0.01 * k)
    rig.tick(time_=3.09)  # the loop catches up: the ticks of the stall run, with nothing new
    rig.tick(status(100_000), time_=3.1)  # the queued one, 3 s late
    for k in range(5):
        rig.tick(status(3_110_000 + 10_000 * k), time_=3.11 + 0.01 * k)  # live again
    memory = rig.memory()
    assert (memory.accepted, memory.rejections, memory.restarts) == (16, 0, 0), memory.last_rejection


@pytest.mark.parametrize("field, value", [("pitch_angle", 1000.0), ("pitch_angle", -0.5),
                                          ("articulation_angle", -50.0), ("articulation_angle", 0.9),
                                          ("left_wheel_velocity", 13.0), ("right_wheel_velocity", -8.9e200)])
def test_an_impossible_base_status_is_rejected_naming_the_field(field, value):
    from agriq_drake.stations.lcm.base import check_base_status

    with pytest.raises(MessageRejected, match=rf"^{field}: expected within \[[-0-9.e]+, [-0-9.e]+\] rad"):
        check_base_status(base_status(**{field: value}), RANGES)
    check_base_status(base_status(**{field: value}))  # without ranges: finite is enough


def test_the_base_ranges_are_the_robot_s_limits_widened_by_the_tolerance():
    params = load_robot_parameters()
    from agriq_drake.stations.lcm.base import check_base_status
    from agriq_drake.stations.lcm.ranges import POSITION_TOLERANCE

    lower, upper = params.pitch.limits
    for pitch in (lower - 0.99 * POSITION_TOLERANCE, upper + 0.99 * POSITION_TOLERANCE):
        check_base_status(base_status(pitch_angle=pitch), RANGES)
    for pitch in (lower - 1.01 * POSITION_TOLERANCE, upper + 1.01 * POSITION_TOLERANCE):
        with pytest.raises(MessageRejected):
            check_base_status(base_status(pitch_angle=pitch), RANGES)


@pytest.mark.parametrize("field, index, value", [("joint_position", 1, 0.1), ("joint_position", 3, 6.2),
                                                 ("joint_velocity", 0, 2.0), ("finger_position", 2, 140.0),
                                                 ("finger_position", 0, -10.0), ("finger_velocity", 1, 500.0)])
def test_an_impossible_arm_status_is_rejected_naming_the_field(field, index, value):
    from agriq_drake.stations.lcm.jaco import check_jaco_status

    message = jaco_status(position=STOW, velocity=np.zeros(7), finger_position=[0.0, 59.34, 118.68])
    check_jaco_status(message, ranges=RANGES)  # the stow pose, fingers open to closed: believed
    values = list(getattr(message, field))
    values[index] = value
    setattr(message, field, values)
    with pytest.raises(MessageRejected, match=rf"^{field}\[{index}\]: expected within"):
        check_jaco_status(message, ranges=RANGES)
    # a continuous joint has no range: any finite raw angle is a reading
    message = jaco_status(position=STOW, velocity=np.zeros(7), finger_position=[0.0] * 3)
    message.joint_position = [50.0] + list(STOW[1:])
    check_jaco_status(message, ranges=RANGES)


def test_the_station_s_receivers_check_the_robot_s_ranges():
    from agriq_drake.scenario import Hardware, Scenario
    from agriq_drake.stations.hardware_station import MakeHardwareStation

    lcm = DrakeLcm("memq://")
    station = MakeHardwareStation(Scenario(station=Hardware()), lcm)
    base, arm = station.receivers[AGRIQ_BASE_STATUS], station.receivers[KINOVA_JACO_STATUS]
    context = station.diagram.CreateDefaultContext()
    base_context, arm_context = (station.diagram.GetSubsystemContext(r, context) for r in (base, arm))
    lcm.Publish(AGRIQ_BASE_STATUS, base_status(utime=10_000, pitch_angle=1000.0).encode())
    pose = STOW.copy()
    pose[1] = 0.2  # joint 2 below its 47 deg stop
    lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=10_000, position=pose).encode())
    lcm.HandleSubscriptions(0)
    assert base.take_in(base_context) and arm.take_in(arm_context)
    assert base.GetOutputPort("valid").Eval(base_context)[0] == 0.0
    assert arm.GetOutputPort("valid").Eval(arm_context)[0] == 0.0
    assert base.last_rejection(base_context).startswith("pitch_angle: expected within")
    assert arm.last_rejection(arm_context).startswith("joint_position[1]: expected within")
