"""The task through a faulty LCM link (docs/safety.md rule 8).

The controller on the hardware station and the emulator on a second bus, joined
by an LcmFaultInjector: 10 % loss (random, and in bursts of up to 3 ticks),
20 +- 10 ms delay, 5 % duplicates, 5 % reordering. The task must complete with
the arm tracking its planned path within 1 cm RMS; with the link down beyond the
watchdogs the robot must stop and the controller say why.

Tracking error, two ways, at the gripper (DH frame 7) over the arm's moves:

- path error: the distance from where the arm is to the nearest point of the
  path it was sent along (each move is a straight line in joint space): does the
  arm go where it was told? This is the figure held to 1 cm.
- timing error: the distance from where the arm is to where the plan says it
  should be now. A link delay d makes the arm run d behind (or, closing on late
  measurements, ahead of) the plan: at the Jaco2's 0.63 rad/s about 1 cm at the
  gripper per 20 ms, whatever the controller does. Reported, not bounded.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from agriq_drake.builders import MakeLcmSimulation
from agriq_drake.kinematics import jaco2
from agriq_drake.scenario import load_scenario
from agriq_drake.testing.link_faults import LinkFaults
from agriq_drake.stations.perception import vineyard_grasp_poses
from agriq_drake.systems.pick_supervisor import ARM_MOVES, Phase
from helpers.field_faults import FIELD_FAULTS, TARGETS, path_error


def run(faults, targets, seconds):
    scenario = load_scenario(scenario_name="Kinematic",
                             scenario_text=f"{{task: {{targets: [{', '.join(targets)}]}}}}")
    names, poses = vineyard_grasp_poses()
    poses = poses[[names.index(t) for t in targets]]
    built = MakeLcmSimulation(scenario, list(poses), faults=faults)
    diagram = built.diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    arm = built.controller.arm_trajectory
    arm_context = arm.GetMyContextFromRoot(context)
    samples = []  # (time, phase, tracking error m, stopped, q)
    while context.get_time() < seconds:
        simulator.AdvanceTo(context.get_time() + 0.05)
        phase = Phase(int(diagram.GetOutputPort("phase").Eval(context)[0]))
        q = np.array(diagram.GetOutputPort("state.q").Eval(context))
        reference = arm.GetOutputPort("arm.position_requested").Eval(arm_context)
        tip = jaco2.forward_kinematics(q[5:])[:3, 3]
        timing = np.linalg.norm(tip - jaco2.forward_kinematics(reference)[:3, 3])
        path = path_error(arm.move(arm_context), q[5:], tip)
        samples.append((context.get_time(), phase, path, diagram.GetOutputPort("safety.stopped").Eval(context)[0],
                        q, timing))
        if phase == Phase.DONE:
            break
    return built, context, samples


@pytest.mark.slow
def test_with_field_faults_the_task_completes_and_the_arm_tracks_within_1_cm_rms():
    built, context, samples = run(LinkFaults(**FIELD_FAULTS, seed=11), TARGETS, 60.0 * len(TARGETS))
    diagram = built.diagram
    assert samples[-1][1] == Phase.DONE
    report = diagram.GetOutputPort("report").Eval(context)
    for name, outcome in zip(TARGETS, report):  # grape_5 is out of reach in any case
        assert outcome.placed or (name == "grape_5" and outcome.reason.startswith("infeasible:")), outcome.reason
    moving = [sample for sample in samples if sample[1] in ARM_MOVES]
    path = np.array([sample[2] for sample in moving])
    timing = np.array([sample[5] for sample in moving])
    assert path.size > 100
    assert np.sqrt(np.mean(path ** 2)) <= 0.01
    print(f"arm tracking over {path.size} samples: path error {1e3 * np.sqrt(np.mean(path ** 2)):.2f} mm RMS, "
          f"timing error {1e3 * np.sqrt(np.mean(timing ** 2)):.2f} mm RMS")
    stats = built.fault_injector.statistics()
    jaco = stats["KINOVA_JACO_COMMAND"]
    assert 0.07 < jaco["lost"] / jaco["sent"] < 0.13  # the faults really happened
    assert jaco["duplicated"] > 0 and jaco["reordered"] > 0


@pytest.mark.slow
def test_with_the_link_down_beyond_the_watchdogs_the_robot_stops_and_the_controller_says_why():
    outage = (9.0, 10.0)  # during the first arm move
    built, context, samples = run(LinkFaults(outages=(outage,), seed=12), ["grape_0"], 60.0)
    diagram = built.diagram
    during = [s for s in samples if outage[0] + 0.15 <= s[0] <= outage[1]]
    assert during and all(s[1] in ARM_MOVES for s in during)
    # The emulated arm stops on its own (the Kinova, 50 ms after the last command): q stands still.
    q = np.array([s[4] for s in during])
    assert np.max(np.abs(q - q[0])) < 1e-9
    # The controller saw its status go stale and stopped; it says why.
    assert all(s[3] == 1.0 for s in during)
    # After the link comes back the task resumes and completes.
    assert samples[-1][1] == Phase.DONE and diagram.GetOutputPort("report").Eval(context)[0].placed
