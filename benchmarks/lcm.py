"""LCM benchmark: the controller's latency on the bus in real time, and the emulator's real-time margin.

Measures, on the task of ``agriq deploy`` (every grape target of
the row) against the hardware emulator:

(0) the machine's own interruptions: one thread that never sleeps reads the clock
    for ``gaps_s`` s; every gap between readings over 0.5 ms is time it did not run
    (another task, or the hypervisor taking the virtual CPU). No process of this
    machine can answer faster than such a gap lets it: a floor under (1).
(1) in real time over ``udpm://``, inside a network namespace the suite makes
    (``unshare -n``, ``ip link set lo up``, ``ip route add 224.0.0.0/4 dev lo``: root
    only; without it this part is skipped and said so), three processes on one bus:
    the real ``agriq emulate --scenario_name KinematicEmulator``, ``agriq deploy``'s
    run (agriq_drake.runtime.deploy.run_on_robot on deploy's arguments, timed through
    its arguments: a Simulator monitor, an observer of the status loop, a subscription
    that stamps when the controller takes each status in; and the sim suite's
    CallbackTimer), and an echo process (the baseline), plus a
    listener in a fourth that stamps the arrival of every message with the kernel's
    receive time of its datagram (SO_TIMESTAMPNS on a plain multicast socket:
    _common.KernelStampedListener), moved to time.perf_counter's clock (CLOCK_MONOTONIC: one
    clock for every process of the machine), so that the listener's own scheduling
    is in no latency (its lag from that stamp to its read is reported apart).
    The timers run inside deploy and their cost is in its figures (one Python call
    per Simulator step, one per status taken in, two perf_counter calls around every
    callback). Over ``realtime_s`` s of the controller's clock after ``warmup_s`` s:

    - raw latency, as this suite was asked to define it: each command's arrival
      minus the arrival of the latest status before it, for the arm
      (KINOVA_JACO_STATUS -> KINOVA_JACO_COMMAND) and the base (AGRIQ_BASE_STATUS ->
      AGRIQ_BASE_COMMAND): p50, p99; target p99 <= 5 ms. Deploy's default loop
      (agriq_drake.runtime.status_loop.StatusDrivenLoop) runs a tick when a status arrives, so this
      is mostly the time deploy takes from a status to the command it makes.
    - causal latency, the same target read as cause to effect: each status's arrival
      minus the arrival of the first command computed from it. Deploy takes a
      status in while its Diagram is at tick t (the end of the monitor's last step
      before the take-in) and publishes the commands of tick t right away (deploy records the
      utime of each, which is in its status's clock); a status first reaches the command of
      tick t + d h, ``d`` the pipeline depth
      measured in (1b) with deploy's own loop (0: the one published right after).
    - the controller process's work: the status -> command path, wall and CPU time
      of deploy's main thread from the loop's wake-up (its poll returning) to the
      end of its publish (told by StatusDrivenLoop.wait and .publish to the loop's
      observer); the CPU of the whole tick (path and updates, time.thread_time at
      each Simulator step, from the monitor); of it, the controller's own callbacks
      (CallbackTimer, planning events apart, as in the sim suite); and the publish lateness, the
      wall time from the tick's scheduled instant (the schedule's origin plus t;
      the origin is the median over the run of each tick's wake-up minus its t) to
      the publish: how far the loop drifts from a steady 100 Hz.
    - command period: intervals between consecutive command arrivals, p50/p99, and
      their distance from 10 ms.
    - baseline in the same run: the echo process subscribes to both statuses and, in
      the handler, decodes each one, builds a command and publishes it with the
      status's utime on KINOVA_JACO_COMMAND_ECHO / AGRIQ_BASE_COMMAND_ECHO (no one
      else reads those): status arrival -> echo arrival at the listener is the bus's
      transport plus one Python process's receive, decode, encode and publish. Ratios
      controller / echo.
    - (1) runs twice (once with ``--quick``): deploy as it is, then ``deploy
      --realtime`` (SCHED_FIFO, memory locked, the CPU-latency PM QoS request; what it read
      back is in the row). For each, status -> command (causal
      where the depth is known, else raw) against that run's echo: p50 at most the
      echo's p50 + 1 ms and p99 at most the echo's p99 + 3 ms (issue 17, C13); and deploy's
      main-thread CPU at p50: at most 2 ms per tick, at most 1 ms on the status -> command
      path (issue 17, C14).
(1b) the pipeline depth ``d`` of each device, in this process, on ``memq://``
    (no real time), driven as deploy drives it: the controller and the hardware
    station on one bus, stepped by deploy's StatusDrivenLoop (wait, take the
    statuses in, publish, advance one tick), the kinematic emulator on a second bus in
    a Simulator of its own, the two stepped in turn and every message relayed in
    the handler. One status is perturbed at a probe time (arm: every joint +1e-3
    rad; base: wheel speeds +0.01 rad/s, articulation and pitch +1e-3 rad); the
    controller's time t when it took that status in is stamped; the first command
    whose bytes differ from the unperturbed run is the first one computed from
    it: stamped t + d h. A base probe is tried at several times, as the base's
    commands follow its status only while a loop is closed and not saturated
    (not during an open-loop ramp).
(2) the emulator's real-time margin: the largest real-time factor it reaches, not
    throttled (a Simulator with no target rate), driven on ``memq://`` by the task's
    own command stream: the commands of ``margin_s`` s of the task, recorded from a
    lock-stepped run of controller, hardware station and kinematic emulator
    (MakeLcmSimulation), replayed stamp by stamp to MakeEmulator of the kinematic and
    of the dynamic station (open loop: the dynamic robot does not quite follow the
    kinematic one). Margin = simulated time / wall time of AdvanceTo (Initialize
    not timed, the first steps are); PASS if > 1. Baselines in
    the same run: the same station without LCM or drivers, driven by the same
    commands from a vector source (emulator / station = what the drivers cost), and
    the replayer alone on the bus (its own cost, included in the margin).

and prints one table with each figure, its target, pass/fail and ratios, the machine and
the code state (commit, uncommitted changes, hash of the sources measured). ``--quick``
runs every part at smoke sizes and judges no target.

    python benchmarks/run.py --suite lcm          # this suite (``python benchmarks/run.py``: all five)
    python benchmarks/lcm.py                      # the same, standalone (about 3 min; root for (1))
    python benchmarks/lcm.py --quick              # smoke run: (1) for 1.5 s if root, (2) for 0.5 s
    python benchmarks/lcm.py --json out.json
"""

import functools
import gc
import importlib
import json
import math
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def _import_lcm_package():
    """This file is benchmarks/lcm.py: with benchmarks/ on sys.path, ``import lcm`` in the code measured
    (agriq_drake.base_bridge) would find it instead of the LCM package. Import the package first, so
    that sys.modules holds it."""
    if getattr(sys.modules.get("lcm"), "__file__", None) == os.path.abspath(__file__):
        del sys.modules["lcm"]  # imported as ``import lcm``: hand the importer the package instead
    saved = sys.path[:]
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != HERE]
    try:
        importlib.import_module("lcm")  # the package, for sys.modules
    except ImportError:
        pass
    finally:
        sys.path[:] = saved


_import_lcm_package()

import _common  # noqa: E402  (benchmarks/_common.py)
from _common import ROOT, Steps, Suite, format_table, summary_row, verdict  # noqa: E402

# The controller, its stations and the LCM systems are being changed while this suite
# is written: it imports them where it uses them, so that a change that breaks it
# breaks only it, not benchmarks/run.py's other suites.

TARGET_LATENCY_MS = 5.0
TARGET_MARGIN = 1.0
# Channels only the echo process publishes (the emulator does not read them).
ARM_ECHO = "KINOVA_JACO_COMMAND_ECHO"
BASE_ECHO = "AGRIQ_BASE_COMMAND_ECHO"
# (1b): ticks after a probe within which a command must change for the depth to count.
MAX_DEPTH = 10
ARM_PERTURBATION = 1e-3  # rad, every joint
BASE_PERTURBATION = (0.01, 1e-3)  # rad/s on both wheel speeds; rad on articulation and pitch
ROLE = "--_role"  # hidden argument: this file as one of the suite's own child processes
CALLBACK_TIMER_ENV = "AGRIQ_LCM_CALLBACK_TIMER"  # "0": deploy runs without the CallbackTimer
STARTUP_TIMEOUT_S = 120.0

