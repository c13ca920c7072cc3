"""SafetyLimiter alone: limits on what it hands over, watchdogs, safe stops, the e-stop latch, faults.

Every check is on the limiter's OUTPUTS (what the station receives and the LCM
station publishes), tick by tick, as the station samples them.
"""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from agriq_drake.params import load_robot_parameters
from agriq_drake.systems import safety_limiter as mut
from agriq_drake.systems.faults import FaultLog
from helpers.safety_report import report

PARAMS = load_robot_parameters()
PERIOD = 0.01
LOWER, UPPER = (np.array(x) for x in PARAMS.arm.position_limits_rad())
ARM_SPEED = np.array(PARAMS.arm.speed_limits_rad_per_s())
WHEEL_SPEED = PARAMS.base.wheel_speed_limit
PITCH_RATE = PARAMS.pitch.rate_limit
PITCH_LOWER, PITCH_UPPER = math.radians(PARAMS.pitch.lower_deg), math.radians(PARAMS.pitch.upper_deg)
Q_HOME = np.radians([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])
# Ticks to run each property example for (enough to see steps, accelerations, watchdogs).
TICKS = 8
# Examples of the limits property: a CI size by default; the full campaign
# (benchmarks/SAFETY_RESULTS.md) sets AGRIQ_SAFETY_EXAMPLES=100000.
EXAMPLES = int(os.environ.get("AGRIQ_SAFETY_EXAMPLES", "80"))


_SHARED = []  # the one SafetyLimiter without a fault log (building one reads the parameter file: ~10 ms)


def shared_limiter():
    """The SafetyLimiter every Bench without a fault log runs: a System holds no state (its
    Context does), so each Bench's fresh default Context starts it exactly as a new one would."""
    if not _SHARED:
        _SHARED.append(mut.SafetyLimiter(parameters=PARAMS, period=PERIOD))
    return _SHARED[0]


class Bench:
    """The limiter in a Simulator; inputs fixed per tick, outputs read after each tick.

    Each Bench has its own fresh default Context (and Simulator) of the shared limiter, so
    every example and trial starts from the limiter's initial state."""

    def __init__(self, fault_log=None, **inputs):
        self.dut = shared_limiter() if fault_log is None else mut.SafetyLimiter(
            parameters=PARAMS, period=PERIOD, fault_log=fault_log)
        self.context = self.dut.CreateDefaultContext()
        defaults = {"base.wheel_velocity_requested": [0.0, 0.0], "base.pitch_rate_requested": [0.0],
                    "arm.position_requested": Q_HOME, "arm.velocity_requested": np.zeros(7),
                    "arm.position_measured": Q_HOME, "base.pitch_measured": [0.1], "arm.status_valid": [1.0],
                    "base.status_valid": [1.0], "safety.estop": [0.0]}
        self.fix(**{**defaults, **inputs})
        self.simulator = Simulator(self.dut, self.context)
        self.simulator.Initialize()
        self.tick = 0

    def fix(self, **inputs):
        for name, value in inputs.items():
            self.dut.GetInputPort(name).FixValue(self.context, np.asarray(value, dtype=float))

    def out(self):
        port = self.dut.GetOutputPort
        return {name: np.array(port(name).Eval(self.context)) for name in (
            "base.wheel_velocity_commanded", "base.pitch_rate_commanded", "arm.position_commanded",
            "arm.velocity_commanded", "safety.stopped")}

    def step(self, **inputs):
        """Fix the inputs the station sees at the next tick, read what it receives, then run the tick."""
        self.fix(**inputs)
        seen = self.out()
        self.tick += 1
        self.simulator.AdvanceTo(self.tick * PERIOD)
        return seen

    def reasons(self):
        return self.dut.GetOutputPort("safety.reasons").Eval(self.context)


