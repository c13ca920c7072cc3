"""The emulator stamps like the real drivers: from the Unix epoch by default (drake-jaco-driver
stamps each status with ``gettimeofday()``), from a given origin when lock-stepped."""

import time

import pytest
from drake import lcmt_jaco_status
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from agriq_drake.builders import LOCKSTEP_CLOCK_ORIGIN, MakeEmulator
from agriq_drake.lcmtypes import AGRIQ_BASE_STATUS, AGRIQ_TARGET, KINOVA_JACO_STATUS, lcmt_agriq_base_status, \
    lcmt_agriq_target
from agriq_drake.scenario import load_scenario
from agriq_drake.deploy_command import hardware_scenario_file

TYPES = {KINOVA_JACO_STATUS: lcmt_jaco_status, AGRIQ_BASE_STATUS: lcmt_agriq_base_status,
         AGRIQ_TARGET: lcmt_agriq_target}


def stamps(**options):
    """The utimes the emulator publishes on each status channel in its first 0.05 s."""
    scenario = load_scenario(hardware_scenario_file(), scenario_name="Emulator",
                             scenario_text='{lcm_buses: {default: {lcm_url: "memq://"}}}')
    lcm = DrakeLcm("memq://")
    heard = {channel: [] for channel in TYPES}
    for channel, lcm_type in TYPES.items():
        lcm.Subscribe(channel, lambda data, c=channel, t=lcm_type: heard[c].append(t.decode(data).utime))
    simulator = Simulator(MakeEmulator(scenario, lcm, **options).diagram)
    simulator.AdvanceTo(0.05)
    lcm.HandleSubscriptions(0)
    return heard


def test_by_default_the_statuses_carry_the_unix_time():
    before = int(time.time() * 1e6)
    heard = stamps()
    after = int(time.time() * 1e6)
    for channel, utimes in heard.items():
        assert utimes, channel
        # stamped from the wall clock when the emulator was built, then by its own time
        assert before <= utimes[0] <= after and utimes[-1] - utimes[0] <= 50_000, channel


def test_a_lock_stepped_emulator_stamps_from_the_origin_it_is_given():
    heard = stamps(clock_origin=LOCKSTEP_CLOCK_ORIGIN)
    origin = int(LOCKSTEP_CLOCK_ORIGIN * 1e6)
    for channel, utimes in heard.items():
        assert utimes[0] == origin and utimes[1] == origin + 10_000, channel


def test_a_bad_driver_or_origin_is_named():
    with pytest.raises(ValueError, match=r"driver: expected 'kinova' .* or 'contract' .*, received 'fast'"):
        stamps(driver="fast")
    with pytest.raises(ValueError, match=r"clock_origin: expected a finite time >= 0 s, received -1.0"):
        stamps(clock_origin=-1.0)


@pytest.mark.parametrize("name", ["KinematicEmulator", "Emulator"])
def test_the_arm_s_statuses_carry_its_torques_as_the_driver_does(name):
    """drake-jaco-driver fills joint_torque from the SDK (src/kinova_driver.cc, PublishStatus); the
    emulator from its station: the holding torques of the kinematic robot, the actuators' efforts of
    the dynamic one. Both hold the same arm at the same pose: the same load, within what the dynamic
    plant adds (at the start pose, q2 = pi, its stiff PD lets joints 1 and 3 turn against each other at
    2.5e-4 rad/s: 0.27 N m of damping on each)."""
    import numpy as np

    from agriq_drake.stations.torques import GravityHoldingTorques

    scenario = load_scenario(hardware_scenario_file(), scenario_name=name,
                             scenario_text='{lcm_buses: {default: {lcm_url: "memq://"}}}')
    lcm = DrakeLcm("memq://")
    heard = []
    lcm.Subscribe(KINOVA_JACO_STATUS, lambda data: heard.append(lcmt_jaco_status.decode(data)))
    emulator = MakeEmulator(scenario, lcm)
    simulator = Simulator(emulator.diagram)
    simulator.AdvanceTo(0.5)
    lcm.HandleSubscriptions(0)
    q = emulator.diagram.GetOutputPort("state.q").Eval(simulator.get_context())
    holding = GravityHoldingTorques()(q)
    assert np.abs(holding).max() > 1.0
    np.testing.assert_allclose(heard[-1].joint_torque, holding, rtol=0.05, atol=0.3)
