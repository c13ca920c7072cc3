"""``agriq deploy`` and ``agriq emulate``: the controller on the robot over LCM, and a robot to try it on.

``agriq deploy`` builds the same controller Diagram as ``agriq sim`` and wires it
to the hardware station (:mod:`agriq_drake.stations.hardware_station`) on the
scenario's LCM bus, then runs it in real time, printing the supervisor's phase
as it changes and a table per target at the end. On Ctrl-C, at the end of the
run, or on any error, it publishes zero velocities to the arm and the base
(``STOP_REPEATS`` times, one control period apart) before it exits.

How the loop keeps time (``--loop``): by default the robot's statuses drive it
(:class:`StatusDrivenLoop`). When a status arrives the bus is drained, the
statuses are taken into the station's subscribers, and the arm's and the base's
commands of the current tick are published at once, computed from them; only
then do the tick's updates run (planners, supervisor, moves, odometry), while
the next status is on its way. So the time from a status in to the command
computed from it is the receivers', the SafetyLimiter's and the senders' work,
not the whole tick's. The controller's clock advances one tick per status
burst, never more than ``LEAD_LIMIT`` ticks ahead of the wall clock, and
catches up with it after a stall; with no status it ticks every 20 ms at most,
so the watchdogs still run. ``--loop clock`` is Drake's real-time pacing instead: ticks on a
free-running clock, commands published at the end of each tick, a status waits
up to one tick.

``agriq emulate`` runs the hardware emulator (:func:`agriq_drake.builders.MakeEmulator`):
the scenario's simulated station behind drivers that behave like the robot's, on
the same kind of bus, in real time, until Ctrl-C or ``--duration``.

``agriq estop [--reset]`` publishes the software e-stop (or its reset) on the bus.

Both read ``diagrams/hardware.yaml`` by default (scenarios ``Default`` and
``Emulator``). Exit codes: 0 done (deploy: every target the planner called
feasible was reached and placed), 1 not, 2 a bad scenario or argument, 130 Ctrl-C.
"""

import gc
import importlib.resources
import math
import sys
import time
from pathlib import Path

# Zero-velocity commands published on the way out.
STOP_REPEATS = 5
# Bus polls after the first datagram of a tick, before the tick runs (a flood must not stall it).
DRAIN_LIMIT = 20
# s: how long a tick waits for the other status of its period (arm and base drivers publish apart).
PAIR_WAIT = 0.001
# Ticks the controller's clock may lead the wall clock by. In steady state it leads by up to one
# tick plus the statuses' jitter (the statuses' phase against the wall clock's grid is whatever the
# start made it), so a limit of one tick made an early status wait for the next one; two hold off
# only the bursts a driver sends when it catches up after a stall.
LEAD_LIMIT = 2


def hardware_scenario_file():
    return Path(str(importlib.resources.files("agriq_drake.diagrams").joinpath("hardware.yaml")))


def _add_common(parser, default_name):
    parser.add_argument("--scenario_file", default=None,
                        help="scenario file (default: the installed diagrams/hardware.yaml)")
    parser.add_argument("--scenario_name", default=default_name, help="scenario in the file (default %(default)s)")
    parser.add_argument("--scenario_text", default="{}", help="YAML applied over the scenario, e.g. "
                                                              "\"{lcm_url: 'udpm://239.255.76.67:7667?ttl=1'}\"")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds (default: the scenario's simulation_duration for "
                             "deploy, until Ctrl-C for emulate)")
    parser.add_argument("--realtime_rate", type=float, default=1.0,
                        help="target real-time rate (default 1: the robot's own time)")
    if default_name == "Default":  # deploy only
        parser.add_argument("--loop", choices=("status", "clock"), default="status",
                            help="status (default): each tick runs as soon as the status arrives, so a command "
                                 "carries the newest status; clock: Drake's real-time pacing of a free-running "
                                 "100 Hz clock (a status waits up to a tick)")


def add_parser(subparsers):
    deploy = subparsers.add_parser("deploy", help="run the controller on the robot over LCM",
                                   description=__doc__.splitlines()[0])
    _add_common(deploy, "Default")
    deploy.set_defaults(run=run_deploy)
    emulate = subparsers.add_parser("emulate", help="run the hardware emulator on LCM (a robot to deploy to)",
                                    description=__doc__.splitlines()[0])
    _add_common(emulate, "Emulator")
    emulate.set_defaults(run=run_emulate)
    estop = subparsers.add_parser("estop", help="send the software e-stop (or, with --reset, its reset) on LCM",
                                  description="Publish one lcmt_agriq_estop on AGRIQ_ESTOP: stop latches every "
                                              "velocity to zero within one tick, until a reset.")
    estop.add_argument("--reset", action="store_true", help="send the reset instead of the stop")
    estop.add_argument("--lcm_url", default=None,
                       help="the bus (default: the lcm_url of diagrams/hardware.yaml's Default scenario)")
    estop.add_argument("--repeats", type=int, default=3, help="copies sent, 10 ms apart (default %(default)s)")
    estop.set_defaults(run=run_estop)


