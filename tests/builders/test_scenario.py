"""Tests of the Scenario, its loader and the loader of its files."""

import numpy as np
import pytest

from agriq_drake import scenario as mut


def same(a, b):
    """Whether two scenarios are equal (Drake's config types have no ==: compare their YAML)."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(a) == yaml_dump_typed(b)


def write(tmp_path, text, name="scenarios.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_shipped_scenarios_load():
    default = mut.load_scenario()
    assert same(default, mut.Scenario()) and isinstance(default.station, mut.Dynamic)
    assert default.station.plant_config.discrete_contact_approximation == "sap"
    assert isinstance(mut.load_scenario(scenario_name="Kinematic").station, mut.Kinematic)
    assert mut.load_scenario(scenario_name="NoisyPerception").station.perception_noise == 0.005


def test_a_scenario_with_only_defaults_and_one_with_everything(tmp_path):
    path = write(tmp_path, """
Empty: {}
Everything:
  random_seed: 7
  simulation_duration: 60.0
  simulator_config: {integration_scheme: runge_kutta2, max_step_size: 0.01}
  task:
    targets: [grape_0, grape_3]
    initial_base: [0.0, -1.0, 90.0, 0.0, 0.0]
    initial_arm: [0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0]
  controller:
    control_period: 0.01
    placement: {mode: barycenter, c_mod_min: 0.4, travel: [-1.0, 2.0]}
    perception_samples: 2
    planning: !Background {}
  station: !Hardware
    lcm_bus: robot
    base_driver: !BaseSetpointDriver {}
  lcm_buses:
    default: {lcm_url: "memq://"}
    robot: {lcm_url: "udpm://239.255.76.67:7667?ttl=0"}
  output_folder: out/test
