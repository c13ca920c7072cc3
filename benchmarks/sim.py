"""Simulation benchmark: the main job ``agriq sim``, each station's real-time factor, the controller's cost per tick.

Measures, on the task of ``agriq sim``: every grape target of the row, in order:

(1) the real command ``python -m agriq_drake.cli sim`` on the default scenario (the
    dynamic station), in a subprocess writing its report and replay into a temporary
    folder: wall time from launch to exit (interpreter start, imports, build,
    simulation, replay, report), target <= 60 s; and the same with ``--no_replay``, so
    the cost of recording and writing the replay shows. Each run's own report gives
    the simulation loop's part.
(2) the real-time factor (simulated time / wall time of the simulation loop, built
    as ``agriq sim`` builds it: MakeSimulation + Simulator, no Meshcat) of the same
    task in this process on each station. Baselines in the same run: the kinematic
    station (dynamic / kinematic wall time per simulated second), and the dynamic
    station alone, without the controller, its commands held at zero.
(3) the controller's cost per 10 ms tick on the kinematic task: every update callback
    that the controller's LeafSystems declare is wrapped with time.perf_counter while
    the diagram is built (no profiler); a tick's cost is the sum of the periodic
    callbacks at that time. Planning events, the callbacks of BasePlacementPlanner and
    SwivelIkSystem in which a solver (plan_placement, plan_pick, best_swivel_ik) ran,
    are left out and reported apart. Target: mean <= 1 ms per tick. Callback times
    include the input-port evaluations they trigger, not the output calculations read
    by the station or Drake's event dispatch.

and prints one table with each figure, its target, pass/fail and ratios, the machine and
the code state (commit, uncommitted changes, hash of the sources measured).

    python benchmarks/run.py --suite sim          # this suite (``python benchmarks/run.py``: all four)
    python benchmarks/sim.py                      # the same, standalone (about 2.5 min)
    python benchmarks/sim.py --quick              # smoke run: one target, kinematic station for (1)
    python benchmarks/sim.py --json out.json
"""

import dataclasses
import functools
import gc
import importlib
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
import typing
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402  (benchmarks/_common.py)
from _common import ROOT, Steps, Suite, format_table, summary_row, verdict  # noqa: E402

# The controller and its stations are being changed while this suite is written: it
# imports them where it uses them, so that a change that breaks it breaks only it,
# not benchmarks/run.py's other suites.

TARGET_SIM_S = 60.0
TARGET_TICK_MS = 1.0
# s of simulated time between two looks at the task's phase, as agriq sim does.
CHECK_STEP = 0.1
CLI_TIMEOUT_S = 900.0

# The systems whose solves are planning events, and the solvers whose calls mark one, as
# (module, attribute path); one the code does not have is skipped, so the list may run
# ahead of the code (or behind it: the suite warns when it sees no planning event).
PLANNING_SYSTEMS = ("BasePlacementPlanner", "SwivelIkSystem")
SOLVERS = (("agriq_drake.systems.base_placement_planner", "plan_placement"),
           ("agriq_drake.systems.swivel_ik_system", "plan_pick"),
           ("agriq_drake.kinematics.jaco2", "Jaco2Model.best_swivel_ik"))
# LeafSystem methods that declare an event with a callback, and when the event fires.
EVENT_DECLARATIONS = {f"Declare{when}{what}Event": "initialization" if when == "Initialization" else "periodic"
                      for when in ("Initialization", "Periodic", "PerStep")
                      for what in ("DiscreteUpdate", "UnrestrictedUpdate", "Publish")}

# cli_scenario: the scenario of (1) (agriq sim's default: "Default", the dynamic station);
# targets: of every task ([]: all); dynamic_duration_s: cap on the dynamic task of (2)
# (None: the scenario's); station_alone_s: simulated time of the dynamic station alone.
FULL = dict(cli_scenario="Default", targets=[], dynamic_duration_s=None, station_alone_s=20.0)
QUICK = dict(cli_scenario="Kinematic", targets=["grape_0"], dynamic_duration_s=0.5, station_alone_s=0.5)


