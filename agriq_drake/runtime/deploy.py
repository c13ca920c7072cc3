"""A run of the controller on the robot over LCM, as ``agriq deploy`` starts it.

:func:`run_on_robot` builds the controller on the hardware station
(:func:`agriq_drake.builders.MakeHardwareControl`) on the bus, runs it in real time,
prints the supervisor's phase as it changes and the table per target at the end, and on
Ctrl-C, SIGTERM (what ``systemd`` and ``docker stop`` send) or SIGHUP (a closed terminal), at
the end of the run or on any error publishes zero velocities to the arm and the base
(:func:`agriq_drake.runtime.stop.publish_stop`) before it returns.

After every tick it also says when and why the robot is held in a safety stop, and when
that ends; keeps the e-stop's latch in its file across restarts
(:mod:`agriq_drake.runtime.estop_latch`); and judges the robot's state status after status
(:class:`agriq_drake.runtime.restarts.RestartWatch`): a state that jumped ends the task,
each target not placed saying so. With the hardware scenario's ``realtime.enabled``
(``agriq deploy --realtime``) the control thread runs SCHED_FIFO with its memory locked, and
the CPUs are kept out of deep idle states while it runs (:mod:`agriq_drake.runtime.realtime`).

Two ways to keep time: ``loop="status"`` (the default) lets the robot's statuses drive it
(:class:`agriq_drake.runtime.status_loop.StatusDrivenLoop`); ``loop="clock"`` is Drake's
real-time pacing instead: ticks on a free-running clock, commands published at the end of
each tick, a status waits up to one tick.

What a caller may watch (a benchmark timing the run) it is handed through arguments:
``on_built`` receives the built control Diagram's handles and its Simulator (to set a
monitor, to keep the controller's systems), ``loop_observer`` the status loop's wake-ups
and publishes; the bus is the caller's own ``lcm``, on which it may subscribe too.
"""

import gc
import math
import re
import signal
import sys
import threading
import time

from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, AGRIQ_BASE_STATUS, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS
from agriq_drake.runtime.restarts import RestartWatch
from agriq_drake.runtime.status_loop import StatusDrivenLoop, next_tick, tick_deadline
from agriq_drake.runtime.stop import publish_stop

__all__ = ["run_on_robot", "LOOPS"]