def _scenario(args, prog, stations):
    from agriq_drake.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario_file or hardware_scenario_file(), scenario_name=args.scenario_name,
                                 scenario_text=args.scenario_text)
    except (ScenarioError, OSError) as error:
        print(f"{prog}: {error}", file=sys.stderr)
        return None
    if scenario.station not in stations:
        print(f"{prog}: scenario.station: expected one of {stations}, received {scenario.station!r}",
              file=sys.stderr)
        return None
    for name in ("duration", "realtime_rate"):
        value = getattr(args, name)
        if value is not None and not value > 0.0:
            print(f"{prog}: --{name}: expected a number > 0, received {value!r}", file=sys.stderr)
            return None
    return scenario


def _setup(args, prog, stations):
    """(scenario, target names, X_OT, bus), or None after printing why (exit code 2)."""
    from pydrake.lcm import DrakeLcm

    from agriq_drake.stations.perception import scenario_targets

    scenario = _scenario(args, prog, stations)
    if scenario is None:
        return None
    try:
        names, poses = scenario_targets(scenario.targets)
    except ValueError as error:
        print(f"{prog}: {error}", file=sys.stderr)
        return None
    return scenario, names, poses, DrakeLcm(scenario.lcm_url)


def publish_stop(lcm, q_arm, *, start_time, repeats=STOP_REPEATS, period=0.01):
    """Publish zero joint velocities (position reference ``q_arm``, or zeros if it is
    not finite) and zero wheel speeds and pitch rate, ``repeats`` times, one
    ``period`` apart in real time. ``utime`` continues the controller's clock
    (docs/lcm_contract.md section 1): ``start_time`` (s, the controller's time at
    the end) plus one period per message, so each is newer than the last command."""
    import numpy as np
    from drake import lcmt_jaco_command

    from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, KINOVA_JACO_COMMAND, lcmt_agriq_base_command
    from agriq_drake.stations.lcm.jaco import JACO_FINGER_COUNT, JACO_JOINT_COUNT

    q_arm = np.asarray(q_arm, dtype=float)
    if q_arm.shape != (JACO_JOINT_COUNT,) or not np.all(np.isfinite(q_arm)):
        q_arm = np.zeros(JACO_JOINT_COUNT)
    for k in range(repeats):
        utime = int(round((start_time + (k + 1) * period) * 1e6))
        arm = lcmt_jaco_command()
        arm.utime, arm.num_joints, arm.num_fingers = utime, JACO_JOINT_COUNT, JACO_FINGER_COUNT
        arm.joint_position, arm.joint_velocity = q_arm.tolist(), [0.0] * JACO_JOINT_COUNT
        arm.finger_position = arm.finger_velocity = [0.0] * JACO_FINGER_COUNT
        lcm.Publish(KINOVA_JACO_COMMAND, arm.encode())
        base = lcmt_agriq_base_command()
        base.utime = utime
        lcm.Publish(AGRIQ_BASE_COMMAND, base.encode())
        if k + 1 < repeats:
            time.sleep(period)


