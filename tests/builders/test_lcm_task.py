"""The whole task through LCM: controller + hardware station + emulator on one memq bus.

One Diagram holds the controller wired to the LCM station and the hardware
emulator (the kinematic station behind the drivers' LCM behaviour), so one
Simulator steps both in lock-step: the same controller Diagram as in the direct
simulation, only the station differs.
"""

import pytest
from pydrake.lcm import DrakeLcm

from agriq_drake.builders import MakeLcmSimulation, MakeSimulation
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.runtime.simulate import simulate_task
from agriq_drake.scenario import load_scenario, load_scenario_files
from agriq_drake.systems.pick_supervisor import Phase

KIN = default_kinematics()


@pytest.mark.slow
def test_through_lcm_the_task_reaches_the_same_targets_as_the_direct_simulation():
    # Three of the row's targets (two feasible, grape_5 not) keep the test short.
    scenario = load_scenario(scenario_name="Kinematic",
                             scenario_text="{task: {targets: [grape_0, grape_1, grape_5]}}")
    files = load_scenario_files(scenario)
    poses = files.target_poses
    direct = MakeSimulation(scenario, files=files).diagram
    direct_report, direct_truth, direct_phase, _ = simulate_task(direct, poses, scenario.simulation_duration)
    lcm = DrakeLcm("memq://")
    through = MakeLcmSimulation(scenario, lcm=lcm, files=files).diagram
    report, truth, phase, _ = simulate_task(through, poses, scenario.simulation_duration)
    assert direct_phase == phase == Phase.DONE
    assert [o.placed for o in report] == [o.placed for o in direct_report]
    assert sum(o.placed for o in report) == 2  # grape_5 is infeasible in both
    for k, (position, orientation) in truth.items():
        assert position <= 0.01 and orientation <= 2.0
        # within 1 cm of where the direct simulation grasped
        assert abs(position - direct_truth[k][0]) <= 0.01
    # The placements agree closely (the exact planner starts from odometry that differs by
    # a millimetre or so, and may settle in a neighbouring optimum of the pitch).
    for a, b in zip(report, direct_report):
        assert a.s == pytest.approx(b.s, abs=0.05) and a.gamma == pytest.approx(b.gamma, abs=0.05)
