"""A receiver meets a stepped clock, a restarted driver and a stray stamp without locking out.

The statuses are stamped as drake-jaco-driver stamps them (src/kinova_driver.cc:
``utime = GetTime()``, ``gettimeofday()`` in microseconds since the Unix epoch, one
status every 10 ms), so a wall clock stepped by NTP or an operator steps their utime.
"""

import re

import numpy as np
import pytest
from pydrake.common.value import AbstractValue

import agriq_drake.stations.lcm as mut
from agriq_drake.timing import TIMING
from helpers.messages import base_status, jaco_status

EPOCH_US = 1_766_275_200_000_000  # 2025-12-21 00:00 UTC, in us
PERIOD = 0.01
HOUR = 3600.0


class Stream:
    """A receiver fed one status per 10 ms of its own clock, each stamped by a sender clock."""

    def __init__(self, receiver=None, make=jaco_status):
        self.dut = receiver or mut.JacoStatusReceiver()
        self.context = self.dut.CreateDefaultContext()
        self.make = make
        self.ticks = 0
        self.ages = []

    def send(self, utime, **fields):
        self.ticks += 1
        self.context.SetTime(self.ticks * PERIOD)
        self.dut.get_input_port(0).FixValue(self.context, AbstractValue.Make(self.make(utime=int(utime), **fields)))
        self.dut.ExecuteForcedEvents(self.context)
        self.ages.append(self.dut.GetOutputPort("status_age").Eval(self.context)[0])

    def silence(self, count):
        """``count`` periods with no new status: the receiver's steps go on (the subscriber holds the last)."""
        for _ in range(count):
            self.ticks += 1
            self.context.SetTime(self.ticks * PERIOD)
            self.dut.ExecuteForcedEvents(self.context)

    def run(self, count, start_us, **fields):
        """``count`` statuses 10 ms apart from ``start_us``; the utime after the last."""
        for k in range(count):
            self.send(start_us + k * PERIOD * 1e6, **fields)
        return start_us + count * PERIOD * 1e6


@pytest.mark.parametrize("step_s", [-0.1, -1.0, 1.0, -HOUR, HOUR], ids=["back 0.1 s", "back 1 s", "forward 1 s",
                                                                         "back 1 h", "forward 1 h"])
def test_a_stepped_wall_clock_costs_one_status_and_is_reported_once_with_its_size(step_s):
    stream = Stream()
    utime = stream.run(50, EPOCH_US)
    stream.run(100, utime + step_s * 1e6, position=np.full(7, 0.4))
    dut, context = stream.dut, stream.context
    assert dut.accepted(context) == 149 and dut.rejections(context) == 1  # the first status after the step
    assert dut.restarts(context) == 1
    jump = float(re.search(r"utime jumped ([-+0-9.e]+) s", dut.last_restart(context)).group(1))
    assert jump == pytest.approx(step_s, abs=2 * PERIOD)  # its size, to the receiver's step
    np.testing.assert_array_equal(dut.GetOutputPort("position_measured").Eval(context), np.full(7, 0.4))
    # Never a lock-out: the status is never older than two periods, well inside the status timeout.
    assert max(stream.ages) <= 2 * PERIOD + 1e-9 < TIMING.status_timeout


def test_a_driver_restarted_from_zero_is_a_new_stream():
    stream = Stream()
    stream.run(30, EPOCH_US)
    stream.run(30, 0)  # an emulator's (or a restarted controller's) clock from 0
    assert stream.dut.restarts(stream.context) == 1 and stream.dut.accepted(stream.context) == 59
    assert "a restarted sender or a stepped clock" in stream.dut.last_restart(stream.context)


def test_one_status_stamped_an_hour_ahead_is_dropped_and_the_stream_goes_on():
    stream = Stream()
    utime = stream.run(20, EPOCH_US)
    stream.send(utime + HOUR * 1e6, position=np.full(7, 9.0))  # a stray datagram, or one bad clock reading
    stream.run(50, utime + PERIOD * 1e6)
    dut, context = stream.dut, stream.context
    assert dut.accepted(context) == 70 and dut.rejections(context) == 1 and dut.restarts(context) == 0
    assert "held until a second message confirms a new stream" in dut.last_rejection(context)
    assert not np.any(dut.GetOutputPort("position_measured").Eval(context) == 9.0)
    assert max(stream.ages) <= 2 * PERIOD + 1e-9


def test_a_small_reordering_is_still_an_older_message():
    stream = Stream()
    utime = stream.run(20, EPOCH_US)
    stream.send(utime - 3 * PERIOD * 1e6)  # 30 ms old: a datagram overtaken on the way
    assert stream.dut.restarts(stream.context) == 0
    assert "(an older message)" in stream.dut.last_rejection(stream.context)


def test_a_pause_of_the_driver_is_not_a_jump():
    stream = Stream()
    utime = stream.run(20, EPOCH_US)
    stream.silence(500)  # 5 s of silence, the sender's clock running on
    stream.run(20, utime + 500 * PERIOD * 1e6)
    assert stream.dut.restarts(stream.context) == 0 and stream.dut.rejections(stream.context) == 0


def test_a_stall_of_the_controller_is_not_a_jump():
    stream = Stream()
    utime = stream.run(20, EPOCH_US)
    # the controller's loop stalled 0.3 s: its clock did not run while the driver's did, and the
    # next status it takes in is stamped 0.3 s on
    stream.run(20, utime + 30 * PERIOD * 1e6)
    assert stream.dut.restarts(stream.context) == 0 and stream.dut.rejections(stream.context) == 0


def test_an_e_stop_s_stop_is_never_held_nor_refused_as_old():
    from agriq_drake.stations.lcm.estop import EstopReceiver, make_estop

    stream = Stream(EstopReceiver(), lambda utime: make_estop(utime, reset=True))
    utime = stream.run(5, EPOCH_US)
    for stamp in (utime + 1.2e6, utime - 10 * 1e6):  # another sender's clock, ahead; and one behind
        stream.make = lambda utime: make_estop(utime)
        stream.send(stamp)
        assert stream.dut.GetOutputPort("safety.estop").Eval(stream.context)[0] == 1.0
        stream.make = lambda utime: make_estop(utime, reset=True)
        stream.send(utime + 2)  # ordered, and behind the held stream: refused, the stop holds
    assert stream.dut.restarts(stream.context) == 0


def test_a_status_delayed_on_the_way_is_not_a_jump():
    stream = Stream()
    utime = stream.run(20, EPOCH_US)
    stream.ticks += 8  # the next status comes 90 ms late (the receiver stalled, or the network)
    utime = stream.run(1, utime)
    stream.run(20, utime)
    assert stream.dut.restarts(stream.context) == 0 and stream.dut.rejections(stream.context) == 0


def test_the_base_status_receiver_treats_its_stream_alike():
    stream = Stream(mut.BaseStatusReceiver(), base_status)
    utime = stream.run(20, EPOCH_US)
    stream.run(20, utime - 1e6)
    assert stream.dut.restarts(stream.context) == 1 and stream.dut.accepted(stream.context) == 39


def test_a_bad_stream_jump_is_named():
    with pytest.raises(ValueError, match=r"stream_jump_back: expected a finite time > 0 s, received 0.0"):
        mut.ValidatingReceiver(object, "x", stream_jump_back=0.0)
    with pytest.raises(ValueError, match=r"stream_jump_ahead: expected a finite time > 0 s, received -1"):
        mut.ValidatingReceiver(object, "x", stream_jump_ahead=-1)
