"""Preliminary (issue 5): the controller's cost per 10 ms tick on the kinematic task.

Runs ``agriq sim --scenario_name Kinematic``'s task under cProfile and reports,
per controller LeafSystem, the time of its update callbacks, and the mean cost
per tick excluding the planning events (BasePlacementPlanner, SwivelIkSystem),
which are reported apart. cProfile inflates the figures; they are upper bounds.
Not yet a suite of benchmarks/run.py.

    python benchmarks/controller_tick.py
"""

import cProfile
import pstats

from pydrake.systems.analysis import Simulator

from agriq_drake.controller import MakeSimulation
from agriq_drake.scenario import load_scenario
from agriq_drake.stations.perception import vineyard_grasp_poses
from agriq_drake.systems.pick_supervisor import Phase

CALLBACKS = ("_update", "_tick", "_advance", "_solve")
PLANNING = ("base_placement_planner.py", "swivel_ik_system.py")


def main():
    scenario = load_scenario(scenario_name="Kinematic")
    _, poses = vineyard_grasp_poses()
    diagram, _, _, _ = MakeSimulation(scenario, list(poses))
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    profile = cProfile.Profile()
    profile.enable()
    while context.get_time() < scenario.simulation_duration:
        simulator.AdvanceTo(context.get_time() + 1.0)
        if diagram.GetOutputPort("phase").Eval(context)[0] == Phase.DONE:
            break
    profile.disable()
    ticks = context.get_time() / scenario.control_period
    rows = {}
    for (path, _, name), (_, calls, _, cumulative, _) in pstats.Stats(profile).stats.items():
        if "agriq_drake/systems" in path and name in CALLBACKS:
            rows[f"{path.split('/')[-1]}:{name}"] = (calls, cumulative)
    for key, (calls, cumulative) in sorted(rows.items()):
        print(f"{key:40} calls {calls:6d}  total {cumulative:7.3f} s  per call {cumulative / calls * 1e3:7.3f} ms")
    control = sum(c for k, (_, c) in rows.items() if not k.startswith(PLANNING))
    planning = sum(c for k, (_, c) in rows.items() if k.startswith(PLANNING))
    print(f"simulated {context.get_time():.1f} s = {ticks:.0f} ticks; controller per tick, planning events "
          f"excluded: {control / ticks * 1e3:.3f} ms (target <= 1 ms); planning events in all: {planning:.2f} s")


if __name__ == "__main__":
    main()