# realtime_s: the controller's run in (1) (deploy --duration); warmup_s: its first
# seconds, left out (initialization, and the Simulator catching up after it);
# publishes: with it, deploy stops (as on Ctrl-C) once it has published that many ticks after
# warmup_s, realtime_s then only its bound: a smoke run that holds commands to measure however
# slowly a busy machine runs it (a starved deploy catches up on the wall clock, its ticks
# unpublished, and 1.5 s of its clock could hold none);
# arm_probes_s / base_probes_s: times tried in (1b); margin_s: simulated time of (2).
FULL = dict(realtime_s=60.0, warmup_s=0.5, arm_probes_s=(1.0,), base_probes_s=(1.0, 1.5, 2.0, 2.5, 3.0),
            margin_s=60.0, gaps_s=10.0)
QUICK = dict(realtime_s=60.0, publishes=100, warmup_s=0.3, arm_probes_s=(0.3,), base_probes_s=(1.8,), margin_s=0.5,
             gaps_s=0.5)
STOP_AFTER_ENV = "AGRIQ_LCM_STOP_AFTER"  # "N@T": deploy stops once it has published N ticks after T s
# Issue 17 C13: status -> command p50 at most the echo's p50 plus this, p99 the echo's p99 plus that (ms).
ECHO_MARGIN_P50_MS, ECHO_MARGIN_P99_MS = 1.0, 3.0
# Issue 17 C14: deploy's main-thread CPU per tick, and on its status -> command path, p50 at most (ms).
TICK_CPU_P50_MS, PATH_CPU_P50_MS = 2.0, 1.0
# (0): a clock reading later than the one before by more than this is a gap (the thread did not run).
GAP_S = 5e-4


def hardware_scenario(name="Default", *, lcm_url=None, inline=False, station=None):
    """A scenario of diagrams/hardware.yaml (the one deploy and emulate read): on the bus ``lcm_url``, with
    planning in the control tick (``inline``), on the simulated ``station`` ("dynamic" or "kinematic")."""
    from agriq_drake.deploy_command import hardware_scenario_file
    from agriq_drake.scenario import Dynamic, Inline, Kinematic, load_scenario

    fields = {} if lcm_url is None else {"lcm_buses": {"default": {"lcm_url": lcm_url}}}
    scenario = load_scenario(hardware_scenario_file(), scenario_name=name, scenario_text=json.dumps(fields))
    if inline:
        scenario.controller.planning = Inline()
    if station is not None:
        scenario.station = {"dynamic": Dynamic, "kinematic": Kinematic}[station]()
    return scenario


def task_poses():
    """The grape poses of every target of the row (deploy's targets when the scenario names none)."""
    from agriq_drake.stations.perception import vineyard_grasp_poses

    return list(vineyard_grasp_poses()[1])


def _stamp(log, data):
    """LCM handler: the arrival time and the message's utime (every type here starts with int64 utime)."""
    log.append((time.perf_counter(), struct.unpack_from(">q", data, 8)[0]))


def _utime(data):
    return struct.unpack_from(">q", data, 8)[0]


def _percentiles(values, scale=1e3):
    """p50, p99, min, max and count of ``values`` (s), in ms."""
    values = np.asarray(values, dtype=float) * scale
    if values.size == 0:
        return {"n": 0, "p50": math.nan, "p99": math.nan, "min": math.nan, "max": math.nan, "mean": math.nan}
    return {"n": int(values.size), "p50": float(np.percentile(values, 50)), "p99": float(np.percentile(values, 99)),
            "min": float(values.min()), "max": float(values.max()), "mean": float(values.mean())}


# ----------------------------------------------------------------------------------
# (0) The machine: how long a thread that never sleeps goes without running.

def bench_clock_gaps(seconds):
    """One thread reads time.perf_counter in a loop for ``seconds`` s and keeps every gap between two
    readings longer than GAP_S: time in which it did not run although it never blocked (the kernel gave
    the core to another task, or the hypervisor took the virtual CPU). Counts per second of gaps over
    1, 5 and 10 ms, the longest, and the share of the time inside gaps over 5 ms."""
    gaps = []
    last = time.perf_counter()
    end = last + seconds
    while last < end:
        now = time.perf_counter()
        if now - last > GAP_S:
            gaps.append(now - last)
        last = now
    gaps = np.asarray(gaps, dtype=float)
    return {"seconds": seconds, "max_ms": float(gaps.max() * 1e3) if gaps.size else 0.0,
            **{f"over_{ms}ms_per_s": float((gaps > ms / 1e3).sum() / seconds) for ms in (1, 5, 10)},
            "share_in_gaps_over_5ms": float(gaps[gaps > 5e-3].sum() / seconds)}


# ----------------------------------------------------------------------------------
# (1) The child processes: the namespace's first process (listener), deploy, echo.

