"""The controller's wiring: every port is named after its signal, and a connection joins two ports of one name."""

import pytest
from pydrake.systems.framework import InputPortIndex, OutputPortIndex

from agriq_drake.builders import CONTROLLER_OUTPUTS, CONTROLLER_SIGNALS, MakeController
from agriq_drake.scenario import load_scenario
from agriq_drake.stations.contract import DRIVES, READS


@pytest.fixture(scope="module")
def controller():
    return MakeController(load_scenario(scenario_name="Kinematic"), 1)


def test_every_internal_connection_joins_an_output_and_an_input_of_the_same_name(controller):
    connections = controller.diagram.connection_map()
    pairs = sorted((source.get_output_port(output).get_name(), sink.get_name(), sink.get_input_port(input_).get_name())
                   for (sink, input_), (source, output) in connections.items())
    assert [(output, system, input_) for output, system, input_ in pairs if output != input_] == []
    # Each signal of CONTROLLER_SIGNALS is connected, and nothing else is.
    assert {output for output, _, _ in pairs} == set(CONTROLLER_SIGNALS)


def test_every_exported_port_carries_the_name_of_the_ports_behind_it(controller):
    diagram = controller.diagram
    inputs = [diagram.get_input_port(k).get_name() for k in range(diagram.num_input_ports())]
    assert sorted(inputs) == sorted(READS)
    for k, name in enumerate(inputs):
        behind = diagram.GetInputPortLocators(InputPortIndex(k))
        assert behind and {system.get_input_port(index).get_name() for system, index in behind} == {name}
    outputs = [diagram.get_output_port(k).get_name() for k in range(diagram.num_output_ports())]
    assert sorted(outputs) == sorted(DRIVES + CONTROLLER_OUTPUTS)
    for k, name in enumerate(outputs):
        system, index = diagram.get_output_port_locator(OutputPortIndex(k))
        assert system.get_output_port(index).get_name() == name


def test_every_input_of_every_leaf_system_is_fed(controller):
    diagram = controller.diagram
    fed = set(diagram.connection_map())
    for k in range(diagram.num_input_ports()):
        fed.update(diagram.GetInputPortLocators(InputPortIndex(k)))
    unfed = [f"{system.get_name()}.{system.get_input_port(k).get_name()}" for system in controller.systems
             for k in range(system.num_input_ports()) if (system, InputPortIndex(k)) not in fed]
    assert unfed == []


def test_the_commands_to_the_station_all_pass_the_safety_limiter(controller):
    diagram = controller.diagram
    for name in DRIVES:
        system, _ = diagram.get_output_port_locator(diagram.GetOutputPort(name).get_index())
        expected = controller.supervisor if name in ("perception.request", "base.goal") else controller.safety
        assert system is expected, name
