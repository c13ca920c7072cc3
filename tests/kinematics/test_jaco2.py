"""Tests of agriq_drake.kinematics.jaco2: FK, Jacobian, swivel IK, feasible set, best swivel."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agriq_drake.kinematics import jaco2 as mut
from agriq_drake.kinematics import manipulability
from agriq_drake.params import load_robot_parameters

MODEL = mut.default_model()
PARAMS = load_robot_parameters().arm
LOWER = np.where(MODEL.limited, MODEL.lower, 0.0)
UPPER = np.where(MODEL.limited, MODEL.upper, 2 * np.pi)
CANDLE = np.radians([0, 180, 0, 180, 0, 180, 0])


def random_q(n, seed):
    return np.random.default_rng(seed).uniform(LOWER, UPPER, size=(n, 7))


def angle_difference(a, b):
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))


def pose_errors(X_a, X_b):
    """Largest position error (m) and rotation-matrix entry error (~rad)."""
    position = np.abs(X_a[..., :3, 3] - X_b[..., :3, 3]).max(axis=-1)
    rotation = np.abs(X_a[..., :3, :3] - X_b[..., :3, :3]).max(axis=(-1, -2))
    return position, rotation


# --------------------------------------------------------------------------------
# Forward kinematics and Jacobian.

def test_candle_pose_puts_the_tip_1_2604_m_above_the_base():
    X = mut.forward_kinematics(CANDLE)
    L = PARAMS.lengths
    assert X[2, 3] == pytest.approx(1.2604, abs=1e-12)
    # The elbow offset e2 is the only lateral displacement.
    assert abs(X[1, 3]) == pytest.approx(L.e2, abs=1e-12)
    assert abs(X[0, 3]) < 1e-12


def test_forward_kinematics_is_batched_and_returns_rigid_transforms():
    q = random_q(24, seed=1).reshape(2, 3, 4, 7)
    X = mut.forward_kinematics(q)
    assert X.shape == (2, 3, 4, 4, 4)
    np.testing.assert_allclose(X[..., 3, :], np.broadcast_to([0, 0, 0, 1], X.shape[:-2] + (4,)))
    R = X[..., :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(X[1, 2, 3], mut.forward_kinematics(q[1, 2, 3]))


def test_forward_kinematics_matches_the_dh_table_product():
    """Independent check: the textbook product T_b0 A_1 ... A_7 with A = Rz Tz Tx Rx."""
    L = PARAMS.lengths
    d = [-L.D1, 0, -(L.D2 + L.D3), -L.e2, -(L.D4 + L.D5), 0, -(L.D6 + L.D7)]
    alpha = [-np.pi / 2] * 6 + [-np.pi]
    for q in random_q(20, seed=2):
        T = np.diag([1.0, -1.0, -1.0, 1.0])
        for i in range(7):
            c, s, ca, sa = np.cos(q[i]), np.sin(q[i]), np.cos(alpha[i]), np.sin(alpha[i])
            T = T @ np.array([[c, -s * ca, s * sa, 0], [s, c * ca, -c * sa, 0], [0, sa, ca, d[i]], [0, 0, 0, 1]])
        np.testing.assert_allclose(mut.forward_kinematics(q), T, atol=1e-14)


def test_geometric_jacobian_matches_central_differences_of_fk():
    h = 1e-6
    for q in random_q(30, seed=3):
        J = mut.geometric_jacobian(q)
        X = mut.forward_kinematics(q)
        for j in range(7):
            dq = np.zeros(7)
            dq[j] = h
            Xp, Xm = mut.forward_kinematics(q + dq), mut.forward_kinematics(q - dq)
            v = (Xp[:3, 3] - Xm[:3, 3]) / (2 * h)
            Rdot = (Xp[:3, :3] - Xm[:3, :3]) / (2 * h)
            S = Rdot @ X[:3, :3].T  # eq. 18
            w = np.array([S[2, 1], S[0, 2], S[1, 0]])
            np.testing.assert_allclose(J[:3, j], v, atol=1e-7)
            np.testing.assert_allclose(J[3:, j], w, atol=1e-7)


# --------------------------------------------------------------------------------
# Swivel IK: round trip, branches, intervals.

def test_round_trip_on_10000_random_configurations():
    q = random_q(10_000, seed=4)
    X = mut.forward_kinematics(q)
    phi = mut.swivel_angle(q)
    result = mut.swivel_ik(X, phi)
    assert result.q.shape == (10_000, 8, 7)
    assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.c_mod))
    # The original configuration is one of the returned branches, and valid.
    difference = angle_difference(result.q, q[:, None, :]).max(axis=-1)
    match = difference.argmin(axis=-1)
    assert difference.min(axis=-1).max() < 1e-8
    assert result.valid[np.arange(10_000), match].all()
    # Every valid branch reproduces the pose.
    position, rotation = pose_errors(mut.forward_kinematics(result.q), X[:, None])
    assert position[result.valid].max() < 1e-9
    assert rotation[result.valid].max() < 1e-9
    # All eight branches occur as the original one.
    assert set(np.unique(match)) == set(range(8))


def test_returned_joints_lie_in_their_limits_interval_or_in_0_2pi():
    result = mut.swivel_ik(mut.forward_kinematics(random_q(2000, seed=5)), 1.0)
    q = result.q[result.valid]
    for j in range(7):
        if MODEL.limited[j]:
            assert np.all((q[:, j] >= MODEL.lower[j]) & (q[:, j] <= MODEL.upper[j]))
        else:
            assert np.all((q[:, j] >= 0.0) & (q[:, j] < 2 * np.pi))


def test_invalid_branches_are_exactly_those_outside_the_limits():
    result = mut.swivel_ik(mut.forward_kinematics(random_q(2000, seed=6)), 2.5)
    inside = np.all((result.q >= MODEL.lower) & (result.q <= MODEL.upper), axis=-1)
    np.testing.assert_array_equal(result.valid, inside)
    assert np.all(result.c_mod[~result.valid] == 0.0)
    assert np.all(result.c_mod[result.valid] > 0.0)
    assert (~result.valid).any(), "the sample should contain out-of-limit branches"


def test_flipped_branches_are_the_documented_joint_maps():
    result = mut.swivel_ik(mut.forward_kinematics(random_q(200, seed=7)), 0.4)
    q = result.q
    np.testing.assert_allclose(angle_difference(q[:, 4, 0], q[:, 0, 0] + np.pi), 0, atol=1e-12)
    np.testing.assert_allclose(angle_difference(q[:, 4, 1], -q[:, 0, 1]), 0, atol=1e-12)
    np.testing.assert_allclose(angle_difference(q[:, 1, 5], -q[:, 0, 5]), 0, atol=1e-12)
    np.testing.assert_allclose(angle_difference(q[:, 1, 6], q[:, 0, 6] + np.pi), 0, atol=1e-12)
    # Primary branches: q2, q4, q6 in [0, pi] before the limits are applied.
    r = np.mod(q, 2 * np.pi)  # the limits' interval may start above 0
    assert np.all(r[:, 0, 1] <= np.pi + 1e-12) and np.all(r[:, 0, 3] <= np.pi + 1e-12)
    assert np.all(r[:, 0, 5] <= np.pi + 1e-12) and np.all(r[:, 2, 3] >= np.pi - 1e-12)


def test_swivel_angle_is_the_authors_definition():
    """Elbow (origin of DH frame 3) = c + r (cos phi u + sin phi v), u = x_R normal to n."""
    L = PARAMS.lengths
    U, Lp = L.D2 + L.D3, math.hypot(L.D4 + L.D5, L.e2)
    X = mut.forward_kinematics(random_q(50, seed=8))
    for phi in (0.0, 1.0, 4.0):
        result = mut.swivel_ik(X, phi)
        for i in range(50):
            p_s = np.array([0, 0, L.D1])
            p_w = X[i, :3, 3] - (L.D6 + L.D7) * X[i, :3, 2]
            d = p_w - p_s
            n = d / np.linalg.norm(d)
            a = np.array([1.0, 0, 0])
            u = (a - a.dot(n) * n) / np.linalg.norm(a - a.dot(n) * n)
            v = np.cross(n, u)
            cos_alpha = (U**2 + d.dot(d) - Lp**2) / (2 * np.linalg.norm(d) * U)
            elbow = p_s + U * cos_alpha * n + U * math.sqrt(1 - cos_alpha**2) * (math.cos(phi) * u + math.sin(phi) * v)
            # origin of frame 3 from FK of each branch
            for b in range(8):
                R, p = MODEL._frames(result.q[i, b])
                np.testing.assert_allclose(p[3], elbow, atol=1e-12)


def test_branch_0_agrees_with_the_authors_closed_forms_for_q1_q2_q4():
    """Their Solveq: q1 = -atan2(pe_y, pe_x), q2 = atan2(|pe_xy|, D1 - pe_z), q4 = acos(cpsi) in (0, pi)."""
    L = PARAMS.lengths
    U, Lf = L.D2 + L.D3, L.D4 + L.D5
    q = random_q(300, seed=9)
    X = mut.forward_kinematics(q)
    result = mut.swivel_ik(X, 0.8)
    for i in np.flatnonzero(result.valid[:, 0]):
        R, p = MODEL._frames(result.q[i, 0])
        pe = p[3]
        p_w = X[i, :3, 3] - (L.D6 + L.D7) * X[i, :3, 2]
        ddp2 = np.sum((p_w - [0, 0, L.D1]) ** 2) - L.e2**2
        cpsi = (Lf**2 + U**2 - ddp2) / (2 * U * Lf)
        expected = [-math.atan2(pe[1], pe[0]), math.atan2(math.hypot(pe[0], pe[1]), L.D1 - pe[2]), math.acos(cpsi)]
        got = result.q[i, 0, [0, 1, 3]]
        np.testing.assert_allclose(angle_difference(got, expected), 0, atol=1e-9)


def test_single_pose_and_batched_calls_agree():
    X = mut.forward_kinematics(random_q(100, seed=10))
    for variant in ("authors_code", "paper"):
        batch = mut.swivel_ik(X, 0.9, variant=variant)
        for i in range(0, 100, 7):
            one = mut.swivel_ik(X[i], 0.9, variant=variant)
            np.testing.assert_allclose(one.q, batch.q[i], atol=1e-12)
            np.testing.assert_array_equal(one.valid, batch.valid[i])
            np.testing.assert_allclose(one.c_mod, batch.c_mod[i], atol=1e-12)


def test_per_pose_swivel_angles_broadcast():
    X = mut.forward_kinematics(random_q(6, seed=11)).reshape(2, 3, 4, 4)
    phi = np.array([0.1, 0.2, 0.3])
    result = mut.swivel_ik(X, phi)
    assert result.q.shape == (2, 3, 8, 7)
    np.testing.assert_allclose(result.q[1, 2], mut.swivel_ik(X[1, 2], 0.3).q, atol=1e-12)


def test_c_mod_of_swivel_ik_matches_the_manipulability_module():
    X = mut.forward_kinematics(random_q(50, seed=12))
    for variant in ("authors_code", "paper"):
        result = mut.swivel_ik(X, 2.0, variant=variant)
        J = mut.geometric_jacobian(result.q)
        expected = manipulability.modified_manipulability(J, result.q, MODEL.lower, MODEL.upper, variant=variant)
        np.testing.assert_allclose(result.c_mod, np.where(result.valid, expected, 0.0), atol=1e-9)


# --------------------------------------------------------------------------------
# Singular families and the edges of the workspace.

def _solve_from(q):
    X = mut.forward_kinematics(q)
    result = mut.swivel_ik(X, mut.swivel_angle(q))
    assert np.all(np.isfinite(result.q))
    position, rotation = pose_errors(mut.forward_kinematics(result.q), X)
    assert result.valid.any()
    assert position[result.valid].max() < 1e-9 and rotation[result.valid].max() < 1e-9
    return result


def test_wrist_straight_q6_pi_gives_finite_exact_solutions():
    q = np.radians([20, 140, 30, 100, 70, 180, 40])
    result = _solve_from(q)
    # q5 and q7 couple: the returned branch keeps q5 + q7 (mod 2 pi) and all else.
    best = angle_difference(result.q[:, [0, 1, 2, 3, 5]], q[[0, 1, 2, 3, 5]]).max(axis=-1).argmin()
    got = result.q[best]
    assert angle_difference(got[4] + got[6], q[4] + q[6]) < 1e-8


def test_elbow_on_the_axis_of_joint_1_q2_pi_gives_finite_exact_solutions():
    q = np.radians([35, 180, 50, 120, 10, 150, 60])
    result = _solve_from(q)
    best = angle_difference(result.q[:, 1:], q[1:]).max(axis=-1)
    # q1 and q3 couple along one axis: q1 + q3 is kept (q1 set to 0 or pi).
    for b in np.flatnonzero(result.valid):
        assert result.q[b, 0] in (0.0, pytest.approx(np.pi))
    assert any(angle_difference(result.q[b, 0] - result.q[b, 2], q[0] - q[2]) < 1e-8
               or angle_difference(result.q[b, 0] + result.q[b, 2], q[0] + q[2]) < 1e-8 for b in range(8))
    assert np.isfinite(best).all()


def test_arm_fully_stretched_q4_pi_merges_the_elbow_branches():
    q = np.radians([10, 150, 20, 180, 30, 120, 40])
    result = _solve_from(q)
    # q4 = pi +- sqrt(2 (1 + cos q4)): rounding of |SW| splits the merged branches
    # by ~sqrt(eps) in angle while both reproduce the pose to 1e-9 (checked above).
    np.testing.assert_allclose(angle_difference(result.q[0], result.q[2]), 0, atol=1e-5)


def test_target_at_the_edge_of_the_workspace_is_solved_and_beyond_is_too_far():
    q = np.radians([10, 150, 20, 180, 30, 120, 40])
    X = mut.forward_kinematics(q)
    W = X[:3, 3] - (PARAMS.lengths.D6 + PARAMS.lengths.D7) * X[:3, 2]
    S = np.array([0, 0, PARAMS.lengths.D1])
    direction = (W - S) / np.linalg.norm(W - S)
    for push, reachable in ((5e-11, True), (1e-6, False)):
        Xp = X.copy()
        Xp[:3, 3] += push * direction
        result = mut.swivel_ik(Xp, 0.3)
        assert np.all(np.isfinite(result.q))
        if reachable:
            assert result.valid.any()
            position, _ = pose_errors(mut.forward_kinematics(result.q), Xp)
            assert position[result.valid].max() < push + 1e-12  # moved onto the reach
        else:
            assert not result.valid.any()
            assert result.reason == mut.TOO_FAR


def test_shoulder_wrist_line_along_x_uses_the_fallback_reference():
    L = PARAMS.lengths
    W = np.array([0.45, 0.0, L.D1])  # exactly along x_R from the shoulder
    X = np.eye(4)
    X[:3, :3] = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # z_E = x_R
    X[:3, 3] = W + (L.D6 + L.D7) * X[:3, 2]
    for phi in np.linspace(0, 2 * np.pi, 9):
        result = mut.swivel_ik(X, phi)
        assert np.all(np.isfinite(result.q)) and result.valid.any()
        position, rotation = pose_errors(mut.forward_kinematics(result.q), X)
        assert position[result.valid].max() < 1e-9 and rotation[result.valid].max() < 1e-9


def test_unreachable_targets_say_why_without_nan_or_exception():
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.3)
    close = np.eye(4)
    close[:3, :3] = np.diag([1.0, -1.0, -1.0])  # z_E = -z_R: wrist centre right above the tip
    close[:3, 3] = (0.0, 0.0, PARAMS.lengths.D1 - (PARAMS.lengths.D6 + PARAMS.lengths.D7) + 0.02)
    for X, reason in ((far, mut.TOO_FAR), (close, mut.TOO_CLOSE)):
        result = mut.swivel_ik(X, 0.0)
        assert result.reason == reason and not result.valid.any()
        assert np.all(result.q == 0.0) and np.all(result.c_mod == 0.0)
        best = mut.best_swivel_ik(X)
        assert not best.success and best.reason == reason and best.branch == -1
        assert np.all(np.isfinite(best.q)) and "too" in best.reason_text()


def test_reachable_position_with_no_orientation_within_limits_is_reported():
    # Tip pointing straight down into the base: the wrist centre sits above it and
    # the arm would have to fold q4 below its 30 deg limit.
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X[:3, 3] = (0.0, 0.05, 0.20)
    best = mut.best_swivel_ik(X)
    assert not best.success
    assert best.reason in (mut.JOINT_LIMITS, mut.TOO_CLOSE)
    assert not any(best.feasible_intervals(b) for b in range(8))


# --------------------------------------------------------------------------------
# Feasible swivel set and best swivel.

def test_analytic_feasible_set_agrees_with_the_ik_validity():
    X = mut.forward_kinematics(random_q(150, seed=13))
    best = mut.best_swivel_ik(X)
    phis = np.random.default_rng(14).uniform(0, 2 * np.pi, size=60)
    checked = 0
    for phi in phis:
        result = mut.swivel_ik(X, phi)
        for i in range(150):
            breaks = best.swivel_breaks[i]
            for b in range(8):
                if np.min(np.abs(breaks[b] - phi)) < 1e-7:
                    continue  # too close to a boundary to judge
                segment = np.searchsorted(breaks[b], phi) - 1
                assert best.swivel_segment_valid[i, b, segment] == result.valid[i, b], (i, b, phi)
                checked += 1
    assert checked > 60 * 150 * 8 * 0.95


def test_feasible_intervals_cover_partial_sets():
    X = mut.forward_kinematics(random_q(300, seed=15))
    best = mut.best_swivel_ik(X)
    partial = 0
    for i in range(300):
        for b in range(8):
            intervals = best.feasible_intervals(b, index=i)
            for lo, hi in intervals:
                assert 0.0 <= lo < hi <= 2 * np.pi
            total = sum(hi - lo for lo, hi in intervals)
            partial += 0.0 < total < 2 * np.pi - 1e-9
    assert partial > 0, "the sample should contain branches with a partial feasible set"


def test_best_swivel_is_never_below_a_1e_3_grid():
    X = mut.forward_kinematics(random_q(40, seed=16))
    best = mut.best_swivel_ik(X)
    grid = np.arange(0, 2 * np.pi, 1e-3)
    dense = np.array([mut.swivel_ik(np.broadcast_to(X[i], (grid.size, 4, 4)), grid).c_mod.max() for i in range(40)])
    assert np.all(best.success)
    assert np.all(best.c_mod >= dense - 1e-9)
    # and the reported solution is what it says
    result = mut.swivel_ik(X, best.swivel)
    np.testing.assert_allclose(result.c_mod[np.arange(40), best.branch], best.c_mod, atol=1e-12)
    np.testing.assert_allclose(result.q[np.arange(40), best.branch], best.q, atol=1e-12)


FINE_STEP = 1e-5  # rad: the dense grid of the 1e-6 check
FINE_GRID = np.arange(0, 2 * np.pi, FINE_STEP)  # 628,319 swivel angles
COARSE_EVERY = 100  # FINE_GRID[::100] is the 1e-3 rad grid
WINDOW = 2 * COARSE_EVERY  # fine samples on either side of a window's centre: +-2e-3 rad


def grid_c_mod(X, swivel, variant):
    """max over the eight branches of c_mod of the pose X at each swivel angle (in chunks)."""
    return np.concatenate([mut.swivel_ik(np.broadcast_to(X, (chunk.size, 4, 4)), chunk, variant=variant)
                           .c_mod.max(axis=-1) for chunk in np.array_split(swivel, max(1, swivel.size // 40_000))])


def fine_grid_maximum_near_the_peaks(X, breaks, variant):
    """The maximum of c_mod over the samples of FINE_GRID where it can peak.

    Those are: every 100th sample (the 1e-3 grid, over the whole circle); and every
    fine sample within 2e-3 rad of a local maximum of that coarse grid (a smooth
    peak lies within one coarse step of its coarse local maximum; a peak at the end
    of a feasible segment is a coarse local maximum too, the next coarse sample
    being past the end) or of an end of a feasible segment of any branch (the
    analytic ends ``breaks``, best_swivel_ik's ``swivel_breaks``: a segment narrower
    than a coarse step may have no coarse sample).
    """
    coarse = np.arange(0, FINE_GRID.size, COARSE_EVERY)
    f = grid_c_mod(X, FINE_GRID[coarse], variant)
    peaks = coarse[(f > 0.0) & (f >= np.roll(f, 1)) & (f >= np.roll(f, -1))]
    ends = breaks[np.isfinite(breaks)]
    centres = np.concatenate([peaks, np.round(ends / FINE_STEP).astype(int)])
    near = np.unique((centres[:, None] + np.arange(-WINDOW, WINDOW + 1)) % FINE_GRID.size)
    return max(f.max(), grid_c_mod(X, FINE_GRID[near], variant).max())


# Poses whose best swivel sits at the end of a feasible segment (1e-9 rad from it), the
# hardest case for the refinement: the regression pose below (authors_code), and the
# second pose of random_q(4, seed=17) (paper).
SEGMENT_END_POSE = {"authors_code": (300, 16, 124), "paper": (4, 17, 1)}


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["authors_code", "paper"])
def test_best_swivel_is_within_1e_6_of_dense_sampling_at_1e_5_rad(variant):
    """best_swivel_ik against a 1e-5 rad grid of swivel angles (628,319 per pose).

    The whole grid is evaluated on one pose per variant, one whose optimum sits at
    the end of a feasible segment (SEGMENT_END_POSE); that pose also checks that the
    grid's samples near its peaks (fine_grid_maximum_near_the_peaks) find the same
    maximum as the whole grid. Twelve poses, random_q(12, seed=17) (the first four
    are those this test checked on the whole grid before), are checked on the grid's
    samples near their peaks: about 1/60 of the whole grid's work per pose. When
    this was chosen, the maximum near the peaks equalled the whole grid's on each
    of these 12 poses and of random_q(40, seed=16), with both variants.
    """
    n, seed, index = SEGMENT_END_POSE[variant]
    X = mut.forward_kinematics(random_q(n, seed=seed)[index])
    best = mut.best_swivel_ik(X, variant=variant)
    assert best.success and min(abs(best.swivel - end) for lo, hi in best.feasible_intervals(best.branch)
                                for end in (lo, hi)) < 1e-6  # the pose is what it is chosen for
    dense = grid_c_mod(X, FINE_GRID, variant).max()
    assert best.c_mod >= dense - 1e-6
    assert fine_grid_maximum_near_the_peaks(X, best.swivel_breaks, variant) == pytest.approx(dense, abs=1e-12)

    X = mut.forward_kinematics(random_q(12, seed=17))
    best = mut.best_swivel_ik(X, variant=variant)
    assert np.all(best.success)
    for i in range(12):
        assert best.c_mod[i] >= fine_grid_maximum_near_the_peaks(X[i], best.swivel_breaks[i], variant) - 1e-6


def test_best_swivel_single_and_batched_agree():
    """One pose and a batch run the same compiled search: the same numbers exactly,
    on one thread or shared between threads."""
    X = mut.forward_kinematics(random_q(40, seed=18))
    batch = mut.best_swivel_ik(X)
    threaded = MODEL._best_swivel(X, manipulability.DEFAULT_VARIANT, manipulability.DEFAULT_ALPHA, "c_mod",
                                  threads=4)
    assert batch.q.shape == (40, 7) and batch.swivel_breaks.shape == (40, 8, 10)
    for name in ("q", "swivel", "branch", "c_mod", "success", "swivel_breaks", "swivel_segment_valid"):
        np.testing.assert_array_equal(getattr(threaded, name), getattr(batch, name))
    for i in range(40):
        one = mut.best_swivel_ik(X[i])
        assert one.success and one.q.shape == (7,) and one.swivel_breaks.shape == (8, 10)
        for name in ("q", "swivel", "branch", "c_mod", "swivel_breaks", "swivel_segment_valid"):
            np.testing.assert_array_equal(getattr(one, name), getattr(batch, name)[i])
        position, rotation = pose_errors(mut.forward_kinematics(one.q), X[i])
        assert position < 1e-9 and rotation < 1e-9


def test_best_solution_reproduces_the_pose_and_prefers_the_lowest_tied_branch():
    X = mut.forward_kinematics(random_q(200, seed=19))
    best = mut.best_swivel_ik(X)
    position, rotation = pose_errors(mut.forward_kinematics(best.q), X)
    assert position.max() < 1e-9 and rotation.max() < 1e-9
    # shoulder and wrist flips tie (symmetric limits); the lowest index is reported
    assert set(np.unique(best.branch)) <= {0, 2}


# --------------------------------------------------------------------------------
# Bad input.

@pytest.mark.parametrize("bad, message", [
    (np.zeros((3, 4)), r"X_RE: expected shape \(\.\.\., 4, 4\), received shape \(3, 4\)"),
    (np.zeros(16), r"X_RE: expected shape \(\.\.\., 4, 4\), received shape \(16,\)"),
    ("a pose", r"X_RE: expected a numeric array"),
])
def test_bad_pose_shapes_are_named(bad, message):
    for function in (lambda X: mut.swivel_ik(X, 0.0), mut.best_swivel_ik):
        with pytest.raises(ValueError, match=message):
            function(bad)


def test_non_finite_pose_is_named_with_its_index():
    X = np.stack([np.eye(4)] * 3)
    X[1, 0, 3] = np.nan
    with pytest.raises(ValueError, match=r"X_RE: expected finite entries, received nan at index \(1, 0, 3\)"):
        mut.swivel_ik(X, 0.0)
    X = np.eye(4)
    X[2, 2] = np.inf
    with pytest.raises(ValueError, match=r"X_RE: expected finite entries, received inf at index \(2, 2\)"):
        mut.best_swivel_ik(X)


def test_bad_last_row_is_named():
    X = np.eye(4)
    X[3, 0] = 0.5
    with pytest.raises(ValueError, match=r"X_RE: expected last row \(0, 0, 0, 1\), received \[0.5, 0.0, 0.0, 1.0\]"):
        mut.swivel_ik(X, 0.0)
    Xb = np.stack([np.eye(4), X])
    with pytest.raises(ValueError, match=r"received \[0.5, 0.0, 0.0, 1.0\] at index \(1,\)"):
        mut.best_swivel_ik(Xb)


@pytest.mark.parametrize("rotation, what", [
    (np.diag([1.0, 1.0, 1.001]), r"\|R R\^T - I\| = 0.002"),
    (np.diag([1.0, 1.0, -1.0]), r"det = -1"),
    (np.array([[1.0, 0.01, 0], [0, 1, 0], [0, 0, 1]]), r"\|R R\^T - I\| = 0.01"),
])
def test_non_orthonormal_rotation_is_named(rotation, what):
    X = np.eye(4)
    X[:3, :3] = rotation
    for batch in (X, np.stack([np.eye(4), X])):
        with pytest.raises(ValueError, match=r"X_RE: expected a rotation \(R R\^T = I within 1e-06, det \+1\), "
                                             r"received .*" + what):
            mut.swivel_ik(batch, 0.0)


def test_bad_joint_positions_are_named():
    with pytest.raises(ValueError, match=r"q: expected shape \(\.\.\., 7\), received shape \(6,\)"):
        mut.forward_kinematics(np.zeros(6))
    with pytest.raises(ValueError, match=r"q: expected finite joint positions, received nan at index \(1, 3\)"):
        q = np.zeros((2, 7))
        q[1, 3] = np.nan
        mut.geometric_jacobian(q)
    with pytest.raises(ValueError, match=r"q: expected a numeric array"):
        mut.swivel_angle("seven")


def test_bad_swivel_variant_and_alpha_are_named():
    X = np.stack([mut.forward_kinematics(CANDLE)] * 2)
    with pytest.raises(ValueError, match=r"swivel: expected finite angles, received nan"):
        mut.swivel_ik(X, np.nan)
    with pytest.raises(ValueError, match=r"swivel: expected a finite angle, received inf"):
        mut.swivel_ik(X[0], float("inf"))
    with pytest.raises(ValueError, match=r"swivel: expected a shape broadcastable to \(2,\), received shape \(3,\)"):
        mut.swivel_ik(X, np.zeros(3))
    with pytest.raises(ValueError, match=r"variant: expected one of \('paper', 'authors_code'\), received 'pape'"):
        mut.swivel_ik(X, 0.0, variant="pape")
    with pytest.raises(ValueError, match=r"alpha: expected a finite number > 0, received -1.0"):
        mut.best_swivel_ik(X, alpha=-1.0)


# --------------------------------------------------------------------------------
# Properties.

joint_vectors = st.tuples(*[st.floats(float(lo), float(hi)) for lo, hi in zip(LOWER, UPPER)])


@settings(max_examples=300, deadline=None)
@given(q=joint_vectors, phi=st.floats(-10.0, 10.0))
def test_property_any_swivel_solutions_reproduce_the_pose(q, phi):
    X = mut.forward_kinematics(np.array(q))
    result = mut.swivel_ik(X, phi)
    assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.c_mod))
    assert np.all((result.c_mod >= 0.0) & (result.c_mod <= 1.0))
    if result.valid.any():
        position, rotation = pose_errors(mut.forward_kinematics(result.q), X)
        assert position[result.valid].max() < 1e-9 and rotation[result.valid].max() < 1e-9


@settings(max_examples=300, deadline=None)
@given(q=joint_vectors)
def test_property_round_trip_finds_the_original(q):
    q = np.array(q)
    result = mut.swivel_ik(mut.forward_kinematics(q), mut.swivel_angle(q))
    difference = angle_difference(result.q, q).max(axis=-1)
    assert difference.min() < 1e-7


@settings(max_examples=300, deadline=None)
@given(entries=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=16, max_size=16),
       phi=st.floats(-7, 7))
def test_property_arbitrary_matrices_raise_or_give_finite_results(entries, phi):
    X = np.array(entries).reshape(4, 4)
    try:
        result = mut.swivel_ik(X, phi)
    except ValueError as error:
        assert str(error).startswith("X_RE: expected")
        return
    assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.c_mod))


@settings(max_examples=200, deadline=None)
@given(position=st.tuples(*[st.floats(-1.5, 1.5)] * 3), angles=st.tuples(*[st.floats(-4, 4)] * 3))
def test_property_best_swivel_on_any_rigid_pose_is_finite_and_consistent(position, angles):
    from agriq_drake.poses import rotation_from_xyz_deg

    X = np.eye(4)
    X[:3, :3] = rotation_from_xyz_deg(*np.degrees(angles))
    X[:3, 3] = position
    best = mut.best_swivel_ik(X)
    assert np.all(np.isfinite(best.q)) and np.isfinite(best.c_mod)
    if best.success:
        position_error, rotation_error = pose_errors(mut.forward_kinematics(best.q), X)
        assert position_error < 1e-9 and rotation_error < 1e-9
        assert best.c_mod > 0.0
    else:
        assert best.reason != mut.REACHABLE and best.c_mod == 0.0


def test_batch_mixing_reachable_and_unreachable_poses_matches_single_calls():
    X = mut.forward_kinematics(random_q(12, seed=20))
    X[::3, :3, 3] += 3.0  # every third pose out of reach
    batch = mut.best_swivel_ik(X)
    assert not batch.success[::3].any() and np.all(batch.reason[::3] == mut.TOO_FAR)
    assert np.all(batch.branch[::3] == -1) and np.all(batch.q[::3] == 0.0)
    for i in range(12):
        one = mut.best_swivel_ik(X[i])
        assert one.success == batch.success[i] and one.reason == batch.reason[i]
        assert one.c_mod == pytest.approx(batch.c_mod[i], abs=1e-6)


def test_objective_c_maximises_the_unpenalised_index_within_the_limits():
    from agriq_drake.kinematics import manipulability

    X = mut.forward_kinematics(random_q(30, seed=21))
    best_c = mut.best_swivel_ik(X, objective="c")
    best_c_mod = mut.best_swivel_ik(X)
    assert best_c.success.all()
    rows = manipulability.rows_for(manipulability.DEFAULT_VARIANT)
    c_of = lambda q: manipulability.inverse_condition_number(mut.geometric_jacobian(q)[..., rows, :])  # noqa: E731
    np.testing.assert_allclose(best_c.c_mod, c_of(best_c.q), atol=1e-9)
    assert np.all(best_c.c_mod >= c_of(best_c_mod.q) - 1e-6)  # c at the c_mod optimum is no better
    with pytest.raises(ValueError, match=r"objective: expected 'c_mod' or 'c', received 'cmod'"):
        mut.best_swivel_ik(X[0], objective="cmod")


def test_regression_best_swivel_on_the_end_of_a_feasible_segment():
    """c_mod need not vanish at a joint limit: here the best swivel sits where q6
    reaches its 65 deg limit, the end of a feasible segment (a coarser search once
    missed it by 0.022)."""
    X = mut.forward_kinematics(random_q(300, seed=16)[124])
    best = mut.best_swivel_ik(X)
    ends = [end for lo, hi in best.feasible_intervals(best.branch) for end in (lo, hi)]
    assert min(abs(best.swivel - end) for end in ends) < 1e-5
    assert abs(best.q[5] - MODEL.lower[5]) < 1e-4
    grid = np.arange(0, 2 * np.pi, 1e-4)
    dense = mut.swivel_ik(np.broadcast_to(X, (grid.size, 4, 4)), grid).c_mod.max()
    assert best.c_mod >= dense - 1e-9


def test_asymmetric_limits_use_all_eight_branches():
    """With limits not symmetric about pi a flip changes validity and c_mod, so no
    branch may stand for another (the general path of swivel_ik and best_swivel_ik)."""
    import copy

    from agriq_drake.kinematics import manipulability

    params = copy.deepcopy(PARAMS)
    params.joints[1].lower_deg = 40.0  # q2 in [40, 313] deg
    params.joints[5].upper_deg = 300.0  # q6 in [65, 300] deg
    model = mut.Jaco2Model(params)
    assert not model.flip_symmetric
    X = mut.forward_kinematics(random_q(60, seed=22))
    batch = model.swivel_ik(X, 1.3)
    inside = np.all((batch.q >= model.lower) & (batch.q <= model.upper), axis=-1)
    np.testing.assert_array_equal(batch.valid, inside)
    J = mut.geometric_jacobian(batch.q)
    expected = manipulability.modified_manipulability(J, batch.q, model.lower, model.upper)
    np.testing.assert_allclose(batch.c_mod, np.where(batch.valid, expected, 0.0), atol=1e-9)
    for i in range(0, 60, 9):
        one = model.swivel_ik(X[i], 1.3)
        np.testing.assert_array_equal(one.valid, batch.valid[i])
        np.testing.assert_allclose(one.c_mod, batch.c_mod[i], atol=1e-12)
    best = model.best_swivel_ik(X[:8])
    grid = np.arange(0, 2 * np.pi, 2e-3)
    for i in range(8):
        dense = model.swivel_ik(np.broadcast_to(X[i], (grid.size, 4, 4)), grid).c_mod.max()
        assert best.c_mod[i] >= dense - 1e-9
