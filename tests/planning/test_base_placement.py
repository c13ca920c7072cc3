"""Tests of agriq_drake.planning.base_placement (paper sec. 3.3 and the exact mode)."""

import math
import re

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


# --- why a target is refused: the reason names the quantity, the range it must be in, and its value ---------------
REACH = KIN.arm.reach_max
WRIST_BEHIND = -KIN.arm.d[6]  # m, the wrist centre behind the target along z_E
OUT = r"no \(s, gamma\) within the travel and pitch ranges reaches the target: out of the arm's workspace: "
NUMBER = r"(-?\d+\.\d+)"


def _shoulder_extremes(q_P=Q_P, travel=mut.DEFAULT_TRAVEL):
    """(min, max) of the shoulder's position in {O}, (3,) each, over a fine grid of the placements."""
    lo, hi = KIN.base.pitch_lower + mut.PITCH_MARGIN, KIN.base.pitch_upper - mut.PITCH_MARGIN
    S, G = np.meshgrid(np.linspace(*travel, 31), np.linspace(lo, hi, 201), indexing="ij")
    state = np.broadcast_to(q_P, S.shape + (5,)).copy()
    state[..., 1] += S
    state[..., 4] = G
    X_OR = KIN.X_OR(state)
    shoulder = X_OR[..., :3, :3] @ KIN.arm.shoulder + X_OR[..., :3, 3]
    return shoulder.reshape(-1, 3).min(axis=0), shoulder.reshape(-1, 3).max(axis=0)


def _range_in(reason, quantity, received):
    """The (lo, hi) the reason gives for ``quantity``, and checks it says ``received``."""
    match = re.search(rf"target {re.escape(quantity)}: expected {NUMBER} to {NUMBER} m, received {received:.3f} m",
                      reason)
    assert match, reason
    return float(match.group(1)), float(match.group(2))


@pytest.mark.parametrize("mode", mut.MODES)
@pytest.mark.parametrize("position, quantity, axis", [
    ([5.0, -0.9, 0.7], "lateral position (x in {O}, across the row)", 0),   # far out across the row
    ([-3.0, -0.9, 0.7], "lateral position (x in {O}, across the row)", 0),  # on the other side of the path
    ([0.5, -0.9, 3.0], "height (z in {O})", 2),                             # too high
    ([0.5, -0.9, -1.0], "height (z in {O})", 2),                            # under the ground
    ([0.5, 5.0, 0.7], "position along the row (y in {O})", 1),              # beyond the travel, ahead
    ([0.5, -5.0, 0.7], "position along the row (y in {O})", 1),             # beyond the travel, behind
])
def test_an_out_of_workspace_target_is_refused_naming_the_coordinate_its_range_and_value(mode, position, quantity,
                                                                                         axis, monkeypatch):
    def no_map(*args, **kwargs):
        raise AssertionError("searched for a placement of a target out of the workspace")

    evaluated, evaluate = [], mut._Planner.evaluate
    monkeypatch.setattr(mut, "slice_map", no_map)  # refused before any search: no map, one IK (the base as it is)
    monkeypatch.setattr(mut._Planner, "evaluate", lambda self, s, gamma: evaluated.append(s.size) or
                        evaluate(self, s, gamma))
    X = side_target(position)
    plan = mut.plan_placement(X, Q_P, mode=mode, c_mod_min=C_MOD_MIN, map_step=STEP)
    assert evaluated == [1]
    assert not plan.feasible and plan.s == 0.0 and plan.attempted is None
    np.testing.assert_array_equal(plan.q_P_final, Q_P)
    assert re.match(OUT + "target ", plan.reason), plan.reason
    assert "reach" in plan.reason and f"{REACH:.3f} m from its shoulder" in plan.reason
    lo, hi = _range_in(plan.reason, quantity, position[axis])
    assert not lo <= position[axis] <= hi
    # The range: the shoulder's extremes over the placements, +- the reach, shifted by the wrist's offset
    # (z_E = i_O: the wrist centre is WRIST_BEHIND m closer to the path than the target).
    low, high = _shoulder_extremes()
    shift = WRIST_BEHIND if axis == 0 else 0.0
    assert lo == pytest.approx(low[axis] - REACH + shift, abs=2e-3)
    assert hi == pytest.approx(high[axis] + REACH + shift, abs=2e-3)
    assert "s in [-1.50, 1.50] m" in plan.reason


def test_every_coordinate_out_of_its_range_is_named():
    plan = mut.plan_placement(side_target([5.0, 0.0, 3.0]), Q_P, mode="exact", c_mod_min=C_MOD_MIN)
    _range_in(plan.reason, "lateral position (x in {O}, across the row)", 5.0)
    _range_in(plan.reason, "height (z in {O})", 3.0)
    assert "position along the row" not in plan.reason


