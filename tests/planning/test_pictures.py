"""Tests of agriq_drake.planning.pictures (paper Fig. 6 and 8)."""

import dataclasses

import matplotlib.image
import numpy as np
import pytest

from agriq_drake.planning import pictures as mut
from agriq_drake.planning.base_placement import plan_placement
from agriq_drake.planning.manipulability_map import slice_map

Q_P = np.array([0.0, 0.0, np.pi / 2, 0.0, 0.1])  # heading along the row (j_O)
C_MOD_MIN = 0.3  # the paper's 0.4 is not reached across the row at x = 0.5 m
STEP = 0.05  # coarse maps keep the suite fast
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def side_target(position):
    """Gripper pointing across the row (z_E = i_O), x_E down."""
    X = np.eye(4)
    X[:3, :3] = np.column_stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]])
    X[:3, 3] = position
    return X


TARGET = side_target([0.5, 0.3, 0.7])


@pytest.fixture(scope="module")
def map_with_c():
    return slice_map(TARGET, Q_P, step=STEP, c_mod_min=C_MOD_MIN, with_c=True)


@pytest.fixture(scope="module")
def plan(map_with_c):
    placement = plan_placement(TARGET, Q_P, mode="exact", c_mod_min=C_MOD_MIN)
    assert placement.feasible and placement.mode == "exact"
    return placement


def assert_a_picture(path):
    """A valid PNG of a reasonable size that is not blank."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert 20_000 < len(data) < 3_000_000
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 400 and image.shape[1] > 600
    rgb = image[..., :3]
    assert rgb.std() > 0.05
    colours = np.unique((rgb.reshape(-1, 3) * 255).round().astype(np.uint8), axis=0)
    assert len(colours) > 50  # a colour map, outlines and markers, not a flat fill


def test_figure_6_draws_both_maps(map_with_c, tmp_path):
    path = mut.figure_6(map_with_c, tmp_path / "sub" / "fig6.png")
    assert path == tmp_path / "sub" / "fig6.png"
    assert_a_picture(path)


def test_figure_8_with_the_map_carried_with_the_base(map_with_c, plan, tmp_path):
    assert_a_picture(mut.figure_8(map_with_c, plan, tmp_path / "fig8.png"))


def test_figure_8_with_the_map_recomputed_after_the_motion(map_with_c, plan, tmp_path):
    after = slice_map(TARGET, plan.q_P_final, step=STEP, c_mod_min=C_MOD_MIN, with_c=False)
    assert_a_picture(mut.figure_8(map_with_c, plan, tmp_path / "fig8.png", after))


def test_figure_8_of_an_infeasible_plan_shows_the_target(map_with_c, tmp_path):
    plan = plan_placement(TARGET, Q_P, mode="barycenter", c_mod_min=C_MOD_MIN, cached_map=map_with_c)
    assert not plan.feasible  # C lies in the hole of the ring-shaped optimal area (reason says why)
    assert_a_picture(mut.figure_8(map_with_c, plan, tmp_path / "fig8.png", target=TARGET))


def test_an_empty_map_is_a_clear_error(map_with_c, plan, tmp_path):
    far = slice_map(side_target([2.0, 0.0, 0.7]), Q_P, step=0.3, c_mod_min=C_MOD_MIN)
    assert not far.reachable.any()
    with pytest.raises(ValueError, match=r"map: the map is empty: no cell of the slice x = 2.000 m is reachable"):
        mut.figure_6(far, tmp_path / "a.png")
    no_cells = dataclasses.replace(map_with_c, y=np.zeros(0), c_mod=np.zeros((map_with_c.z.size, 0)),
                                   c=np.zeros((map_with_c.z.size, 0)),
                                   reachable=np.zeros((map_with_c.z.size, 0), bool))
    with pytest.raises(ValueError, match=r"map_before: the map is empty \(no cell\)"):
        mut.figure_8(no_cells, plan, tmp_path / "b.png")
    assert not (tmp_path / "a.png").exists() and not (tmp_path / "b.png").exists()


def test_figure_6_needs_c(map_with_c, tmp_path):
    without_c = dataclasses.replace(map_with_c, c=np.zeros_like(map_with_c.c))
    with pytest.raises(ValueError, match="map: c is zero on every reachable cell; compute the map with with_c=True"):
        mut.figure_6(without_c, tmp_path / "a.png")


def test_maps_of_another_base_state_are_rejected(map_with_c, plan, tmp_path):
    with pytest.raises(ValueError, match="map_before: expected the map for placement.q_P_initial"):
        mut.figure_8(dataclasses.replace(map_with_c, q_P=plan.q_P_final), plan, tmp_path / "a.png")
    with pytest.raises(ValueError, match="map_after: expected the map for placement.q_P_final"):
        mut.figure_8(map_with_c, plan, tmp_path / "a.png", map_after=map_with_c)
    with pytest.raises(ValueError, match=r"map_before: expected c_mod, c and reachable of shape \(nz, ny\)"):
        mut.figure_8(dataclasses.replace(map_with_c, c_mod=map_with_c.c_mod[1:]), plan, tmp_path / "a.png")


def test_figure_8_of_a_target_needing_no_motion_has_one_panel(map_with_c, tmp_path):
    best = map_with_c.cell_positions()[np.unravel_index(np.argmax(map_with_c.c_mod), map_with_c.c_mod.shape)]
    plan = plan_placement(side_target(best), Q_P, mode="exact", c_mod_min=C_MOD_MIN)
    assert plan.feasible and plan.mode == "none"
    path = mut.figure_8(map_with_c, plan, tmp_path / "fig8.png")
    assert_a_picture(path)
    height, width = matplotlib.image.imread(path).shape[:2]
    assert width < 1.4 * height  # the "before" panel only
