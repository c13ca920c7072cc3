"""``agriq deploy`` and ``agriq emulate``: the controller on the robot over LCM, and a robot to try it on.

``agriq deploy`` runs the same controller Diagram as ``agriq sim`` on the hardware
station, on the scenario's LCM bus, in real time
(:func:`agriq_drake.runtime.deploy.run_on_robot`: the phases as they change, a table per
target at the end, zero velocities to the arm and the base on the way out). ``--loop``:
``status`` (default) lets the robot's statuses set the pace
(:mod:`agriq_drake.runtime.status_loop`), ``clock`` is Drake's real-time pacing.

``agriq emulate`` runs the hardware emulator (:func:`agriq_drake.builders.MakeEmulator`):
the scenario's simulated station behind drivers that behave like the robot's, on
the same kind of bus, in real time, until Ctrl-C or ``--duration``.

``agriq estop [--reset]`` publishes the software e-stop (or its reset) on the bus.

Both read ``diagrams/hardware.yaml`` by default (scenarios ``Default`` and
``Emulator``). Exit codes: 0 done (deploy: every target the planner called
feasible was reached and placed), 1 not, 2 a bad scenario or argument, 130 Ctrl-C.
"""

import importlib.resources
import sys
import time
from pathlib import Path

from agriq_drake.timing import TIMING


def hardware_scenario_file():
    return Path(str(importlib.resources.files("agriq_drake.diagrams").joinpath("hardware.yaml")))


def _add_common(parser, default_name):
    parser.add_argument("--scenario_file", default=None,
                        help="scenario file (default: the installed diagrams/hardware.yaml)")
    parser.add_argument("--scenario_name", default=default_name, help="scenario in the file (default %(default)s)")
    parser.add_argument("--scenario_text", default="{}",
                        help="YAML applied over the scenario, e.g. "
                             "\"{lcm_buses: {default: {lcm_url: 'udpm://239.255.76.67:7667?ttl=1'}}}\"")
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
        parser.add_argument("--realtime", action="store_true",
                            help="run the control thread SCHED_FIFO with its memory locked (the scenario's "
                                 "station.realtime: priority, CPUs); where not permitted, warn and go on")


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
                       help="the bus (default: the hardware station's bus of diagrams/hardware.yaml's Default "
                            "scenario)")
    estop.add_argument("--repeats", type=int, default=3, help="copies sent, 10 ms apart (default %(default)s)")
    estop.set_defaults(run=run_estop)


def _setup(args, prog, kinds, what):
    """(scenario, its files), or None after printing why (exit code 2). ``kinds``: the
    station types the command runs, ``what``: how to name them."""
    from agriq_drake.scenario import ScenarioError, load_scenario, load_scenario_files

    for name in ("duration", "realtime_rate"):
        value = getattr(args, name)
        if value is not None and not value > 0.0:
            print(f"{prog}: --{name}: expected a number > 0, received {value!r}", file=sys.stderr)
            return None
    try:
        scenario = load_scenario(args.scenario_file or hardware_scenario_file(), scenario_name=args.scenario_name,
                                 scenario_text=args.scenario_text)
        if not isinstance(scenario.station, kinds):
            raise ScenarioError(f"scenario.station: expected {what}, received !{type(scenario.station).__name__}")
        return scenario, load_scenario_files(scenario)
    except (ScenarioError, OSError) as error:
        print(f"{prog}: {error}", file=sys.stderr)
        return None


def run_deploy(args):
    from pydrake.lcm import DrakeLcm

    from agriq_drake.runtime.deploy import run_on_robot
    from agriq_drake.scenario import Hardware

    setup = _setup(args, "agriq deploy", Hardware, "a Hardware station (!Hardware)")
    if setup is None:
        return 2
    scenario, files = setup
    if args.realtime:
        scenario.station.realtime.enabled = True
    return run_on_robot(scenario, DrakeLcm(scenario.lcm_url()), files=files, loop=args.loop, duration=args.duration,
                        realtime_rate=args.realtime_rate)


def run_emulate(args):
    from agriq_drake.builders import MakeEmulator
    from agriq_drake.runtime.simulate import make_simulator
    from agriq_drake.scenario import DEFAULT_LCM_BUS, SIMULATED_STATIONS

    prog = "agriq emulate"
    setup = _setup(args, prog, SIMULATED_STATIONS, "a simulated station to emulate (!Dynamic or !Kinematic)")
    if setup is None:
        return 2
    scenario, files = setup
    # The emulator on a bus of its own, pumped inside.
    simulator = make_simulator(scenario, MakeEmulator(scenario, files=files).diagram)
    simulator.set_target_realtime_rate(args.realtime_rate)
    context = simulator.get_mutable_context()
    kind = type(scenario.station).__name__.lower()
    print(f"{prog}: the {kind} station on {scenario.lcm_url(DEFAULT_LCM_BUS)}; Ctrl-C stops", file=sys.stderr)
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


def publish_estop(lcm, *, reset=False, repeats=3, period=TIMING.control_period):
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
    from agriq_drake.scenario import LCM_PROVIDERS, is_lcm_url

    url = args.lcm_url or load_scenario(hardware_scenario_file()).lcm_url()
    if not is_lcm_url(url):
        print(f"agriq estop: --lcm_url: expected an LCM URL ({', '.join(p + '://...' for p in LCM_PROVIDERS)}), "
              f"received {url!r}; nothing sent", file=sys.stderr)
        return 2
    if url.startswith("memq://"):
        print(f"agriq estop: --lcm_url: expected a bus other processes share (the robot's udpm://...), received "
              f"{url!r} (a bus inside one process); nothing sent", file=sys.stderr)
        return 2
    what = "reset" if args.reset else "STOP"
    unreachable = unreachable_bus(url)
    if unreachable is not None:
        print(f"agriq estop: {what} not sent: {unreachable}", file=sys.stderr)
        return 1
    publish_estop(DrakeLcm(url), reset=args.reset, repeats=args.repeats)
    print(f"agriq estop: {what} published {args.repeats} time(s) on {url}, which this machine routes; "
          f"deploy prints when it latches or clears it", file=sys.stderr)
    return 0


def unreachable_bus(url):
    """Why other processes cannot hear what is published on ``url`` (a one-line reason), or None.

    For ``udpm://`` (and LCM's default, "") the group must be routable: LCM with
    no multicast route prints a warning and then publishes to no one but itself (its own
    subscribers still hear it, so hearing oneself proves nothing); the kernel's route is asked
    the way LCM's own check does, by connecting a UDP socket to the group."""
    import socket
    import urllib.parse

    provider = url.split("://", 1)[0] if "://" in url else "udpm"
    if provider not in ("udpm", "mpudpm"):
        return None
    where = urllib.parse.urlsplit(url if "://" in url else "udpm://239.255.76.67:7667")
    host, port = where.hostname or "239.255.76.67", where.port or 7667
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.connect((host, port))
        except OSError as error:
            return (f"no route to the multicast group {host}:{port} ({error.strerror}): nothing would leave "
                    f"this machine (the README's 'Run it on the robot' adds the route)")
    return None
