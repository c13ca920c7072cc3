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

from agriq_drake.systems import safety_limiter as limiter_module
from test_safety_limiter import PERIOD, Bench

ROOT = Path(__file__).resolve().parents[1]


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


def limiter_bench():
    """test_safety_limiter's Bench (the limiter's outputs tick by tick), started in a safe stop
    (arm status not valid) with a velocity request the stop holds back."""
    bench = Bench(**{"arm.velocity_requested": np.full(7, 0.5), "arm.status_valid": [0.0]})
    bench.velocity = lambda: np.array(bench.dut.GetOutputPort("arm.velocity_commanded").Eval(bench.context))

    def advance(ticks=1):
        # To whole ticks (k * PERIOD, as the periodic events): sums of 0.01 would overshoot an event.
        bench.tick += ticks
        bench.simulator.AdvanceTo(bench.tick * PERIOD)

    bench.advance = advance
    return bench


@pytest.mark.parametrize("commit_first", [True, False])
def test_the_limiter_steps_from_what_it_published_when_inputs_change_before_the_updates(commit_first):
    step = limiter_module.ARM_ACCELERATION_LIMIT * PERIOD
    bench = limiter_bench()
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
    bench = limiter_bench()
    bench.fix(**{"arm.status_valid": [1.0]})
    bench.advance(3)
    before = np.max(np.abs(bench.velocity()))
    bench.dut.ExecuteForcedEvents(bench.context, publish=False)
    bench.dut.ExecuteForcedEvents(bench.context, publish=False)  # a second commit of the same instant: no-op
    bench.advance()
    assert np.max(np.abs(bench.velocity())) == pytest.approx(before + limiter_module.ARM_ACCELERATION_LIMIT * PERIOD)
