"""Benchmark: where a controller tick's CPU goes, warm: the framework's share and each system's.

Two measurements, in one process, back to back (caches warm: deploy's cold ticks cost 2-3x
these, ``benchmarks/deploy_idle.py``):

1. Drake's own cost per 10 ms tick of Python ``LeafSystem`` s that do nothing, by how their
   state is updated: N systems with a periodic unrestricted update of an abstract state
   (what the controller's systems declare), the same N handlers on one system, N systems
   with a periodic discrete update. The difference is the framework's per-system cost of
   each kind of event.
2. The controller's systems in deploy's own loop (``StatusDrivenLoop`` on the hardware
   station, the statuses relayed from a lock-stepped kinematic emulator on memq, as in
   ``benchmarks/lcm.py`` (1b)): the main thread's CPU in each system's callbacks per tick,
   exclusive of the callbacks it calls (an update that evaluates an input runs the upstream
   output's callback, which is counted there), after the first ``SKIP`` ticks. The systems
   timed are the guarded ones (``GuardedLeafSystem``: all but the SafetyLimiter); the
   limiter, the station's receivers and senders, the encoding and Drake's own work are the
   rest of the whole tick.

    python benchmarks/tick_cost.py
    python benchmarks/tick_cost.py --seconds 20
"""

import argparse
import collections
import importlib.util
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import ROOT, machine_info  # noqa: E402

SKIP = 200  # ticks left out at the start (the first target's approach builds up)
TICKS = 2000  # ticks of each framework case


def framework_costs():
    """{case: CPU per tick (s)} of do-nothing Python systems stepped by a Simulator."""
    from pydrake.common.value import AbstractValue
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    class Frozen:
        def __deepcopy__(self, memo):
            return self

    class Idle(LeafSystem):
        def __init__(self, events, discrete):
            super().__init__()
            if discrete:
                self._state = self.DeclareDiscreteState(4)
                for _ in range(events):
                    self.DeclarePeriodicDiscreteUpdateEvent(0.01, 0.0, self._discrete)
            else:
                self._state = self.DeclareAbstractState(AbstractValue.Make(Frozen()))
                for _ in range(events):
                    self.DeclarePeriodicUnrestrictedUpdateEvent(0.01, 0.0, self._unrestricted)
            self.DeclareVectorOutputPort("y", 1, lambda context, output: output.SetAtIndex(0, 1.0))

        def _unrestricted(self, context, state):
            state.get_mutable_abstract_state(self._state).set_value(Frozen())

        def _discrete(self, context, discrete_state):
            pass

    def per_tick(systems, events=1, discrete=False):
        builder = DiagramBuilder()
        for _ in range(systems):
            builder.AddSystem(Idle(events, discrete))
        simulator = Simulator(builder.Build())
        simulator.Initialize()
        for k in range(1, SKIP):
            simulator.AdvanceTo(0.01 * k)
        started = time.thread_time()
        for k in range(SKIP, SKIP + TICKS):
            simulator.AdvanceTo(0.01 * k)
        return (time.thread_time() - started) / TICKS

    return {"1 system, 1 unrestricted update": per_tick(1),
            "7 systems, 1 unrestricted update each": per_tick(7),
            "1 system, 7 unrestricted updates": per_tick(1, 7),
            "7 systems, 1 discrete update each": per_tick(7, 1, True)}


def controller_costs(seconds):
    """({(system, callback): (CPU per tick, calls per tick)}, whole tick's CPU per tick), s."""
    spec = importlib.util.spec_from_file_location("lcm_bench", os.path.join(ROOT, "benchmarks", "lcm.py"))
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    from agriq_drake.runtime import status_loop
    from agriq_drake.systems import faults

    spent, calls, nested = collections.defaultdict(float), collections.Counter(), []
    timing = [False]
    guard = faults.GuardedLeafSystem._guard

    def timed_guard(system, callback, kind):
        guarded = guard(system, callback, kind)
        key = (type(system).__name__, getattr(callback, "__name__", kind))

        def timed(context, *args):
            if not timing[0]:
                return guarded(context, *args)
            started = time.thread_time()
            nested.append(0.0)
            try:
                return guarded(context, *args)
            finally:
                elapsed = time.thread_time() - started
                inner = nested.pop()
                spent[key] += elapsed - inner
                calls[key] += 1
                if nested:
                    nested[-1] += elapsed
        return timed

    tick = status_loop.StatusDrivenLoop.tick
    ticks, whole = [0], [0.0]

    def timed_tick(loop, until):
        ticks[0] += 1
        timing[0] = ticks[0] > SKIP
        started = time.thread_time()
        tick(loop, until)
        if timing[0]:
            whole[0] += time.thread_time() - started
        timing[0] = False

    faults.GuardedLeafSystem._guard, status_loop.StatusDrivenLoop.tick = timed_guard, timed_tick
    try:
        bench._relayed_run(bench.hardware_scenario(inline=True), bench.task_poses(), seconds)
    finally:
        faults.GuardedLeafSystem._guard, status_loop.StatusDrivenLoop.tick = guard, tick
    counted = ticks[0] - SKIP
    return {key: (spent[key] / counted, calls[key] / counted) for key in spent}, whole[0] / counted


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="seconds of the task in (2) (default 10)")
    args = parser.parse_args(argv)
    if not args.seconds > SKIP * 0.01 + 1.0:
        parser.exit(2, f"tick_cost.py: --seconds: expected more than {SKIP * 0.01 + 1.0:g} s, "
                       f"received {args.seconds!r}\n")
    info = machine_info()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    print(f"where a tick's CPU goes, warm, {commit}\nmachine: {info['cpu']}, {info['cores']} cores, "
          f"Python {info['python']}, drake {info['drake']}\n")
    print(f"(1) Drake's cost per 10 ms tick of Python systems that do nothing ({TICKS} ticks each)")
    for case, seconds in framework_costs().items():
        print(f"  {case:40s} {seconds * 1e6:7.1f} us")
    systems, whole = controller_costs(args.seconds)
    print(f"\n(2) the controller's systems in deploy's loop, CPU per tick exclusive of the callbacks they call "
          f"(whole tick {whole * 1e6:.0f} us, these "
          f"{sum(s for s, _ in systems.values()) * 1e6:.0f} us of it; the rest: the SafetyLimiter, the station, Drake)")
    for (system, callback), (seconds, count) in sorted(systems.items(), key=lambda item: -item[1][0]):
        print(f"  {system + '.' + callback:44s} {seconds * 1e6:7.1f} us  {count:5.2f} calls")
    return 0


if __name__ == "__main__":
    sys.exit(main())
