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


def test_the_station_executes_what_the_limiter_committed_and_the_limiter_decides_once_per_tick(monkeypatch):
    from agriq_drake.systems import safety_limiter

    decisions = {}  # tick -> decisions made for it
    decide = safety_limiter.SafetyLimiter._decide

    def counted(self, context):
        tick = round(context.get_time() / 0.01)
        decisions[tick] = decisions.get(tick, 0) + 1
        return decide(self, context)

    monkeypatch.setattr(safety_limiter.SafetyLimiter, "_decide", counted)
    scenario = load_scenario(scenario_name="Kinematic", scenario_text="{controller: {placement: {c_mod_min: 0.3}}}")
    simulation = MakeSimulation(scenario, [grasp_pose([0.5, -0.6, 0.8])])
    diagram, limiter = simulation.diagram, simulation.controller.safety
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    limiter_context = limiter.GetMyContextFromRoot(context)
    times, executed, committed = [], [], []

    def monitor(root):
        # At the end of the step from t to t + 0.01: the station has run its update of t, the limiter has
        # committed t. (A step of a few 1e-17 s, between two sums of the period that differ in their
        # last bit, is left out.)
        if times and root.get_time() - times[-1] < 1e-9:
            return
        times.append(root.get_time())
        executed.append(diagram.GetOutputPort("state.q").Eval(root).copy())
        committed.append(limiter.committed(limiter_context))

    simulator.set_monitor(monitor)
    while diagram.GetOutputPort("phase").Eval(context)[0] != Phase.DONE and context.get_time() < 60.0:
        simulator.AdvanceTo(context.get_time() + 0.5)
    assert diagram.GetOutputPort("phase").Eval(context)[0] == Phase.DONE
    q = np.array(executed)
    np.testing.assert_allclose(np.diff(times), 0.01, rtol=0, atol=1e-9)
    np.testing.assert_allclose([memory.time for memory in committed[1:]], times[:-1], rtol=0, atol=1e-9)
    # The arm's joints moved, over each tick, by exactly the velocity the limiter committed at its start.
    arm_steps = (q[1:, 5:] - q[:-1, 5:]) / 0.01
    velocities = np.array([memory.arm_velocity for memory in committed[1:]])
    assert np.abs(velocities).max() > 0.1  # the arm moved
    np.testing.assert_allclose(arm_steps, velocities, rtol=0, atol=1e-9)
    assert set(decisions.values()) == {1}, {k: n for k, n in decisions.items() if n != 1}
