"""The LCM controller against statuses stamped as the real drivers stamp them: its commands in
that clock, none before the first status, and clock steps that never stop the robot.

drake-jaco-driver (src/kinova_driver.cc) stamps each ``lcmt_jaco_status`` with
``gettimeofday()`` in microseconds, always with 7 joints and 3 fingers, its fingers in the
SDK's 0-6800 units read as radians (0-118.68 on the wire). The base driver is taken to stamp
its status from the same wall clock, so a step of that clock steps both streams.
"""

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from agriq_drake.builders import MakeHardwareControl
from drake import lcmt_jaco_command

from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS,
                                  lcmt_agriq_base_command)
from agriq_drake.scenario import Hardware, Scenario
from helpers.messages import base_status, jaco_status

EPOCH_US = 1_766_275_200_000_000
PERIOD = 0.01
HOUR = 3600.0
STOW = np.radians(Scenario().task.initial_arm)


class Bus:
    """memq with a listener of the arm's and the base's commands (their utimes, in order)."""

    def __init__(self):
        self.lcm = DrakeLcm("memq://")
        self.commands = {KINOVA_JACO_COMMAND: [], AGRIQ_BASE_COMMAND: []}
        for channel, lcm_type in ((KINOVA_JACO_COMMAND, lcmt_jaco_command),
                                  (AGRIQ_BASE_COMMAND, lcmt_agriq_base_command)):
            self.lcm.Subscribe(channel, lambda data, c=channel, t=lcm_type: self.commands[c].append(
                t.decode(data).utime))


def run(stamps, bus=None, silent_ticks=0):
    """The controller on the LCM station (no targets), one arm and one base status per 10 ms tick,
    stamped ``stamps[k]`` us at tick k (after ``silent_ticks`` ticks with none); per tick
    (safety.stopped, arm.status_valid, base.status_valid) and the station's receivers."""
    scenario = Scenario(station=Hardware())
    bus = bus or Bus()
    lcm = bus.lcm
    control = MakeHardwareControl(scenario, lcm, target_count=0)
    simulator = Simulator(control.diagram)
    context = simulator.get_mutable_context()
    station = control.station.diagram
    station_context = station.GetMyContextFromRoot(context)
    stopped = control.controller.diagram.GetOutputPort("safety.stopped")
    controller_context = control.controller.diagram.GetMyContextFromRoot(context)
    rows = []
    for k in range(silent_ticks):
        simulator.AdvanceTo((k + 1) * PERIOD)
    for k, utime in enumerate(stamps, start=silent_ticks):
        lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=int(utime), position=STOW, velocity=np.zeros(7),
                                                    finger_position=[0.0, 0.0, 0.0]).encode())
        lcm.Publish(AGRIQ_BASE_STATUS, base_status(utime=int(utime)).encode())
        simulator.AdvanceTo((k + 1) * PERIOD)
        rows.append((stopped.Eval(controller_context)[0],
                     station.GetOutputPort("arm.status_valid").Eval(station_context)[0],
                     station.GetOutputPort("base.status_valid").Eval(station_context)[0]))
    return np.array(rows), control.station.receivers, station, station_context


def clock(ticks, step_at=None, step_s=0.0):
    utime = EPOCH_US + np.arange(ticks) * PERIOD * 1e6
    if step_at is not None:
        utime[step_at:] += step_s * 1e6
    return utime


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