def _netns_main(config_json):
    """In the new network namespace: route multicast on lo, start emulate, echo and deploy, listen."""
    from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS

    config = json.loads(config_json)
    folder = Path(config["folder"])
    record = {"returncodes": {}, "logs": {}}

    def finish(**more):
        record.update(more)
        (folder / "netns.json").write_text(json.dumps(record))
        return 0 if "error" not in record else 1

    for command in (["ip", "link", "set", "lo", "up"], ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"]):
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode:
            return finish(error=f"{' '.join(command)}: exit {done.returncode}: {done.stderr.strip()}")
    url = config["url"]
    channels = (KINOVA_JACO_STATUS, KINOVA_JACO_COMMAND, AGRIQ_BASE_STATUS, AGRIQ_BASE_COMMAND, ARM_ECHO, BASE_ECHO)
    listener = _common.KernelStampedListener(url, channels)
    arrivals, pump = listener.arrivals, listener.pump

    text = json.dumps({"lcm_buses": {"default": {"lcm_url": url}}})
    here = os.path.abspath(__file__)
    commands = {
        "emulate": [sys.executable, "-m", "agriq_drake.cli", "emulate", "--scenario_name", "KinematicEmulator",
                    "--scenario_text", text, "--duration", str(config["duration"] + 2 * STARTUP_TIMEOUT_S)],
        "echo": [sys.executable, here, ROLE, "echo", url, str(config["duration"] + 2 * STARTUP_TIMEOUT_S)],
        "deploy": [sys.executable, here, ROLE, "deploy", str(folder / "deploy.json"), "--", "deploy",
                   "--scenario_text", text, "--duration", str(config["duration"]), *config.get("deploy_args", [])],
    }
    processes = {}

    environments = {"deploy": {**os.environ, STOP_AFTER_ENV: config["stop_after"]}} if config.get("stop_after") else {}

    def start(name):
        log = open(folder / f"{name}.log", "w")
        processes[name] = subprocess.Popen(commands[name], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                           env=environments.get(name))
        log.close()

    error = None
    try:
        start("emulate")
        if not pump(lambda: arrivals[KINOVA_JACO_STATUS] and arrivals[AGRIQ_BASE_STATUS], STARTUP_TIMEOUT_S):
            error = "no status from agriq emulate"
        else:
            start("echo")
            if not pump(lambda: arrivals[ARM_ECHO], STARTUP_TIMEOUT_S):
                error = "no echo from the echo process"
            else:
                start("deploy")
                pump(lambda: processes["deploy"].poll() is not None, config["duration"] + 2 * STARTUP_TIMEOUT_S)
                pump(lambda: False, 0.3)  # deploy's last commands and stops
    finally:
        for name, process in processes.items():
            record["returncodes"][name] = _common.interrupt(process)
            text = (folder / f"{name}.log").read_text()
            record["logs"][name] = text[-3000:]
            if name == "deploy":  # what deploy --realtime read back, or why not
                record["realtime_said"] = "; ".join(line.split("real-time: ", 1)[1] for line in text.splitlines()
                                                    if "real-time: " in line)
    stamps = {"kernel_stamps": listener.kernel_stamps, "listener_delay": _percentiles(listener.delays)}
    if error is not None:
        return finish(error=error, arrivals=arrivals, **stamps)
    deploy = folder / "deploy.json"
    return finish(arrivals=arrivals, deploy=json.loads(deploy.read_text()) if deploy.exists() else None, **stamps)


def _deploy_main(out, *argv):
    """``agriq deploy``'s run on its own arguments (agriq_drake.runtime.deploy.run_on_robot, on a bus
    this function makes), timed through run_on_robot's seams: a Simulator monitor and the controller's
    handles (``on_built``), the status loop's wake-ups and publishes (``loop_observer``), and a
    subscription on the bus that stamps when the controller takes each status in."""
    import argparse

    from pydrake.systems.framework import EventStatus

    import sim  # benchmarks/sim.py: CallbackTimer, PLANNING_SYSTEMS

    argv = list(argv[1:] if argv[:1] == ("--",) else argv)
    # before agriq_drake is imported: nothing can take the LeafSystem.Declare*Event methods before the
    # timer wraps them (a module that keeps a reference to one would escape it). CALLBACK_TIMER_ENV=0
    # leaves the timer out.
    timer = sim.CallbackTimer().__enter__() if os.environ.get(CALLBACK_TIMER_ENV, "1") != "0" else None
    from pydrake.lcm import DrakeLcm

    from agriq_drake import deploy_command
    from agriq_drake.lcmtypes import AGRIQ_BASE_STATUS, KINOVA_JACO_STATUS
    from agriq_drake.runtime.deploy import run_on_robot
    from agriq_drake.runtime.status_loop import LoopObserver
    from agriq_drake.scenario import load_scenario, load_scenario_files

    parser = argparse.ArgumentParser(prog="agriq")
    deploy_command.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    if args.command != "deploy":
        raise ValueError(f"expected the arguments of agriq deploy, received {argv}")
    scenario = load_scenario(args.scenario_file or deploy_command.hardware_scenario_file(),
                             scenario_name=args.scenario_name, scenario_text=args.scenario_text)
    if args.realtime:  # as agriq deploy --realtime does
        scenario.station.realtime.enabled = True
    steps, controls, publishes, woke = [], [], [], [None, None]
    count, _, after = os.environ.get(STOP_AFTER_ENV, "").partition("@")
    stop_after = (int(count), float(after)) if count else None
    # channel -> [(controller time, us; utime of the command published then)]: the commands carry
    # their status's clock (docs/lcm_contract.md section 1), the analysis labels them by tick
    command_times = {}
    takein = {KINOVA_JACO_STATUS: [], AGRIQ_BASE_STATUS: []}
    lcm = DrakeLcm(scenario.lcm_url())
    for channel, log in takein.items():  # first on the bus: called from the poll before the station's queues hear
        lcm.Subscribe(channel, functools.partial(_stamp, log))

    def monitor(context):  # called at the end of every step, right after its publishes
        steps.append((context.get_time(), time.perf_counter(), time.thread_time()))
        return EventStatus.DidNothing()

    def built(control, simulator):
        controls.append(control)
        simulator.set_monitor(monitor)

    class Observer(LoopObserver):
        def woke(self, arrived):  # the loop's wake-up: when its poll returned
            woke[:] = time.perf_counter(), time.thread_time()

        def published(self, time_):  # (context time, wake-up wall and CPU, after-publish wall and CPU)
            publishes.append((time_, woke[0], woke[1], time.perf_counter(), time.thread_time()))
            for publisher in controls[0].station.command_publishers:  # the utime each has just sent
                if publisher.last_utime is not None:
                    command_times.setdefault(publisher.channel, []).append((round(time_ * 1e6), publisher.last_utime))
            if stop_after is not None and sum(t >= stop_after[1] for t, *_ in publishes) >= stop_after[0]:
                raise KeyboardInterrupt("enough ticks published")  # deploy's own stop path, as on Ctrl-C

    try:
        code = run_on_robot(scenario, lcm, files=load_scenario_files(scenario), loop=args.loop,
                            duration=args.duration, realtime_rate=args.realtime_rate, on_built=built,
                            loop_observer=Observer())
    finally:
        if timer is not None:
            timer.__exit__(None, None, None)
    record = {"returncode": code, "steps": steps, "takein": takein, "publishes": publishes,
              "command_times": command_times}
    if controls and timer is not None:
        period = scenario.controller.control_period
        controller = controls[0].controller
        systems = controller.systems
        record["callbacks"] = timer.summary(systems, period)
        record["callbacks"]["systems_timed"] = len(record["callbacks"]["by_system"])
        record["callbacks"]["systems"] = len(systems)
        # diagrams/hardware.yaml's Default plans in a worker process: no planning event in the loop
        record["callbacks"]["planning_background"] = bool(controller.planning.background)
        mine = {id(s) for s in systems}
        record["planning_ticks"] = sorted({round(c.time / period) for c in timer.calls
                                           if id(c.system) in mine and c.solves
                                           and type(c.system).__name__ in sim.PLANNING_SYSTEMS})
    Path(out).write_text(json.dumps(record))
    return code


def _echo_main(url, duration):
    """The baseline: every status answered at once by a command on the echo channels, with its utime."""
    from drake import lcmt_jaco_command, lcmt_jaco_status
    from pydrake.lcm import DrakeLcm

    from agriq_drake.lcmtypes import (AGRIQ_BASE_STATUS, KINOVA_JACO_STATUS, lcmt_agriq_base_command,
                                      lcmt_agriq_base_status)

    lcm = DrakeLcm(url)

    def arm(data):
        status = lcmt_jaco_status.decode(data)
        command = lcmt_jaco_command()
        command.utime, command.num_joints, command.num_fingers = status.utime, status.num_joints, status.num_fingers
        command.joint_position = list(status.joint_position)
        command.joint_velocity = [0.0] * status.num_joints
        command.finger_position = list(status.finger_position)
        command.finger_velocity = [0.0] * status.num_fingers
        lcm.Publish(ARM_ECHO, command.encode())

    def base(data):
        status = lcmt_agriq_base_status.decode(data)
        command = lcmt_agriq_base_command()
        command.utime = status.utime
        lcm.Publish(BASE_ECHO, command.encode())

    lcm.Subscribe(KINOVA_JACO_STATUS, arm)
    lcm.Subscribe(AGRIQ_BASE_STATUS, base)
    # SIGINT (the suite's stop) sets a flag that the loop reads between polls: raised as
    # KeyboardInterrupt it could land inside a subscription callback, within LCM's C code.
    stopped = []
    signal.signal(signal.SIGINT, lambda *_: stopped.append(True))
    end = time.monotonic() + float(duration)
    while not stopped and time.monotonic() < end:
        lcm.HandleSubscriptions(100)
    return 0


def _role_main(argv):
    role, *rest = argv
    return {"netns": _netns_main, "deploy": _deploy_main, "echo": _echo_main}[role](*rest)


# ----------------------------------------------------------------------------------
# (1) In real time, over udpm in a network namespace: the run and its figures.

def netns_unavailable():
    """Why (1) cannot run here (None if it can)."""
    if os.geteuid() != 0:
        return "needs root (unshare -n, ip route)"
    missing = [tool for tool in ("unshare", "ip") if shutil.which(tool) is None]
    return f"{', '.join(missing)} not found" if missing else None


def run_realtime(sizes, url):
    """Runs (1) in a new network namespace; the listener's record (see _netns_main), and the wall time."""
    with tempfile.TemporaryDirectory(prefix="agriq_lcm_benchmark_") as folder:
        stop_after = f"{sizes['publishes']}@{sizes['warmup_s']}" if sizes.get("publishes") else ""
        config = json.dumps({"folder": folder, "url": url, "duration": sizes["realtime_s"],
                             "deploy_args": list(sizes.get("deploy_args", ())), "stop_after": stop_after})
        command = ["unshare", "-n", "--", sys.executable, os.path.abspath(__file__), ROLE, "netns", config]
        start = time.perf_counter()
        try:
            done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True,
                                  timeout=sizes["realtime_s"] + 6 * STARTUP_TIMEOUT_S)
            returncode, stderr = done.returncode, done.stderr
        except subprocess.TimeoutExpired as error:
            returncode, stderr = None, f"timed out\n{error.stderr or ''}"
        seconds = time.perf_counter() - start
        path = Path(folder) / "netns.json"
        record = json.loads(path.read_text()) if path.exists() else {"error": f"exit {returncode}: {stderr[-1500:]}"}
    record["seconds"] = seconds
    return record