def test_a_plain_command_passes_unchanged():
    bench = Bench()
    v = np.full(7, 0.005)
    bench.step(**{"arm.velocity_requested": v, "base.wheel_velocity_requested": [0.02, 0.01]})
    seen = bench.step(**{"arm.velocity_requested": v, "base.wheel_velocity_requested": [0.02, 0.01]})
    np.testing.assert_allclose(seen["arm.velocity_commanded"], v)
    np.testing.assert_allclose(seen["base.wheel_velocity_commanded"], [0.02, 0.01])
    np.testing.assert_allclose(seen["arm.position_commanded"], Q_HOME)
    assert seen["safety.stopped"][0] == 0.0


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
anything = st.one_of(finite, st.just(math.nan), st.just(math.inf), st.just(-math.inf),
                     st.floats(min_value=-10.0, max_value=10.0))
# A request vector is all finite (beyond every limit too) or adversarial value by value: with every
# value drawn from ``anything`` alone, 3 in 5 requests hold a non-finite value and are refused, and
# the limits themselves were hardly reached (843 of 800,000 ticks not stopped in the first full run).
vector = lambda n: st.one_of(st.lists(st.floats(min_value=-10.0, max_value=10.0), min_size=n, max_size=n),  # noqa: E731
                             st.lists(anything, min_size=n, max_size=n))
# Ticks of one constant, finite request before the adversarial ones, in some examples: the arm's
# speed limits are 32 ticks of its acceleration limit away from rest.
WARMUP = 36
# Where an example starts: the home pose, or one joint near the inside edge of its margin (the
# reference starts at the first measurement, so the joint-margin clip is reached).
LIMITED = [k for k in range(7) if math.isfinite(LOWER[k])]
start = st.one_of(st.none(), st.tuples(st.sampled_from(LIMITED), st.sampled_from([-1.0, 1.0]),
                                       st.floats(min_value=0.0, max_value=0.05)))


def test_every_published_command_is_within_the_limits():
    """Adversarial requests (huge, NaN, inf, jumps) for TICKS ticks: zero violations on the outputs.

    Each hypothesis example runs a fresh Bench (a new default Context of the shared limiter)."""
    figures = {"examples": 0, "ticks": 0, "ticks_not_stopped": 0, "violations": 0, "nonfinite_request_values": 0,
               "max_wheel_speed_of_limit": 0.0, "max_pitch_rate_of_limit": 0.0, "max_arm_speed_of_limit": 0.0,
               "max_wheel_step_of_limit": 0.0, "max_arm_velocity_step_of_limit": 0.0,
               "max_arm_position_step_of_limit": 0.0, "min_joint_clearance_rad": math.inf,
               "ticks_with_the_pitch_at_a_limit": 0}
    try:
        every_published_command_is_within_the_limits(figures)
    finally:
        report("limits on the published commands (hypothesis)", **figures)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(requests=st.lists(st.tuples(vector(2), vector(1), vector(7), vector(7), st.floats(-0.2, 0.7)),
                         min_size=TICKS, max_size=TICKS),
       begin=start, warmup=st.sampled_from([0, 0, 0, WARMUP]), push=st.sampled_from([-10.0, 10.0]))
def every_published_command_is_within_the_limits(figures, requests, begin, warmup, push):
    figures["examples"] += 1
    try:
        check_the_limits(requests, figures, begin=begin, warmup=warmup, push=push)
    except AssertionError:
        figures["violations"] += 1  # (hypothesis then shrinks it and the test fails)
        raise


