"""The LCM controller on a memq bus, fed one arm and one base status per tick as the real
drivers stamp them (the Unix epoch, in microseconds), for the tests of the LCM path."""

import numpy as np
from drake import lcmt_jaco_command
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from agriq_drake.builders import MakeHardwareControl
from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS,
                                  lcmt_agriq_base_command)
from agriq_drake.scenario import Hardware, Scenario
from helpers.messages import base_status, jaco_status

EPOCH_US = 1_766_275_200_000_000
PERIOD = 0.01
HOUR = 3600.0
STOW = np.radians(Scenario().task.initial_arm)


class Bus:
    """memq with a listener of the arm's and the base's commands (their utimes, in order); after
    :func:`run`, ``control`` is the HardwareControl it ran."""

    def __init__(self):
        self.lcm = DrakeLcm("memq://")
        self.commands = {KINOVA_JACO_COMMAND: [], AGRIQ_BASE_COMMAND: []}
        for channel, lcm_type in ((KINOVA_JACO_COMMAND, lcmt_jaco_command),
                                  (AGRIQ_BASE_COMMAND, lcmt_agriq_base_command)):
            self.lcm.Subscribe(channel, lambda data, c=channel, t=lcm_type: self.commands[c].append(
                t.decode(data).utime))


def run(stamps, bus=None, silent_ticks=0, after_statuses=None, arm_position=None, on_tick=None):
    """The controller on the LCM station (no targets), one arm and one base status per 10 ms tick,
    stamped ``stamps[k]`` us at tick k (after ``silent_ticks`` ticks with none), and then
    ``after_statuses(lcm, k, utime)`` if given (what else reaches the bus in that tick); the arm
    at ``arm_position(k)`` (default the stow pose); ``on_tick(control, context)`` after each
    tick if given; per tick
    (safety.stopped, arm.status_valid, base.status_valid) and the station's receivers."""
    scenario = Scenario(station=Hardware())
    bus = bus or Bus()
    lcm = bus.lcm
    control = bus.control = MakeHardwareControl(scenario, lcm, target_count=0)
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
        position = STOW if arm_position is None else arm_position(k)
        lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=int(utime), position=position, velocity=np.zeros(7),
                                                    finger_position=[0.0, 0.0, 0.0]).encode())
        lcm.Publish(AGRIQ_BASE_STATUS, base_status(utime=int(utime)).encode())
        if after_statuses is not None:
            after_statuses(lcm, k, int(utime))
        simulator.AdvanceTo((k + 1) * PERIOD)
        if on_tick is not None:
            on_tick(control, context)
        rows.append((stopped.Eval(controller_context)[0],
                     station.GetOutputPort("arm.status_valid").Eval(station_context)[0],
                     station.GetOutputPort("base.status_valid").Eval(station_context)[0]))
    return np.array(rows), control.station.receivers, station, station_context


def clock(ticks, step_at=None, step_s=0.0):
    utime = EPOCH_US + np.arange(ticks) * PERIOD * 1e6
    if step_at is not None:
        utime[step_at:] += step_s * 1e6
    return utime