def task_scenario(sizes, station, duration=None):
    """The default scenario on ``station`` with the sizes' targets (and a cap on its simulated time)."""
    from agriq_drake.scenario import Dynamic, Kinematic, load_scenario

    fields = {}
    if sizes["targets"]:
        fields["task"] = {"targets": sizes["targets"]}
    if duration is not None:
        fields["simulation_duration"] = duration
    scenario = load_scenario(scenario_text=json.dumps(fields))  # JSON is YAML
    return dataclasses.replace(scenario, station={"dynamic": Dynamic, "kinematic": Kinematic}[station]())


def task_poses(scenario):
    """The grape poses of the scenario's targets, in its order (all of the row when it names none)."""
    from agriq_drake.scenario import load_scenario_files

    return list(load_scenario_files(scenario).target_poses)


# ----------------------------------------------------------------------------------
# (1) The real command.

def run_cli(args, folder):
    """Runs ``agriq sim`` with ``args`` in a subprocess; its wall time and what its report says."""
    command = [sys.executable, "-m", "agriq_drake.cli", "sim", *args]
    start = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=CLI_TIMEOUT_S)
        returncode, stderr = done.returncode, done.stderr
    except subprocess.TimeoutExpired as error:
        returncode, stderr = None, f"timed out after {CLI_TIMEOUT_S:g} s\n{error.stderr or ''}"
    seconds = time.perf_counter() - start
    out = {"command": shlex.join(["python", *command[1:]]).replace(str(folder), "<tmp>"), "seconds": seconds,
           "returncode": returncode, "stderr_tail": stderr[-1500:] if returncode != 0 else ""}
    report, replay = Path(folder) / "report.json", Path(folder) / "replay.html"
    if report.exists():
        r = json.loads(report.read_text())
        out.update(simulated_s=r["simulated_time_s"], loop_s=r["wall_time_s"], finished=r["finished"],
                   targets=len(r["targets"]), reached=sum(t["reached"] for t in r["targets"]))
        out["rest_s"] = seconds - out["loop_s"]
    out["replay_bytes"] = replay.stat().st_size if replay.exists() else None
    return out


def bench_cli(sizes, replay):
    args = [] if sizes["cli_scenario"] == "Default" else ["--scenario_name", sizes["cli_scenario"]]
    if not replay:
        args.append("--no_replay")
    with tempfile.TemporaryDirectory(prefix="agriq_sim_benchmark_") as folder:
        fields = {"output_folder": folder}
        if sizes["targets"]:
            fields["task"] = {"targets": sizes["targets"]}
        return run_cli([*args, "--scenario_text", json.dumps(fields)], folder)


# ----------------------------------------------------------------------------------
# (2) The task in this process, and the dynamic station alone.

def run_task(scenario):
    """Builds the task as agriq sim does (no Meshcat) and runs it to DONE or the scenario's duration."""
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeSimulation
    from agriq_drake.systems.pick_supervisor import Phase

    gc.collect()
    start = time.perf_counter()
    simulation = MakeSimulation(scenario, task_poses(scenario))
    diagram, controller = simulation.diagram, simulation.controller
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    build = time.perf_counter() - start
    start = time.perf_counter()
    finished = False
    while context.get_time() < scenario.simulation_duration and not finished:
        simulator.AdvanceTo(min(context.get_time() + CHECK_STEP, scenario.simulation_duration))
        finished = diagram.GetOutputPort("phase").Eval(context)[0] == Phase.DONE
    wall = time.perf_counter() - start
    report = diagram.GetOutputPort("report").Eval(context)
    simulated = context.get_time()
    return {"station": type(scenario.station).__name__.lower(), "build_s": build, "wall_s": wall, "simulated_s": simulated,
            "real_time_factor": simulated / wall, "wall_per_simulated_s": wall / simulated,
            "finished": bool(finished), "targets": len(report),
            "reached": sum(bool(o.reached) for o in report)}, controller


