"""MakeStation: every station a scenario names exports the one station contract."""

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm

from agriq_drake.builders import MakeController
from agriq_drake.builders import MakeStation
from agriq_drake.scenario import load_scenario
from agriq_drake.stations.contract import (DRIVES, READS, SIM_ONLY_INPUTS, SIM_ONLY_OUTPUTS, STATION_INPUTS,
                                          STATION_OUTPUTS)
from agriq_drake.stations.dynamic_station import SAMPLE_OUTPUTS


@pytest.mark.parametrize("station", ["kinematic", "dynamic", "hardware"])
def test_each_station_exports_the_contract_the_controller_uses(station):
    scenario = load_scenario(scenario_text=f"{{station: !{station.capitalize()} {{}}}}")
    dut = MakeStation(scenario, lcm=DrakeLcm("memq://")) if station == "hardware" else MakeStation(scenario)
    inputs = {dut.get_input_port(i).get_name(): dut.get_input_port(i).size() for i in range(dut.num_input_ports())}
    outputs = {dut.get_output_port(i).get_name(): dut.get_output_port(i).size()
               for i in range(dut.num_output_ports())}
    assert {k: v for k, v in inputs.items() if k not in SIM_ONLY_INPUTS} == STATION_INPUTS
    # Besides the contract, the sim-only ground truth (and the dynamic station's bunches).
    contract = {k: v for k, v in outputs.items() if k not in SIM_ONLY_OUTPUTS + SAMPLE_OUTPUTS}
    assert contract == STATION_OUTPUTS
    assert (set(SAMPLE_OUTPUTS) <= set(outputs)) == (station == "dynamic")
    if station == "hardware":
        assert contract == outputs and inputs == STATION_INPUTS  # no ground truth, no sim-only e-stop button
    controller = MakeController(scenario, 1).diagram
    for name in READS:
        assert controller.GetInputPort(name).size() == outputs[name]
    for name in DRIVES:
        assert controller.GetOutputPort(name).size() == inputs[name]


def test_the_hardware_station_builds_its_own_bus_from_the_scenario():
    dut = MakeStation(load_scenario(scenario_text="{lcm_buses: {default: {lcm_url: 'memq://'}}}"),
                      hardware=True)
    assert dut.HasSubsystemNamed("lcm_interface") and dut.HasOutputPort("arm.status_valid")


def test_the_setpoint_interface_sends_each_new_placement_once_and_models_the_base():
    from pydrake.systems.analysis import Simulator

    from agriq_drake.lcmtypes import AGRIQ_BASE_SETPOINT, lcmt_agriq_base_setpoint
    from agriq_drake.stations.hardware_station import SetpointBase

    lcm = DrakeLcm("memq://")
    received = []
    lcm.Subscribe(AGRIQ_BASE_SETPOINT, lambda data: received.append(lcmt_agriq_base_setpoint.decode(data)))
    dut = SetpointBase(lcm, initial_pitch=0.1, forward=1.0, period=0.01)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("base.wheel_velocity_commanded").FixValue(context, [1.0, 1.0])
    dut.GetInputPort("base.pitch_rate_commanded").FixValue(context, [0.05])
    dut.GetInputPort("base.goal").FixValue(context, [float("nan")] * 3)  # the supervisor before its start
    simulator = Simulator(dut, context)
    simulator.AdvanceTo(0.1)
    dut.GetInputPort("base.goal").FixValue(context, [0.0, 2.0, 0.1])  # where the base stands: no set-point
    simulator.AdvanceTo(0.2)
    dut.GetInputPort("base.goal").FixValue(context, [0.0, 3.25, 0.3])  # a placement 1.25 m on
    simulator.AdvanceTo(1.0)
    lcm.HandleSubscriptions(0)
    assert dut.sent(context) == 1 and len(received) == 1
    assert received[0].advance_ref == pytest.approx(1.25) and received[0].pitch_ref == pytest.approx(0.3)
    assert received[0].roll_ref == 0.0
    np.testing.assert_allclose(dut.GetOutputPort("base.wheel_velocity_measured").Eval(context), [1.0, 1.0])
    assert dut.GetOutputPort("base.pitch_measured").Eval(context)[0] == pytest.approx(0.1 + 0.05 * 1.0, abs=1e-3)
    assert dut.GetOutputPort("base.status_valid").Eval(context)[0] == 1.0


def test_the_hardware_station_on_the_setpoint_interface_exports_the_same_contract():
    scenario = load_scenario(scenario_text="{station: !Hardware {base_driver: !BaseSetpointDriver {}}}")
    dut = MakeStation(scenario, lcm=DrakeLcm("memq://"))
    assert {dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())} == set(STATION_INPUTS)
    assert {dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())} == set(STATION_OUTPUTS)
    assert dut.HasSubsystemNamed("setpoint_base") and not dut.HasSubsystemNamed("base_status_subscriber")


def test_agriq_deploy_refuses_an_unknown_target_before_opening_anything(capsys):
    from agriq_drake.cli import main

    assert main(["deploy", "--scenario_text",
                 "{task: {targets: [grape_9]}, lcm_buses: {default: {lcm_url: 'memq://'}}}"]) == 2
    assert "scenario.task.targets: expected names among" in capsys.readouterr().err


def test_deploy_and_emulate_refuse_a_station_of_the_other_kind_by_its_tag(capsys):
    from agriq_drake.cli import main

    assert main(["deploy", "--scenario_text", "{station: !Kinematic {}}"]) == 2
    assert capsys.readouterr().err.strip() == ("agriq deploy: scenario.station: expected a Hardware station "
                                              "(!Hardware), received !Kinematic")
    assert main(["emulate", "--scenario_text", "{station: !Hardware {}}"]) == 2
    assert capsys.readouterr().err.strip() == ("agriq emulate: scenario.station: expected a simulated station to "
                                              "emulate (!Dynamic or !Kinematic), received !Hardware")