def check_the_limits(requests, figures, begin=None, warmup=0, push=10.0):
    q0 = Q_HOME.copy()
    if begin is not None:  # joint k, a distance inside its margin from the lower (-1) or upper (+1) end
        k, side, inside = begin
        q0[k] = (LOWER[k] + mut.JOINT_MARGIN + inside) if side < 0 else (UPPER[k] - mut.JOINT_MARGIN - inside)
    bench = Bench(**{"arm.position_measured": q0, "arm.position_requested": q0})
    previous = bench.out()
    # The warm-up pushes every joint and wheel, and the pitch, the same way (towards the limit of the
    # starting joint), then the adversarial requests follow; every tick is checked alike.
    toward = float(begin[1]) * abs(push) if begin is not None else push
    steady = ([toward] * 2, [toward], list(q0 + toward), [toward] * 7, 0.1)
    for wheels, pitch_rate, q, v, pitch in [steady] * warmup + list(requests):
        seen = bench.step(**{"base.wheel_velocity_requested": wheels, "base.pitch_rate_requested": pitch_rate,
                             "arm.position_requested": q, "arm.velocity_requested": v,
                             "base.pitch_measured": [pitch]})
        figures["ticks"] += 1
        figures["nonfinite_request_values"] += int(np.sum(~np.isfinite(np.concatenate([wheels, pitch_rate, q, v]))))
        for value in seen.values():
            assert np.all(np.isfinite(value))
        w, r = seen["base.wheel_velocity_commanded"], seen["base.pitch_rate_commanded"][0]
        qc, vc = seen["arm.position_commanded"], seen["arm.velocity_commanded"]
        assert np.all(np.abs(w) <= WHEEL_SPEED + 1e-12)
        assert abs(r) <= PITCH_RATE + 1e-12
        assert np.all(np.abs(vc) <= ARM_SPEED + 1e-12)
        stopping = seen["safety.stopped"][0] == 1.0
        used = {"max_wheel_speed_of_limit": np.max(np.abs(w)) / WHEEL_SPEED,
                "max_pitch_rate_of_limit": abs(r) / PITCH_RATE,
                "max_arm_speed_of_limit": np.max(np.abs(vc) / ARM_SPEED)}
        if not stopping:
            figures["ticks_not_stopped"] += 1
            used.update({
                "max_wheel_step_of_limit": np.max(np.abs(w - previous["base.wheel_velocity_commanded"]))
                / (mut.WHEEL_ACCELERATION_LIMIT * PERIOD),
                "max_arm_velocity_step_of_limit": np.max(np.abs(vc - previous["arm.velocity_commanded"]))
                / (mut.ARM_ACCELERATION_LIMIT * PERIOD),
                "max_arm_position_step_of_limit": np.max(np.abs(qc - previous["arm.position_commanded"])
                                                         / (ARM_SPEED * PERIOD))})
        for name, value in used.items():
            figures[name] = max(figures[name], float(value))
        if not stopping:  # accelerations and steps (a stop goes to zero at once, by design)
            assert np.all(np.abs(w - previous["base.wheel_velocity_commanded"])
                          <= mut.WHEEL_ACCELERATION_LIMIT * PERIOD + 1e-12)
            assert np.all(np.abs(vc - previous["arm.velocity_commanded"])
                          <= mut.ARM_ACCELERATION_LIMIT * PERIOD + 1e-12)
            assert np.all(np.abs(qc - previous["arm.position_commanded"]) <= ARM_SPEED * PERIOD + 1e-9)
        limited = np.isfinite(LOWER)
        figures["min_joint_clearance_rad"] = min(figures["min_joint_clearance_rad"], float(np.min(np.minimum(
            qc[limited] - (LOWER[limited] + mut.JOINT_MARGIN), UPPER[limited] - mut.JOINT_MARGIN - qc[limited]))))
        assert np.all(qc[limited] >= LOWER[limited] + mut.JOINT_MARGIN - 1e-12)
        assert np.all(qc[limited] <= UPPER[limited] - mut.JOINT_MARGIN + 1e-12)
        figures["ticks_with_the_pitch_at_a_limit"] += int(pitch >= PITCH_UPPER - mut.PITCH_MARGIN
                                                          or pitch <= PITCH_LOWER + mut.PITCH_MARGIN)
        if pitch >= PITCH_UPPER - mut.PITCH_MARGIN:
            assert r <= 0.0
        if pitch <= PITCH_LOWER + mut.PITCH_MARGIN:
            assert r >= 0.0
        previous = seen


