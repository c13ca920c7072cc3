"""The hand's verdicts: grasped, missed, lost and opened, from the finger angles alone."""

import numpy as np
import pytest

from agriq_drake.planning import hand as mut
from agriq_drake.planning.hand import Grip, HandCommand, HandLimits, Verdict

LIMITS = HandLimits(closed=1.34, speed_limit=1.0)
DT = 0.01


def run(command, fingers_at, seconds, grip=None, start=0.0):
    """Ticks of ``command`` for ``seconds``; ``fingers_at(t, velocity)`` is the measured hand
    after the last tick's request. Returns the grip and the verdict after each tick."""
    grip = grip or Grip()
    verdicts = []
    velocity = np.zeros(3)
    for k in range(int(round(seconds / DT))):
        t = start + k * DT
        grip = mut.step(LIMITS, grip, command, fingers_at(t, velocity), t)
        velocity = grip.velocity
        verdicts.append(grip.verdict)
    return grip, verdicts


class Hand:
    """Fingers that follow the request, each stopping at its object's angle (NaN: none)."""

    def __init__(self, stops, start=0.0):
        self.q = np.full(3, start)
        self.stops = np.asarray(stops, dtype=float)

    def __call__(self, t, velocity):
        self.q = np.clip(self.q + velocity * DT, 0.0, LIMITS.closed)
        met = np.isfinite(self.stops) & (self.q > self.stops)
        self.q[met] = self.stops[met]
        return self.q.copy()


def test_closing_on_an_object_is_grasped_once_the_fingers_stall_short_of_closed():
    grip, verdicts = run(HandCommand.CLOSE, Hand([0.7, 0.7, 0.75]), 2.0)
    assert verdicts[0] == Verdict.MOVING and grip.verdict == Verdict.GRASPED
    assert np.allclose(grip.grasp, [0.7, 0.7, 0.75])
    assert np.all(grip.velocity > 0.0)  # it keeps pressing
    # Once the last finger stopped (0.75 rad at 0.8 rad/s: 0.9375 s) and STALL_TIME passed, give
    # or take the STALL_STEP it last moved by (0.025 s) and a tick.
    first = verdicts.index(Verdict.GRASPED) * DT
    assert 0.9375 + mut.STALL_TIME - mut.STALL_STEP / 0.8 - DT <= first <= 0.9375 + mut.STALL_TIME + DT


def test_closing_on_nothing_is_missed_and_one_finger_on_an_object_is_not_a_grasp():
    grip, _ = run(HandCommand.CLOSE, Hand([np.nan, np.nan, np.nan]), 2.5)
    assert grip.verdict == Verdict.MISSED
    grip, _ = run(HandCommand.CLOSE, Hand([0.6, np.nan, np.nan]), 2.5)
    assert grip.verdict == Verdict.MISSED


def test_an_object_that_slips_out_after_the_grasp_is_lost():
    fingers = Hand([0.7, 0.7, 0.7])
    grip, _ = run(HandCommand.CLOSE, fingers, 1.5)
    assert grip.verdict == Verdict.GRASPED
    fingers.stops[:] = np.nan  # the object is gone: the fingers close on
    grip, verdicts = run(HandCommand.CLOSE, fingers, 1.0, grip=grip, start=1.5)
    assert grip.verdict == Verdict.LOST
    # As soon as the fingers passed their grasp by SLIP_ANGLE (0.15 rad at 0.8 rad/s: 0.19 s).
    assert verdicts.index(Verdict.LOST) * DT <= mut.SLIP_ANGLE / 0.8 + 2 * DT


def test_a_grasp_that_holds_stays_grasped_and_opening_ends_opened():
    fingers = Hand([0.7, 0.7, 0.7])
    grip, _ = run(HandCommand.CLOSE, fingers, 3.0)
    assert grip.verdict == Verdict.GRASPED
    fingers.stops[:] = np.nan
    grip, verdicts = run(HandCommand.OPEN, fingers, 1.5, grip=grip, start=3.0)
    assert verdicts[0] == Verdict.MOVING and grip.verdict == Verdict.OPENED
    assert np.all(fingers.q <= mut.OPEN_TOLERANCE) and not np.any(grip.velocity)


def test_hold_stops_the_fingers_and_a_bad_measurement_requests_no_motion():
    grip, _ = run(HandCommand.CLOSE, Hand([np.nan] * 3), 0.3)
    assert np.all(grip.velocity > 0.0)
    held = mut.step(LIMITS, grip, HandCommand.HOLD, np.full(3, 0.2), 0.3)
    assert held.verdict == Verdict.IDLE and not np.any(held.velocity)
    blind = mut.step(LIMITS, grip, HandCommand.CLOSE, [0.2, np.nan, 0.2], 0.3)
    assert not np.any(blind.velocity) and blind.verdict == grip.verdict


def test_a_command_that_is_not_one_is_refused():
    with pytest.raises(ValueError):
        mut.step(LIMITS, Grip(), 7, np.zeros(3), 0.0)