def _by_utime(pairs):
    """{utime: first arrival} of (arrival, utime) pairs."""
    out = {}
    for arrival, utime in pairs:
        out.setdefault(int(utime), float(arrival))
    return out


def _tick(t, period):
    return int(math.floor(t / period + 1e-6))


def step_figures(deploy, period, warmup, end):
    """Per tick of deploy's loop: CPU of the whole tick, the status-to-command path, and publish lateness.

    The loop publishes tick t's commands right after its wake-up and take-in (StatusDrivenLoop.publish,
    timed: wake-up and after-publish wall and CPU), then runs the updates at t (Simulator steps, timed
    by the monitor at each step's end)."""
    steps = np.asarray(deploy["steps"], dtype=float)
    t, cpu = steps[:, 0], steps[:, 2]
    ticks = {}  # tick k -> main-thread CPU from the end of the last step before it to the end of its steps
    for j in range(1, len(t)):
        k = _tick(t[j - 1], period)
        ticks[k] = ticks.get(k, 0.0) + cpu[j] - cpu[j - 1]
    pubs = np.asarray(deploy.get("publishes") or np.zeros((0, 5)), dtype=float).reshape(-1, 5)
    publish = {int(round(row[0] * 1e6)): float(row[3]) for row in pubs}  # utime (us) -> wall after the publish
    # The schedule's origin, wall time of t = 0: wake-up of tick k = origin + k*h when on time. The loop
    # ticks on the statuses, so its phase is the emulator's, and its clock may lead the wall clock by up
    # to LEAD_LIMIT ticks after a burst: the median of (wake-up - t) over the run, so that neither the
    # first ticks of a late start-up nor those leads set the schedule for all the others.
    origin = float(np.median(pubs[:, 1] - pubs[:, 0])) if len(pubs) else math.nan
    first, last = _tick(warmup, period), _tick(end, period)
    planning = set(deploy.get("planning_ticks", ()))
    inside = np.array([first <= _tick(row[0], period) < last for row in pubs], dtype=bool)
    window = pubs[inside] if len(pubs) else pubs
    measured = [k for k in sorted(ticks) if first <= k < last]
    cpu_tick = np.array([ticks[k] for k in measured])
    calm = np.array([k not in planning for k in measured], dtype=bool)
    late = window[:, 3] - (origin + window[:, 0])
    calm_late = np.array([_tick(row[0], period) not in planning for row in window], dtype=bool)
    return {"origin": origin, "publish": publish, "ticks": len(measured),
            "planning_ticks": int((~calm).sum()) if calm.size else 0,
            "cpu": _percentiles(cpu_tick), "cpu_without_planning": _percentiles(cpu_tick[calm] if calm.size else []),
            "path_wall": _percentiles(window[:, 3] - window[:, 1]), "path_cpu": _percentiles(window[:, 4] - window[:, 2]),
            "lateness": _percentiles(late),
            "lateness_without_planning": _percentiles(late[calm_late] if calm_late.size else []),
            "over_period": int((late > period).sum()), "over_target": int((late > TARGET_LATENCY_MS / 1e3).sum())}


def device_figures(record, status_channel, command_channel, echo_channel, depth, steps, period, warmup, end):
    """Raw and causal latency, command period and the echo baseline of one device (arm or base)."""
    arrivals = record["arrivals"]
    status = np.asarray(arrivals[status_channel], dtype=float).reshape(-1, 2)
    commands = np.asarray(arrivals[command_channel], dtype=float).reshape(-1, 2)
    # Each command labelled with deploy's tick that published it (its utime is its status's clock);
    # the stop commands after the loop, published by no tick, drop out.
    tick_of = {int(u): t for t, u in ((record.get("deploy") or {}).get("command_times") or {}).get(command_channel, [])}
    commands = np.array([(a, tick_of[int(u)]) for a, u in commands if int(u) in tick_of], dtype=float).reshape(-1, 2)
    lo, hi = round(warmup * 1e6), round(end * 1e6)
    window = commands[(commands[:, 1] >= lo) & (commands[:, 1] <= hi)]
    out = {"commands": int(window.shape[0]), "statuses": int(status.shape[0])}
    if window.shape[0] < 2 or status.shape[0] == 0:
        return out
    # raw: command arrival - arrival of the latest status before it
    latest = np.searchsorted(status[:, 0], window[:, 0]) - 1
    ok = latest >= 0
    out["raw"] = _percentiles(window[ok, 0] - status[latest[ok], 0])
    # command period at the listener
    intervals = np.diff(np.sort(window[:, 0]))
    out["interval"] = _percentiles(intervals)
    out["interval"]["p1"] = float(np.percentile(intervals, 1) * 1e3)
    out["interval_jitter"] = _percentiles(np.abs(intervals - period))
    command_at = _by_utime(commands)
    status_at = _by_utime(status)
    # causal: status arrival -> arrival of the command of tick k*h + d*h, k the controller's tick at its take-in
    deploy = record.get("deploy") or {}
    if depth is not None and deploy.get("takein"):
        step_t = np.asarray(deploy["steps"], dtype=float)
        takein = np.asarray(deploy["takein"][status_channel], dtype=float).reshape(-1, 2)
        j = np.searchsorted(step_t[:, 1], takein[:, 0])  # the step during which the status was taken in
        causal, waits, in_process = [], [], []
        for (taken, utime), index in zip(takein, j):
            if not 1 <= index < len(step_t) or int(utime) not in status_at:
                continue
            label = int(round((_tick(step_t[index - 1, 0], period) + depth) * period * 1e6))
            if not lo <= label <= hi or label not in command_at:
                continue
            arrived = status_at[int(utime)]
            causal.append(command_at[label] - arrived)
            waits.append(taken - arrived)
            if label in steps["publish"]:
                in_process.append(steps["publish"][label] - taken)
        out["causal"] = _percentiles(causal)
        out["takein_wait"] = _percentiles(waits)
        out["takein_to_publish"] = _percentiles(in_process)
    # publish (deploy's step end) -> listener arrival
    transport = [command_at[u] - w for u, w in steps["publish"].items() if lo <= u <= hi and u in command_at]
    out["transport"] = _percentiles(transport)
    # the echo baseline over the same stretch of wall time
    first, last = window[:, 0].min(), window[:, 0].max()
    echo_at = _by_utime(np.asarray(arrivals[echo_channel], dtype=float).reshape(-1, 2))
    echo = [echo_at[u] - a for u, a in status_at.items() if first <= a <= last and u in echo_at]
    out["echo"] = _percentiles(echo)
    return out


def bench_realtime(sizes, depths):
    from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS

    scenario = hardware_scenario()
    period, url = scenario.controller.control_period, scenario.lcm_url()
    record = run_realtime(sizes, url)
    out = {"url": url, "seconds": record["seconds"], "returncodes": record.get("returncodes", {}),
           "logs": {k: v[-600:] for k, v in record.get("logs", {}).items()},
           "realtime_said": record.get("realtime_said", "")}
    if "error" in record or not record.get("deploy"):
        out["error"] = record.get("error", "agriq deploy wrote no record") + (
            "" if "logs" not in record else f"; deploy log: {record['logs'].get('deploy', '')[-800:]!r}")
        return out
    deploy = record["deploy"]
    end = max(t for t, _, _ in deploy["steps"])
    warmup = sizes["warmup_s"]
    steps = step_figures(deploy, period, warmup, end)
    out["ticks"] = {k: v for k, v in steps.items() if k != "publish"}
    out["callbacks"] = {k: deploy["callbacks"][k] for k in
                        ("ticks", "mean_ms", "p50_ms", "p99_ms", "max_ms", "planning_events", "planning_total_s",
                         "planning_max_ms", "systems_timed", "systems", "planning_background")
                        if k in deploy["callbacks"]} if "callbacks" in deploy else None
    out["measured_s"] = end - warmup
    out["arm"] = device_figures(record, KINOVA_JACO_STATUS, KINOVA_JACO_COMMAND, ARM_ECHO, depths.get("arm"), steps,
                                period, warmup, end)
    out["base"] = device_figures(record, AGRIQ_BASE_STATUS, AGRIQ_BASE_COMMAND, BASE_ECHO, depths.get("base"), steps,
                                 period, warmup, end)
    # the emulator's status period at the listener, over the stretch of wall time the commands measured span
    commands = np.asarray(record["arrivals"][KINOVA_JACO_COMMAND], dtype=float).reshape(-1, 2)
    commands = commands[(commands[:, 1] >= round(warmup * 1e6)) & (commands[:, 1] <= round(end * 1e6))]
    status = np.sort(np.asarray(record["arrivals"][KINOVA_JACO_STATUS], dtype=float).reshape(-1, 2)[:, 0])
    if commands.shape[0]:
        status = status[(status >= commands[:, 0].min()) & (status <= commands[:, 0].max())]
    out["status_interval"] = _percentiles(np.diff(status))
    out["listener"] = {"kernel_stamps": record.get("kernel_stamps"), "delay": record.get("listener_delay")}
    return out