# run_on_robot's loop: who sets the pace.
LOOPS = ("status", "clock")


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, taken as Ctrl-C is: the run stops the robot and returns 128 + the signal."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _stop_exception(signum):
    """What a stop signal raises: KeyboardInterrupt for SIGINT (as Python's own handler), else Terminated."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


class _StopSignals:
    """The handler of the stop signals during a run: it raises the signal's exception where the
    signal lands, and remembers the signal. Python drops an exception raised inside an object's
    ``__del__`` or a weakref callback ("Exception ignored in ..."; llvmlite's
    ``ObjectRef.__del__`` runs during numba's compiles, for one), so the loop also calls
    :meth:`check` at every tick: a signal whose exception was dropped stops the run there."""

    def __init__(self):
        self.received = None

    def __call__(self, signum, frame):
        self.received = signum
        raise _stop_exception(signum)

    def check(self):
        """Raise the stop signal's exception if one was received."""
        if self.received is not None:
            raise _stop_exception(self.received)


def _handle_stop_signals(handler):
    """Set ``handler`` for SIGINT, SIGTERM and SIGHUP; the handlers it replaced. Outside the
    main thread signals cannot be handled: nothing is changed."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {number: signal.signal(number, handler) for number in STOP_SIGNALS}


def _restore_signals(previous):
    for number, handler in previous.items():
        signal.signal(number, handler)


class _Latch:
    """The e-stop's latch file (agriq_drake.runtime.estop_latch) kept in step with the limiter:
    a latch found at the start is applied, and each latch and clear is written and said."""

    def __init__(self, scenario, limiter, root, prog):
        from agriq_drake.runtime.estop_latch import EstopLatchFile, latch_path
        from agriq_drake.scenario import Hardware

        setting = scenario.station.estop_latch_file if isinstance(scenario.station, Hardware) else ""
        self._file, self._prog = EstopLatchFile(latch_path(setting)), prog
        self._limiter, self._context = limiter, limiter.GetMyContextFromRoot(root)
        held = self._file.held()
        if held is not None:
            limiter.latch_estop(self._context)
            print(f"{prog}: the e-stop is latched from an earlier run ({held}; {self._file.path}): the robot stays "
                  f"stopped until a reset (agriq estop --reset)", file=sys.stderr)
        self._latched = held is not None

    def follow(self):
        latched = self._limiter.estop_latched(self._context)
        if latched == self._latched:
            return
        now = self._context.get_time()
        if latched:
            trouble = self._file.latch(now)
            print(f"[{now:7.2f} s] e-stop latched: every velocity zero until a reset (agriq estop --reset)",
                  file=sys.stderr)
        else:
            trouble = self._file.clear()
            print(f"[{now:7.2f} s] e-stop cleared by a reset", file=sys.stderr)
        if trouble is not None:
            print(f"{self._prog}: {trouble}", file=sys.stderr)
        self._latched = latched


def _drop_backlog(lcm, station, period):
    """Take in what queued on the bus while the controller was built, for two periods, and keep
    only the newest datagram of each channel: the first one LCM kept is as old as the build, and
    taken in at the controller's time 0 it would read as the robot's clock jumping ahead."""
    end = time.monotonic() + 2.0 * period
    while time.monotonic() < end:
        lcm.HandleSubscriptions(max(1, math.ceil(1000.0 * (end - time.monotonic()))))
    for queue in station.queues.values():
        queue.drop_backlog()


def _stop_kinds(reasons):
    """The reasons of a safety stop without their figures (which change every tick)."""
    return tuple(re.sub(r"[-+]?\d+(\.\d+)?( s)?", "…", reason) for reason in reasons)


def _report_stop(stop, limiter, context, prog):
    """Print when the controller's safety stop starts, changes its reasons or ends; returns the
    stop now ((start time, kinds), or None when not stopped). Reads what the SafetyLimiter
    committed at the last tick (its output would decide the next tick's command once more)."""
    now = context.get_time()
    memory = limiter.committed(context)
    if not memory.stopped:
        if stop is not None:
            print(f"[{now:7.2f} s] safety stop cleared after {now - stop[0]:.2f} s", file=sys.stderr)
        return None
    reasons = tuple(memory.reasons)
    kinds = _stop_kinds(reasons)
    if stop is not None and stop[1] == kinds:
        return stop
    print(f"[{now:7.2f} s] safety stop: {'; '.join(reasons) or 'no reason given'}", file=sys.stderr)
    return (now if stop is None else stop[0], kinds)


def _stop_stamp(control, status, command, root):
    """Where the stop commands on ``command`` start (s, the clock of the ``status`` channel): the
    sender's clock now, or the last command sent if that is later (a stamp the publisher
    moved on); None without that channel or before its first status."""
    receiver = control.station.receivers.get(status)
    if receiver is None:
        return None
    publisher = next((p for p in control.station.command_publishers if getattr(p, "channel", None) == command), None)
    station = control.station.diagram
    context = station.GetSubsystemContext(receiver, station.GetMyContextFromRoot(root))
    if receiver.GetOutputPort("valid").Eval(context)[0] < 0.5:
        return None
    stamp = float(receiver.GetOutputPort("sender_time").Eval(context)[0])
    last = getattr(publisher, "last_utime", None)
    return stamp if last is None else max(stamp, last / 1e6)


def run_on_robot(scenario, lcm, *, files=None, loop="status", duration=None, realtime_rate=1.0, prog="agriq deploy",
                 on_built=None, loop_observer=None):
    """Run the scenario's task on the robot on ``lcm``; returns the exit code.

    ``files``: the scenario's :class:`~agriq_drake.scenario.ScenarioFiles`, read here when not given.
    ``on_built(control, simulator)``, if given, is called once the
    :class:`~agriq_drake.builders.HardwareControl` and its Simulator are built, before the
    Simulator is initialized (e.g. ``simulator.set_monitor``). ``loop_observer`` (a
    :class:`~agriq_drake.runtime.status_loop.LoopObserver`) goes to the status loop; the
    clock loop has no wait or publish of its own and ignores it.

    0: done, and every target the planner called feasible was reached and placed; 1: not, or
    an error; 130: Ctrl-C; 143: SIGTERM; 129: SIGHUP. Progress goes to stderr, the table to stdout.
    """
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeHardwareControl
    from agriq_drake.report import print_table, table_rows
    from agriq_drake.runtime.realtime import enter_realtime
    from agriq_drake.scenario import Hardware, load_scenario_files
    from agriq_drake.systems.pick_supervisor import Phase

    if loop not in LOOPS:
        raise ValueError(f"loop: expected one of {LOOPS}, received {loop!r}")
    # The status loop pumps the bus itself, between ticks: a datagram taken in by an
    # LcmInterfaceSystem in the middle of a tick would add steps to it and change its inputs
    # after the commit (StatusDrivenLoop.tick).
    files = files if files is not None else load_scenario_files(scenario)
    names, period = files.target_names, scenario.controller.control_period
    control = MakeHardwareControl(scenario, lcm, files=files, pump=loop == "clock",
                                  publish_commands="periodic" if loop == "clock" else "forced")
    simulator = Simulator(control.diagram)
    if loop == "clock":
        simulator.set_target_realtime_rate(realtime_rate)
    if on_built is not None:
        on_built(control, simulator)
    status_loop = StatusDrivenLoop(simulator, lcm, control.station, period, observer=loop_observer) \
        if loop == "status" else None
    context = simulator.get_mutable_context()
    controller, station = control.controller.diagram, control.station.diagram
    controller_context = controller.GetMyContextFromRoot(context)
    station_context = station.GetMyContextFromRoot(context)
    duration = duration if duration is not None else scenario.simulation_duration
    where = "a worker process" if control.controller.planning.background else "the control loop"
    code, phase, last, stop = 1, Phase.START, None, None
    release_realtime = None
    stop_signals = _StopSignals()
    previous = _handle_stop_signals(stop_signals)  # SIGTERM and SIGHUP stop the robot as Ctrl-C (SIGINT) does
    try:
        # Printed once the handlers are in place: from here a signal stops the robot.
        print(f"{prog}: controller on {scenario.lcm_url()}, {len(names)} targets, planning in {where}; "
              f"Ctrl-C stops the robot", file=sys.stderr, flush=True)
        simulator.Initialize()
        realtime = scenario.station.realtime if isinstance(scenario.station, Hardware) else None
        if realtime is not None and realtime.enabled:
            done, warnings, release_realtime = enter_realtime(realtime)
            for warning in warnings:
                print(f"{prog}: warning: real-time: {warning}; going on without it", file=sys.stderr)
            if done:
                print(f"{prog}: real-time: {', '.join(done)} (read back)", file=sys.stderr)
        latch = _Latch(scenario, control.controller.safety, context, prog)
        limiter_context = control.controller.safety.GetMyContextFromRoot(context)
        restarts, restarted = RestartWatch(control.station.receivers, station, context, files.parameters), None
        phase_port, target_port = controller.GetOutputPort("phase"), controller.GetOutputPort("target")
        # Everything built so far lives as long as the run: keep it out of the garbage
        # collector's full passes, whose pauses would land inside ticks.
        gc.collect()
        gc.freeze()
        if status_loop is not None:
            _drop_backlog(lcm, control.station, period)
        started = time.monotonic()
        while context.get_time() < duration:
            stop_signals.check()
            if loop == "clock":
                simulator.AdvanceTo(min(context.get_time() + 0.1, duration))
            else:
                status_loop.wait(tick_deadline(started, context.get_time(), period, realtime_rate))
                until = next_tick((time.monotonic() - started) * realtime_rate, context.get_time(),
                                  period)
                if until is None:
                    continue
                status_loop.tick(min(until, duration))
            latch.follow()
            verdict = restarts.check()
            if verdict is not None:
                print(f"[{context.get_time():7.2f} s] {verdict.message}", file=sys.stderr)
                if verdict.ends:
                    restarted = f"not verified: the robot restarted at {context.get_time():.2f} s"
                    break
            stop = _report_stop(stop, control.controller.safety, limiter_context, prog)
            phase = Phase(int(phase_port.Eval(controller_context)[0]))
            current = int(target_port.Eval(controller_context)[0])
            if (current, phase) != last:
                where = names[current] if current < len(names) else "-"
                waiting = " (waiting for the first valid arm and base status)" if phase == Phase.START else ""
                print(f"[{context.get_time():7.2f} s] {where}: {phase.name.lower()}{waiting}", file=sys.stderr)
                last = (current, phase)
            if phase == Phase.DONE:
                break
        stop_signals.check()  # a signal in the last tick whose exception was dropped
        rows = table_rows(names, controller.GetOutputPort("report").Eval(controller_context), {})
        if restarted is not None:  # what was placed before stays placed; the rest says why not
            for row in rows:
                if not row["placed"]:
                    row["reason"] = f"{restarted}; {row['reason']}" if row["reason"] else restarted
        print_table(rows)
        failed = [r["target"] for r in rows
                  if not (r["reached"] and r["placed"]) and not r["reason"].startswith("infeasible")]
        code = 0 if phase == Phase.DONE and not failed else 1
    except Terminated as signal_received:
        print(f"{prog}: {signal_received}; stopping the robot", file=sys.stderr)
        code = 128 + signal_received.signum
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; stopping the robot", file=sys.stderr)
        code = 130
    except Exception as error:  # noqa: BLE001 - whatever failed, the robot is stopped first
        print(f"{prog}: {type(error).__name__}: {error}; stopping the robot", file=sys.stderr)
        code = 1
    finally:
        ignored = _handle_stop_signals(signal.SIG_IGN)  # nothing interrupts the stop path
        try:
            q_arm = station.GetOutputPort("arm.position_measured").Eval(station_context)
            publish_stop(lcm, q_arm, start_time=context.get_time(),
                         arm_time=_stop_stamp(control, KINOVA_JACO_STATUS, KINOVA_JACO_COMMAND, context),
                         base_time=_stop_stamp(control, AGRIQ_BASE_STATUS, AGRIQ_BASE_COMMAND, context),
                         period=period)
            print(f"{prog}: published zero velocities to the arm and the base", file=sys.stderr)
            control.controller.planning.close()
        finally:
            if release_realtime is not None:
                release_realtime()  # the CPUs' idle states as before the run
            _restore_signals({**ignored, **previous})  # SIGINT as it was, SIGTERM and SIGHUP as before the run
    return code