def bench_station_alone(scenario, seconds):
    """The scenario's station with no controller, every input held at zero (the robot stands still)."""
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeStation

    gc.collect()
    station = MakeStation(scenario, target_poses=task_poses(scenario))
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    for i in range(station.num_input_ports()):
        port = station.get_input_port(i)
        port.FixValue(context, np.zeros(port.size()))
    start = time.perf_counter()
    simulator.AdvanceTo(seconds)
    wall = time.perf_counter() - start
    return {"simulated_s": context.get_time(), "wall_s": wall, "real_time_factor": context.get_time() / wall,
            "wall_per_simulated_s": wall / context.get_time()}


# ----------------------------------------------------------------------------------
# (3) The controller's callbacks, timed.

class Call(typing.NamedTuple):
    """One call of a timed callback."""

    system: object  # the LeafSystem
    callback: str  # its name
    kind: str  # "initialization" or "periodic"
    time: float  # simulated, s
    seconds: float  # wall
    solves: int  # solver calls during it


class CallbackTimer:
    """While active, every event callback a LeafSystem declares is timed, and the solvers' calls counted.

    Each call of a wrapped callback adds a ``Call`` to ``calls``. Callbacks are wrapped
    at declaration, so the diagram must be built inside the ``with``; the solvers are
    counted only inside it, so the simulation must run there too.
    """

    def __init__(self):
        self.calls = []
        self.solves = 0
        self._undo = []

    def __enter__(self):
        from pydrake.systems.framework import LeafSystem

        for name, kind in EVENT_DECLARATIONS.items():
            if hasattr(LeafSystem, name):
                self._patch(LeafSystem, name, self._declaring(getattr(LeafSystem, name), kind))
        for module, path in SOLVERS:
            *parents, name = path.split(".")
            try:
                owner = functools.reduce(getattr, parents, importlib.import_module(module))
            except (ImportError, AttributeError):
                continue
            if hasattr(owner, name):
                self._patch(owner, name, self._counted(getattr(owner, name)))
        return self

    def __exit__(self, *exc):
        for owner, name, before in reversed(self._undo):
            if before is None:
                delattr(owner, name)
            else:
                setattr(owner, name, before)
        self._undo.clear()

    def _patch(self, owner, name, replacement):
        self._undo.append((owner, name, vars(owner).get(name)))
        setattr(owner, name, replacement)

    def _counted(self, function):
        @functools.wraps(function)
        def counted(*args, **kwargs):
            self.solves += 1
            return function(*args, **kwargs)
        return counted

    def _declaring(self, declare, kind):
        def declaring(system, *args, **kwargs):
            args = [self._timed(system, a, kind) if callable(a) else a for a in args]
            kwargs = {k: self._timed(system, v, kind) if callable(v) else v for k, v in kwargs.items()}
            return declare(system, *args, **kwargs)
        return declaring

    def _timed(self, system, callback, kind):
        name = getattr(callback, "__name__", repr(callback))

        def timed(context, *args):
            solves = self.solves
            start = time.perf_counter()
            result = callback(context, *args)
            seconds = time.perf_counter() - start
            self.calls.append(Call(system, name, kind, context.get_time(), seconds, self.solves - solves))
            return result
        return timed

    def summary(self, systems, period):
        """The figures of (3) for the callbacks of ``systems`` (the controller's), ticks of ``period`` s."""
        mine = {id(s) for s in systems}
        per_tick = {}  # tick -> s of its periodic callbacks, planning events left out
        by_system = {}
        planning = {name: {"events": 0, "total_s": 0.0, "max_ms": 0.0, "at_initialization": 0}
                    for name in PLANNING_SYSTEMS}
        initialization = 0.0
        elsewhere = 0  # solver calls in callbacks that are not planning events
        for call in self.calls:
            if id(call.system) not in mine:
                continue
            cls = type(call.system).__name__
            s = by_system.setdefault(f"{call.system.get_name()} ({cls})",
                                     {"callbacks": [], "calls": 0, "total_s": 0.0, "max_ms": 0.0})
            if call.callback not in s["callbacks"]:
                s["callbacks"].append(call.callback)
            if call.solves and cls in PLANNING_SYSTEMS:
                p = planning[cls]
                p["events"] += 1
                p["total_s"] += call.seconds
                p["max_ms"] = max(p["max_ms"], call.seconds * 1e3)
                p["at_initialization"] += call.kind == "initialization"
                continue
            elsewhere += call.solves
            if call.kind == "initialization":
                initialization += call.seconds
                continue
            tick = round(call.time / period)
            per_tick[tick] = per_tick.get(tick, 0.0) + call.seconds
            s["calls"] += 1
            s["total_s"] += call.seconds
            s["max_ms"] = max(s["max_ms"], call.seconds * 1e3)
        ticks = np.array(list(per_tick.values())) if per_tick else np.full(1, np.nan)
        for s in by_system.values():
            s["per_tick_ms"] = s["total_s"] / ticks.size * 1e3
        return {"ticks": len(per_tick), "mean_ms": float(ticks.mean()) * 1e3,
                "p50_ms": float(np.percentile(ticks, 50)) * 1e3, "p99_ms": float(np.percentile(ticks, 99)) * 1e3,
                "max_ms": float(ticks.max()) * 1e3, "periodic_total_s": float(np.nansum(ticks)),
                "initialization_s": initialization,
                "planning_events": sum(p["events"] for p in planning.values()),
                "planning_total_s": sum(p["total_s"] for p in planning.values()),
                "planning_max_ms": max(p["max_ms"] for p in planning.values()),
                "planning_at_initialization": sum(p["at_initialization"] for p in planning.values()),
                "planning_by_system": planning, "solver_calls_elsewhere": elsewhere, "by_system": by_system}