def test_the_wheel_speed_limit_holds_once_the_ramp_reaches_it():
    """The property's examples are too short for the wheels' ramp (3 rad/s^2 to 6.32 rad/s: 2.1 s):
    here they are pushed for 3 s, beyond the limit, one way on each side."""
    bench = Bench()
    ramp = mut.WHEEL_ACCELERATION_LIMIT * PERIOD
    previous = np.zeros(2)
    for _ in range(300):
        seen = bench.step(**{"base.wheel_velocity_requested": [100.0, -100.0]})
        wheels = seen["base.wheel_velocity_commanded"]
        assert np.all(np.abs(wheels) <= WHEEL_SPEED + 1e-12)
        assert np.all(np.abs(wheels - previous) <= ramp + 1e-12)
        previous = wheels
    np.testing.assert_allclose(wheels, [WHEEL_SPEED, -WHEEL_SPEED])  # at the limit, not short of it


def test_no_joint_velocity_pushes_past_a_limit():
    at_limit = Q_HOME.copy()
    at_limit[1] = UPPER[1] - mut.JOINT_MARGIN / 2  # joint 2 inside the margin
    bench = Bench(**{"arm.position_measured": at_limit})
    for _ in range(5):
        seen = bench.step(**{"arm.velocity_requested": np.full(7, 0.3)})
    assert seen["arm.velocity_commanded"][1] == 0.0 and seen["arm.velocity_commanded"][0] > 0.0


@pytest.mark.parametrize("part, watchdog", [("base", mut.BASE_WATCHDOG), ("arm", mut.ARM_WATCHDOG)])
def test_a_request_that_stops_being_valid_is_held_until_its_watchdog_then_stops_in_one_tick(part, watchdog):
    bench = Bench()
    good = {"base.wheel_velocity_requested": [0.02, 0.02], "arm.velocity_requested": np.full(7, 0.01)}
    for _ in range(3):
        bench.step(**good)
    name = "base.wheel_velocity_requested" if part == "base" else "arm.velocity_requested"
    bad = {**good, name: np.full(2 if part == "base" else 7, np.nan)}
    held = []
    for k in range(int(round(watchdog / PERIOD)) + 2):
        seen = bench.step(**bad)
        held.append(seen["safety.stopped"][0] == 0.0)
    # Held (the last valid request) while younger than the watchdog, then a stop.
    assert all(held[:int(round(watchdog / PERIOD))]) and not held[-1]
    np.testing.assert_array_equal(seen["arm.velocity_commanded"], np.zeros(7))
    np.testing.assert_array_equal(seen["base.wheel_velocity_commanded"], np.zeros(2))
    assert any(reason.startswith(f"{part} watchdog") for reason in bench.reasons())
    # A valid request again resumes (from rest, within the acceleration limit).
    seen = bench.step(**good)
    seen = bench.step(**good)
    assert seen["safety.stopped"][0] == 0.0


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 0.3), st.sampled_from(["arm.status_valid", "base.status_valid"]))
def test_a_status_that_becomes_invalid_stops_everything_within_one_tick(speed, which):
    bench = Bench()
    good = {"base.wheel_velocity_requested": [speed * 2, speed * 2], "arm.velocity_requested": np.full(7, speed)}
    for _ in range(40):
        bench.step(**good)
    measured = Q_HOME + 0.01
    seen = bench.step(**{**good, which: [0.0], "arm.position_measured": measured})
    assert seen["safety.stopped"][0] == 1.0
    np.testing.assert_array_equal(seen["arm.velocity_commanded"], np.zeros(7))
    np.testing.assert_array_equal(seen["base.wheel_velocity_commanded"], np.zeros(2))
    assert seen["base.pitch_rate_commanded"][0] == 0.0
    # Held at the last pose measured with a valid status: this one if the arm's status
    # is still valid, the one before if it is the arm's status that went bad.
    held = measured if which == "base.status_valid" else Q_HOME
    np.testing.assert_allclose(seen["arm.position_commanded"], held)
    for _ in range(5):  # and held there, whatever the measurement does meanwhile
        seen = bench.step(**{**good, which: [0.0], "arm.position_measured": measured + 0.2})
    np.testing.assert_allclose(seen["arm.position_commanded"], held)