class StatusDrivenLoop:
    """Answers the robot's statuses as soon as they arrive: take them in, publish, then update.

    ``simulator``'s Diagram holds the hardware ``station``, built with
    ``publish_commands="forced"``, and the controller wired to it; the station's LCM
    systems are on ``lcm``, which this loop pumps itself. :meth:`wait` blocks
    until the next status (at most ``2 * period`` s; other datagrams do not end
    the wait), then takes the rest of the bus's queue without waiting, and waits
    (up to ``PAIR_WAIT`` s) only for the other status of the same period (of
    those the station subscribes to) if it has not come yet. :meth:`tick` then, at the context's current instant t (a
    control tick whose updates have not run yet):

    1. takes the new messages into the station's subscribers (their forced
       updates), so that everything evaluated at t reads them;
    2. publishes the arm's and the base's commands of t (:meth:`publish`): the
       controller's outputs at t, computed from its state and the statuses just
       taken in. The arm's velocity command closes on the measured position
       (ArmTrajectory's position gain) and the base's law reads the measured
       pitch and articulation through the odometry, both by direct feedthrough,
       so the status is in the command that leaves right after it (pipeline
       depth 0, benchmarks/lcm.py (1b));
    3. advances the Diagram to ``until``: the updates at t (the SafetyLimiter
       commits the very decision that was published, since no input changed
       in between; the planners, the supervisor, the moves and the odometry
       step), which prepare the state of the next tick while the robot's next
       status is on its way.

    The status-to-command path is thus steps 1 and 2 only: the receivers, the
    limiter's decision, the two senders and their encoding, not the whole tick.
    """

    def __init__(self, simulator, lcm, station, period):
        from agriq_drake.lcmtypes import AGRIQ_BASE_STATUS, KINOVA_JACO_STATUS

        if getattr(station, "publish_commands", None) != "forced":
            raise ValueError("station: expected a HardwareStation built with publish_commands='forced' (this "
                             f"loop publishes the commands itself), received publish_commands="
                             f"{getattr(station, 'publish_commands', None)!r}")
        self._simulator, self._lcm, self._period = simulator, lcm, float(period)
        context = simulator.get_mutable_context()
        self._subscribers = [(system, system.GetMyContextFromRoot(context)) for _, system in station.subscribers]
        self._publishers = [(system, system.GetMyContextFromRoot(context)) for system in station.command_publishers]
        # Which statuses came in since the last wait (our own handlers, on the same bus).
        self._arrived = set()
        channels = {channel for channel, _ in station.subscribers}
        self._statuses = tuple(channel for channel in (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS) if channel in channels)
        self._subscriptions = [lcm.Subscribe(channel, lambda _data, channel=channel: self._arrived.add(channel))
                               for channel in self._statuses]

    def wait(self):
        """Block until a status arrives (at most ``2 * period`` s) and drain the bus. True if one did.

        Other datagrams on the bus (targets, the e-stop, and on a multicast bus every
        message of every process, this loop's own commands included) are taken by
        their subscribers' buffers but do not end the wait: only a status or the
        deadline starts a tick."""
        self._arrived.clear()
        deadline = time.monotonic() + 2.0 * self._period
        while not self._arrived:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return False
            self._lcm.HandleSubscriptions(max(1, math.ceil(1000.0 * remaining)))
        polls = 0
        deadline = time.monotonic() + PAIR_WAIT
        while polls < DRAIN_LIMIT:  # a flood must not stall the tick
            polls += 1
            if self._lcm.HandleSubscriptions(0) > 0:
                continue
            if not self._arrived or self._arrived.issuperset(self._statuses) or time.monotonic() >= deadline:
                break
            # One status of the period is here and the other is not yet: wait a little for it.
            if self._lcm.HandleSubscriptions(max(1, int(1000 * PAIR_WAIT))) == 0:
                break
        return True

    def publish(self):
        """Publish the commands of the context's instant (step 2)."""
        for publisher, context in self._publishers:
            publisher.ForcedPublish(context)

    def tick(self, until):
        """Steps 1-3 above: take the messages in, publish the commands of now, advance to ``until``."""
        for subscriber, context in self._subscribers:
            subscriber.ExecuteForcedEvents(context, publish=False)
        self.publish()
        self._simulator.AdvanceTo(until)


def _loop_until(now, time_, period):
    """Where a tick at ``time_`` advances to, the wall clock being at ``now`` (both in the
    controller's seconds): None if the controller is more than LEAD_LIMIT ticks ahead of the
    wall clock (a burst of statuses: what came waits for its tick), else the next tick, or, if
    the loop has fallen behind, the last tick time not after the wall clock (the ticks in
    between run their updates unpublished)."""
    if time_ > now + LEAD_LIMIT * period + 1e-9:
        return None
    return max(time_ + period, math.floor(now / period + 1e-9) * period)