# ----------------------------------------------------------------------------------
# (1b) The pipeline depth, lock-stepped on memq.

def _relayed_run(scenario, poses, until, perturb=None):
    """Controller + hardware station on bus B, driven as ``agriq deploy`` drives them (its
    StatusDrivenLoop: wait for the statuses, take them in, publish, advance one tick), against the
    kinematic emulator on bus A in a Simulator of its own, the two stepped in turn, every message
    relayed. Returns (commands B published {channel: {utime: bytes}}, {status utime: the controller's
    context time when it was taken in}). ``perturb``: (status channel, utime, edit)."""
    from drake import lcmt_jaco_status
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.builders import LOCKSTEP_CLOCK_ORIGIN, MakeEmulator, MakeHardwareControl
    from agriq_drake.runtime.status_loop import StatusDrivenLoop
    from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, AGRIQ_PERCEPTION_REQUEST, AGRIQ_TARGET,
                                      KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS, lcmt_agriq_base_status)

    robot, controller_bus = DrakeLcm("memq://"), DrakeLcm("memq://")
    types = {KINOVA_JACO_STATUS: lcmt_jaco_status, AGRIQ_BASE_STATUS: lcmt_agriq_base_status}
    commands = {KINOVA_JACO_COMMAND: {}, AGRIQ_BASE_COMMAND: {}}
    taken_in = {}

    def relay(source, sink, channel):
        def handler(data):
            if perturb is not None and perturb[0] == channel and _utime(data) == perturb[1]:
                message = types[channel].decode(data)
                perturb[2](message)
                data = message.encode()
            sink.Publish(channel, data)
        source.Subscribe(channel, handler)

    for channel in (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS, AGRIQ_TARGET):
        relay(robot, controller_bus, channel)
    for channel in (KINOVA_JACO_COMMAND, AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST):
        relay(controller_bus, robot, channel)
    for channel, log in commands.items():
        controller_bus.Subscribe(channel, lambda data, log=log: log.setdefault(_utime(data), data))
    robot_side = DiagramBuilder()
    robot_side.AddNamedSystem("robot_lcm", LcmInterfaceSystem(robot))
    robot_side.AddNamedSystem("emulator", MakeEmulator(hardware_scenario("KinematicEmulator"), robot,
                                                       target_poses=poses,
                                                       clock_origin=LOCKSTEP_CLOCK_ORIGIN).diagram)
    emulator = Simulator(robot_side.Build())
    control = MakeHardwareControl(scenario, controller_bus, target_count=len(poses), publish_commands="forced", pump=False)
    station = control.station
    deploy = Simulator(control.diagram)
    context = deploy.get_mutable_context()
    if perturb is not None:  # stamp the take-in of the perturbed status with the controller's time
        controller_bus.Subscribe(perturb[0], lambda data: taken_in.setdefault(_utime(data), context.get_time()))
    loop = StatusDrivenLoop(deploy, controller_bus, station, scenario.controller.control_period)
    emulator.Initialize()
    deploy.Initialize()
    period = scenario.controller.control_period
    k = 0
    while context.get_time() < until - 1e-9:
        emulator.AdvanceTo(k * period)  # the robot's tick k: its statuses are published
        robot.HandleSubscriptions(0)  # ... and relayed to bus B
        loop.wait()
        loop.tick((k + 1) * period)  # the controller's tick k: its commands published on bus B, then updates
        controller_bus.HandleSubscriptions(0)  # ... and relayed to the robot before its next tick
        k += 1
    return commands, taken_in


def _perturb_arm(message):
    message.joint_position = [q + ARM_PERTURBATION for q in message.joint_position]


def _perturb_base(message):
    speed, angle = BASE_PERTURBATION
    message.left_wheel_velocity += speed
    message.right_wheel_velocity += speed
    message.articulation_angle += angle
    message.pitch_angle += angle


def bench_depth(sizes):
    """The pipeline depth of the arm and of the base (see (1b)): {"arm": d or None, "base": ..., probes}."""
    from agriq_drake.builders import LOCKSTEP_CLOCK_ORIGIN
    from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS

    # Inline planning: the probe compares two runs message by message, so a plan must arrive at the same
    # tick in both (in the background it arrives when the worker is done). The tick's own path is the
    # same in both modes.
    scenario = hardware_scenario(lcm_url="memq://", inline=True)
    period, poses = scenario.controller.control_period, task_poses()
    horizon = (MAX_DEPTH + 1) * period
    start = time.perf_counter()
    reference, _ = _relayed_run(scenario, poses, max(sizes["arm_probes_s"] + sizes["base_probes_s"]) + horizon)
    out = {"probes": []}
    for device, status, command, edit, probes in (
            ("arm", KINOVA_JACO_STATUS, KINOVA_JACO_COMMAND, _perturb_arm, sizes["arm_probes_s"]),
            ("base", AGRIQ_BASE_STATUS, AGRIQ_BASE_COMMAND, _perturb_base, sizes["base_probes_s"])):
        out[device] = None
        for t0 in probes:
            u0 = int(round((LOCKSTEP_CLOCK_ORIGIN + t0) * 1e6))  # the emulator stamps from its epoch
            perturbed, taken_in = _relayed_run(scenario, poses, t0 + horizon, (status, u0, edit))
            if u0 not in taken_in:
                out["probes"].append({"device": device, "at_s": t0, "first_change_ticks": None,
                                      "note": "no status with that utime was taken in"})
                continue
            # the controller's time when it took the status in, in the status's clock (the commands')
            t_in = int(round((LOCKSTEP_CLOCK_ORIGIN + taken_in[u0]) * 1e6))
            changed = sorted(u for u, data in perturbed[command].items()
                             if u >= t_in and reference[command].get(u) != data)
            ticks = round((changed[0] - t_in) / (period * 1e6)) if changed else None
            out["probes"].append({"device": device, "at_s": t0, "taken_in_at_s": taken_in[u0],
                                  "first_change_ticks": ticks})
            if ticks is not None and ticks <= MAX_DEPTH:
                out[device] = ticks  # the command stamped t_in + d h is the first computed from it
                break
    out["seconds"] = time.perf_counter() - start
    return out


# ----------------------------------------------------------------------------------
# (2) The emulator's real-time margin.

def record_commands(seconds):
    """The task's commands over ``seconds`` s (lock-stepped controller, hardware station and kinematic
    emulator on memq): {tick: [(channel, bytes)]}, and how fast that run went."""
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeLcmSimulation
    from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST, KINOVA_JACO_COMMAND

    scenario = hardware_scenario("KinematicEmulator", lcm_url="memq://")
    period = scenario.controller.control_period
    lcm = DrakeLcm("memq://")
    by_tick = {}
    gc.collect()
    diagram = MakeLcmSimulation(scenario, task_poses(), lcm=lcm).diagram
    simulator = Simulator(diagram)
    # Each command under the tick at which the bus delivered it (the Simulator's time: the arm's and
    # the base's utimes are their statuses' clock, the perception request's the controller's).
    for channel in (KINOVA_JACO_COMMAND, AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST):
        lcm.Subscribe(channel, lambda data, channel=channel: by_tick.setdefault(
            round(simulator.get_context().get_time() / period), []).append((channel, data)))
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(seconds)
    wall = time.perf_counter() - start
    simulated = simulator.get_context().get_time()
    return by_tick, {"simulated_s": simulated, "wall_s": wall, "real_time_factor": simulated / wall,
                     "messages": sum(len(v) for v in by_tick.values())}


