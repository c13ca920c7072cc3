"""The controller Diagram on the kinematic station: the crop-sampling task end to end."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from agriq_drake.builders import MakeController, MakeSimulation
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.scenario import load_scenario
from agriq_drake.stations.contract import DRIVES, READS, STATION_INPUTS, STATION_OUTPUTS
from agriq_drake.stations.perception import grasp_pose
from agriq_drake.systems.pick_supervisor import Phase

KIN = default_kinematics()


def run(targets, scenario_text="{controller: {placement: {c_mod_min: 0.3}}}", seconds=80.0):
    scenario = load_scenario(scenario_name="Kinematic", scenario_text=scenario_text)
    diagram = MakeSimulation(scenario, targets).diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    grasps = {}  # target index -> true X_OE at the grasp
    for k in range(1, int(seconds / 0.05) + 1):
        simulator.AdvanceTo(k * 0.05)
        phase = diagram.GetOutputPort("phase").Eval(context)[0]
        report = diagram.GetOutputPort("report").Eval(context)
        if phase == Phase.GRASP:
            current = int(diagram.GetOutputPort("target").Eval(context)[0])
            assert report[current].reason in ("", "reached")  # still in progress (the hand closing)
            grasps[current] = KIN.X_OE(diagram.GetOutputPort("state.q").Eval(context))
        if phase == Phase.DONE:
            break
    return diagram.GetOutputPort("report").Eval(context), grasps, phase


def rotation_angle(R):
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def test_the_controller_uses_only_station_ports_of_the_right_size():
    controller = MakeController(load_scenario(scenario_name="Kinematic"), 1).diagram
    for name in READS:
        assert name in STATION_OUTPUTS
        size = controller.GetInputPort(name).size()
        assert STATION_OUTPUTS[name] == size
    for name in DRIVES:
        assert STATION_INPUTS[name] == controller.GetOutputPort(name).size()


def test_a_feasible_target_is_reached_and_an_infeasible_one_reported_with_no_arm_motion():
    targets = [grasp_pose([0.5, -0.6, 0.8]), grasp_pose([0.5, 5.0, 0.7]), grasp_pose([0.45, -0.3, 0.75])]
    report, grasps, phase = run(targets)
    assert phase == Phase.DONE
    assert [o.reached for o in report] == [True, False, True]
    assert report[1].reason.startswith("infeasible:") and "move_arm" not in report[1].phase_times
    for i in (0, 2):
        X = grasps[i]
        assert np.linalg.norm(X[:3, 3] - targets[i][:3, 3]) <= 0.01
        assert rotation_angle(X[:3, :3].T @ targets[i][:3, :3]) <= np.radians(2.0)
        assert report[i].c_mod > 0.3 and report[i].position_error < 1e-3


@pytest.mark.slow
def test_the_task_with_5_mm_perception_noise():
    targets = [grasp_pose([0.5, -0.6, 0.8]), grasp_pose([0.45, -0.3, 0.75])]
    report, grasps, phase = run(targets, "{controller: {placement: {c_mod_min: 0.3}}, station: !Kinematic {perception_noise: 0.005}, "
                                 "random_seed: 3}")
    assert phase == Phase.DONE and all(o.reached for o in report)
    for i in (0, 1):
        assert np.linalg.norm(grasps[i][:3, 3] - targets[i][:3, 3]) <= 0.01
