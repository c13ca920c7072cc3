"""Tests of agriq_drake.planning.base_placement (paper sec. 3.3 and the exact mode)."""

import math

import numpy as np
import pytest

from agriq_drake.kinematics import jaco2
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.planning import base_placement as mut
from agriq_drake.planning.manipulability_map import slice_map

KIN = default_kinematics()
Q_P = np.array([0.0, 0.0, np.pi / 2, 0.0, 0.1])  # heading along the row (j_O)
C_MOD_MIN = 0.3
STEP = 0.04  # coarse maps keep the suite fast


def side_target(position):
    """Gripper pointing across the row (z_E = i_O), x_E down."""
    X = np.eye(4)
    X[:3, :3] = np.column_stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]])
    X[:3, 3] = position
    return X


def reached(placement):
    """Pose of {E} in {O} with the planned base state and arm goal."""
    return KIN.X_OR(placement.q_P_final) @ jaco2.forward_kinematics(placement.q)


@pytest.fixture(scope="module")
def targets():
    return [side_target(p) for p in ([0.5, -0.2, 0.8], [0.5, 0.3, 0.7], [0.45, -1.5, 0.65], [0.5, -0.9, 0.72])]


@pytest.fixture(scope="module")
def plans(targets):
    return [(mut.plan_placement(X, Q_P, mode="barycenter", c_mod_min=C_MOD_MIN, map_step=STEP),
             mut.plan_placement(X, Q_P, mode="exact", c_mod_min=C_MOD_MIN)) for X in targets]


def test_a_feasible_plan_reaches_the_target_with_c_mod_above_the_threshold(targets, plans):
    feasible = 0
    for X, pair in zip(targets, plans):
        for plan in pair:
            if not plan.feasible:
                continue
            feasible += 1
            assert plan.c_mod > C_MOD_MIN
            np.testing.assert_allclose(reached(plan), X, atol=1e-9)
            assert plan.q_P_final[1] - plan.q_P_initial[1] == pytest.approx(plan.s, abs=1e-12)  # eq. 28
            lo, hi = KIN.base.pitch_lower, KIN.base.pitch_upper
            assert lo <= plan.gamma <= hi and -1.5 <= plan.s <= 1.5
            np.testing.assert_allclose(plan.q_P_final[[0, 2]], plan.q_P_initial[[0, 2]], atol=1e-12)  # no i_O motion
    assert feasible >= 4


def test_the_exact_mode_is_never_worse_than_the_barycenter_mode(plans):
    for barycenter, exact in plans:
        if barycenter.feasible:
            assert exact.feasible and exact.c_mod >= barycenter.c_mod - 1e-6
    assert any(exact.feasible and not barycenter.feasible for barycenter, exact in plans)


def test_the_barycenter_mode_moves_C_onto_the_target():
    X = side_target([0.5, 0.3, 0.7])
    plan = mut.plan_placement(X, Q_P, mode="barycenter", c_mod_min=C_MOD_MIN, map_step=STEP)
    assert plan.barycenter is not None
    X_OR0, X_OR1 = KIN.X_OR(Q_P), KIN.X_OR(plan.q_P_final if plan.feasible else _solved_state(plan, X))
    C_R = X_OR0[:3, :3].T @ (plan.barycenter - X_OR0[:3, 3])
    moved = X_OR1[:3, :3] @ C_R + X_OR1[:3, 3]
    np.testing.assert_allclose(moved[1:], X[1:3, 3], atol=1e-6)


def _solved_state(plan, X):
    # Barycenter placed but c_mod too low: the reason says so; recover (s, gamma) by re-solving.
    assert "barycenter moved onto the target" in plan.reason
    m = slice_map(X, Q_P, step=STEP, c_mod_min=C_MOD_MIN, with_c=False)
    planner = mut._Planner(KIN, X, Q_P, C_MOD_MIN, np.array(mut.DEFAULT_TRAVEL), "authors_code", 4.0)
    import scipy.optimize

    X_OR0 = KIN.X_OR(Q_P)
    C_R = X_OR0[:3, :3].T @ (m.barycenter() - X_OR0[:3, 3])
    fit = scipy.optimize.least_squares(lambda x: (planner.X_OR(*x)[:3, :3] @ C_R + planner.X_OR(*x)[:3, 3])[1:]
                                       - X[1:3, 3], [0.5, 0.1], bounds=([-1.5, KIN.base.pitch_lower],
                                                                        [1.5, KIN.base.pitch_upper]))
    return planner.final_state(*fit.x)


def test_a_cached_map_gives_the_same_plan():
    X = side_target([0.5, -0.2, 0.8])
    m = slice_map(X, Q_P, step=STEP, c_mod_min=C_MOD_MIN, with_c=False)
    a = mut.plan_placement(X, Q_P, c_mod_min=C_MOD_MIN, cached_map=m)
    b = mut.plan_placement(X, Q_P, c_mod_min=C_MOD_MIN, map_step=STEP)
    assert (a.feasible, a.reason, a.s, a.gamma) == (b.feasible, b.reason, b.s, b.gamma)
    with pytest.raises(ValueError, match=r"cached_map: expected the map of this target .* whose base state differ"):
        mut.plan_placement(X, Q_P + [0, 0.1, 0, 0, 0], c_mod_min=C_MOD_MIN, cached_map=m)
    elsewhere = X.copy()
    elsewhere[0, 3] = 0.9
    with pytest.raises(ValueError, match=r"whose plane differ"):
        mut.plan_placement(elsewhere, Q_P, c_mod_min=C_MOD_MIN, cached_map=m)
    with pytest.raises(ValueError, match=r"whose c_mod_min differ"):
        mut.plan_placement(X, Q_P, c_mod_min=0.25, cached_map=m)


