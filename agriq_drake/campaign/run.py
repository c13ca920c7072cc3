"""One run of a campaign, as a worker runs it: draw the row, build the Diagram, simulate, judge.

:func:`run_one` is the task a campaign's workers execute. It takes plain, picklable data
(the campaign's YAML text and the run's index), builds everything inside the worker
(scenario, row, robot, Diagram), runs the task as ``agriq sim`` does and returns one
record (a dict of plain data, written as JSON): never raises for what goes wrong inside
the run, which is recorded as the run's ``status`` ("error", "timeout") and error.

The scenario always plans inline (``controller.planning: !Inline``): a campaign needs no
real-time loop, and a planner in a worker process of its own would make a run's outcome
depend on how fast the machine was, and a run inside a worker spawn a process of its own.
"""

import logging
import math
import os
import time
import traceback

__all__ = ["run_one", "check_scenario_of", "RECORD_VERSION", "TIMING_KEYS", "FAIL_ENV", "KILL_ENV"]

# The version of a run's record: a campaign folder written by another one is not resumed.
RECORD_VERSION = 1
# The keys of a record that depend on the machine, not on the draw (left out when two
# campaigns' records are compared).
TIMING_KEYS = ("wall_time_s", "worker")


def _scenario(config, draw):
    from agriq_drake.scenario import Dynamic, Inline, Kinematic, ScenarioError, check_scenario, load_scenario

    scenario = load_scenario(config.scenario_file or None, scenario_name=config.scenario_name,
                             scenario_text=config.scenario_text)
    if not isinstance(scenario.station, (Dynamic, Kinematic)):
        raise ScenarioError(f"campaign.scenario_text: expected a simulated station (!Kinematic or !Dynamic), "
                            f"received !{type(scenario.station).__name__}")
    if isinstance(scenario.station, Dynamic) and draw.mismatch:
        raise ScenarioError("campaign.mismatch: expected no mismatch with the dynamic station (its plant is the "
                            "shipped robot model, models/agriq.sdf), received "
                            f"{sorted(draw.mismatch)}")
    scenario.controller.planning = Inline()
    scenario.random_seed = draw.scenario_seed
    scenario.station.perception_noise = draw.perception_noise
    scenario.task.targets = []
    check_scenario(scenario)
    return scenario


def check_scenario_of(config):
    """CampaignError (one line) if the runs of ``config`` cannot start from its scenario: one that
    does not load, a station that is not simulated, a mismatch on the dynamic station. Checked
    once, before any run, on run 0's draw (the others differ only in drawn numbers)."""
    from agriq_drake.campaign.config import CampaignError
    from agriq_drake.campaign.draws import draw_run
    from agriq_drake.scenario import ScenarioError

    try:
        _scenario(config, draw_run(config, 0))
    except ScenarioError as error:
        raise CampaignError(str(error)) from None


def _files(scenario, draw):
    """(the controller's ScenarioFiles, the simulated robot's): the drawn row in both, the
    nominal robot in the first, the drawn one in the second."""
    import dataclasses

    from agriq_drake.campaign.draws import drawn_poses, drawn_vineyard, true_parameters
    from agriq_drake.kinematics.whole_body import AgriQKinematics
    from agriq_drake.scenario import load_scenario_files

    shipped = load_scenario_files(scenario)
    vineyard = drawn_vineyard(shipped.vineyard, draw)
    names, poses = [b.name for b in draw.bunches], drawn_poses(draw)
    nominal = dataclasses.replace(shipped, vineyard=vineyard, target_names=names, target_poses=poses)
    parameters = true_parameters(shipped.parameters, draw)
    if parameters is shipped.parameters:
        return nominal, nominal
    return nominal, dataclasses.replace(nominal, parameters=parameters, kinematics=AgriQKinematics(parameters))