def bench_ticks(scenario):
    """The task with the controller's callbacks timed (CallbackTimer), and how it ran."""
    with CallbackTimer() as timer:
        task, controller = run_task(scenario)
        figures = timer.summary(controller.systems, scenario.controller.control_period)
    figures["task"] = task
    callbacks = figures["periodic_total_s"] + figures["planning_total_s"] + figures["initialization_s"]
    figures["controller_share_of_wall"] = callbacks / task["wall_s"]
    return figures


# ----------------------------------------------------------------------------------

def run(quick, seed):
    """The sim suite: prints its steps and table; returns its record (see benchmarks/_common.py)."""
    del seed  # the task is deterministic (no perception noise in the default scenario)
    sizes = QUICK if quick else FULL
    targets = ", ".join(sizes["targets"]) or "every grape target of the row"
    print(f"setup:   task of agriq sim on {targets}; (1) scenario {sizes['cli_scenario']}; (2) and (3) the "
          f"default scenario with its station set")
    step = Steps()
    f = {}
    step(f"(1) agriq sim, scenario {sizes['cli_scenario']}, in a subprocess (with its replay)")
    f["cli"] = bench_cli(sizes, replay=True)
    step("(1) the same with --no_replay")
    f["cli_no_replay"] = bench_cli(sizes, replay=False)
    step("(2) the task in this process, kinematic station")
    f["kinematic"], _ = run_task(task_scenario(sizes, "kinematic"))
    step("(2) the task in this process, dynamic station"
         + ("" if sizes["dynamic_duration_s"] is None else f" (first {sizes['dynamic_duration_s']:g} s)"))
    f["dynamic"], _ = run_task(task_scenario(sizes, "dynamic", sizes["dynamic_duration_s"]))
    step(f"(2) the dynamic station alone, inputs at zero, {sizes['station_alone_s']:g} s")
    f["station_alone"] = bench_station_alone(task_scenario(sizes, "dynamic"), sizes["station_alone_s"])
    step("(3) the task on the kinematic station, the controller's callbacks timed")
    f["ticks"] = bench_ticks(task_scenario(sizes, "kinematic"))
    total, other_total = step.done()

    # ------------------------------------------------------------------------------
    c, cn, k, d, alone, t = f["cli"], f["cli_no_replay"], f["kinematic"], f["dynamic"], f["station_alone"], f["ticks"]
    full = not quick

    def cli_notes(run):
        if "loop_s" not in run:
            return f"exit {run['returncode']}, no report; {run['stderr_tail'][-200:]!r}"
        return (f"exit {run['returncode']}; loop {run['loop_s']:.1f} s for {run['simulated_s']:.1f} s simulated "
                f"(RTF {run['simulated_s'] / run['loop_s']:.2f}), the rest (start, imports, build"
                f"{', replay' if run['replay_bytes'] else ''}, report) {run['rest_s']:.1f} s; "
                f"reached {run['reached']}/{run['targets']}{'' if run['finished'] else ', NOT finished'}")

    cli_ok = c["returncode"] == 0 and c["seconds"] <= TARGET_SIM_S
    dyn_over_kin = d["wall_per_simulated_s"] / k["wall_per_simulated_s"]
    task_over_alone = d["wall_per_simulated_s"] / alone["wall_per_simulated_s"]
    rows = [("1", f"agriq sim, scenario {sizes['cli_scenario']}: wall time", f"{c['seconds']:.1f} s",
             f"<= {TARGET_SIM_S:g} s" + ("" if full else " (Default)"), verdict(cli_ok) if full else "n/a",
             f"{c['seconds'] / TARGET_SIM_S:.2f}x target; " + cli_notes(c))]
    replay_cost = c["seconds"] - cn["seconds"]
    rows.append(("1", "  the same, --no_replay", f"{cn['seconds']:.1f} s", "-", "-",
                 f"the replay costs {replay_cost:+.1f} s ({replay_cost / c['seconds']:+.0%} of the run)"
                 + (f", replay.html {c['replay_bytes'] / 1e6:.1f} MB" if c["replay_bytes"] else "")
                 + "; " + cli_notes(cn)))
    for name, r in (("kinematic", k), ("dynamic", d)):
        rows.append(("2", f"real-time factor, {name} station", f"{r['real_time_factor']:.2f}x", "-", "-",
                     f"{r['simulated_s']:.1f} s simulated in {r['wall_s']:.2f} s (build {r['build_s']:.2f} s); "
                     f"{r['wall_per_simulated_s'] * 1e3:.1f} ms of wall per simulated s; reached "
                     f"{r['reached']}/{r['targets']}" + ("" if r["finished"] else ", not finished")
                     + ("" if name == "kinematic" else f"; dynamic/kinematic (wall per simulated s) = "
                                                         f"{dyn_over_kin:.2f}x")))
    rows.append(("2", "  baseline: dynamic station alone, inputs at zero", f"{alone['real_time_factor']:.2f}x",
                 "-", "-", f"{alone['simulated_s']:.1f} s simulated in {alone['wall_s']:.2f} s, no controller, "
                           f"robot standing still; dynamic task / station alone = {task_over_alone:.2f}x"))
    rows.append(("3", "controller per 10 ms tick, planning excluded, mean", f"{t['mean_ms']:.3f} ms",
                 f"<= {TARGET_TICK_MS:g} ms", verdict(t["mean_ms"] <= TARGET_TICK_MS),
                 f"p50 {t['p50_ms']:.3f} ms, p99 {t['p99_ms']:.3f} ms, max {t['max_ms']:.3f} ms over {t['ticks']} "
                 f"ticks; kinematic task; {t['mean_ms'] / TARGET_TICK_MS:.2f}x target"))
    for key, s in sorted(t["by_system"].items(), key=lambda kv: -kv[1]["total_s"]):
        rows.append(("3", f"  {key}", f"{s['per_tick_ms']:.3f} ms/tick", "-", "-",
                     f"{'/'.join(s['callbacks'])}: {s['calls']} periodic calls, max {s['max_ms']:.3f} ms"))
    rows.append(("3", "planning events (solves), apart", f"{t['planning_events']} in {t['planning_total_s']:.2f} s",
                 "-", "-", f"max {t['planning_max_ms']:.1f} ms; "
                 + ", ".join(f"{name} {p['events']} ({p['total_s']:.2f} s, max {p['max_ms']:.1f} ms)"
                             for name, p in t["planning_by_system"].items())
                 + f"; {t['planning_at_initialization']} at initialization; solver calls in other callbacks "
                   f"{t['solver_calls_elsewhere']}"))
    rows.append(("3", "  controller callbacks / wall of that run", f"{t['controller_share_of_wall']:.0%}", "-", "-",
                 f"all its callbacks (planning included) against {t['task']['wall_s']:.2f} s of wall; that run / "
                 f"the uninstrumented one of (2) = {t['task']['wall_s'] / k['wall_s']:.2f}x (timing overhead "
                 f"and noise)"))
    print()
    print(format_table(rows))
    print()
    checks = {"agriq_sim_wall": cli_ok, "controller_tick_mean": t["mean_ms"] <= TARGET_TICK_MS}
    if not full:
        del checks["agriq_sim_wall"]
    print(f"targets: {sum(checks.values())}/{len(checks)} met: "
          + ", ".join(f"{k} {verdict(v)}" for k, v in checks.items()))
    if not full:
        print(f"NOTE: sizes below the required minimums (targets {sizes['targets']}, scenario "
              f"{sizes['cli_scenario']} for (1), dynamic task cut at {sizes['dynamic_duration_s']:g} s): smoke run "
              f"only, not a measurement.")
    if t["planning_events"] == 0 and k["targets"]:
        print("WARNING: no planning event seen: the solvers the suite counts (SOLVERS) may have been renamed.")
    print(f"total run time {total:.1f} s; other processes used {other_total:.2f} of {os.cpu_count()} cores "
          f"on average meanwhile (max over steps {step.max_other():.2f})")

    at = "" if full else " (smoke size: n/a)"
    summary = [
        summary_row(f"(1) agriq sim, scenario {sizes['cli_scenario']}, wall time", f"{c['seconds']:.1f} s",
                    f"<= {TARGET_SIM_S:g} s" + at, verdict(cli_ok) if full else "n/a",
                    f"{c['seconds'] / TARGET_SIM_S:.2f}x target; --no_replay {cn['seconds']:.1f} s"),
        summary_row("(2) real-time factor, dynamic station", f"{d['real_time_factor']:.2f}x", "-", "n/a",
                    f"dynamic/kinematic = {dyn_over_kin:.2f}x (kinematic RTF {k['real_time_factor']:.1f}x); "
                    f"task/station alone = {task_over_alone:.2f}x"),
        summary_row("(3) controller per 10 ms tick, planning excluded, mean", f"{t['mean_ms']:.3f} ms",
                    f"<= {TARGET_TICK_MS:g} ms", verdict(checks["controller_tick_mean"]),
                    f"p99 {t['p99_ms']:.3f} ms; planning events {t['planning_events']}, "
                    f"{t['planning_total_s']:.2f} s, max {t['planning_max_ms']:.1f} ms")]
    return {"sizes": sizes, "total_seconds": total,
            "setup": {"check_step_s": CHECK_STEP, "planning_systems": PLANNING_SYSTEMS,
                      "solvers": [f"{module}.{path}" for module, path in SOLVERS]},
            "targets": {"agriq_sim_s": TARGET_SIM_S, "controller_tick_ms": TARGET_TICK_MS},
            "checks": checks, "figures": f, "summary": summary,
            "other_processes_cores": {"mean": other_total, "by_step": step.log}}


SUITE = Suite("sim", "Simulation benchmark",
              ("agriq_drake", "diagrams/scenarios.yaml", "models/agriq.sdf", "models/agriq_parameters.yaml",
               "models/jaco2_arm.sdf", "models/vineyard.yaml", "models/vineyard_row.sdf"), run)


def main(argv=None):
    return _common.main(__doc__.split("\n\n")[0], [SUITE], argv, script="benchmarks/sim.py")


if __name__ == "__main__":
    sys.exit(main())