def _replayer(lcm, by_tick, period):
    """A LeafSystem that publishes, every ``period`` s, the recorded messages of that tick."""
    from pydrake.systems.framework import LeafSystem

    class CommandReplayer(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

        def _publish(self, context):
            for channel, data in by_tick.get(round(context.get_time() / period), ()):
                lcm.Publish(channel, data)

    return CommandReplayer()


# The station inputs the recorded commands carry (the station's other inputs are held at zero).
COMMAND_PORTS = {"arm.position_commanded": 7, "arm.velocity_commanded": 7, "base.wheel_velocity_commanded": 2,
                 "base.pitch_rate_commanded": 1, "perception.request": 1}


def _command_source(by_tick, period, names):
    """A LeafSystem with the controller's command ports ``names``, holding each recorded tick's
    command through the next tick (as the emulator applies it: taken in after the updates of its tick)."""
    from drake import lcmt_jaco_command
    from pydrake.systems.framework import LeafSystem

    from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST, KINOVA_JACO_COMMAND,
                                      lcmt_agriq_base_command, lcmt_agriq_perception_request)

    last = max(by_tick) if by_tick else 0
    values = {name: np.zeros((last + 1, size)) for name, size in COMMAND_PORTS.items()}
    for k, messages in by_tick.items():
        for channel, data in messages:
            if channel == KINOVA_JACO_COMMAND:
                m = lcmt_jaco_command.decode(data)
                values["arm.position_commanded"][k] = m.joint_position
                values["arm.velocity_commanded"][k] = m.joint_velocity
            elif channel == AGRIQ_BASE_COMMAND:
                m = lcmt_agriq_base_command.decode(data)
                values["base.wheel_velocity_commanded"][k] = (m.left_wheel_velocity, m.right_wheel_velocity)
                values["base.pitch_rate_commanded"][k] = m.pitch_rate
            elif channel == AGRIQ_PERCEPTION_REQUEST:
                values["perception.request"][k] = lcmt_agriq_perception_request.decode(data).request

    class CommandSource(LeafSystem):
        def __init__(self):
            super().__init__()
            for name in names:
                self.DeclareVectorOutputPort(name, values[name].shape[1], functools.partial(self._calc, name),
                                             prerequisites_of_calc={self.time_ticket()})

        @staticmethod
        def _calc(name, context, output):
            k = min(max(_tick(context.get_time(), period) - 1, 0), last)
            output.SetFromVector(values[name][k])

    return CommandSource()


def _timed(diagram, seconds, fix_inputs=False):
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    if fix_inputs:
        for i in range(diagram.num_input_ports()):
            port = diagram.get_input_port(i)
            port.FixValue(context, np.zeros(port.size()))
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(seconds)
    wall = time.perf_counter() - start
    return {"simulated_s": context.get_time(), "wall_s": wall, "real_time_factor": context.get_time() / wall}


def bench_emulator(station, by_tick, seconds):
    """MakeEmulator of ``station`` on memq, driven by the recorded commands, not throttled."""
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.builders import MakeEmulator

    scenario = hardware_scenario("Emulator", station=station, lcm_url="memq://")
    gc.collect()
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    builder.AddNamedSystem("emulator", MakeEmulator(scenario, lcm, target_poses=task_poses()).diagram)
    builder.AddNamedSystem("replayer", _replayer(lcm, by_tick, scenario.controller.control_period))
    return _timed(builder.Build(), seconds)


def bench_station_alone(station, by_tick, seconds):
    """The same station (MakeStation), no LCM and no drivers, driven by the same commands."""
    from pydrake.systems.framework import DiagramBuilder

    from agriq_drake.builders import MakeStation
    from agriq_drake.stations.contract import DRIVES

    scenario = hardware_scenario("Emulator", station=station, lcm_url="memq://")
    gc.collect()
    builder = DiagramBuilder()
    system = builder.AddNamedSystem("station", MakeStation(scenario, target_poses=task_poses()))
    names = [n for n in DRIVES if system.HasInputPort(n) and n in COMMAND_PORTS]
    source = builder.AddNamedSystem("commands", _command_source(by_tick, scenario.controller.control_period, names))
    for name in names:
        builder.Connect(source.GetOutputPort(name), system.GetInputPort(name))
    for i in range(system.num_input_ports()):  # any other input (a sim-only one, say) at zero
        port = system.get_input_port(i)
        if port.get_name() not in names:
            builder.ExportInput(port, port.get_name())
    return _timed(builder.Build(), seconds, fix_inputs=True)


def bench_replayer_alone(by_tick, seconds):
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem

    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddSystem(LcmInterfaceSystem(lcm))
    builder.AddSystem(_replayer(lcm, by_tick, hardware_scenario().controller.control_period))
    return _timed(builder.Build(), seconds)


# ----------------------------------------------------------------------------------