def run_one(config_text, index):
    """Run ``index`` of the campaign whose :class:`~agriq_drake.campaign.config.CampaignConfig`
    is ``config_text`` (YAML, ``yaml_dump_typed``'s); its record (module docstring)."""
    from pydrake.common.yaml import yaml_load_typed

    from agriq_drake.campaign.config import CampaignConfig
    from agriq_drake.campaign.draws import draw_run

    started = time.perf_counter()
    logging.getLogger("drake").setLevel(logging.WARNING)  # a worker's Drake says nothing of each build
    config = yaml_load_typed(schema=CampaignConfig, data=config_text)
    draw = draw_run(config, index)
    record = {"version": RECORD_VERSION, "run": index, "draw": draw.as_dict(), "status": "ok", "error": "",
              "simulated_time_s": None, "finished": False, "targets": [], "worker": f"{os.uname().nodename}:"
                                                                                   f"{os.getpid()}"}
    try:
        _simulate(config, draw, record, deadline=time.monotonic() + config.run_timeout)
    except Exception as error:  # noqa: BLE001 - a run's failure is its record, the campaign goes on
        from agriq_drake.runtime.simulate import TaskTimeout

        record["status"] = "timeout" if isinstance(error, TaskTimeout) else "error"
        last = traceback.extract_tb(error.__traceback__)[-1:] or [None]
        where = f" ({os.path.basename(last[0].filename)}:{last[0].lineno})" if last[0] is not None else ""
        record["error"] = f"{type(error).__name__}: {error}{where}"
    record["wall_time_s"] = time.perf_counter() - started
    return record


def _simulate(config, draw, record, *, deadline):
    from agriq_drake.builders import MakeSimulation
    from agriq_drake.report import table_rows
    from agriq_drake.runtime.simulate import make_simulator, sample_truth, simulate_task
    from agriq_drake.systems.pick_supervisor import Phase

    _injected_faults(draw.index)
    scenario = _scenario(config, draw)
    nominal, true = _files(scenario, draw)
    simulation = MakeSimulation(scenario, files=nominal, station_files=true)
    simulator = make_simulator(scenario, simulation.diagram)
    report, truth, phase, simulated = simulate_task(simulation.diagram, nominal.target_poses,
                                                    scenario.simulation_duration, simulator=simulator,
                                                    kinematics=true.kinematics, deadline=deadline)
    samples = sample_truth(simulation.diagram, simulator.get_context(), kinematics=true.kinematics,
                           parameters=true.parameters)
    rows = table_rows(nominal.target_names, report, truth, samples)
    for row, bunch in zip(rows, draw.bunches):
        row["bunch_position_m"] = list(bunch.position)
        row["approach_yaw_deg"] = bunch.approach_yaw_deg
        row["bunch_time_s"] = round(sum(row["phase_times_s"].values()), 3)
        for key in ("true_position_error_m", "true_orientation_error_deg", "position_error_m",
                    "orientation_error_deg", "c_mod"):
            if isinstance(row[key], float) and not math.isfinite(row[key]):
                row[key] = None
    record.update(simulated_time_s=simulated, finished=phase == Phase.DONE, targets=rows)


# The tests' ways into a worker, which shares nothing with them but its environment:
# "3,5" makes runs 3 and 5 raise (the campaign records them and goes on); "2:PATH" kills the
# worker process running run 2, once (PATH is created then), as a machine that dies would.
FAIL_ENV = "AGRIQ_CAMPAIGN_FAIL_RUNS"
KILL_ENV = "AGRIQ_CAMPAIGN_KILL_ONCE"


def _injected_faults(index):
    if str(index) in os.environ.get(FAIL_ENV, "").split(","):
        raise RuntimeError(f"run {index} made to fail ({FAIL_ENV})")
    kill = os.environ.get(KILL_ENV, "")
    if kill.partition(":")[0] == str(index):
        marker = kill.partition(":")[2]
        try:
            with open(marker, "x"):
                pass
        except FileExistsError:
            return
        os._exit(1)
