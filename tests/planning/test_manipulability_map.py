"""Tests of agriq_drake.planning.manipulability_map (slice maps, eq. 29)."""

import numpy as np
import pytest

from agriq_drake.kinematics import jaco2
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.planning import manipulability_map as mut

KIN = default_kinematics()
Q_P = np.array([0.0, 0.0, np.pi / 2, 0.0, 0.1])  # heading along the row (j_O)


def side_target(position):
    """Gripper pointing across the row (z_E = i_O), x_E down."""
    X = np.eye(4)
    X[:3, :3] = np.column_stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]])
    X[:3, 3] = position
    return X


@pytest.fixture(scope="module")
def coarse_map():
    return mut.slice_map(side_target([0.5, -0.6, 0.7]), Q_P, step=0.05, c_mod_min=0.2)


def test_every_reachable_cell_has_an_ik_that_reaches_it_with_the_orientation(coarse_map):
    m = coarse_map
    assert m.c_mod.shape == (24, 24) and m.reachable.any() and not m.reachable.all()
    X_OR = KIN.X_OR(m.q_P)
    X_RE = mut.targets_in_arm_frame(X_OR, m.R_OT, m.cell_positions())
    best = jaco2.best_swivel_ik(X_RE)
    reached = X_OR @ jaco2.forward_kinematics(best.q)
    cells = m.cell_positions()
    np.testing.assert_allclose(reached[m.reachable][:, :3, 3], cells[m.reachable], atol=1e-9)
    np.testing.assert_allclose(reached[m.reachable][:, :3, :3], np.broadcast_to(m.R_OT, (m.reachable.sum(), 3, 3)),
                               atol=1e-9)
    assert np.all(m.c_mod[~m.reachable] == 0.0) and np.all(m.c_mod[m.reachable] > 0.0)
    assert np.all(m.c[m.reachable] > 0.0)
    np.testing.assert_allclose(cells[..., 0], 0.5)


def test_barycenter_is_eq_29(coarse_map):
    m = coarse_map
    optimal = m.optimal
    assert optimal.any()
    r = m.cell_positions()[optimal]
    w = m.c_mod[optimal]
    np.testing.assert_allclose(m.barycenter(), (w[:, None] * r).sum(axis=0) / w.sum(), atol=1e-12)
    empty = mut.SliceMap(**{**m.__dict__, "c_mod_min": 0.99})
    assert empty.barycenter() is None


def test_grid_is_centred_on_the_shoulder_by_default(coarse_map):
    shoulder = KIN.X_OR(Q_P) @ np.r_[KIN.arm.shoulder, 1.0]
    assert np.mean(coarse_map.y) == pytest.approx(shoulder[1])
    assert np.mean(coarse_map.z) == pytest.approx(shoulder[2])
    assert np.allclose(np.diff(coarse_map.y), 0.05) and np.allclose(np.diff(coarse_map.z), 0.05)


@pytest.mark.parametrize("kwargs, message", [
    ({"step": 0.0}, r"step: expected a finite length > 0 m, received 0.0"),
    ({"extent": (1.0,)}, r"extent: expected two finite lengths >= step"),
    ({"c_mod_min": 1.5}, r"c_mod_min: expected a number in \[0, 1\), received 1.5"),
    ({"center": (0.0, np.nan)}, r"center: expected \(y, z\) finite"),
])
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        mut.slice_map(side_target([0.5, -0.6, 0.7]), Q_P, **kwargs)


def test_bad_target_and_base_state_are_named():
    X = side_target([0.5, -0.6, 0.7])
    X[0, 0] = 2.0
    with pytest.raises(ValueError, match=r"X_OT: expected a rotation"):
        mut.slice_map(X, Q_P)
    with pytest.raises(ValueError, match=r"q_P\[4\] \(gamma\): expected within"):
        mut.slice_map(side_target([0.5, -0.6, 0.7]), [0, 0, 0, 0, 1.0])


def test_a_map_shared_between_processes_is_the_same_map(coarse_map):
    m = mut.slice_map(side_target([0.5, -0.6, 0.7]), Q_P, step=0.05, c_mod_min=0.2, workers=2)
    np.testing.assert_array_equal(m.c_mod, coarse_map.c_mod)
    np.testing.assert_array_equal(m.c, coarse_map.c)
    np.testing.assert_array_equal(m.reachable, coarse_map.reachable)
    with pytest.raises(ValueError, match=r"workers: expected a count >= 1, received 0"):
        mut.slice_map(side_target([0.5, -0.6, 0.7]), Q_P, step=0.05, workers=0)