def test_nothing_moves_before_the_first_valid_status_and_the_hold_is_never_zeros():
    bench = Bench(**{"arm.status_valid": [0.0], "arm.position_measured": np.zeros(7)})
    for _ in range(10):
        seen = bench.step(**{"arm.velocity_requested": np.full(7, 0.2), "base.wheel_velocity_requested": [1, 1]})
        assert seen["safety.stopped"][0] == 1.0
        np.testing.assert_array_equal(seen["arm.velocity_commanded"], np.zeros(7))
    assert "arm status not valid (none yet, or stale)" in bench.reasons()
    # The first valid status: the position reference starts from it, not from zeros.
    bench.step(**{"arm.status_valid": [1.0], "arm.position_measured": Q_HOME, "arm.position_requested": Q_HOME})
    seen = bench.step(**{"arm.position_requested": Q_HOME})
    np.testing.assert_allclose(seen["arm.position_commanded"], Q_HOME)


def test_the_estop_latches_within_one_tick_until_an_explicit_reset():
    bench = Bench()
    good = {"base.wheel_velocity_requested": [0.5, 0.5], "arm.velocity_requested": np.full(7, 0.2)}
    for _ in range(30):
        bench.step(**good)
    seen = bench.step(**{**good, "safety.estop": [mut.ESTOP_STOP]})
    assert seen["safety.stopped"][0] == 1.0 and not np.any(seen["arm.velocity_commanded"])
    assert not np.any(seen["base.wheel_velocity_commanded"])
    for value in (mut.ESTOP_NONE, mut.ESTOP_STOP, 7.0):  # nothing but a reset clears it
        for _ in range(3):
            seen = bench.step(**{**good, "safety.estop": [value]})
            assert seen["safety.stopped"][0] == 1.0
    assert bench.reasons()[0].startswith("e-stop latched")
    bench.step(**{**good, "safety.estop": [mut.ESTOP_RESET]})
    seen = bench.step(**{**good, "safety.estop": [mut.ESTOP_RESET]})
    assert seen["safety.stopped"][0] == 0.0
    assert 0.0 < seen["arm.velocity_commanded"][0] <= 2 * mut.ARM_ACCELERATION_LIMIT * PERIOD  # from rest


def test_a_controller_fault_stops_for_good_and_is_reported():
    log = FaultLog()
    bench = Bench(fault_log=log)
    good = {"arm.velocity_requested": np.full(7, 0.05)}
    for _ in range(10):
        bench.step(**good)
    log.record(0.1, "supervisor", "_tick", RuntimeError("boom"))
    seen = bench.step(**good)
    assert seen["safety.stopped"][0] == 1.0
    for _ in range(20):
        seen = bench.step(**good)
        assert seen["safety.stopped"][0] == 1.0 and not np.any(seen["arm.velocity_commanded"])
    assert any("controller fault: supervisor._tick" in r and "RuntimeError: boom" in r for r in bench.reasons())


def test_bad_period_is_named():
    with pytest.raises(ValueError, match=r"period: expected a finite time > 0 s, received 0.0"):
        mut.SafetyLimiter(parameters=PARAMS, period=0.0)


# Randomized watchdog trials (docs/safety.md rules 1-2): a CI size; the full campaign sets
# AGRIQ_SAFETY_TRIALS=1000.
WATCHDOG_TRIALS = int(os.environ.get("AGRIQ_SAFETY_TRIALS", "15"))


