"""Manipulability maps over a slice of the workspace (paper sec. 3.3, Fig. 6 and 8).

For a target pose X_OT (position P, orientation R_OT) in {O} and the current base
state q_P, the slice is the plane through P parallel to {j_O, k_O}. Each cell of
a square grid on it is asked: with the target's orientation, can the arm reach
the cell, and with what best c_mod (and best c) over all IK branches and swivel
angles? The optimal area holds the reachable cells with c_mod > c_mod_min and its
manipulability barycenter is eq. 29:

    r_C = sum_i c_mod_i r_i / sum_i c_mod_i      over the optimal area.
"""

import dataclasses
import math

import numpy as np

from agriq_drake.kinematics import manipulability as _manip
from agriq_drake.kinematics.jaco2 import check_pose
from agriq_drake.kinematics.whole_body import default_kinematics

# The paper's example threshold (sec. 3.3, "In the reported example, c_mod,min = 0.4").
DEFAULT_C_MOD_MIN = 0.4
DEFAULT_STEP = 0.01  # m
DEFAULT_EXTENT = (1.2, 1.2)  # m along j_O and k_O


@dataclasses.dataclass
class SliceMap:
    """Best manipulability over a slice x = plane_x of the workspace, in {O}.

    Attributes
    ----------
    plane_x : float
        The slice's x in {O} (that of the target).
    y, z : ndarray (ny,), (nz,)
        Cell centres along j_O and k_O, m.
    R_OT : ndarray (3, 3)
        Orientation the end effector must have, in {O}.
    q_P : ndarray (5,)
        Base state the map was computed for.
    c_mod, c : ndarray (nz, ny)
        Best c_mod and best c = 1/kappa over all branches and swivel angles; 0
        where the cell is not reachable with the orientation.
    reachable : ndarray of bool (nz, ny)
    c_mod_min : float
    """

    plane_x: float
    y: np.ndarray
    z: np.ndarray
    R_OT: np.ndarray
    q_P: np.ndarray
    c_mod: np.ndarray
    c: np.ndarray
    reachable: np.ndarray
    c_mod_min: float

    @property
    def optimal(self):
        """The optimal area: reachable cells with c_mod > c_mod_min."""
        return self.reachable & (self.c_mod > self.c_mod_min)

    def cell_positions(self):
        """Cell centres in {O}, (nz, ny, 3)."""
        Y, Z = np.meshgrid(self.y, self.z)
        return np.stack([np.full(Y.shape, self.plane_x), Y, Z], axis=-1)

    def barycenter(self):
        """r_C of eq. 29 in {O}, or None when the optimal area is empty."""
        weights = np.where(self.optimal, self.c_mod, 0.0)
        total = weights.sum()
        if total <= 0.0:
            return None
        return np.einsum("ij,ijk->k", weights, self.cell_positions()) / total


def slice_map(X_OT, q_P, *, step=DEFAULT_STEP, extent=DEFAULT_EXTENT, center=None,
              c_mod_min=DEFAULT_C_MOD_MIN, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA,
              with_c=True, kinematics=None, workers=None):
    """Compute the :class:`SliceMap` of a target pose for a base state.

    Parameters
    ----------
    X_OT : array-like (4, 4)
        Target pose in {O}; the slice passes through its position.
    q_P : array-like (5,)
        Base state (x1, y1, phi1, delta, gamma).
    step : float
        Grid step, m.
    extent : (float, float)
        Size of the grid along j_O and k_O, m.
    center : (float, float), optional
        (y, z) of the grid centre in {O}; by default the arm's shoulder.
    with_c : bool
        Also compute the best unpenalised c (doubles the cost).
    workers : int, optional
        Threads to share the cells between; by default one per core (a map of
        a few cells runs on one).
    """
    kinematics = kinematics or default_kinematics()
    X_OT = check_pose(X_OT, "X_OT")
    step = float(step)
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step: expected a finite length > 0 m, received {step!r}")
    extent = np.asarray(extent, dtype=float)
    if extent.shape != (2,) or not np.all(np.isfinite(extent) & (extent >= step)):
        raise ValueError(f"extent: expected two finite lengths >= step ({step} m), received {extent.tolist()}")
    if not (0.0 <= float(c_mod_min) < 1.0):
        raise ValueError(f"c_mod_min: expected a number in [0, 1), received {c_mod_min!r}")
    X_OR = kinematics.X_OR(q_P)
    if center is None:
        shoulder = X_OR[:3, :3] @ kinematics.arm.shoulder + X_OR[:3, 3]
        center = shoulder[1:]
    center = np.asarray(center, dtype=float)
    if center.shape != (2,) or not np.all(np.isfinite(center)):
        raise ValueError(f"center: expected (y, z) finite, m, received {center.tolist()}")
    counts = np.maximum(np.round(extent / step).astype(int), 1)
    y = center[0] + (np.arange(counts[0]) - 0.5 * (counts[0] - 1)) * step
    z = center[1] + (np.arange(counts[1]) - 0.5 * (counts[1] - 1)) * step
    result = SliceMap(plane_x=float(X_OT[0, 3]), y=y, z=z, R_OT=X_OT[:3, :3].copy(), q_P=np.array(q_P, float),
                      c_mod=None, c=None, reachable=None, c_mod_min=float(c_mod_min))
    X_RE = targets_in_arm_frame(X_OR, result.R_OT, result.cell_positions())
    objectives = ("c_mod", "c") if with_c else ("c_mod",)
    found = _best_over_cells(kinematics.arm, X_RE, variant, alpha, objectives, workers)
    result.reachable, result.c_mod = found["c_mod"]
    result.c = found["c"][1] if with_c else np.zeros_like(result.c_mod)
    return result


def _best_over_cells(arm, X_RE, variant, alpha, objectives, workers):
    """{objective: (success, best index)} over the cells (nz, ny, 4, 4); each cell is
    independent, and the compiled search shares them between ``workers`` threads."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise ValueError(f"workers: expected a count >= 1, received {workers!r}")
    _manip.check_variant(variant)
    alpha = _manip._check_alpha(alpha)
    out = {}
    for objective in objectives:
        best = arm._best_swivel(X_RE, variant, alpha, objective, threads=None if workers is None else int(workers))
        out[objective] = (best.success, best.c_mod)
    return out


def targets_in_arm_frame(X_OR, R_OT, p_OT):
    """Poses X_RE (..., 4, 4) of targets with orientation R_OT at positions p_OT (..., 3)."""
    R_RO = X_OR[:3, :3].T
    X = np.zeros(p_OT.shape[:-1] + (4, 4))
    X[..., :3, :3] = R_RO @ R_OT
    X[..., :3, 3] = (p_OT - X_OR[:3, 3]) @ R_RO.T
    X[..., 3, 3] = 1.0
    return X
