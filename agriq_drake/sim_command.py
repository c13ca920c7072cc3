"""``agriq sim``: the crop-sampling task on a scenario's station (paper sec. 3).

Loads a scenario (``diagrams/scenarios.yaml`` by default), builds the controller
Diagram wired to the scenario's station with the vineyard row's grape targets,
runs it with progress on stderr (``--meshcat`` also shows it live), prints a table
per target (the errors at the grasp are the simulation's ground truth; the report
also holds the controller's own view) and writes into the scenario's output
folder a JSON report, a Meshcat replay (``replay.html``, a static page that plays
the recording) and a picture of the Diagram (``diagram.dot``, and ``diagram.png``
when Graphviz is installed). Exits 1 if a target that the planner
declared feasible was not reached, 2 on a bad scenario.
"""

import json
import sys
import time
from pathlib import Path

from agriq_drake.report import print_table, table_rows


def add_parser(subparsers):
    parser = subparsers.add_parser("sim", help="run the crop-sampling task on a scenario",
                                   description=__doc__.splitlines()[0])
    parser.add_argument("--scenario_file", default=None, help="scenario file (default diagrams/scenarios.yaml)")
    parser.add_argument("--scenario_name", default="Default", help="scenario in the file (default %(default)s)")
    parser.add_argument("--scenario_text", default="{}", help="YAML applied over the scenario, e.g. "
                                                              "\"{station: !Kinematic {}}\"")
    parser.add_argument("--no_replay", action="store_true", help="do not write the Meshcat replay (replay.html)")
    parser.add_argument("--meshcat", action="store_true", help="show the simulation live in Meshcat "
                                                               "(prints the URL) as well as recording it")
    parser.set_defaults(run=run)


def run(args):
    from agriq_drake.builders import MakeSimulation
    from agriq_drake.runtime.simulate import make_simulator, sample_truth, simulate_task
    from agriq_drake.scenario import (SIMULATED_STATIONS, ScenarioError, load_scenario, load_scenario_files,
                                      scenario_as_dict)
    from agriq_drake.systems.pick_supervisor import Phase

    try:
        scenario = load_scenario(args.scenario_file, scenario_name=args.scenario_name,
                                 scenario_text=args.scenario_text)
        if not isinstance(scenario.station, SIMULATED_STATIONS):
            raise ScenarioError(f"scenario.station: expected a simulated station (!Dynamic or !Kinematic), "
                                f"received !{type(scenario.station).__name__} (the robot runs with agriq deploy)")
        files = load_scenario_files(scenario)
    except (ScenarioError, OSError) as error:
        print(f"agriq sim: {error}", file=sys.stderr)
        return 2
    names, poses = files.target_names, files.target_poses
    meshcat = None
    if args.meshcat or not args.no_replay:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
        if args.meshcat:
            print(f"agriq sim: Meshcat at {meshcat.web_url()}", file=sys.stderr)
    simulation = MakeSimulation(scenario, meshcat=meshcat, files=files)
    diagram, visualizer = simulation.diagram, simulation.visualizer
    output = Path(scenario.output_folder)
    output.mkdir(parents=True, exist_ok=True)
    picture, why_not = write_diagram_picture(diagram, output)
    if picture is None:
        print(f"agriq sim: wrote {output / 'diagram.dot'}; {why_not}, so there is no diagram.png", file=sys.stderr)
    if visualizer is not None:
        visualizer.StartRecording()
    started = time.perf_counter()

    def progress(now, current, phase):
        where = names[current] if current < len(names) else "-"
        print(f"[{now:7.2f} s] {where}: {phase.name.lower()}", file=sys.stderr)

    simulator = make_simulator(scenario, diagram)
    report, truth, phase, simulated = simulate_task(diagram, poses, scenario.simulation_duration, progress,
                                                    simulator=simulator, kinematics=files.kinematics)
    samples = sample_truth(diagram, simulator.get_context(), kinematics=files.kinematics,
                           parameters=files.parameters)
    wall = time.perf_counter() - started
    if visualizer is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
        if not args.no_replay:
            (output / "replay.html").write_text(meshcat.StaticHtml())
    rows = table_rows(names, report, truth, samples)
    print_table(rows)
    summary = {"scenario": scenario_as_dict(scenario), "simulated_time_s": simulated,
               "wall_time_s": wall, "finished": phase == Phase.DONE, "targets": rows}
    (output / "report.json").write_text(json.dumps(summary, indent=2))
    replay = "" if args.no_replay else f"; replay: {output / 'replay.html'}"
    print(f"simulated {simulated:.1f} s in {wall:.1f} s of wall time; report: {output / 'report.json'}"
          f"{replay}")
    failed = [r["target"] for r in rows if r["outcome"] != "placed" and not r["reason"].startswith("infeasible")]
    if failed or phase != Phase.DONE:
        print(f"agriq sim: not in the container although feasible: {failed or 'the task did not finish'}",
              file=sys.stderr)
        return 1
    return 0


# Levels of the diagram drawn: the simulation, the station and the controller, and
# their systems (the plant's own internals are not).
DIAGRAM_DEPTH = 2


# s: how long Graphviz may take to draw the diagram (it takes about a second).
DOT_TIMEOUT = 120


def write_diagram_picture(diagram, folder):
    """Write ``diagram.dot`` (Graphviz) into ``folder`` and, when Graphviz's ``dot``
    is installed and works, ``diagram.png`` from it. Returns (the PNG's path, None), or
    (None, why there is none): the picture is an extra, and a missing or failing
    ``dot`` never fails the simulation."""
    import shutil
    import subprocess

    dot_file = Path(folder) / "diagram.dot"
    dot_file.write_text(diagram.GetGraphvizString(max_depth=DIAGRAM_DEPTH))
    dot = shutil.which("dot")
    if dot is None:
        return None, "Graphviz's dot is not installed (Debian: apt-get install graphviz)"
    png = dot_file.with_suffix(".png")
    try:
        done = subprocess.run([dot, "-Tpng", "-o", str(png), str(dot_file)], timeout=DOT_TIMEOUT,
                              capture_output=True, text=True)
    except subprocess.TimeoutExpired:
        return None, f"Graphviz's dot ({dot}) did not finish within {DOT_TIMEOUT} s"
    except OSError as error:
        return None, f"Graphviz's dot ({dot}) could not run: {error}"
    if done.returncode != 0:
        said = done.stderr.strip().splitlines()
        return None, (f"Graphviz's dot ({dot}) failed with exit {done.returncode}"
                      + (f": {said[0]}" if said else ""))
    return png, None
