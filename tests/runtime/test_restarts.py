"""The robot's state is judged, status after status: a stepped clock goes on, a restarted
robot (its state jumped further than its speed allows) ends the task, whether or not its
clock said so (agriq_drake/runtime/restarts.py, used by deploy)."""

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agriq_drake.params import load_robot_parameters
from agriq_drake.runtime.restarts import RestartWatch
from helpers.lcm_controller import HOUR, PERIOD, STOW, clock, run


def watched(stamps, arm_position=None):
    verdicts, watch = [], []

    def on_tick(control, context):
        if not watch:
            watch.append(RestartWatch(control.station.receivers, control.station.diagram, context,
                                      load_robot_parameters()))
        verdict = watch[0].check()
        if verdict is not None:
            verdicts.append(verdict)

    run(stamps, arm_position=arm_position, on_tick=on_tick)
    return verdicts


@pytest.mark.parametrize("step_s", [-HOUR, 1.0])
def test_a_stepped_clock_with_the_state_unchanged_goes_on(step_s):
    verdicts = watched(clock(100, step_at=50, step_s=step_s))
    assert len(verdicts) == 1, verdicts  # both streams jumped in the same tick: one line
    assert not verdicts[0].ends
    assert "the robot's state is continuous across it (a stepped clock): the task goes on" in verdicts[0].message


def test_a_restarted_robot_whose_arm_came_up_elsewhere_ends_the_task():
    stamps = clock(100)
    stamps[50:] = 1_000_000 + np.arange(50) * PERIOD * 1e6  # the robot side's clock from 1 s again
    elsewhere = STOW.copy()
    elsewhere[1] += 0.5
    verdicts = watched(stamps, arm_position=lambda k: STOW if k < 50 else elsewhere)
    assert len(verdicts) == 1 and verdicts[0].ends, verdicts
    message = verdicts[0].message
    assert message.startswith("KINOVA_JACO_STATUS: the robot's state jumped between two statuses (position[1] by "
                              "0.5 rad in "), message
    assert "a new stream (utime jumped" in message and message.endswith("the task ends here")


def test_a_robot_restarted_on_the_wall_clock_is_caught_by_its_state_alone():
    # drake-jaco-driver stamps gettimeofday(): a restarted driver's stream goes on in time.
    elsewhere = STOW.copy()
    elsewhere[3] -= 0.3
    verdicts = watched(clock(100), arm_position=lambda k: STOW if k < 50 else elsewhere)
    assert len(verdicts) == 1 and verdicts[0].ends, verdicts
    assert "position[3] by 0.3 rad in 0.01 s, at most 0.0563; the same stream)" in verdicts[0].message


def test_motion_at_the_rated_speed_and_a_continuous_joint_s_wrap_are_not_jumps():
    rate = np.radians(36.0)  # joint 2's rated speed, rad/s

    def moving(k):
        q = STOW.copy()
        q[1] += rate * PERIOD * k  # at the rated speed
        q[0] = (2 * np.pi - 0.1 + rate * PERIOD * k) % (2 * np.pi)  # a continuous joint, wrapped past a turn
        return q

    assert watched(clock(60), arm_position=moving) == []


@functools.lru_cache(maxsize=1)
def _watch_alone():
    """A RestartWatch with nothing to watch: its judgement of two readings, on their own."""
    return RestartWatch({}, None, None, load_robot_parameters())


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_float_check_of_a_continuous_state_never_clears_a_jump_the_arrays_would_find(data):
    """RestartWatch._continuous, the per-tick check on floats, says "continuous" only where the arrays'
    judgement finds no jump; moves near the bounds, wraps of the continuous joints and NaN included."""
    from types import SimpleNamespace

    watch = _watch_alone()
    rates = watch._rates
    elapsed = data.draw(st.floats(0.0, 0.6), label="elapsed")
    reading = st.floats(-20.0, 20.0)
    before, after = {}, {}
    for key in ("position", "finger_position", "articulation", "pitch", "wheel_angle"):
        size = {"position": 7, "finger_position": 3, "wheel_angle": 2}.get(key, 1)  # as the receivers hold them
        old = np.array(data.draw(st.lists(reading, min_size=size, max_size=size), label=f"{key} before"))
        reach = 0.05 + np.asarray(rates[key], float) * min(elapsed, 0.5)  # around the bounds, both sides
        scale = data.draw(st.lists(st.sampled_from([0.0, 0.5, 0.999, 1.0, 1.001, 2.0]), min_size=size,
                                   max_size=size), label=f"{key} scale")
        turns = data.draw(st.lists(st.integers(-3, 3), min_size=size, max_size=size), label=f"{key} turns")
        new = old + np.asarray(scale) * reach + 2.0 * np.pi * np.asarray(turns)
        if data.draw(st.booleans(), label=f"{key} nan"):
            new[0] = np.nan
        before[key], after[key] = old, new
    memories = (SimpleNamespace(values=before, seen_time=0.0, utime=None, restarts=0),
                SimpleNamespace(values=after, seen_time=elapsed, utime=None, restarts=0))
    assert watch._jumps(*memories) == watch._array_jumps(before, after, min(elapsed, 0.5)), (before, after)


def test_a_tick_s_small_move_is_judged_continuous_on_floats_alone():
    watch = _watch_alone()
    before = {"position": np.linspace(0.1, 0.7, 7), "finger_position": np.zeros(3), "pitch": np.array([0.1]),
              "articulation": np.zeros(1), "wheel_angle": np.array([3.0, -1.0])}
    after = {key: np.asarray(value) + 1e-3 for key, value in before.items()}
    after["position"][4] += 2.0 * np.pi  # a continuous joint's wrap
    assert watch._continuous(before, after, 0.01)
    after["pitch"] += 0.2
    assert not watch._continuous(before, after, 0.01)
    assert watch._array_jumps(before, after, 0.01) == ["pitch[0] by 0.201 rad in 0.01 s, at most 0.051"]


def test_a_robot_at_its_rated_speed_taken_in_late_and_bunched_is_not_a_jump():
    """The statuses' own clock bounds the move: two statuses 50 ms apart on the robot, taken in one
    tick apart by a busy controller (10 ms of its clock), with a joint that moved at its rated
    speed for the 50 ms."""
    from types import SimpleNamespace

    watch = _watch_alone()
    rate = float(np.asarray(watch._rates["position"])[3])
    before = {"position": np.linspace(0.1, 0.7, 7)}
    after = {"position": before["position"].copy()}
    after["position"][3] += 0.05 + rate * 0.05 - 1e-4  # the tolerance and 50 ms at the rated speed, just inside

    def memory(values, seen, utime):
        return SimpleNamespace(values=values, seen_time=seen, utime=utime, restarts=0)

    assert watch._jumps(memory(before, 1.00, 1_000_000), memory(after, 1.01, 1_050_000)) == []
    # On the controller's clock alone (a new stream: its stamps say nothing of the old one's) it would be one.
    moved = SimpleNamespace(values=after, seen_time=1.01, utime=5, restarts=1)
    assert watch._jumps(memory(before, 1.00, 1_000_000), moved) != []
