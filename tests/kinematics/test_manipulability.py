"""Tests of agriq_drake.kinematics.manipulability (paper eq. 21-26, both readings)."""

import numpy as np
import pytest

from agriq_drake.kinematics import jaco2
from agriq_drake.kinematics import manipulability as mut

MODEL = jaco2.default_model()


def test_inverse_condition_number_is_one_over_the_2_norm_condition_number():
    rng = np.random.default_rng(0)
    for shape in ((6, 7), (3, 7), (2, 5)):
        J = rng.normal(size=(200,) + shape)
        np.testing.assert_allclose(mut.inverse_condition_number(J), 1.0 / np.linalg.cond(J), rtol=1e-9)


def test_inverse_condition_number_of_rank_deficient_and_zero_matrices_is_zero():
    J = np.zeros((3, 7))
    J[0, 0] = 1.0
    J[1, 1] = 1.0
    assert mut.inverse_condition_number(J) == pytest.approx(0.0, abs=1e-7)
    assert mut.inverse_condition_number(np.zeros((3, 7))) == 0.0


def test_penalty_is_one_at_mid_range_zero_at_the_limits_and_one_on_continuous_joints():
    lower = np.array([-np.inf, 0.5, -np.inf])
    upper = np.array([np.inf, 5.8, np.inf])  # the paper's Fig. 5 range
    for variant in mut.VARIANTS:
        mid = mut.penalty_factors([[1.0, 3.15, 2.0]], lower, upper, variant=variant)
        np.testing.assert_allclose(mid, [[1.0, 1.0, 1.0]])
        edge = mut.penalty_factors([[0.0, 0.5, 9.0], [0.0, 5.8, 9.0], [0.0, 6.0, 9.0]], lower, upper, variant=variant)
        np.testing.assert_array_equal(edge[:, 1], 0.0)
        np.testing.assert_array_equal(edge[:, [0, 2]], 1.0)


def test_penalty_formulas_of_both_readings():
    lo, hi, alpha = 0.5, 5.8, 4.0
    q = np.linspace(0.6, 5.7, 11)
    span, middle, distance = hi - lo, 2 * q - hi - lo, (hi - q) ** 2 * (q - lo) ** 2
    paper = 1 / np.sqrt(1 + span**2 * middle**2 / (alpha * distance))  # eq. 23-24 as printed
    code = 1 / np.sqrt(1 + np.abs(span**2 * middle / (4 * distance)))  # Jaco2SwivelIK grad_h
    got_paper = mut.penalty_factors(q[:, None], [lo], [hi], variant="paper")[:, 0]
    got_code = mut.penalty_factors(q[:, None], [lo], [hi], variant="authors_code")[:, 0]
    np.testing.assert_allclose(got_paper, paper, rtol=1e-13)
    np.testing.assert_allclose(got_code, code, rtol=1e-13)
    # a larger alpha relaxes the penalty (Fig. 5)
    assert np.all(mut.penalty_factors(q[:, None], [lo], [hi], alpha=40.0)[:, 0] >= got_code - 1e-15)


def test_c_mod_readings_use_the_documented_rows():
    rng = np.random.default_rng(1)
    q = rng.uniform(np.where(MODEL.limited, MODEL.lower, 0), np.where(MODEL.limited, MODEL.upper, 6.28), (50, 7))
    J = jaco2.geometric_jacobian(q)
    for variant, rows in (("paper", slice(0, 6)), ("authors_code", slice(0, 3))):
        p = mut.penalty_factors(q, MODEL.lower, MODEL.upper, variant=variant)
        expected = 1.0 / np.linalg.cond(J[:, rows, :] * p[:, None, :])
        got = mut.modified_manipulability(J, q, MODEL.lower, MODEL.upper, variant=variant)
        np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_default_variant_is_the_authors_code():
    assert mut.DEFAULT_VARIANT == "authors_code"
    assert mut.DEFAULT_ALPHA == 4.0


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"variant: expected one of \('paper', 'authors_code'\), received 'x'"):
        mut.penalty_factors([[1.0]], [0.0], [2.0], variant="x")
    with pytest.raises(ValueError, match=r"alpha: expected a finite number > 0, received nan"):
        mut.penalty_factors([[1.0]], [0.0], [2.0], alpha=float("nan"))
    with pytest.raises(ValueError, match=r"J: expected shape \(\.\.\., m, n\) with m <= n, received \(7, 6\)"):
        mut.inverse_condition_number(np.zeros((7, 6)))
    with pytest.raises(ValueError, match=r"J: expected finite entries, received NaN or Inf"):
        mut.inverse_condition_number(np.full((3, 7), np.nan))
    with pytest.raises(ValueError, match=r"J: expected shape \(\.\.\., 6, n\), received \(3, 7\)"):
        mut.modified_manipulability(np.zeros((3, 7)), np.zeros(7), MODEL.lower, MODEL.upper)
    # The compiled kernel reads one limit per joint: a short limit array is refused first.
    with pytest.raises(ValueError, match=r"lower: expected shape \(7,\) \(one limit per joint of q\), "
                                         r"received shape \(3,\)"):
        mut.penalty_factors(np.zeros(7), MODEL.lower[:3], MODEL.upper)
    with pytest.raises(ValueError, match=r"upper: expected shape \(2,\) \(one limit per joint of q\), "
                                         r"received shape \(7,\)"):
        mut.penalty_factors(np.zeros((4, 2)), [0.0, 0.0], MODEL.upper)
    with pytest.raises(ValueError, match=r"q: expected shape \(\.\.\., n\), received shape \(\)"):
        mut.penalty_factors(1.0, [0.0], [2.0])


def test_why_the_default_is_the_authors_code():
    """The paper's thresholds (0.4-0.6) are out of reach of the 6-row reading."""
    rng = np.random.default_rng(2)
    q = rng.uniform(np.where(MODEL.limited, MODEL.lower, 0), np.where(MODEL.limited, MODEL.upper, 6.28), (200, 7))
    X = jaco2.forward_kinematics(q)
    paper = jaco2.best_swivel_ik(X, variant="paper")
    code = jaco2.best_swivel_ik(X, variant="authors_code")
    assert paper.success.all() and code.success.all()
    unpenalised = mut.inverse_condition_number(jaco2.geometric_jacobian(paper.q))
    assert unpenalised.max() < 0.2 and paper.c_mod.max() < 0.2
    assert np.mean(code.c_mod > 0.4) > 0.1 and code.c_mod.max() > 0.6
