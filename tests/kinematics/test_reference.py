"""The kinematics hold the numbers of the committed reference fixture.

``reference/kinematics_reference.npz`` (written by ``reference/make_reference.py``
with the numpy implementation the compiled core replaced) holds FK, the Jacobian,
the swivel angle, every branch of ``swivel_ik`` and the batched ``best_swivel_ik``
on 2,000 seeded poses, singular families included, and the whole body's pose and
Jacobian on 500 q. Whatever implements the equations must return them:

- to ``TOLERANCE`` (1e-12) in every number, exactly in validity and reason;
- where the equations themselves are ill-conditioned, to what they determine
  (``agreement`` says which, and ``benchmarks/core_agreement.py`` measures it on
  100,000 poses): c and c_mod to 1e-12 plus ``GRAM_ROUNDING`` eps / c, the
  rounding of c = sqrt(lambda_min / lambda_max) from the Gram matrix's
  eigenvalues (it matters only where c is below about 1e-4, near a singularity);
  the best swivel angle to ``BRACKET`` (its c_mod as above); the best branch
  except where two branches tie (their c_mod equal as above); the feasible
  swivel set as a set (a limit touching its sinusoid tangentially can add or
  drop a sliver of ``SLIVER`` rad).
"""

import importlib.util
import pathlib

import numpy as np
import pytest

from agriq_drake.kinematics import jaco2

REFERENCE = pathlib.Path(__file__).parent / "reference" / "kinematics_reference.npz"
TOLERANCE = 1e-12
GRAM_ROUNDING = 4.0  # c's rounding from the Gram eigenvalues is about eps / c (measured: at most 1.5)
# Where c_mod is flat to rounding at its maximum, the search's zoom may settle a few
# of its last stages' steps away: the angle is determined to this, its c_mod to 1e-12.
BRACKET = 1e-5  # rad
# A limit tangent to a sinusoid of small amplitude (the q6 = pi family) cuts a
# sliver whose width is that of rounding amplified by 1 / sqrt(amplitude).
SLIVER = 1e-5  # rad
NUMBERS = ("fk", "jacobian", "wb_X_OE", "wb_jacobian")
INDICES = ("ik_c_mod", "ik_c_mod_paper", "best_c_mod")  # c_mod: 1e-12 + GRAM_ROUNDING eps / c
ANGLES = ("ik_q", "swivel_angle")  # compared modulo 2 pi
EXACT = ("ik_valid", "ik_reason", "best_success", "best_reason")


def angle_error(a, b):
    return np.abs(np.mod(a - b + np.pi, 2 * np.pi) - np.pi)


def feasible_set_error(ref_breaks, ref_valid, breaks, valid):
    """Largest measure (rad) of the symmetric difference of two feasible swivel sets,
    per pose and branch: breaks (..., 10), segment validity (..., 9)."""
    ref_b, ref_v = ref_breaks.reshape(-1, 10), ref_valid.reshape(-1, 9)
    b, v = breaks.reshape(-1, 10), valid.reshape(-1, 9)
    worst = 0.0
    for k in np.flatnonzero(np.any(ref_b != b, axis=-1) | np.any(ref_v != v, axis=-1)):
        worst = max(worst, _measure(ref_b[k], ref_v[k], b[k], v[k]))
    return worst


def _intervals(breaks, valid):
    return [(breaks[k], breaks[k + 1]) for k in range(9) if valid[k] and breaks[k + 1] > breaks[k]]


def _measure(ref_breaks, ref_valid, breaks, valid):
    """Measure of the symmetric difference of two unions of intervals in [0, 2 pi]."""
    points = sorted(set(ref_breaks.tolist()) | set(breaks.tolist()))
    a, b = _intervals(ref_breaks, ref_valid), _intervals(breaks, valid)
    total = 0.0
    for lo, hi in zip(points[:-1], points[1:]):
        mid = 0.5 * (lo + hi)
        if any(s <= mid <= e for s, e in a) != any(s <= mid <= e for s, e in b):
            total += hi - lo
    return total