def run_deploy(args):
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeHardwareControl
    from agriq_drake.sim_command import print_table, table_rows
    from agriq_drake.systems.pick_supervisor import Phase

    prog = "agriq deploy"
    # The status loop pumps the bus itself, between ticks: a datagram taken in by an
    # LcmInterfaceSystem in the middle of a tick would add steps to it and change its inputs
    # after the commit (StatusDrivenLoop.tick).
    setup = _setup(args, prog, ("hardware",))
    if setup is None:
        return 2
    scenario, names, _, lcm = setup
    control = MakeHardwareControl(scenario, len(names), lcm, pump=args.loop == "clock",
                                  publish_commands="periodic" if args.loop == "clock" else "forced")
    simulator = Simulator(control.diagram)
    if args.loop == "clock":
        simulator.set_target_realtime_rate(args.realtime_rate)
    loop = StatusDrivenLoop(simulator, lcm, control.station, scenario.control_period) \
        if args.loop == "status" else None
    context = simulator.get_mutable_context()
    controller, station = control.controller.diagram, control.station.diagram
    controller_context = controller.GetMyContextFromRoot(context)
    station_context = station.GetMyContextFromRoot(context)
    duration = args.duration if args.duration is not None else scenario.simulation_duration
    where = "a worker process" if control.controller.planning.background else "the control loop"
    print(f"{prog}: controller on {scenario.lcm_url}, {len(names)} targets, planning in {where}; "
          f"Ctrl-C stops the robot", file=sys.stderr)
    code, phase, last = 1, Phase.START, None
    try:
        simulator.Initialize()
        # Everything built so far lives as long as the run: keep it out of the garbage
        # collector's full passes, whose pauses would land inside ticks.
        gc.collect()
        gc.freeze()
        started = time.monotonic()
        while context.get_time() < duration:
            if args.loop == "clock":
                simulator.AdvanceTo(min(context.get_time() + 0.1, duration))
            else:
                loop.wait()
                until = _loop_until((time.monotonic() - started) * args.realtime_rate, context.get_time(),
                                    scenario.control_period)
                if until is None:
                    continue
                loop.tick(min(until, duration))
            phase = Phase(int(controller.GetOutputPort("phase").Eval(controller_context)[0]))
            current = int(controller.GetOutputPort("target").Eval(controller_context)[0])
            if (current, phase) != last:
                where = names[current] if current < len(names) else "-"
                waiting = " (waiting for the first valid arm and base status)" if phase == Phase.START else ""
                print(f"[{context.get_time():7.2f} s] {where}: {phase.name.lower()}{waiting}", file=sys.stderr)
                last = (current, phase)
            if phase == Phase.DONE:
                break
        rows = table_rows(names, controller.GetOutputPort("report").Eval(controller_context), {})
        print_table(rows)
        failed = [r["target"] for r in rows
                  if not (r["reached"] and r["placed"]) and not r["reason"].startswith("infeasible")]
        code = 0 if phase == Phase.DONE and not failed else 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; stopping the robot", file=sys.stderr)
        code = 130
    except Exception as error:  # noqa: BLE001 - whatever failed, the robot is stopped first
        print(f"{prog}: {type(error).__name__}: {error}; stopping the robot", file=sys.stderr)
        code = 1
    finally:
        q_arm = station.GetOutputPort("arm.position_measured").Eval(station_context)
        publish_stop(lcm, q_arm, start_time=context.get_time(), period=scenario.control_period)
        print(f"{prog}: published zero velocities to the arm and the base", file=sys.stderr)
        control.controller.planning.close()
    return code


def run_emulate(args):
    from pydrake.systems.analysis import Simulator

    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem

    from agriq_drake.builders import MakeEmulator

    prog = "agriq emulate"
    setup = _setup(args, prog, ("dynamic", "kinematic"))
    if setup is None:
        return 2
    scenario, _, poses, lcm = setup
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    builder.AddNamedSystem("emulator", MakeEmulator(scenario, lcm, target_poses=poses))
    simulator = Simulator(builder.Build())
    simulator.set_target_realtime_rate(args.realtime_rate)
    context = simulator.get_mutable_context()
    print(f"{prog}: the {scenario.station} station on {scenario.lcm_url}; Ctrl-C stops", file=sys.stderr)
    started = time.monotonic()
    try:
        simulator.Initialize()
        while args.duration is None or context.get_time() < args.duration:
            end = context.get_time() + 1.0
            simulator.AdvanceTo(end if args.duration is None else min(end, args.duration))
            print(f"[{context.get_time():7.2f} s] emulating; real-time rate "
                  f"{context.get_time() / max(time.monotonic() - started, 1e-9):.2f}", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    return 0


def publish_estop(lcm, *, reset=False, repeats=3, period=0.01):
    """Publish the e-stop (or its reset) ``repeats`` times, one ``period`` apart. ``utime``
    is the sender's clock (Unix time, us), strictly increasing between copies."""
    from agriq_drake.lcmtypes import AGRIQ_ESTOP
    from agriq_drake.stations.lcm.estop import make_estop

    for k in range(repeats):
        lcm.Publish(AGRIQ_ESTOP, make_estop(time.time_ns() // 1000 + k, reset=reset).encode())
        if k + 1 < repeats:
            time.sleep(period)


def run_estop(args):
    from pydrake.lcm import DrakeLcm

    from agriq_drake.scenario import load_scenario

    if not 1 <= args.repeats <= 100:
        print(f"agriq estop: --repeats: expected 1 to 100, received {args.repeats}", file=sys.stderr)
        return 2
    url = args.lcm_url or load_scenario(hardware_scenario_file()).lcm_url
    publish_estop(DrakeLcm(url), reset=args.reset, repeats=args.repeats)
    print(f"agriq estop: sent {'reset' if args.reset else 'STOP'} on {url}", file=sys.stderr)
    return 0