@pytest.mark.parametrize("part, watchdog", [("base", mut.BASE_WATCHDOG), ("arm", mut.ARM_WATCHDOG)])
def test_watchdog_randomized_trials_zero_misses(part, watchdog):
    """Random speeds, random moments and kinds of invalid request (NaN, inf): the published
    command is held while the last valid one is younger than the watchdog and is zero from
    the first tick after it; measured on the outputs, counted over every trial."""
    rng = np.random.default_rng(7 if part == "base" else 8)
    name = "base.wheel_velocity_requested" if part == "base" else "arm.velocity_requested"
    published = "base.wheel_velocity_commanded" if part == "base" else "arm.velocity_commanded"
    size = 2 if part == "base" else 7
    ticks = int(round(watchdog / PERIOD))
    misses = []
    held_ages, stop_ages = [], []  # per trial: the oldest age still held, the first age stopped
    for trial in range(WATCHDOG_TRIALS):
        bench = Bench()
        speed = rng.uniform(0.001, 0.01) * rng.choice([-1.0, 1.0])
        good = {"base.wheel_velocity_requested": [0.0, 0.0], "arm.velocity_requested": np.zeros(7)}
        good[name] = np.full(size, speed)
        for _ in range(int(rng.integers(3, 30))):
            bench.step(**good)
        bad = dict(good)
        bad[name] = np.full(size, speed)
        bad[name][int(rng.integers(size))] = rng.choice([np.nan, np.inf, -np.inf])
        held, stopped = [], []
        for k in range(ticks + 3):
            seen = bench.step(**bad)[published]
            # Tick k sees a last valid request k + 1 ticks old (the one of the tick before the first bad one).
            age = (k + 1) * PERIOD
            expected_zero = age > watchdog + 1e-9
            if expected_zero != (not np.any(seen)):
                misses.append((trial, k, seen.tolist()))
            (stopped if not np.any(seen) else held).append(age)
        held_ages.append(max(held, default=0.0))
        stop_ages.append(min(stopped, default=math.inf))
    report(f"{part} watchdog ({watchdog * 1e3:.0f} ms) on the limiter's outputs", trials=WATCHDOG_TRIALS,
           misses=len(misses), ticks=WATCHDOG_TRIALS * (ticks + 3), max_held_age_ms=1e3 * max(held_ages),
           min_stop_age_ms=1e3 * min(stop_ages), max_stop_age_ms=1e3 * max(stop_ages))
    assert misses == [], misses[:5]


def test_the_limiters_clip_is_numpys_bit_for_bit():
    from agriq_drake.systems.safety_limiter import _clip

    rng = np.random.default_rng(3)
    values = np.array([-0.0, 0.0, np.nan, np.inf, -np.inf, 1.0, -1.0, 0.5, -0.5, 1e308, -1e308])
    for _ in range(3000):
        x, lower, upper = (rng.choice(values, 7) for _ in range(3))
        assert _clip(x, lower, upper).tobytes() == np.clip(x, lower, upper).tobytes()
    assert float(_clip(0.3, -0.1, 0.1)) == 0.1


def test_the_fingers_are_limited_in_speed_and_range_and_stop_with_the_arm():
    closed, limit = PARAMS.hand.closed_rad, PARAMS.hand.speed_limit
    fingers = {"hand.finger_position_measured": [0.5, closed, 0.0]}
    bench = Bench(**fingers)
    ask = {"hand.finger_velocity_requested": [5.0, 0.3, -0.3]}
    bench.step(**ask)
    seen = bench.step(**ask)
    # Speed-limited; the closed finger is not closed further, the open one not opened further.
    np.testing.assert_allclose(bench.dut.GetOutputPort("hand.finger_velocity_commanded").Eval(bench.context),
                               [limit, 0.0, 0.0])
    assert seen["safety.stopped"][0] == 0.0
    bench.step(**{"safety.estop": [float(mut.ESTOP_STOP)]})
    assert not np.any(bench.dut.GetOutputPort("hand.finger_velocity_commanded").Eval(bench.context))
    # A finger request that is not finite is no request: the arm's watchdog then stops the fingers too.
    bench = Bench(**fingers)
    bench.step(**ask)
    bench.step(**{"hand.finger_velocity_requested": [np.nan, 0.0, 0.0]})
    for _ in range(int(round(mut.ARM_WATCHDOG / PERIOD)) + 1):
        bench.step()
    assert bench.out()["safety.stopped"][0] == 1.0
    assert not np.any(bench.dut.GetOutputPort("hand.finger_velocity_commanded").Eval(bench.context))
    assert any("arm watchdog" in reason for reason in bench.reasons())