@pytest.mark.parametrize("mode", mut.MODES)
def test_a_target_whose_coordinates_are_each_in_range_but_beyond_the_reach_gives_the_distance(mode):
    """grape_5's case: 1.5 m high with a horizontal approach; each coordinate alone is reachable."""
    plan = mut.plan_placement(side_target([0.5, 0.3, 1.5]), Q_P, mode=mode, c_mod_min=C_MOD_MIN, map_step=STEP)
    assert not plan.feasible
    match = re.match(OUT + r"distance from the arm's shoulder to the target's wrist centre: expected at most "
                     rf"{REACH:.3f} m \(the arm's reach\) from some placement, received {NUMBER} m from the closest "
                     rf"\(s = {NUMBER} m, gamma = {NUMBER} deg\)", plan.reason)
    assert match, plan.reason
    closest, s, gamma = (float(g) for g in match.groups())
    assert REACH < closest < REACH + 0.05 and -1.5 <= s <= 1.5
    # the closest placement, checked: the wrist centre (x 0.5 - WRIST_BEHIND, y 0.3, z 1.5) from the shoulder there
    state = Q_P.copy()
    state[1], state[4] = s, math.radians(gamma)
    X_OR = KIN.X_OR(state)
    shoulder = X_OR[:3, :3] @ KIN.arm.shoulder + X_OR[:3, 3]
    assert np.linalg.norm([0.5 - WRIST_BEHIND, 0.3, 1.5] - shoulder) == pytest.approx(closest, abs=2e-3)


def test_an_in_reach_target_whose_orientation_has_no_ik_solution_says_so():
    X = np.eye(4)
    X[:3, :3] = np.column_stack([[0, 1, 0], [0, 0, -1], [-1, 0, 0]])  # z_E = -i_O: pointing back at the robot
    X[:3, 3] = [0.3, -0.9, 0.5]
    plan = mut.plan_placement(X, Q_P, mode="exact", c_mod_min=C_MOD_MIN)
    assert not plan.feasible and plan.s == 0.0
    match = re.fullmatch(r"no \(s, gamma\) within the travel and pitch ranges reaches the target with its "
                         r"orientation: no IK solution within the joint limits: the target's wrist centre is within "
                         r"the arm's reach at (\d+) of the (\d+) placements searched, but its orientation is outside "
                         r"the joint limits at every one", plan.reason)
    assert match, plan.reason
    assert 0 < int(match.group(1)) <= int(match.group(2))
    assert "workspace" not in plan.reason and "c_mod" not in plan.reason


def test_a_reachable_target_below_the_c_mod_threshold_gives_the_best_c_mod():
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])  # z_E = -k_O: pointing down
    X[:3, 3] = [0.6, -0.5, 0.9]
    plan = mut.plan_placement(X, Q_P, mode="exact", c_mod_min=C_MOD_MIN)
    assert not plan.feasible and plan.s == 0.0
    match = re.fullmatch(rf"c_mod at the target: expected above {C_MOD_MIN:g} \(c_mod_min\) for some \(s, gamma\) "
                         rf"within the travel and pitch ranges, received at best {NUMBER} \(s = {NUMBER} m, gamma = "
                         rf"{NUMBER} deg\): reachable, but not well enough", plan.reason)
    assert match, plan.reason
    c_mod, s, gamma = (float(g) for g in match.groups())
    assert 0.0 < c_mod <= C_MOD_MIN
    assert plan.attempted[2] == pytest.approx(c_mod, abs=5e-4) and plan.attempted[0] == pytest.approx(s, abs=5e-4)
    # with a threshold below that c_mod, the same target is feasible there
    assert mut.plan_placement(X, Q_P, mode="exact", c_mod_min=c_mod - 0.01).feasible


def test_the_workspace_check_refuses_no_target_the_search_would_serve():
    """Targets refused before the search, searched anyway: none has a placement."""
    rng = np.random.default_rng(7)
    refused = 0
    for k in range(40):
        q_P = np.array([0.0, rng.uniform(-1, 1), np.pi / 2 + rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4), 0.1])
        X = np.eye(4)
        X[:3, :3] = jaco2.forward_kinematics(rng.uniform(0, 2 * np.pi, 7))[:3, :3]
        X[:3, 3] = [rng.uniform(-0.9, 1.3), q_P[1] + rng.uniform(-3.5, 2.5), rng.uniform(-0.1, 1.7)]
        planner = mut._Planner(KIN, X, q_P, 0.0, np.array(mut.DEFAULT_TRAVEL), jaco2._manip.DEFAULT_VARIANT,
                               jaco2._manip.DEFAULT_ALPHA)
        if not planner.workspace().outside:
            continue
        refused += 1
        searched = planner.exact()
        assert not searched.feasible, (k, X[:3, 3], q_P)
    assert refused >= 10
