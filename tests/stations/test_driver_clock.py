"""The LCM controller against statuses stamped as the real drivers stamp them: its commands in
that clock, none before the first status, and clock steps that never stop the robot.

drake-jaco-driver (src/kinova_driver.cc) stamps each ``lcmt_jaco_status`` with
``gettimeofday()`` in microseconds, always with 7 joints and 3 fingers, its fingers in the
SDK's 0-6800 units read as radians (0-118.68 on the wire). The base driver is taken to stamp
its status from the same wall clock, so a step of that clock steps both streams.
"""

import numpy as np
import pytest

from agriq_drake.lcmtypes import KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS
from helpers.lcm_controller import EPOCH_US, HOUR, PERIOD, Bus, clock, run


@pytest.mark.parametrize("step_s", [-1.0, 1.0, -HOUR, HOUR], ids=["back 1 s", "forward 1 s", "back 1 h",
                                                                   "forward 1 h"])
def test_a_stepped_wall_clock_never_stops_the_robot(step_s):
    rows, receivers, station, context = run(clock(120, step_at=60, step_s=step_s))
    running = rows[5:]  # once the first statuses are in
    assert not running[:, 0].any(), f"safe stops at ticks {5 + np.flatnonzero(running[:, 0])}"
    assert running[:, 1:].all()
    arm = receivers[KINOVA_JACO_STATUS]
    assert arm.restarts(station.GetSubsystemContext(arm, context)) == 1


def test_one_status_stamped_an_hour_ahead_never_stops_the_robot():
    stamps = clock(120)
    stamps[60] += HOUR * 1e6
    rows, receivers, station, context = run(stamps)
    assert not rows[5:, 0].any() and rows[5:, 1:].all()
    arm = receivers[KINOVA_JACO_STATUS]
    arm_context = station.GetSubsystemContext(arm, context)
    assert arm.restarts(arm_context) == 0 and arm.rejections(arm_context) == 1


def test_no_command_goes_out_before_the_first_status_and_each_is_stamped_in_its_status_s_clock():
    bus = Bus()
    stamps = clock(60)
    run(stamps, bus, silent_ticks=30)
    for channel, utimes in bus.commands.items():
        utimes = np.array(utimes)
        # One per tick from the first status on, none in the 30 ticks before it (the last tick's
        # publish may still be on its way: LcmInterfaceSystem takes the bus in at the next step).
        assert len(utimes) >= len(stamps) - 2, (channel, len(utimes))
        assert utimes.min() >= EPOCH_US, channel  # never a controller-clock (from 0) stamp
        assert np.all(np.diff(utimes) > 0), channel
        # Within a control period of the status it answers: well inside drake-jaco-driver's
        # max_timestamp_offset (0.1 s) from the last status.
        nearest = stamps[np.clip(np.searchsorted(stamps, utimes, side="right") - 1, 0, None)]
        assert np.max(utimes - nearest) <= PERIOD * 1e6, channel


def test_after_a_clock_step_the_commands_follow_the_new_clock():
    bus = Bus()
    stamps = clock(120, step_at=60, step_s=-HOUR)
    run(stamps, bus)
    late = np.array(bus.commands[KINOVA_JACO_COMMAND][-50:])  # well after the step
    new_clock = stamps[60:]
    nearest = new_clock[np.clip(np.searchsorted(new_clock, late, side="right") - 1, 0, None)]
    assert np.all((late >= nearest) & (late - nearest <= PERIOD * 1e6)), late - nearest
