"""The report's outcome per target (agriq_drake.report): the ground truth decides "placed"."""

import pytest

from agriq_drake.planning.pick_sequence import TargetOutcome
from agriq_drake.report import table_rows
from agriq_drake.runtime.simulate import SampleTruth

IN_BOX = SampleTruth((0.1, 0.2, 0.55), True, True)
ON_GROUND = SampleTruth((0.3, -0.2, 0.06), False, True)
FALLING = SampleTruth((0.1, 0.2, 0.40), False, False)
RELEASED = dict(reached=True, placed=True, hand="released", reason="reached and placed")


def row(outcome, sample):
    return table_rows(["grape_0"], [outcome], {}, None if sample is None else [sample])[0]


@pytest.mark.parametrize("outcome, sample, word, placed", [
    (TargetOutcome(0, **RELEASED), IN_BOX, "placed", True),
    (TargetOutcome(0, **RELEASED), ON_GROUND, "dropped", False),
    (TargetOutcome(0, **RELEASED), FALLING, "dropped", False),
    (TargetOutcome(0, reached=True, hand="missed", reason="reached; the fingers closed on nothing (missed)"),
     ON_GROUND, "missed", False),
    (TargetOutcome(0, reached=True, hand="lost", reason="reached; the sample was lost in phase place"),
     ON_GROUND, "lost", False),
    (TargetOutcome(0, reached=True, reason="reached"), ON_GROUND, "reached", False),
    (TargetOutcome(0, reason="infeasible: out of reach"), ON_GROUND, "not", False),
    # A sample in the container that the supervisor did not release there is still in the box.
    (TargetOutcome(0, reached=True, hand="grasped", reason="reached"), IN_BOX, "placed", True),
    # On the robot there is no ground truth: the hand's verdict decides.
    (TargetOutcome(0, **RELEASED), None, "placed", True),
    (TargetOutcome(0, reached=True, hand="missed", reason="missed"), None, "missed", False),
])
def test_the_outcome_is_placed_only_when_the_ground_truth_has_the_sample_in_the_container(outcome, sample, word,
                                                                                          placed):
    r = row(outcome, sample)
    assert (r["outcome"], r["placed"]) == (word, placed)
    assert r["sample_in_container"] == (None if sample is None else sample.in_container)
    assert r["sample_final_position_m"] == (None if sample is None else list(sample.position))
    assert r["hand"] == outcome.hand


def test_a_dropped_sample_s_reason_says_where_it_ended_instead_of_placed():
    assert row(TargetOutcome(0, **RELEASED), ON_GROUND)["reason"] == (
        "reached and released over the container, but the sample is not in it: at (0.300, -0.200, 0.060) m in {O}")
    assert row(TargetOutcome(0, **RELEASED), FALLING)["reason"].endswith("at (0.100, 0.200, 0.400) m in {O}, "
                                                                         "still moving")
    assert row(TargetOutcome(0, **RELEASED), IN_BOX)["reason"] == "reached and placed"
