"""Tests of the kinematic station: KinematicStation and SimulatedPerception alone,
then the MakeKinematicStation diagram."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.params import load_robot_parameters
from agriq_drake.stations import contract
from agriq_drake.stations import kinematic_station as mut
from agriq_drake.stations.perception import SimulatedPerception, grasp_pose, vineyard_grasp_poses

KIN = default_kinematics()
PARAMS = load_robot_parameters()
CANDLE = np.radians([0.0, 180.0, 0.0, 180.0, 0.0, 180.0, 0.0])
Q0 = np.concatenate([[1.0, 2.0, 0.3, 0.1, 0.2], CANDLE])


def station_context(dut, wheels, pitch_rate, arm_velocity):
    context = dut.CreateDefaultContext()
    dut.GetInputPort("base.wheel_velocity_commanded").FixValue(context, wheels)
    dut.GetInputPort("base.pitch_rate_commanded").FixValue(context, [pitch_rate])
    dut.GetInputPort("arm.position_commanded").FixValue(context, CANDLE)
    dut.GetInputPort("arm.velocity_commanded").FixValue(context, arm_velocity)
    return context


def test_station_base_follows_the_saturating_model_and_the_arm_integrates_clipped():
    dut = mut.KinematicStation(Q0, kinematics=KIN)
    wheels = [2.0, 3.0 * KIN.base.wheel_speed_limit]  # the right wheel beyond its limit
    arm_velocity = np.array([0.1, 10.0, -0.2, -10.0, 0.0, 0.3, -0.5])  # q2, q4 beyond the speed limit
    context = station_context(dut, wheels, 1.0, arm_velocity)  # pitch rate beyond its limit
    Simulator(dut, context).AdvanceTo(1.0)
    expected_P = Q0[:5].copy()
    for _ in range(100):
        expected_P = KIN.base.step(expected_P, [*wheels, 1.0], 0.01).q_P
    q = dut.GetOutputPort("state.q").Eval(context)
    np.testing.assert_allclose(q[:5], expected_P, atol=1e-12)
    assert q[4] == pytest.approx(0.2 + KIN.base.pitch_rate_limit)  # saturated rate, 1 s
    limits = KIN.arm.speed_limits
    expected_R = CANDLE + np.clip(arm_velocity, -limits, limits) * 1.0
    expected_R = np.where(KIN.arm.limited, np.clip(expected_R, KIN.arm.lower, KIN.arm.upper), expected_R)
    np.testing.assert_allclose(q[5:], expected_R, atol=1e-12)
    # measured ports are the state; the wheel speeds are the applied, saturated command
    np.testing.assert_allclose(dut.GetOutputPort("base.wheel_velocity_measured").Eval(context),
                               [2.0, KIN.base.wheel_speed_limit])
    assert dut.GetOutputPort("base.articulation_measured").Eval(context)[0] == q[3]
    assert dut.GetOutputPort("base.pitch_measured").Eval(context)[0] == q[4]
    np.testing.assert_array_equal(dut.GetOutputPort("arm.position_measured").Eval(context), q[5:])
    np.testing.assert_allclose(dut.GetOutputPort("arm.velocity_measured").Eval(context),
                               np.clip(arm_velocity, -limits, limits), atol=1e-9)
    X_OR = dut.GetOutputPort("state.X_OR").Eval(context)
    np.testing.assert_allclose(X_OR.GetAsMatrix4(), KIN.X_OR(q[:5]), atol=1e-12)


def test_station_arm_stops_at_joint_limits_and_on_a_zero_command():
    q0 = Q0.copy()
    q0[5 + 1] = KIN.arm.lower[1] + 0.05  # q2 close to its lower limit
    dut = mut.KinematicStation(q0, kinematics=KIN)
    arm_velocity = np.zeros(7)
    arm_velocity[1] = -0.5
    context = station_context(dut, [0.0, 0.0], 0.0, arm_velocity)
    simulator = Simulator(dut, context)
    simulator.AdvanceTo(0.5)
    q = dut.GetOutputPort("state.q").Eval(context)
    assert q[6] == KIN.arm.lower[1]
    assert dut.GetOutputPort("arm.velocity_measured").Eval(context)[1] == 0.0  # held at the stop
    np.testing.assert_array_equal(q[:5], q0[:5])  # the base did not move
    dut.GetInputPort("arm.velocity_commanded").FixValue(context, np.zeros(7))
    simulator.AdvanceTo(1.0)
    np.testing.assert_array_equal(dut.GetOutputPort("state.q").Eval(context), q)


def test_the_station_s_arm_torques_hold_the_arm_against_gravity_at_its_pose():
    from agriq_drake.stations.torques import GravityHoldingTorques

    def torques(q):
        dut = mut.KinematicStation(q, kinematics=KIN)
        context = station_context(dut, [0.0, 0.0], 0.0, np.zeros(7))
        return dut.GetOutputPort("arm.torque_measured").Eval(context)

    candle = Q0.copy()
    candle[4] = 0.0  # the panel level: the arm straight up
    np.testing.assert_allclose(torques(candle), 0.0, atol=0.05)  # its weight on its axes
    assert np.abs(torques(Q0)).max() > 1.0  # the panel pitched 0.2 rad tilts it
    forearm_level = candle.copy()
    forearm_level[5:] = np.radians([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])
    level = torques(forearm_level)
    np.testing.assert_allclose(level, GravityHoldingTorques()(forearm_level))
    assert level[3] > 5.0 and level[1] < -5.0  # the elbow holds the forearm up; the shoulder the rest
    pitched = forearm_level.copy()
    pitched[4] += 0.3  # the panel tilts the arm: the load moves to the axes it tilted
    assert abs(torques(pitched)[0]) > 0.05 and not np.allclose(torques(pitched), level, atol=0.1)


def test_station_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"initial_q\[6\] \(q2\): expected within"):
        mut.KinematicStation(np.concatenate([np.zeros(5), np.zeros(7)]), kinematics=KIN)
    with pytest.raises(ValueError, match=r"period: expected a finite time > 0 s"):
        mut.KinematicStation(Q0, period=0.0, kinematics=KIN)
    with pytest.raises(ValueError, match=r"initial_q"):
        mut.KinematicStation(Q0[:11], kinematics=KIN)


def test_grasp_pose_points_across_the_row_with_x_down():
    X_OT = grasp_pose([0.5, 1.0, 0.9])
    np.testing.assert_array_equal(X_OT[:3, 0], [0, 0, -1])
    np.testing.assert_array_equal(X_OT[:3, 1], [0, 1, 0])
    np.testing.assert_array_equal(X_OT[:3, 2], [1, 0, 0])
    names, poses = vineyard_grasp_poses()
    assert len(names) == len(poses) > 0 and poses.shape[1:] == (4, 4)


def perception_context(dut, X_OR, request):
    context = dut.CreateDefaultContext()
    dut.GetInputPort("state.X_OR").FixValue(context, X_OR)
    dut.GetInputPort("perception.request").FixValue(context, [request])
    return context


def test_perception_observes_only_when_the_request_changes():
    targets = [grasp_pose([1.0, 2.0, 0.8]), grasp_pose([1.0, 3.0, 0.9])]
    dut = SimulatedPerception(targets)
    X_OR = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.2, -0.4, 0.5])
    context = perception_context(dut, X_OR, 0)
    simulator = Simulator(dut, context)
    simulator.AdvanceTo(0.05)
    assert dut.GetOutputPort("perception.target_id").Eval(context)[0] == -1
    assert dut.GetOutputPort("perception.X_RT").Eval(context).IsExactlyIdentity()
    dut.GetInputPort("perception.request").FixValue(context, [2])
    simulator.AdvanceTo(0.1)
    assert dut.GetOutputPort("perception.target_id").Eval(context)[0] == 1
    seen = dut.GetOutputPort("perception.X_RT").Eval(context).GetAsMatrix4()
    np.testing.assert_allclose(seen, np.linalg.inv(X_OR.GetAsMatrix4()) @ targets[1], atol=1e-12)
    assert dut.observations(context) == 1
    # the robot moves, the request stays: the last observation holds
    dut.GetInputPort("state.X_OR").FixValue(context, RigidTransform([5.0, 0.0, 0.0]))
    simulator.AdvanceTo(0.2)
    np.testing.assert_array_equal(dut.GetOutputPort("perception.X_RT").Eval(context).GetAsMatrix4(), seen)
    assert dut.observations(context) == 1
    # a changed request: a new observation from the new pose
    dut.GetInputPort("perception.request").FixValue(context, [1])
    simulator.AdvanceTo(0.25)
    np.testing.assert_allclose(dut.GetOutputPort("perception.X_RT").Eval(context).translation(),
                               np.array([1.0, 2.0, 0.8]) - [5.0, 0.0, 0.0], atol=1e-12)
    # out of range or 0: cleared
    for request in (3, 0):
        dut.GetInputPort("perception.request").FixValue(context, [request])
        simulator.AdvanceTo(context.get_time() + 0.05)
        assert dut.GetOutputPort("perception.target_id").Eval(context)[0] == -1
        assert dut.GetOutputPort("perception.X_RT").Eval(context).IsExactlyIdentity()


def test_perception_noise_has_the_requested_statistics():
    noise = 0.01
    target = grasp_pose([1.0, 2.0, 0.8])
    dut = SimulatedPerception([target, target], noise=noise, seed=3)
    context = perception_context(dut, RigidTransform(), 1)
    simulator = Simulator(dut, context)
    errors = []
    for k in range(600):
        dut.GetInputPort("perception.request").FixValue(context, [1 + k % 2])  # each period a change
        simulator.AdvanceTo(0.01 * k + 0.005)
        X_RT = dut.GetOutputPort("perception.X_RT").Eval(context)
        np.testing.assert_allclose(X_RT.rotation().matrix(), target[:3, :3], atol=1e-12)
        errors.append(X_RT.translation() - target[:3, 3])
    errors = np.array(errors)
    assert dut.observations(context) == 600
    sigma = noise / math.sqrt(3.0)  # per axis: noise is the RMS length of the error
    assert np.all(np.abs(errors.mean(axis=0)) < 4 * sigma / math.sqrt(len(errors)))
    np.testing.assert_allclose(errors.std(axis=0), sigma, rtol=0.15)
    assert np.sqrt(np.mean(np.sum(errors ** 2, axis=1))) == pytest.approx(noise, rel=0.15)
    assert len(np.unique(errors[:, 0])) == len(errors)


def test_perception_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"target_poses: expected a list of finite 4 x 4 poses"):
        SimulatedPerception([np.eye(3)])
    with pytest.raises(ValueError, match=r"noise: expected a finite RMS error >= 0 m"):
        SimulatedPerception([np.eye(4)], noise=-1.0)


def port_names(system, kind):
    count = system.num_input_ports() if kind == "input" else system.num_output_ports()
    get = system.get_input_port if kind == "input" else system.get_output_port
    return {get(i).get_name() for i in range(count)}


def test_diagram_exports_exactly_the_station_ports():
    diagram = mut.MakeKinematicStation(Q0, kinematics=KIN, parameters=PARAMS, with_geometry=False)
    assert port_names(diagram, "input") == set(contract.STATION_INPUTS) | set(contract.SIM_ONLY_INPUTS)
    assert port_names(diagram, "output") == set(contract.STATION_OUTPUTS) | {"state.q", "samples.position"}
    for name, size in {**contract.STATION_INPUTS, **contract.STATION_OUTPUTS}.items():
        port = diagram.GetInputPort(name) if name in contract.STATION_INPUTS else diagram.GetOutputPort(name)
        assert port.size() == size, name


def test_diagram_with_geometry_moves_the_robot_and_answers_queries():
    diagram = mut.MakeKinematicStation(Q0, kinematics=KIN, parameters=PARAMS)
    assert port_names(diagram, "output") == set(contract.STATION_OUTPUTS) | set(contract.SIM_ONLY_OUTPUTS)
    assert all(diagram.HasSubsystemNamed(n) for n in ("kinematic_station", "perception", "scene_graph",
                                                      "q_to_plant_positions", "plant_positions_to_geometry_pose"))
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("base.wheel_velocity_commanded").FixValue(context, [2.0, 2.0])
    diagram.GetInputPort("base.pitch_rate_commanded").FixValue(context, [0.0])
    diagram.GetInputPort("arm.position_commanded").FixValue(context, CANDLE)
    diagram.GetInputPort("arm.velocity_commanded").FixValue(context, np.zeros(7))
    diagram.GetInputPort("hand.finger_velocity_commanded").FixValue(context, np.zeros(3))
    diagram.GetInputPort("perception.request").FixValue(context, [1])
    Simulator(diagram, context).AdvanceTo(1.0)
    q = diagram.GetOutputPort("state.q").Eval(context)
    travelled = np.hypot(q[0] - Q0[0], q[1] - Q0[1])
    assert travelled == pytest.approx(KIN.base.wheel_radius * 2.0 * 1.0, rel=1e-9)
    assert math.atan2(q[1] - Q0[1], q[0] - Q0[0]) == pytest.approx(Q0[2])
    assert diagram.GetOutputPort("perception.target_id").Eval(context)[0] == 0
    query_object = diagram.GetOutputPort("query_object").Eval(context)
    inspector = query_object.inspector()
    assert inspector.num_geometries() > 0
    # the robot's geometry moved with state.q: some frame pose differs from t = 0's
    start = diagram.CreateDefaultContext()
    for name in contract.STATION_INPUTS:
        diagram.GetInputPort(name).FixValue(start, np.zeros(diagram.GetInputPort(name).size()))
    start_query = diagram.GetOutputPort("query_object").Eval(start)
    moved = [g for g in inspector.GetAllGeometryIds()
             if not query_object.GetPoseInWorld(g).IsNearlyEqualTo(start_query.GetPoseInWorld(g), 1e-6)]
    assert moved