def test_an_infeasible_result_reports_what_was_tried():
    X = side_target([0.5, 0.3, 0.7])
    plan = mut.plan_placement(X, Q_P, mode="barycenter", c_mod_min=C_MOD_MIN, map_step=STEP)
    assert not plan.feasible and "barycenter moved onto the target" in plan.reason
    s, gamma, c_mod = plan.attempted
    assert s != 0.0 and 0.0 < c_mod <= C_MOD_MIN and f"{c_mod:.3f}" in plan.reason
    assert plan.s == 0.0  # nothing moves


def test_no_motion_when_the_target_is_already_reachable_well():
    probe = side_target([0.5, -0.9, 0.72])
    m = slice_map(probe, Q_P, step=STEP, c_mod_min=C_MOD_MIN, with_c=False)
    best_cell = m.cell_positions()[np.unravel_index(np.argmax(m.c_mod), m.c_mod.shape)]
    X = side_target(best_cell)  # the best cell of the current map
    for mode in mut.MODES:
        plan = mut.plan_placement(X, Q_P, mode=mode, c_mod_min=C_MOD_MIN)
        assert plan.feasible and plan.mode == "none" and plan.s == 0.0 and plan.gamma == Q_P[4]
        assert plan.c_mod == pytest.approx(m.c_mod.max(), abs=1e-6)
        np.testing.assert_allclose(reached(plan), X, atol=1e-9)


def test_the_barycenter_can_fall_outside_the_optimal_area():
    """Eq. 29 averages positions: an optimal area shaped as a ring has C in its hole."""
    m = slice_map(side_target([0.5, -0.9, 0.72]), Q_P, step=STEP, c_mod_min=C_MOD_MIN, with_c=False)
    C = m.barycenter()
    cell = (np.argmin(np.abs(m.z - C[2])), np.argmin(np.abs(m.y - C[1])))
    assert m.optimal.sum() > 10 and not m.optimal[cell]


@pytest.mark.parametrize("mode", mut.MODES)
def test_an_unreachable_target_is_infeasible_before_any_motion(mode):
    for X, words in ((side_target([0.5, 4.0, 0.7]), "reach"), (side_target([2.5, -0.9, 0.7]), "")):
        plan = mut.plan_placement(X, Q_P, mode=mode, c_mod_min=C_MOD_MIN, map_step=STEP)
        assert not plan.feasible and plan.s == 0.0 and plan.branch == -1
        np.testing.assert_array_equal(plan.q_P_final, Q_P)
        assert plan.reason
    sideways = np.array([0.0, 0.0, 0.0, 0.0, 0.1])  # heading across the rows
    plan = mut.plan_placement(side_target([0.5, 2.0, 0.7]), sideways, mode=mode, c_mod_min=C_MOD_MIN)
    assert not plan.feasible and "not along the row" in plan.reason


@pytest.mark.parametrize("kwargs, message", [
    ({"mode": "paper"}, r"mode: expected one of \('barycenter', 'exact'\), received 'paper'"),
    ({"travel": (0.5, 1.0)}, r"travel: expected \(min, max\) finite m with min <= 0 <= max"),
    ({"c_mod_min": -0.1}, r"c_mod_min: expected a number in \[0, 1\), received -0.1"),
])
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        mut.plan_placement(side_target([0.5, 0.3, 0.7]), Q_P, **kwargs)


def test_bad_target_and_base_state_are_named():
    X = side_target([0.5, 0.3, 0.7])
    X[1, 3] = math.nan
    with pytest.raises(ValueError, match=r"X_OT: expected finite entries"):
        mut.plan_placement(X, Q_P)
    with pytest.raises(ValueError, match=r"q_P\[3\] \(delta\): expected within"):
        mut.plan_placement(side_target([0.5, 0.3, 0.7]), [0, 0, 1.5, 0.9, 0])


def test_travel_that_would_fold_the_articulation_is_excluded():
    """Reversing with delta near its limit makes delta grow (eq. 7): those (s, gamma)
    are left out of the exact search and the barycenter fit, never returned."""
    folded = np.array([0.0, 0.0, np.pi / 2, 0.6, 0.1])
    X = side_target([0.45, -1.8, 0.75])  # behind the arm: needs s < 0
    exact = mut.plan_placement(X, folded, mode="exact", c_mod_min=0.2)
    barycenter = mut.plan_placement(X, folded, mode="barycenter", c_mod_min=0.2, map_step=STEP)
    for plan in (exact, barycenter):
        assert plan.reason
        if plan.feasible:
            assert abs(plan.q_P_final[3]) <= KIN.base.articulation_limit
            np.testing.assert_allclose(reached(plan), X, atol=1e-9)
    limit_s = -KIN.base.module_distance * math.log(math.tan(KIN.base.articulation_limit / 2) / math.tan(0.3))
    if exact.feasible:
        assert exact.s >= limit_s - 1e-9