def agreement(reference, got):
    """{check: largest error} of ``got`` against ``reference`` (dicts of arrays), each
    to be held to ``LIMITS[check]``."""
    errors = {}
    for name in NUMBERS:
        errors[name] = float(np.abs(got[name] - reference[name]).max(initial=0.0))
    for name in ANGLES:
        errors[name] = float(angle_error(got[name], reference[name]).max(initial=0.0))
    for name in EXACT:
        errors[name] = float(np.count_nonzero(got[name] != reference[name]))
    for name in INDICES:
        # The error in units of the allowance: at most 1 passes.
        c = np.maximum(got[name], reference[name])
        allowance = TOLERANCE + GRAM_ROUNDING * np.finfo(float).eps / np.where(c > 0.0, c, np.inf)
        errors[name] = float((np.abs(got[name] - reference[name]) / allowance).max(initial=0.0))
        errors[name + "_beyond_1e-12"] = float(np.count_nonzero(np.abs(got[name] - reference[name]) > TOLERANCE))
    same = got["best_branch"] == reference["best_branch"]
    # A different branch is a tie: its c_mod is the reference's (best_c_mod above).
    errors["best_branch_ties"] = float(np.count_nonzero(~same))
    errors["best_swivel"] = float(angle_error(got["best_swivel"], reference["best_swivel"])[same].max(initial=0.0))
    errors["best_q"] = float(angle_error(got["best_q"], reference["best_q"])[same].max(initial=0.0))
    errors["feasible_set"] = feasible_set_error(reference["best_breaks"], reference["best_segment_valid"],
                                                got["best_breaks"], got["best_segment_valid"])
    return errors


LIMITS = {**{name: TOLERANCE for name in NUMBERS + ANGLES}, **{name: 1.0 for name in INDICES},
          **{name: 0.0 for name in EXACT}, "best_swivel": BRACKET, "best_q": 10 * BRACKET, "feasible_set": SLIVER}


def failures(errors):
    """The checks of ``agreement`` beyond their limits."""
    return {k: v for k, v in errors.items() if k in LIMITS and v > LIMITS[k]}


def generator():
    spec = importlib.util.spec_from_file_location("make_reference", REFERENCE.with_name("make_reference.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


def test_every_output_matches_the_reference(reference):
    errors = agreement(reference, generator().compute(reference))
    assert not failures(errors), f"differs from the reference: {errors}"


def test_a_tied_branch_reaches_the_reference_c_mod(reference):
    got = generator().compute(reference)
    for i in np.flatnonzero(got["best_branch"] != reference["best_branch"]):
        at_reference = jaco2.swivel_ik(reference["X"][i], float(reference["best_swivel"][i]))
        assert at_reference.c_mod[reference["best_branch"][i]] == pytest.approx(got["best_c_mod"][i], abs=1e-12)


def test_single_pose_calls_match_the_reference(reference):
    for i in range(0, reference["X"].shape[0], 10):
        one = jaco2.swivel_ik(reference["X"][i], float(reference["swivel"][i]))
        np.testing.assert_array_equal(one.valid, reference["ik_valid"][i])
        assert int(one.reason) == reference["ik_reason"][i]
        assert angle_error(one.q, reference["ik_q"][i]).max() <= TOLERANCE
        assert np.abs(one.c_mod - reference["ik_c_mod"][i]).max() <= TOLERANCE
        best = jaco2.best_swivel_ik(reference["X"][i])
        assert abs(float(best.c_mod) - reference["best_c_mod"][i]) <= TOLERANCE


def test_the_comparison_sees_a_difference(reference):
    """The check itself: a changed number, a flipped validity, a moved feasible set."""
    got = {k: v.copy() for k, v in reference.items()}
    well_conditioned = np.argwhere(reference["ik_c_mod"] > 0.1)[0]
    got["ik_c_mod"][tuple(well_conditioned)] += 1e-11
    got["ik_valid"][7, 3] = ~got["ik_valid"][7, 3]
    got["best_segment_valid"][11, 0] = ~got["best_segment_valid"][11, 0]
    got["best_swivel"][13] += 1e-4
    errors = agreement(reference, got)
    assert set(failures(errors)) >= {"ik_c_mod", "ik_valid", "feasible_set", "best_swivel"}
    assert not failures(agreement(reference, reference))