def run(quick, seed):
    """The lcm suite: prints its steps and table; returns its record (see benchmarks/_common.py)."""
    del seed  # nothing random: the task has no perception noise, and (1) is what the clock gives
    sizes = QUICK if quick else FULL
    unavailable = netns_unavailable()
    length = (f"{sizes['publishes']} ticks published after {sizes['warmup_s']:g} s (at most {sizes['realtime_s']:g} s)"
              if sizes.get("publishes") else f"{sizes['realtime_s']:g} s")
    print("setup:   agriq deploy (Default) against agriq emulate (KinematicEmulator), every grape target; (1) "
          + (f"{length} in real time over udpm in a network namespace, the first "
             f"{sizes['warmup_s']:g} s left out" if unavailable is None else f"SKIPPED: {unavailable}")
          + f"; (2) {sizes['margin_s']:g} s of the task's commands replayed on memq")
    step = Steps()
    f = {}
    step(f"(0) a thread that only reads the clock, {sizes['gaps_s']:g} s (the machine's own gaps)")
    f["gaps"] = bench_clock_gaps(sizes["gaps_s"])
    step("(1b) pipeline depth: one status perturbed, lock-stepped on memq")
    f["depth"] = bench_depth(sizes)
    if unavailable is None:
        step(f"(1) agriq deploy + agriq emulate + echo + listener over udpm in a network namespace, "
             f"{length} in real time")
        f["realtime"] = bench_realtime(sizes, f["depth"])
        if quick:  # a smoke run runs (1) once
            f["realtime_fifo"] = {"skipped": "not in --quick"}
        else:
            step(f"(1) the same with agriq deploy --realtime (SCHED_FIFO, memory locked, PM QoS), {length}")
            f["realtime_fifo"] = bench_realtime(
                {**sizes, "deploy_args": [*sizes.get("deploy_args", ()), "--realtime"]}, f["depth"])
    else:
        f["realtime"] = f["realtime_fifo"] = {"skipped": unavailable}
    step(f"(2) the task's commands, {sizes['margin_s']:g} s, recorded lock-stepped on memq")
    by_tick, f["recording"] = record_commands(sizes["margin_s"])
    for station in ("kinematic", "dynamic"):
        step(f"(2) the {station} emulator driven by them, not throttled")
        f[f"emulator_{station}"] = bench_emulator(station, by_tick, sizes["margin_s"])
        step(f"(2) the {station} station alone (no LCM, no drivers), the same commands")
        f[f"station_{station}"] = bench_station_alone(station, by_tick, sizes["margin_s"])
    step("(2) the replayer alone on the bus")
    f["replayer"] = bench_replayer_alone(by_tick, sizes["margin_s"])
    total, other_total = step.done()

    # ------------------------------------------------------------------------------
    full = not quick
    rt, depth = f["realtime"], f["depth"]
    rows, checks = [], {}

    def ms(p, key="p99"):
        return f"{p[key]:.2f} ms"

    def spread(p):
        return f"p50 {p['p50']:.2f}, p99 {p['p99']:.2f}, min {p['min']:.2f}, max {p['max']:.2f} ms over {p['n']}"

    depth_note = {d: ("not found" if depth[d] is None else f"d = {depth[d]}") for d in ("arm", "base")}
    g = f["gaps"]
    rows.append(("0", "a thread that never sleeps: gaps over 5 ms per second", f"{g['over_5ms_per_s']:.2f}/s",
                 "-", "-", f"over 1 ms {g['over_1ms_per_s']:.2f}/s, over 10 ms {g['over_10ms_per_s']:.2f}/s, longest "
                           f"{g['max_ms']:.1f} ms; {100 * g['share_in_gaps_over_5ms']:.2f} % of the time in gaps over "
                           f"5 ms; over {g['seconds']:g} s, before (1), nothing else of the suite running"))
    ok_rt = "skipped" not in rt and "error" not in rt
    if ok_rt:
        ticks, cb = rt["ticks"], rt["callbacks"]
        raw_worst = max(rt[d]["raw"]["p99"] for d in ("arm", "base"))
        checks["latency_raw_p99"] = raw_worst <= TARGET_LATENCY_MS
        causal = [rt[d]["causal"]["p99"] for d in ("arm", "base") if "causal" in rt[d]]
        if len(causal) == 2:
            checks["latency_causal_p99"] = max(causal) <= TARGET_LATENCY_MS
        for d, name in (("arm", "arm"), ("base", "base")):
            r = rt[d]
            echo = r["echo"]
            rows.append(("1", f"raw latency, {name}: status -> next command, p99", ms(r["raw"]),
                         f"<= {TARGET_LATENCY_MS:g} ms",
                         verdict(r["raw"]["p99"] <= TARGET_LATENCY_MS) if full else "n/a",
                         f"{spread(r['raw'])} commands; raw / echo p50 = {r['raw']['p50'] / echo['p50']:.0f}x; with "
                         f"deploy's status-driven loop, mostly its processing of that status"))
        for d, name in (("arm", "arm"), ("base", "base")):
            r = rt[d]
            if "causal" not in r:
                rows.append(("1", f"causal latency, {name}", "-", f"<= {TARGET_LATENCY_MS:g} ms", "n/a",
                             f"pipeline depth {depth_note[d]} in (1b)"))
                continue
            rows.append(("1", f"causal latency, {name}: status -> first command computed from it, p99",
                         ms(r["causal"]), f"<= {TARGET_LATENCY_MS:g} ms",
                         verdict(r["causal"]["p99"] <= TARGET_LATENCY_MS) if full else "n/a",
                         f"{spread(r['causal'])} statuses; depth {depth_note[d]} (the command of the tick "
                         f"{depth[d]} ticks after the take-in's); causal / echo p50 = "
                         f"{r['causal']['p50'] / r['echo']['p50']:.0f}x"))
            rows.append(("1", f"  {name}: status waits for the controller's poll (arrival -> take-in)",
                         ms(r["takein_wait"], "p50"), "-", "-",
                         f"{spread(r['takein_wait'])}; take-in -> publish of that command in deploy: "
                         f"{spread(r['takein_to_publish'])}"))
        rows.append(("1", "deploy's status -> command path (wake-up to after its publish), wall p99",
                     ms(ticks["path_wall"]), "-", "-",
                     f"wall {spread(ticks['path_wall'])} ticks; main-thread CPU p50 {ticks['path_cpu']['p50']:.2f}, "
                     f"p99 {ticks['path_cpu']['p99']:.2f} ms: take-in, the limiter's decision, both commands "
                     f"encoded and sent"))
        rows.append(("1", "deploy's work per tick (main-thread CPU, path and updates), p50", ms(ticks["cpu"], "p50"),
                     "-", "-", f"{spread(ticks['cpu'])} ticks; without the {ticks['planning_ticks']} planning "
                               f"ticks: p99 {ticks['cpu_without_planning']['p99']:.2f}, max "
                               f"{ticks['cpu_without_planning']['max']:.2f} ms"))
        if cb:
            rows.append(("1", "  of which the controller's callbacks, planning excluded, mean",
                         f"{cb['mean_ms']:.3f} ms", "-", "-",
                         f"p50 {cb['p50_ms']:.3f}, p99 {cb['p99_ms']:.3f}, max {cb['max_ms']:.2f} ms over "
                         f"{cb['ticks']} ticks (CallbackTimer); "
                         + ("planning in a worker process, none in the loop" if cb.get("planning_background")
                            else f"planning events {cb['planning_events']} in {cb['planning_total_s']:.2f} s, "
                                 f"max {cb['planning_max_ms']:.0f} ms")))
        rows.append(("1", "  publish lateness (tick's median-phase instant -> publish), p99", ms(ticks["lateness"]),
                     "-", "-", f"{spread(ticks['lateness'])}; without planning ticks p99 "
                               f"{ticks['lateness_without_planning']['p99']:.2f} ms; {ticks['over_target']} later "
                               f"than 5 ms, {ticks['over_period']} later than 10 ms"))
        rows.append(("1", "  deploy's publish -> listener arrival, arm, p99",
                     ms(rt["arm"]["transport"]), "-", "-",
                     f"{spread(rt['arm']['transport'])}; one clock (CLOCK_MONOTONIC) in both processes; < 0 when "
                     f"the listener had it before deploy's timer ran"))
        for d in ("arm", "base"):
            r = rt[d]
            rows.append(("1", f"command period, {d}: interval p50", ms(r["interval"], "p50"), "-", "-",
                         f"p1 {r['interval']['p1']:.2f}, p99 {r['interval']['p99']:.2f}, max "
                         f"{r['interval']['max']:.1f} ms; |interval - 10 ms| p50 {r['interval_jitter']['p50']:.2f}, "
                         f"p99 {r['interval_jitter']['p99']:.2f} ms; {r['commands']} commands"))
        for d in ("arm", "base"):
            rows.append(("1", f"  baseline: echo process, {d} status -> echo command, p99", ms(rt[d]["echo"]), "-",
                         "-", f"{spread(rt[d]['echo'])}; same bus, same run"))
        lag = rt["listener"]
        if lag.get("delay"):
            rows.append(("1", "  listener: kernel receive stamp -> its read, p99", ms(lag["delay"]), "-", "-",
                         f"{spread(lag['delay'])} datagrams; "
                         + ("every arrival above is the kernel's stamp (SO_TIMESTAMPNS): this lag is in none of "
                            "them" if lag.get("kernel_stamps") else "SO_TIMESTAMPNS refused: the arrivals above are "
                            "user-space stamps, this lag included")))
        rows.append(("1", "  emulator's status period (arm) meanwhile, p99", ms(rt["status_interval"]), "-", "-",
                     f"{spread(rt['status_interval'])} intervals; the whole run took {rt['seconds']:.1f} s "
                     f"(start-up included); exits {rt['returncodes']}"))
        # Issue 17 C13: the latency against the machine's floor, the echo process of the same run.
        for key, how in (("realtime", "deploy as it is"), ("realtime_fifo", "deploy --realtime")):
            run_ = f[key]
            if "skipped" in run_ or "error" in run_:
                rows.append(("1", f"status -> command against the echo, {how}", "-", "-", "n/a",
                             f"not run: {run_.get('skipped') or run_.get('error')}"))
                continue
            for d in ("arm", "base"):
                r = run_[d]
                kind = "causal" if "causal" in r else "raw"
                lat, echo = r[kind], r["echo"]
                ok = (lat["p50"] <= echo["p50"] + ECHO_MARGIN_P50_MS and lat["p99"] <= echo["p99"] + ECHO_MARGIN_P99_MS)
                checks[f"latency_vs_echo_{key}_{d}"] = ok
                rows.append(("1", f"status -> command ({kind}), {d}, {how}: p50 / p99 against the echo's",
                             f"{lat['p50']:.2f} / {lat['p99']:.2f} ms",
                             f"<= echo + {ECHO_MARGIN_P50_MS:g} / + {ECHO_MARGIN_P99_MS:g} ms",
                             verdict(ok) if full else "n/a",
                             f"echo p50 {echo['p50']:.2f}, p99 {echo['p99']:.2f} ms, same run"
                             + (f"; {run_['realtime_said']}" if run_.get("realtime_said") else "")))
            # Issue 17 C14: what deploy's main thread spends, per tick and on the path.
            work = run_.get("ticks")
            if not work:
                checks[f"deploy_cpu_{key}"] = False
                rows.append(("1", f"deploy's CPU per tick / on the status -> command path, {how}", "-",
                             f"<= {TICK_CPU_P50_MS:g} / {PATH_CPU_P50_MS:g} ms", "FAIL" if full else "n/a",
                             "no tick was timed in this run"))
            else:
                tick_cpu, path_cpu = work["cpu"]["p50"], work["path_cpu"]["p50"]
                ok = tick_cpu <= TICK_CPU_P50_MS and path_cpu <= PATH_CPU_P50_MS
                checks[f"deploy_cpu_{key}"] = ok
                rows.append(("1", f"deploy's CPU per tick / on the status -> command path, p50, {how}",
                             f"{tick_cpu:.2f} / {path_cpu:.2f} ms",
                             f"<= {TICK_CPU_P50_MS:g} / {PATH_CPU_P50_MS:g} ms", verdict(ok) if full else "n/a",
                             f"main-thread CPU (time.thread_time); tick p99 {work['cpu']['p99']:.2f}, path p99 "
                             f"{work['path_cpu']['p99']:.2f} ms over {work['ticks']} ticks"))
    else:
        why = rt.get("skipped") or rt.get("error")
        rows.append(("1", "latency over udpm in real time", "-", f"<= {TARGET_LATENCY_MS:g} ms",
                     "n/a" if "skipped" in rt else "FAIL", f"{'skipped' if 'skipped' in rt else 'failed'}: {why}"))
        if "error" in rt:
            checks["latency_raw_p99"] = False
    rows.append(("1b", "pipeline depth in deploy's loop (ticks from a status's take-in to its command)",
                 f"arm {depth['arm']}, base {depth['base']}", "-", "-",
                 "probes (device at s: first command changed N ticks after): "
                 + ", ".join(f"{p['device']} {p['at_s']:g}: {p['first_change_ticks']}" for p in depth["probes"])
                 + f"; {depth['seconds']:.1f} s"))
    rec = f["recording"]
    for station in ("kinematic", "dynamic"):
        e, s = f[f"emulator_{station}"], f[f"station_{station}"]
        ok = e["real_time_factor"] > TARGET_MARGIN
        checks[f"emulator_margin_{station}"] = ok
        rows.append(("2", f"emulator's real-time margin, {station} station", f"{e['real_time_factor']:.2f}x",
                     f"> {TARGET_MARGIN:g}x", verdict(ok) if full else "n/a",
                     f"{e['simulated_s']:.1f} s simulated in {e['wall_s']:.2f} s; the station alone, same commands: "
                     f"{s['real_time_factor']:.2f}x; emulator / station (wall) = {e['wall_s'] / s['wall_s']:.2f}x"))
    rows.append(("2", "  replayer alone on the bus", f"{f['replayer']['wall_s']:.3f} s", "-", "-",
                 f"for {f['replayer']['simulated_s']:.1f} s: included in the margins above"))
    rows.append(("2", "  the recording run: controller + stations + emulator lock-stepped",
                 f"{rec['real_time_factor']:.2f}x", "-", "-",
                 f"{rec['simulated_s']:.1f} s in {rec['wall_s']:.2f} s; {rec['messages']} commands recorded"))
    print()
    print(format_table(rows))
    print()
    if not full:  # every figure needs the full sizes (the first 0.5 s of a station is mostly its warm-up)
        checks.clear()
    print(f"targets: {sum(checks.values())}/{len(checks)} met: "
          + ", ".join(f"{k} {verdict(v)}" for k, v in checks.items()))
    if not full:
        print(f"NOTE: sizes below the required minimums ((1) {FULL['realtime_s']:g} s, (2) {FULL['margin_s']:g} s): "
              f"smoke run only, not a measurement.")
    if ok_rt and rt["callbacks"] and (rt["callbacks"]["systems_timed"] < rt["callbacks"]["systems"]
                                      or (rt["callbacks"]["planning_events"] == 0
                                          and not rt["callbacks"].get("planning_background"))):
        print(f"WARNING: the CallbackTimer timed {rt['callbacks']['systems_timed']} of the controller's "
              f"{rt['callbacks']['systems']} systems and saw {rt['callbacks']['planning_events']} planning events: "
              f"the controller's callbacks figure may be incomplete.")
    if unavailable is not None:
        print(f"NOTE: (1) not run: {unavailable}; only the in-process memq parts ((1b), (2)) ran.")
    print(f"total run time {total:.1f} s; other processes used {other_total:.2f} of {os.cpu_count()} cores "
          f"on average meanwhile (max over steps {step.max_other():.2f})")

    at = "" if full else " (smoke size: n/a)"
    summary = []
    if ok_rt:
        summary.append(summary_row(
            "(1) latency, status -> next command (raw), p99, arm / base",
            f"{rt['arm']['raw']['p99']:.2f} / {rt['base']['raw']['p99']:.2f} ms", f"<= {TARGET_LATENCY_MS:g} ms" + at,
            verdict(checks["latency_raw_p99"]) if full else "n/a",
            f"p50 {rt['arm']['raw']['p50']:.2f} / {rt['base']['raw']['p50']:.2f} ms; echo p50 "
            f"{rt['arm']['echo']['p50']:.2f} ms"))
        if all("causal" in rt[d] for d in ("arm", "base")):
            summary.append(summary_row(
                "(1) latency, status -> first command computed from it, p99, arm / base",
                f"{rt['arm']['causal']['p99']:.2f} / {rt['base']['causal']['p99']:.2f} ms",
                f"<= {TARGET_LATENCY_MS:g} ms" + at, verdict(checks["latency_causal_p99"]) if full else "n/a",
                f"p50 {rt['arm']['causal']['p50']:.2f} / {rt['base']['causal']['p50']:.2f} ms; depth "
                f"{depth['arm']} / {depth['base']}; deploy per tick p50 {rt['ticks']['cpu']['p50']:.2f} ms CPU"))
    else:
        summary.append(summary_row("(1) latency over udpm in real time", "-", f"<= {TARGET_LATENCY_MS:g} ms",
                                   "n/a" if "skipped" in rt else "FAIL", rt.get("skipped") or rt.get("error")[:80]))
    for station in ("kinematic", "dynamic"):
        e, s = f[f"emulator_{station}"], f[f"station_{station}"]
        summary.append(summary_row(f"(2) emulator's real-time margin, {station} station",
                                   f"{e['real_time_factor']:.2f}x", f"> {TARGET_MARGIN:g}x" + at,
                                   verdict(checks[f"emulator_margin_{station}"]) if full else "n/a",
                                   f"station alone {s['real_time_factor']:.2f}x; emulator / station = "
                                   f"{e['wall_s'] / s['wall_s']:.2f}x"))
    return {"sizes": sizes, "total_seconds": total,
            "setup": {"echo_channels": [ARM_ECHO, BASE_ECHO], "max_depth_ticks": MAX_DEPTH,
                      "arm_perturbation_rad": ARM_PERTURBATION, "base_perturbation": BASE_PERTURBATION,
                      "netns": unavailable or "run"},
            "targets": {"latency_p99_ms": TARGET_LATENCY_MS, "emulator_margin": TARGET_MARGIN},
            "checks": checks, "figures": f, "summary": summary,
            "other_processes_cores": {"mean": other_total, "by_step": step.log}}


SUITE = Suite("lcm", "LCM benchmark",
              ("agriq_drake", "diagrams/hardware.yaml", "models/agriq.sdf", "models/agriq_parameters.yaml",
               "models/jaco2_arm.sdf", "models/vineyard.yaml", "models/vineyard_row.sdf"), run)


def main(argv=None):
    return _common.main(__doc__.split("\n\n")[0], [SUITE], argv, script="benchmarks/lcm.py")


if __name__ == "__main__":
    sys.exit(_role_main(sys.argv[2:]) if sys.argv[1:2] == [ROLE] else main())
