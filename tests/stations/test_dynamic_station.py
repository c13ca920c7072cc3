"""The dynamic station: a discrete SAP MultibodyPlant behind the station contract."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.params import load_robot_parameters
from agriq_drake.scenario import Dynamic, Scenario
from agriq_drake.stations.contract import SIM_ONLY_INPUTS, SIM_ONLY_OUTPUTS, STATION_INPUTS, STATION_OUTPUTS
from agriq_drake.stations.dynamic_station import SAMPLE_OUTPUTS, MakeDynamicStation
from agriq_drake.stations.perception import grasp_pose
from agriq_drake.world import load_vineyard

KIN = default_kinematics()
PARAMS = load_robot_parameters()
R_WHEEL = KIN.base.wheel_radius
Q0 = np.concatenate([[0.0, 0.0, np.pi / 2, 0.0, 0.1], np.radians(Scenario().task.initial_arm)])


def simulate(seconds, *, wheels=(0.0, 0.0), pitch_rate=0.0, arm_rate=None, q0=Q0):
    station = MakeDynamicStation(q0, kinematics=KIN, parameters=PARAMS)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort("base.wheel_velocity_commanded").FixValue(context, np.array(wheels, dtype=float))
    station.GetInputPort("base.pitch_rate_commanded").FixValue(context, [pitch_rate])
    station.GetInputPort("arm.position_commanded").FixValue(context, q0[5:])
    station.GetInputPort("arm.velocity_commanded").FixValue(
        context, np.zeros(7) if arm_rate is None else np.asarray(arm_rate, dtype=float))
    station.GetInputPort("hand.finger_velocity_commanded").FixValue(context, np.zeros(3))
    station.GetInputPort("perception.request").FixValue(context, [0.0])
    q_start = station.GetOutputPort("state.q").Eval(context).copy()
    simulator.AdvanceTo(seconds)
    return station, context, q_start


def test_the_station_exports_exactly_the_contract_ports():
    station = MakeDynamicStation(Q0, kinematics=KIN, parameters=PARAMS)
    inputs = {station.get_input_port(i).get_name(): station.get_input_port(i).size()
              for i in range(station.num_input_ports())}
    outputs = {station.get_output_port(i).get_name(): station.get_output_port(i).size()
               for i in range(station.num_output_ports())}
    assert inputs == {**STATION_INPUTS, **{name: 1 for name in SIM_ONLY_INPUTS}}
    assert set(outputs) == set(STATION_OUTPUTS) | set(SIM_ONLY_OUTPUTS) | set(SAMPLE_OUTPUTS)
    for name, size in STATION_OUTPUTS.items():
        assert outputs[name] == size
    assert outputs["state.q"] == 12
    bunches = len(load_vineyard().grapes.targets)
    assert (outputs["samples.stem_intact"], outputs["samples.position"], outputs["samples.velocity"]) == (
        bunches, 3 * bunches, 3 * bunches)


def test_the_initial_state_is_initial_q_the_hand_open_and_the_bunches_hanging_at_their_targets():
    station = MakeDynamicStation(Q0, kinematics=KIN, parameters=PARAMS)
    context = station.CreateDefaultContext()
    np.testing.assert_allclose(station.GetOutputPort("state.q").Eval(context), Q0, atol=1e-12)
    np.testing.assert_allclose(station.GetOutputPort("arm.position_measured").Eval(context), Q0[5:], atol=1e-12)
    assert station.GetOutputPort("base.pitch_measured").Eval(context)[0] == pytest.approx(Q0[4])
    np.testing.assert_array_equal(station.GetOutputPort("hand.finger_position_measured").Eval(context), np.zeros(3))
    targets = load_vineyard().grapes.targets
    np.testing.assert_array_equal(station.GetOutputPort("samples.stem_intact").Eval(context), np.ones(len(targets)))
    np.testing.assert_allclose(station.GetOutputPort("samples.position").Eval(context),
                               np.concatenate([t.position for t in targets]), atol=1e-15)
    np.testing.assert_array_equal(station.GetOutputPort("samples.velocity").Eval(context), np.zeros(3 * len(targets)))


def test_zero_commands_the_robot_stays_put_the_arm_holds_and_the_bunches_hang_still():
    station, context, q_start = simulate(2.0)
    targets = load_vineyard().grapes.targets
    hanging = station.GetOutputPort("samples.position").Eval(context).reshape(-1, 3)
    assert np.max(np.linalg.norm(hanging - [t.position for t in targets], axis=1)) < 1e-3
    np.testing.assert_array_equal(station.GetOutputPort("samples.stem_intact").Eval(context), np.ones(len(targets)))
    q = station.GetOutputPort("state.q").Eval(context)
    assert np.hypot(q[0] - q_start[0], q[1] - q_start[1]) < 0.005
    assert abs(q[2] - q_start[2]) < 1e-3
    assert np.max(np.abs(q[5:] - q_start[5:])) < 1e-3
    assert abs(q[4] - q_start[4]) < 1e-3
    np.testing.assert_allclose(station.GetOutputPort("base.wheel_velocity_measured").Eval(context), 0, atol=1e-3)


def test_equal_wheel_speeds_drive_the_front_module_forward_along_its_heading():
    omega, seconds = 2.0, 3.0
    station, context, q_start = simulate(seconds, wheels=(omega, omega))
    q = station.GetOutputPort("state.q").Eval(context)
    d = q[:2] - q_start[:2]
    heading = np.array([np.cos(q_start[2]), np.sin(q_start[2])])
    along, across = d @ heading, abs(heading[0] * d[1] - heading[1] * d[0])
    assert along == pytest.approx(R_WHEEL * omega * seconds, rel=0.2)
    assert across < 0.05 * along
    np.testing.assert_allclose(station.GetOutputPort("base.wheel_velocity_measured").Eval(context), omega, rtol=0.02)


def test_a_pitch_rate_command_moves_the_panel_by_rate_times_time():
    rate, seconds = 0.05, 2.0
    station, context, q_start = simulate(seconds, pitch_rate=rate)
    gamma = station.GetOutputPort("base.pitch_measured").Eval(context)[0]
    assert gamma - q_start[4] == pytest.approx(rate * seconds, rel=0.1)


def test_an_arm_velocity_command_moves_the_arm_joints_accordingly():
    rate = np.array([0.2, -0.1, 0.15, 0.1, -0.2, 0.3, 0.25])
    seconds = 1.0
    station, context, q_start = simulate(seconds, arm_rate=rate)
    q = station.GetOutputPort("arm.position_measured").Eval(context)
    np.testing.assert_allclose(q - q_start[5:], rate * seconds, atol=0.01)
    np.testing.assert_allclose(station.GetOutputPort("arm.velocity_measured").Eval(context), rate, atol=0.02)


def test_perception_sees_the_target_from_the_true_arm_base():
    X_OT = grasp_pose([0.5, 0.2, 0.8])
    station = MakeDynamicStation(Q0, kinematics=KIN, parameters=PARAMS, target_poses=[X_OT])
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    for name, size in STATION_INPUTS.items():
        station.GetInputPort(name).FixValue(context, np.zeros(size))
    station.GetInputPort("arm.position_commanded").FixValue(context, Q0[5:])
    station.GetInputPort("perception.request").FixValue(context, [1.0])
    simulator.AdvanceTo(0.05)
    assert station.GetOutputPort("perception.target_id").Eval(context)[0] == 0
    X_RT = station.GetOutputPort("perception.X_RT").Eval(context).GetAsMatrix4()
    X_OR = KIN.X_OR(station.GetOutputPort("state.q").Eval(context)[:5])
    np.testing.assert_allclose(X_OR @ X_RT, X_OT, atol=1e-3)


def test_make_simulation_builds_the_dynamic_station_for_a_dynamic_scenario():
    from agriq_drake.builders import MakeSimulation
    from agriq_drake.scenario import load_scenario

    scenario = load_scenario(scenario_name="Default")
    assert isinstance(scenario.station, Dynamic)
    simulation = MakeSimulation(scenario, [grasp_pose([0.5, -0.6, 0.8])])
    diagram, station = simulation.diagram, simulation.station
    assert station.get_name() == "station" and station.HasOutputPort("query_object")
    np.testing.assert_allclose(diagram.GetOutputPort("state.q").Eval(diagram.CreateDefaultContext())[:3],
                               [0.0, 0.0, np.pi / 2], atol=1e-12)


def held_station(q0=Q0):
    """The station with every command zero (the arm held at q0); (station, simulator, context)."""
    station = MakeDynamicStation(q0, kinematics=KIN, parameters=PARAMS)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    for name, size in STATION_INPUTS.items():
        station.GetInputPort(name).FixValue(context, np.zeros(size))
    station.GetInputPort("arm.position_commanded").FixValue(context, q0[5:])
    return station, simulator, context


def test_a_finger_velocity_command_closes_the_plants_fingers_and_opens_them_again():
    station, simulator, context = held_station()
    fingers = station.GetInputPort("hand.finger_velocity_commanded")
    measured = station.GetOutputPort("hand.finger_position_measured")
    fingers.FixValue(context, [0.5, 0.5, 5.0])  # 5 rad/s is the speed limit, 1 rad/s
    simulator.AdvanceTo(0.5)
    np.testing.assert_allclose(measured.Eval(context), [0.25, 0.25, 0.5], atol=0.02)
    simulator.AdvanceTo(2.0)  # closed on nothing: at the range's end
    np.testing.assert_allclose(measured.Eval(context), [1.0, 1.0, PARAMS.hand.closed_rad], atol=0.02)
    fingers.FixValue(context, [-1.0, -1.0, -1.0])
    simulator.AdvanceTo(3.0)  # 1 s at the speed limit
    np.testing.assert_allclose(measured.Eval(context), [0.0, 0.0, PARAMS.hand.closed_rad - 1.0], atol=0.02)
    simulator.AdvanceTo(3.5)
    np.testing.assert_allclose(measured.Eval(context), np.zeros(3), atol=0.01)


def test_the_plant_is_asked_for_the_finger_drive_s_desired_state_between_its_updates():
    from agriq_drake.description import FINGER_JOINT_NAMES

    station, simulator, context = held_station()
    station.GetInputPort("hand.finger_velocity_commanded").FixValue(context, [0.5, -0.2, 0.8])
    hand, drive, plant = (station.GetSubsystemByName(name) for name in ("hand", "drive_command", "plant"))
    robot = plant.GetModelInstanceByName("agriq")
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(robot)]
    slots = [[a.joint().name() for a in actuators].index(name) for name in FINGER_JOINT_NAMES]
    for t in (0.013, 0.0175, 0.02, 0.1234):  # inside periods and at an update
        simulator.AdvanceTo(t)
        expected = hand.GetOutputPort("x_desired").Eval(hand.GetMyContextFromRoot(context))
        x = drive.GetOutputPort("x_desired").Eval(drive.GetMyContextFromRoot(context))
        np.testing.assert_array_equal(x[slots], expected[:3])
        np.testing.assert_array_equal(x[len(actuators) + np.array(slots)], expected[3:])
    assert expected[0] > 0.0 and expected[2] > 0.0 and expected[1] == 0.0  # two closing, one held open


def test_a_target_named_after_its_bunch_keeps_that_bunch_s_truth_where_perception_sees_it_elsewhere():
    vineyard = load_vineyard()
    names = [t.name for t in vineyard.grapes.targets]
    seen = grasp_pose(np.asarray(vineyard.grapes.targets[2].position) + [0.0, 0.10, 0.0])  # it moved 10 cm
    by_pose = MakeDynamicStation(Q0, kinematics=KIN, parameters=PARAMS, target_poses=[seen])
    by_name = MakeDynamicStation(Q0, kinematics=KIN, parameters=PARAMS, target_poses=[seen],
                                 target_names=[names[2]])
    assert np.all(np.isnan(by_pose.GetOutputPort("samples.position").Eval(by_pose.CreateDefaultContext())))
    np.testing.assert_allclose(by_name.GetOutputPort("samples.position").Eval(by_name.CreateDefaultContext()),
                               vineyard.grapes.targets[2].position, atol=1e-9)
    for bad in (["grape_9"], names[:2]):
        with pytest.raises(ValueError, match=r"target_names: expected one bunch of the world \(\['grape_0'.*\) per "
                                             r"target pose, received \["):
            MakeDynamicStation(Q0, kinematics=KIN, parameters=PARAMS, target_poses=[seen], target_names=bad)


def test_a_held_arm_s_actuator_torques_are_the_torques_that_hold_it_against_gravity():
    """The plant's PD efforts on a held arm are its gravity load -g(q), within what the rover's
    settling on its tyres adds (the joints still move at ~1e-4 rad/s after 2 s: kd times that, 0.1 N m);
    the kinematic station's planar model (GravityHoldingTorques) gives the same load on the joints
    across the arm."""
    from agriq_drake.description import ARM_JOINT_NAMES
    from agriq_drake.stations.torques import GravityHoldingTorques

    # Away from q2 = pi (Q0's), where joints 1 and 3 share an axis and the stiff PD lets them turn
    # against each other at a few 1e-4 rad/s.
    q0 = np.concatenate([Q0[:5], np.radians([30.0, 170.0, 0.0, 100.0, 0.0, 180.0, 0.0])])
    station, simulator, context = held_station(q0)
    simulator.AdvanceTo(2.0)
    measured = station.GetOutputPort("arm.torque_measured").Eval(context)
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    arm = [plant.GetJointByName(name).velocity_start() for name in ARM_JOINT_NAMES]
    gravity_load = -plant.CalcGravityGeneralizedForces(plant_context)[arm]
    assert np.abs(gravity_load).max() > 5.0  # the arm's own weight, not a pose with no load
    np.testing.assert_allclose(measured, gravity_load, rtol=0, atol=0.15)
    holding = GravityHoldingTorques()(station.GetOutputPort("state.q").Eval(context))
    np.testing.assert_allclose(measured[[1, 3, 5]], holding[[1, 3, 5]], rtol=0.03, atol=0.05)


def test_the_finger_velocities_are_the_plant_s_finger_rates():
    station, simulator, context = held_station()
    station.GetInputPort("hand.finger_velocity_commanded").FixValue(context, [0.5, 0.0, -0.5])
    simulator.AdvanceTo(0.3)
    rates = station.GetOutputPort("hand.finger_velocity_measured").Eval(context)
    np.testing.assert_allclose(rates, [0.5, 0.0, 0.0], atol=0.05)  # the third is open already: it cannot open