""")
    assert same(mut.load_scenario(path, scenario_name="Empty"), mut.Scenario())
    everything = mut.load_scenario(path, scenario_name="Everything")
    assert everything.task.targets == ["grape_0", "grape_3"]
    assert everything.controller.placement == mut.PlacementConfig("barycenter", 0.4, [-1.0, 2.0])
    assert isinstance(everything.controller.planning, mut.Background)
    assert everything.random_seed == 7 and everything.simulator_config.integration_scheme == "runge_kutta2"
    assert everything.station == mut.Hardware("robot", mut.BaseSetpointDriver())
    assert everything.lcm_url() == "udpm://239.255.76.67:7667?ttl=0"
    assert everything.lcm_url(mut.DEFAULT_LCM_BUS) == "memq://"


def test_an_override_text_applies_over_the_file():
    s = mut.load_scenario(scenario_name="NoisyPerception",
                          scenario_text="{task: {targets: [grape_1]}, controller: {perception_samples: 2}}")
    assert s.station.perception_noise == 0.005 and s.task.targets == ["grape_1"]
    assert s.controller.perception_samples == 2 and s.controller.placement == mut.PlacementConfig()
    kinematic = mut.load_scenario(scenario_text="{station: !Kinematic {perception_noise: 0.01}}")
    assert kinematic.station == mut.Kinematic(0.01)


def test_the_scenario_as_plain_data_round_trips():
    from pydrake.common.yaml import yaml_dump, yaml_load_typed

    scenario = mut.load_scenario(scenario_text="{station: !Kinematic {}, task: {targets: [grape_2]}}")
    data = mut.scenario_as_dict(scenario)
    assert data["task"]["targets"] == ["grape_2"] and data["controller"]["control_period"] == 0.01
    assert same(yaml_load_typed(schema=mut.Scenario, data=yaml_dump(data)), scenario)


def test_a_misspelt_key_or_tag_fails_with_a_clear_message(tmp_path):
    path = write(tmp_path, "Default:\n  statoin: !Kinematic {}\n")
    with pytest.raises(mut.ScenarioError, match=r"scenario 'Default': .*\['statoin'\] were unknown"):
        mut.load_scenario(path)
    with pytest.raises(mut.ScenarioError, match=r"scenario_text: .*\['noise'\] were unknown"):
        mut.load_scenario(scenario_text="{station: {noise: 0.1}}")
    with pytest.raises(mut.ScenarioError, match=r"scenario_text: .*'Kinematik' did not match"):
        mut.load_scenario(scenario_text="{station: !Kinematik {}}")


@pytest.mark.parametrize("override, message", [
    ("{controller: {placement: {mode: paper}}}", r"scenario.controller.placement.mode: expected one of"),
    ("{controller: {control_period: 0.0}}",
     r"scenario.controller.control_period: expected a finite time > 0 s, received 0.0"),
    ("{controller: {placement: {c_mod_min: 1.2}}}",
     r"scenario.controller.placement.c_mod_min: expected a number in \[0, 1\), received 1.2"),
    ("{station: {perception_noise: -0.1}}", r"scenario.station.perception_noise: expected a finite length >= 0 m"),
    ("{station: {plant_config: {time_step: 0.0}}}", r"scenario.station.plant_config.time_step: expected a finite"),
    ("{station: {plant_config: {discrete_contact_approximation: tamsi}}}",
     r"scenario.station.plant_config.discrete_contact_approximation: expected one of \('sap', "),
    ("{task: {initial_base: [0, 0, 90]}}", r"scenario.task.initial_base: expected 5 finite numbers"),
    ("{task: {initial_arm: [0, 180, 0, 90, 0, 180, .nan]}}", r"scenario.task.initial_arm: expected 7 finite joint"),
    ("{controller: {perception_samples: 0}}",
     r"scenario.controller.perception_samples: expected an integer in \[1, 100\]"),
    ("{controller: {placement: {travel: [0.5, 1.0]}}}",
     r"scenario.controller.placement.travel: expected \(min, max\) finite m with min <= 0 <= max"),
    ("{task: {targets: [grape_0, grape_0]}}", r"scenario.task.targets: expected distinct names"),
    ("{station: !Hardware {lcm_bus: robot}}",
     r"scenario.station.lcm_bus: expected a key of scenario.lcm_buses \['default'\], received 'robot'"),
    ("{simulation_duration: .inf}", r"scenario.simulation_duration: expected a finite time > 0 s"),
])
def test_values_out_of_range_are_named(override, message):
    with pytest.raises(mut.ScenarioError, match=message):
        mut.load_scenario(scenario_text=override)


@pytest.mark.parametrize("override, message", [
    ("{controller: {control_period: fast}}", r"^scenario_text.controller.control_period: expected a number, "
                                             r"received 'fast'$"),
    ("{task: {targets: grape_0}}", r"^scenario_text.task.targets: expected a list, received 'grape_0'$"),
    ("{task: {initial_arm: 45}}", r"^scenario_text.task.initial_arm: expected a list, received 45$"),
    ("{task: {initial_arm: [0, a, 0, 90, 0, 180, 0]}}",
     r"^scenario_text.task.initial_arm: expected a list of numbers, received \[0, 'a', 0, 90, 0, 180, 0\]$"),
    ("{task: {targets: [grape_0", r"^scenario_text: expected a YAML mapping of scenario fields, received text that "
                                  r"is not YAML \(expected ',' or '\]', but got '<stream end>' at line 1, column 26\)$"),
    ("[1, 2]", r"^scenario_text: expected a YAML mapping of scenario fields, received a list: '\[1, 2\]'$"),
    ("{lcm_buses: {default: {lcm_url: bogus}}}", r"^scenario.lcm_buses\['default'\].lcm_url: expected an LCM URL "
                                                r"\(udpm://..., mpudpm://..., memq://..., file://..., tcpq://...\), "
                                                r"received 'bogus'$"),
])
def test_a_malformed_override_is_one_line_naming_the_field(override, message):
    with pytest.raises(mut.ScenarioError, match=message):
        mut.load_scenario(scenario_text=override)


@pytest.mark.parametrize("content, message", [
    (b"hello world\n", r"expected a mapping of scenario names to scenarios, received a str: 'hello world'$"),
    (b"\x00\x01\x02", r"expected a mapping of scenario names to scenarios, received text that is not YAML "
                      r"\(unacceptable character #x0000: special characters are not allowed\)$"),
    (b"\xff\xfe\x00\x81", r"expected YAML text, received bytes that are not UTF-8$"),
], ids=["text", "control bytes", "binary"])
def test_a_file_that_is_not_a_scenario_file_is_one_line(tmp_path, content, message):
    path = tmp_path / "scenarios.yaml"
    path.write_bytes(content)
    with pytest.raises(mut.ScenarioError, match=rf"^scenario file {path}: " + message):
        mut.load_scenario(path)


def test_an_unknown_scenario_name_is_named():
    with pytest.raises(mut.ScenarioError, match=r"scenario_name: expected one of \['Default', 'Kinematic', "
                                                r"'NoisyPerception'\] in .*, received 'Dynamic'"):
        mut.load_scenario(scenario_name="Dynamic")


def test_the_files_are_read_once_into_the_targets_of_the_task():
    from agriq_drake.stations.perception import vineyard_grasp_poses

    all_names, all_poses = vineyard_grasp_poses()
    files = mut.load_scenario_files(mut.load_scenario(scenario_text="{task: {targets: [grape_3, grape_0]}}"))
    assert files.target_names == ["grape_3", "grape_0"]
    np.testing.assert_array_equal(files.target_poses, all_poses[[all_names.index("grape_3"), 0]])
    L = files.parameters.arm.lengths
    assert files.kinematics.arm.d[2] == -(L.D2 + L.D3)  # the kinematics are those of the file read
    every = mut.load_scenario_files(mut.Scenario())
    assert every.target_names == all_names and len(every.vineyard.grapes.targets) == len(all_names)


def test_an_unknown_target_or_file_is_named(tmp_path):
    with pytest.raises(mut.ScenarioError, match=r"scenario.task.targets: expected names among .* "
                                                r"received \['grape_9'\]"):
        mut.load_scenario_files(mut.load_scenario(scenario_text="{task: {targets: [grape_0, grape_9]}}"))
    with pytest.raises(mut.ScenarioError, match=r"scenario.world: expected a readable file .* received "
                                                r"'package://agriq/nowhere.yaml'"):
        mut.load_scenario_files(mut.Scenario(world="package://agriq/nowhere.yaml"))
    bad = write(tmp_path, "base: {}\n", "robot.yaml")
    with pytest.raises(mut.ScenarioError, match=r"scenario.robot_parameters: parameters"):
        mut.load_scenario_files(mut.Scenario(robot_parameters=str(bad)))


def test_a_parameter_file_that_would_change_the_models_is_refused(tmp_path):
    shipped = mut.resolve_file("robot_parameters", mut.ROBOT_PARAMETERS_URL).read_text()
    same = write(tmp_path, shipped, "same.yaml")
    files = mut.load_scenario_files(mut.Scenario(robot_parameters=str(same)))  # a copy makes the same models
    assert files.parameters == mut.load_scenario_files(mut.Scenario()).parameters
    longer = write(tmp_path, shipped.replace("D2: 0.2050", "D2: 0.2150", 1), "longer.yaml")
    assert longer.read_text() != shipped
    with pytest.raises(mut.ScenarioError, match=r"scenario.robot_parameters: expected a file the models in models/ "
                                                r"were generated from .* changes jaco2_arm.sdf"):
        mut.load_scenario_files(mut.Scenario(robot_parameters=str(longer)))
