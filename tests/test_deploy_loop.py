"""``agriq deploy``'s status-driven loop (deploy_command.StatusDrivenLoop).

Two properties the latency target rests on (issue 6 section 5):

- the command computed from a status goes out in the tick that took the status
  in, for the arm and for the base (pipeline depth 0), measured by perturbing one
  status in a run driven exactly as deploy drives it (benchmarks/lcm.py (1b));
- taking the statuses in between a tick's publish and its updates does not let
  the SafetyLimiter forget what it published: its step and acceleration limits
  are relative to the command that went out.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from agriq_drake.systems import safety_limiter as limiter_module

ROOT = Path(__file__).resolve().parents[1]
PERIOD = 0.01
Q = np.radians([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])


def load_lcm_benchmark():
    # benchmarks/lcm.py by path: as a module named ``lcm`` it would shadow the LCM package.
    spec = importlib.util.spec_from_file_location("agriq_lcm_benchmark", ROOT / "benchmarks" / "lcm.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_a_status_reaches_the_command_of_the_tick_that_took_it_in():
    bench = load_lcm_benchmark()
    depth = bench.bench_depth(dict(bench.QUICK))
    probes = {p["device"]: p for p in depth["probes"]}
    # The first command that differs is stamped one tick after the controller's time at the
    # take-in: the one published at the end of that same tick.
    assert depth["arm"] == 0, depth
    assert depth["base"] == 0, depth
    assert probes["arm"]["first_change_ticks"] == 1 and probes["base"]["first_change_ticks"] == 1, depth


class LimiterBench:
    """A SafetyLimiter with fixed inputs, stepped one tick at a time like the controller."""

    def __init__(self):
        self.dut = limiter_module.SafetyLimiter(period=PERIOD)
        self.context = self.dut.CreateDefaultContext()
        self.fix(**{"base.wheel_velocity_requested": [0.0, 0.0], "base.pitch_rate_requested": [0.0],
                    "arm.position_requested": Q, "arm.velocity_requested": np.full(7, 0.5),
                    "arm.position_measured": Q, "base.pitch_measured": [0.1], "arm.status_valid": [0.0],
                    "base.status_valid": [1.0], "safety.estop": [0.0]})
        self.simulator = Simulator(self.dut, self.context)
        self.simulator.Initialize()
        self.tick = 0

    def fix(self, **inputs):
        for name, value in inputs.items():
            self.dut.GetInputPort(name).FixValue(self.context, np.asarray(value, dtype=float))

    def velocity(self):
        return np.array(self.dut.GetOutputPort("arm.velocity_commanded").Eval(self.context))

    def advance(self, ticks=1):
        # To whole ticks (k * PERIOD, as the periodic events): sums of 0.01 would overshoot an event.
        self.tick += ticks
        self.simulator.AdvanceTo(self.tick * PERIOD)


@pytest.mark.parametrize("commit_first", [True, False])
def test_the_limiter_steps_from_what_it_published_when_inputs_change_before_the_updates(commit_first):
    step = limiter_module.ARM_ACCELERATION_LIMIT * PERIOD
    bench = LimiterBench()
    bench.advance(5)  # arm status not valid: a safe stop, zero velocity published
    np.testing.assert_array_equal(bench.velocity(), 0.0)
    # Deploy's order: the status becomes valid after the publish of this instant, before its updates.
    if commit_first:
        bench.dut.ExecuteForcedEvents(bench.context, publish=False)  # StatusDrivenLoop.tick, step 1
    bench.fix(**{"arm.status_valid": [1.0]})
    bench.advance()
    jump = np.max(np.abs(bench.velocity()))
    if commit_first:
        assert jump == pytest.approx(step, abs=1e-12)  # one acceleration step from the published zero
    else:
        # Without the commit the periodic update records the decision the new input makes (a
        # start), not the stop that went out, and the next command is two steps from it: the
        # sequence this test builds does reach the failure it guards against.
        assert jump == pytest.approx(2 * step, abs=1e-12)


def test_the_limiter_commits_once_per_instant():
    bench = LimiterBench()
    bench.fix(**{"arm.status_valid": [1.0]})
    bench.advance(3)
    before = np.max(np.abs(bench.velocity()))
    bench.dut.ExecuteForcedEvents(bench.context, publish=False)
    bench.dut.ExecuteForcedEvents(bench.context, publish=False)  # a second commit of the same instant: no-op
    bench.advance()
    assert np.max(np.abs(bench.velocity())) == pytest.approx(before + limiter_module.ARM_ACCELERATION_LIMIT * PERIOD)
