"""Decoupled base placement (paper sec. 3.3, eq. 27-29, Fig. 7-8).

The base moves only along the row (its heading, j_O in the paper) by the row
travel s = y1_f - y1_i (eq. 28) and pitches the panel to gamma; then the arm
alone reaches the target. Two modes:

``"barycenter"`` (the paper's)
    The slice map of the target's orientation, computed for the current base
    state, is attached to {R}. (s, gamma) are chosen so that its manipulability
    barycenter C (eq. 29) lands on the target P: the base's travel translates the
    map along the row and the pitch turns it about the hinge (Fig. 7-8).
``"exact"`` (ours)
    The target's orientation seen from {R} changes with gamma, which the
    barycenter method ignores. This mode maximises the actual best c_mod at the
    target over (s, gamma) in their ranges: a grid over the box, then two
    nested grids around the best cells.

Rule for "already reachable": when the best c_mod at the target with the
current base state exceeds c_mod_min, the base does not move (mode ``"none"``).
Every plan is checked before it is returned: the target must be reachable after
the placement with c_mod > c_mod_min, or the result is infeasible and says why
(nothing has moved; no exception, no partial plan).

Why, for a target no placement can serve, in this order (:func:`plan_placement`):

- **out of the workspace**: the wrist centre W of the target (W is fixed in {O}
  by the target's pose: ``-d7`` behind it along z_E) is beyond the arm's reach
  from its shoulder for every base placement of the travel and pitch ranges. The
  reason names the target's coordinate at fault (across the row x_O, height z_O,
  along the row y_O), the range of it the arm can reach with the target's
  orientation from some placement, and the value received; or, when each
  coordinate is within its range but no placement is, the shoulder-wrist distance
  against the reach. Checked before the search, so a far target costs no search.
- **no IK solution** (exact mode): the wrist centre is in reach from some
  placements, but the target's orientation is outside the joint limits at each.
- **c_mod**: reachable, but the best c_mod over the placements is not above c_mod_min.

Barycenter mode keeps the paper's method's own reasons for a target in the
workspace (its placement can fail where exact mode succeeds).

While travelling, the front module drives straight (both wheels together); the
back module's articulation angle then decays in closed form
(:meth:`agriq_drake.kinematics.base.BaseModel.drive_straight`).
"""

import dataclasses
import math

import numpy as np
import scipy.optimize

from agriq_drake.kinematics import manipulability as _manip
from agriq_drake.kinematics.jaco2 import JOINT_LIMITS, check_pose
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.planning.manipulability_map import DEFAULT_C_MOD_MIN, slice_map

MODES = ("barycenter", "exact")
# Allowed row travel of one placement, m: a task setting, not a robot value.
DEFAULT_TRAVEL = (-1.5, 1.5)
# rad: the pitch chosen stays this far inside its range. The SafetyLimiter
# (agriq_drake.systems.safety_limiter) refuses to pitch further out than this, so
# a goal on the range's end would never be reached.
PITCH_MARGIN = math.radians(0.5)
# The base must head along the row: |sin phi1| at least this (about 25 deg off at most).
MIN_ALONG_ROW = math.cos(math.radians(65.0))
# Exact mode: coarse grid over (s, gamma), then REFINE_STAGES grids of REFINE^2
# cells around the best coarse cell, each spanning two cells of the previous grid.
EXACT_TRAVEL_STEP = 0.05  # m
EXACT_PITCH_CELLS = 11
EXACT_REFINE = 7
EXACT_REFINE_STAGES = 2
# The workspace check: the shoulder's positions over a grid of (s, gamma) of this
# travel step and pitch cells, and the margin by which a target must be outside the
# reach of all of them to be refused before the search (the grid's extremes miss
# the true ones by second-order terms, well below it).
WORKSPACE_TRAVEL_STEP = 0.025  # m
WORKSPACE_PITCH_CELLS = 41
WORKSPACE_MARGIN = 0.005  # m
OUT_OF_WORKSPACE = "no (s, gamma) within the travel and pitch ranges reaches the target: out of the arm's workspace"


@dataclasses.dataclass
class Placement:
    """A base placement for one target.

    Attributes
    ----------
    feasible : bool
    mode : str
        "none" (already reachable), "barycenter" or "exact".
    reason : str
        What was done, or why there is no plan.
    s : float
        Row travel y1_f - y1_i (eq. 28), m; 0 when infeasible.
    gamma : float
        Pitch after the placement, rad.
    q_P_initial, q_P_final : ndarray (5,)
    c_mod : float
        Predicted best c_mod at the target after the placement (0 if unreachable).
    branch : int
    swivel : float
    q : ndarray (7,)
        The arm's goal configuration (best c_mod) after the placement.
    X_RT : ndarray (4, 4)
        The target in {R} after the placement.
    barycenter : ndarray (3,) or None
        C of eq. 29 in {O} before the motion (barycenter mode).
    attempted : (s, gamma, c_mod) or None
        On an infeasible result, the placement that was tried and the best c_mod
        it gave at the target (0 if unreachable); None when nothing was tried.
    """

    feasible: bool
    mode: str
    reason: str
    s: float
    gamma: float
    q_P_initial: np.ndarray
    q_P_final: np.ndarray
    c_mod: float
    branch: int
    swivel: float
    q: np.ndarray
    X_RT: np.ndarray
    barycenter: object = None
    attempted: object = None


def plan_placement(X_OT, q_P, *, mode="barycenter", c_mod_min=DEFAULT_C_MOD_MIN, travel=DEFAULT_TRAVEL,
                   cached_map=None, map_step=None, variant=_manip.DEFAULT_VARIANT, alpha=_manip.DEFAULT_ALPHA,
                   kinematics=None):
    """Plan the base placement for the target pose ``X_OT`` in {O}.

    Parameters
    ----------
    X_OT : array-like (4, 4)
    q_P : array-like (5,)
        Current base state (x1, y1, phi1, delta, gamma).
    mode : "barycenter" or "exact"
    c_mod_min : float
        Threshold of the optimal area and of "reachable well enough".
    travel : (float, float)
        Allowed row travel s, m.
    cached_map : SliceMap, optional
        The target orientation's slice map for ``q_P`` (barycenter mode).
    map_step : float, optional
        Grid step of the slice map when it must be computed (default 1 cm).

    Returns
    -------
    Placement
    """
    kinematics = kinematics or default_kinematics()
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, received {mode!r}")
    X_OT = check_pose(X_OT, "X_OT")
    q_P = kinematics.base.check_platform(q_P)
    travel = np.asarray(travel, dtype=float)
    if travel.shape != (2,) or not (np.all(np.isfinite(travel)) and travel[0] <= 0.0 <= travel[1]):
        raise ValueError(f"travel: expected (min, max) finite m with min <= 0 <= max, received {travel.tolist()}")
    if not (0.0 <= float(c_mod_min) < 1.0):
        raise ValueError(f"c_mod_min: expected a number in [0, 1), received {c_mod_min!r}")
    planner = _Planner(kinematics, X_OT, q_P, float(c_mod_min), travel, variant, alpha)
    now = planner.evaluate(np.array([0.0]), np.array([q_P[4]]))
    if now.success[0] and now.c_mod[0] > c_mod_min:
        return planner.result("none", 0.0, q_P[4], "target already reachable with c_mod above the threshold")
    if abs(math.sin(q_P[2])) < MIN_ALONG_ROW:
        return planner.infeasible(mode, f"the base heads {math.degrees(q_P[2]):.1f} deg, not along the row (j_O)")
    workspace = planner.workspace()
    if workspace.outside:
        return planner.infeasible(mode, workspace.reason())
    if mode == "barycenter":
        return planner.barycenter(cached_map, map_step)
    return planner.exact()


class _Planner:
    def __init__(self, kinematics, X_OT, q_P, c_mod_min, travel, variant, alpha):
        self.kinematics = kinematics
        self.X_OT = X_OT
        self.q_P = q_P
        self.c_mod_min = c_mod_min
        self.travel = travel
        self.variant = variant
        self.alpha = alpha
        self.gamma_range = kinematics.base.pitch_lower + PITCH_MARGIN, kinematics.base.pitch_upper - PITCH_MARGIN

    # -- the base after (s, gamma) ---------------------------------------------------

    def final_state(self, s, gamma):
        """Base states (..., 5) after travel s along the row and pitch gamma."""
        s = np.asarray(s, dtype=float)
        sine = math.sin(self.q_P[2])
        distance = np.divide(s, sine, out=np.zeros(s.shape), where=s != 0.0)
        state = _drive_straight(self.kinematics.base, self.q_P, distance)
        state[..., 4] = gamma
        return state

    def X_OR(self, s, gamma):
        """{R} in {O} after the placement, (..., 4, 4); no validation (inner loop)."""
        return self.kinematics._X_OR(self.final_state(s, gamma))

    def evaluate(self, s, gamma):
        """best_swivel_ik at the target for each (s, gamma) (arrays of one shape)."""
        X_OR = self.X_OR(s, gamma)
        R_RO = np.swapaxes(X_OR[..., :3, :3], -1, -2)
        X_RT = np.zeros(X_OR.shape)
        X_RT[..., :3, :3] = R_RO @ self.X_OT[:3, :3]
        X_RT[..., :3, 3] = np.einsum("...ij,...j->...i", R_RO, self.X_OT[:3, 3] - X_OR[..., :3, 3])
        X_RT[..., 3, 3] = 1.0
        best = self.kinematics.arm.best_swivel_ik(X_RT, variant=self.variant, alpha=self.alpha)
        best.X_RT = X_RT
        return best

    # -- the workspace ---------------------------------------------------------------

    def workspace(self):
        """Where the target's wrist centre stands against the arm's reach over the
        placements (a :class:`_Workspace`), from the shoulder's positions on a grid
        of (s, gamma): the travel range (its part that keeps the articulation in
        range, ends included) by WORKSPACE_TRAVEL_STEP, the pitch range in
        WORKSPACE_PITCH_CELLS."""
        arm = self.kinematics.arm
        s_lo, s_hi = self._admissible_travel()
        s = np.linspace(s_lo, s_hi, max(2, int(math.ceil((s_hi - s_lo) / WORKSPACE_TRAVEL_STEP)) + 1))
        gamma = np.linspace(*self.gamma_range, WORKSPACE_PITCH_CELLS)
        S, G = np.meshgrid(s, gamma, indexing="ij")
        X_OR = self.kinematics._X_OR(self.final_state(S, G))
        shoulder = X_OR[..., :3, :3] @ arm.shoulder + X_OR[..., :3, 3]
        offset = arm.d[6] * self.X_OT[:3, 2]  # W - P: the wrist centre is -d7 behind the target along z_E
        return _Workspace(self.X_OT[:3, 3], offset, shoulder.reshape(-1, 3), S.ravel(), G.ravel(), arm.reach_min,
                          arm.reach_max, (s_lo, s_hi), self.gamma_range)

    def _admissible_travel(self):
        """The part of the travel range whose drive keeps the articulation in its range
        (reversing with delta != 0 makes |delta| grow, eq. 7)."""
        base = self.kinematics.base
        s_lo, s_hi = (float(t) for t in self.travel)
        half = abs(math.tan(0.5 * self.q_P[3]))
        if half == 0.0:
            return s_lo, s_hi
        # |delta| <= limit  <=>  distance >= -b ln(tan(limit / 2) / |tan(delta / 2)|)  (<= 0)
        limit = -base.module_distance * math.log(math.tan(0.5 * base.articulation_limit) / half)
        limit *= 1.0 - 1e-12  # inside by a rounding: drive_straight refuses a delta past its range
        sine = math.sin(self.q_P[2])
        if sine > 0.0:
            s_lo = min(max(s_lo, limit * sine), 0.0)
        else:
            s_hi = max(min(s_hi, limit * sine), 0.0)
        return s_lo, s_hi

    # -- results -------------------------------------------------------------------

    def result(self, mode, s, gamma, reason, barycenter=None):
        best = self.evaluate(np.array([s]), np.array([gamma]))
        ok = bool(best.success[0]) and best.c_mod[0] > self.c_mod_min
        if not ok:
            what = ("the target is not reachable with its orientation there" if not best.success[0]
                    else f"c_mod at the target would be {best.c_mod[0]:.3f}, not above {self.c_mod_min}")
            return self.infeasible(mode, f"{reason}; but {what}", barycenter,
                                   attempted=(float(s), float(gamma), float(best.c_mod[0])))
        return Placement(feasible=True, mode=mode, reason=reason, s=float(s), gamma=float(gamma),
                         q_P_initial=self.q_P.copy(), q_P_final=self.final_state(s, gamma),
                         c_mod=float(best.c_mod[0]), branch=int(best.branch[0]), swivel=float(best.swivel[0]),
                         q=best.q[0].copy(), X_RT=best.X_RT[0].copy(), barycenter=barycenter)

    def infeasible(self, mode, reason, barycenter=None, attempted=None):
        return Placement(feasible=False, mode=mode, reason=reason, s=0.0, gamma=float(self.q_P[4]),
                         q_P_initial=self.q_P.copy(), q_P_final=self.q_P.copy(), c_mod=0.0, branch=-1,
                         swivel=0.0, q=np.zeros(ARM_JOINT_COUNT), X_RT=np.eye(4), barycenter=barycenter,
                         attempted=attempted)

    # -- the paper's method ----------------------------------------------------------

    def barycenter(self, cached_map, map_step):
        if cached_map is None:
            kwargs = {} if map_step is None else {"step": map_step}
            cached_map = slice_map(self.X_OT, self.q_P, c_mod_min=self.c_mod_min, variant=self.variant,
                                   alpha=self.alpha, with_c=False, kinematics=self.kinematics, **kwargs)
        else:
            matches = {"base state": np.allclose(cached_map.q_P, self.q_P),
                       "orientation": np.allclose(cached_map.R_OT, self.X_OT[:3, :3]),
                       "plane": abs(cached_map.plane_x - self.X_OT[0, 3]) < 1e-9,
                       "c_mod_min": cached_map.c_mod_min == self.c_mod_min}
            wrong = [name for name, ok in matches.items() if not ok]
            if wrong:
                raise ValueError(f"cached_map: expected the map of this target (orientation, plane x = "
                                 f"{self.X_OT[0, 3]:.6g} m, c_mod_min = {self.c_mod_min}) for this base state; "
                                 f"received one whose {', '.join(wrong)} differ")
        C = cached_map.barycenter()
        if C is None:
            return self.infeasible("barycenter", f"the optimal area (c_mod > {self.c_mod_min}) of the "
                                                 "target's orientation is empty")
        X_OR0 = self.X_OR(0.0, self.q_P[4])
        C_R = X_OR0[:3, :3].T @ (C - X_OR0[:3, 3])  # C is fixed in {R}
        P = self.X_OT[:3, 3]

        def residual(x):
            X = self.X_OR(x[0], x[1])
            return (X[:3, :3] @ C_R + X[:3, 3] - P)[1:]  # in the slice plane: (y, z)

        lower = [self.travel[0], self.gamma_range[0]]
        upper = [self.travel[1], self.gamma_range[1]]
        start = [float(np.clip(P[1] - C[1], *self.travel)), float(self.q_P[4])]
        try:
            fit = scipy.optimize.least_squares(residual, start, bounds=(lower, upper), xtol=1e-12, ftol=1e-12)
        except ValueError as error:  # e.g. the articulation would leave its range
            return self.infeasible("barycenter", f"no admissible base motion: {error}", C)
        miss = float(np.linalg.norm(fit.fun))
        if miss > 1e-3:
            return self.infeasible("barycenter", f"the barycenter cannot be moved onto the target within the "
                                                 f"travel and pitch ranges (closest {miss:.3f} m)", C)
        s, gamma = fit.x
        return self.result("barycenter", s, gamma, f"barycenter moved onto the target (to {miss:.1e} m)", C)

    # -- ours -------------------------------------------------------------------------

    def exact(self):
        s_lo, s_hi = self.travel
        g_lo, g_hi = self.gamma_range
        s_cells = max(2, int(math.ceil((s_hi - s_lo) / EXACT_TRAVEL_STEP)) + 1)
        s_grid = np.linspace(s_lo, s_hi, s_cells)
        g_grid = np.linspace(g_lo, g_hi, EXACT_PITCH_CELLS)
        s_step, g_step = s_grid[1] - s_grid[0], g_grid[1] - g_grid[0]
        best_s, best_g, best_c = None, None, 0.0
        S, G = np.meshgrid(s_grid, g_grid, indexing="ij")
        coarse = None
        for stage in range(EXACT_REFINE_STAGES + 1):
            try:
                found = self.evaluate(S, G)
            except ValueError:  # the articulation would leave its range on part of the grid
                found = self._evaluate_admissible(S, G)
            coarse = found if coarse is None else coarse
            score = np.where(found.success, found.c_mod, 0.0)
            k = np.unravel_index(np.argmax(score), score.shape)
            if score[k] > best_c:
                best_s, best_g, best_c = S[k], G[k], score[k]
            if best_s is None:
                break
            s_step, g_step = 2.0 * s_step / (EXACT_REFINE - 1), 2.0 * g_step / (EXACT_REFINE - 1)
            s_local = np.clip(best_s + s_step * (np.arange(EXACT_REFINE) - EXACT_REFINE // 2), s_lo, s_hi)
            g_local = np.clip(best_g + g_step * (np.arange(EXACT_REFINE) - EXACT_REFINE // 2), g_lo, g_hi)
            S, G = np.meshgrid(s_local, g_local, indexing="ij")
        if best_s is None:
            return self.infeasible("exact", self._no_ik_reason(coarse))
        if best_c <= self.c_mod_min:
            return self.infeasible("exact", f"c_mod at the target: expected above {self.c_mod_min:g} (c_mod_min) "
                                            f"for some (s, gamma) within the travel and pitch ranges, received at "
                                            f"best {best_c:.3f} (s = {best_s:.3f} m, gamma = "
                                            f"{math.degrees(best_g):.1f} deg): reachable, but not well enough",
                                   attempted=(float(best_s), float(best_g), float(best_c)))
        return self.result("exact", float(best_s), float(best_g),
                           f"best c_mod at the target over (s, gamma): {best_c:.3f}")

    def _no_ik_reason(self, coarse):
        """Why no cell of the exact search's grid has an IK solution (the target is in
        the workspace): its orientation, or a sliver of reach between the cells."""
        reasons = np.asarray(coarse.reason).ravel()
        in_reach = int(np.count_nonzero(reasons == JOINT_LIMITS))
        total = reasons.size
        if in_reach == 0:  # in reach only between the grid's placements: a sliver at the edge of the reach
            return ("no (s, gamma) within the travel and pitch ranges reaches the target: its wrist centre is "
                    f"within the arm's reach only at the edge of the workspace, between the {total} placements "
                    "searched")
        return ("no (s, gamma) within the travel and pitch ranges reaches the target with its orientation: "
                f"no IK solution within the joint limits: the target's wrist centre is within the arm's reach at "
                f"{in_reach} of the {total} placements searched, but its orientation is outside the joint limits at "
                f"every one")

    def _evaluate_admissible(self, S, G):
        """evaluate() where the drive keeps the articulation in range; 0 elsewhere."""
        base = self.kinematics.base
        distance = S / math.sin(self.q_P[2])
        delta = 2.0 * np.arctan(np.tan(0.5 * self.q_P[3]) * np.exp(-distance / base.module_distance))
        admissible = np.abs(delta) <= base.articulation_limit
        found = self.evaluate(np.where(admissible, S, 0.0), G)
        found.success = found.success & admissible
        return found


class _Workspace:
    """The target's wrist centre W against the arm's reach from the shoulder positions
    ``shoulder`` (n, 3) of placements (s, gamma) (n each), in {O}. ``position`` is the
    target P, ``offset`` W - P."""

    # The target's coordinates checked, in this order: (axis of {O}, what it is).
    COORDINATES = ((0, "lateral position (x in {O}, across the row)"), (2, "height (z in {O})"),
                   (1, "position along the row (y in {O})"))

    def __init__(self, position, offset, shoulder, s, gamma, reach_min, reach_max, travel, gamma_range):
        self.position, self.offset = np.asarray(position, dtype=float), np.asarray(offset, dtype=float)
        self.wrist = self.position + self.offset
        self.reach_min, self.reach_max = reach_min, reach_max
        self.travel, self.gamma_range = travel, gamma_range
        self.s, self.gamma = s, gamma
        self.distance = np.linalg.norm(shoulder - self.wrist, axis=-1)
        # The range of each coordinate of P whose W some shoulder position reaches.
        self.ranges = np.stack([shoulder.min(axis=0) - reach_max, shoulder.max(axis=0) + reach_max], axis=-1)
        self.ranges -= self.offset[:, None]
        self.out_of_range = [(axis, name) for axis, name in self.COORDINATES
                             if not (self.ranges[axis, 0] - WORKSPACE_MARGIN <= self.position[axis]
                                     <= self.ranges[axis, 1] + WORKSPACE_MARGIN)]
        #: No placement of the grid has W within the reach, even by WORKSPACE_MARGIN.
        self.nowhere_in_reach = not np.any((self.distance >= reach_min - WORKSPACE_MARGIN)
                                           & (self.distance <= reach_max + WORKSPACE_MARGIN))
        #: Refused before the search: no placement reaches the target's wrist centre.
        self.outside = bool(self.out_of_range) or self.nowhere_in_reach

    def _placements(self, reach=True):
        (s_lo, s_hi), (g_lo, g_hi) = self.travel, self.gamma_range
        reach = (f"the arm reaches {self.reach_max:.3f} m from its shoulder to its wrist centre, which is" if reach
                 else "the wrist centre is")
        return (f"over the base placements s in [{s_lo:.2f}, {s_hi:.2f}] m, gamma in "
                f"[{math.degrees(g_lo):.1f}, {math.degrees(g_hi):.1f}] deg; {reach} "
                f"{np.linalg.norm(self.offset):.3f} m behind the target along its z_E")

    def reason(self):
        """Why the target is out of the workspace ("" when it is not)."""
        if self.out_of_range:
            parts = [f"target {name}: expected {self.ranges[axis, 0]:.3f} to {self.ranges[axis, 1]:.3f} m, "
                     f"received {self.position[axis]:.3f} m" for axis, name in self.out_of_range]
            return f"{OUT_OF_WORKSPACE}: {'; '.join(parts)} ({self._placements()})"
        if self.nowhere_in_reach:
            far = self.distance.min() > self.reach_max
            k = int(np.argmin(self.distance) if far else np.argmax(self.distance))
            expected = (f"at most {self.reach_max:.3f} m (the arm's reach)" if far
                        else f"at least {self.reach_min:.3f} m (the arm's inner reach)")
            return (f"{OUT_OF_WORKSPACE}: distance from the arm's shoulder to the target's wrist centre: expected "
                    f"{expected} from some placement, received {self.distance[k]:.3f} m from the "
                    f"{'closest' if far else 'farthest'} (s = {self.s[k]:.3f} m, gamma = "
                    f"{math.degrees(self.gamma[k]):.1f} deg) ({self._placements(reach=False)})")
        return ""


def _drive_straight(base, q_P, distance):
    distance = np.asarray(distance, dtype=float)
    return base.drive_straight(np.broadcast_to(q_P, distance.shape + (5,)), distance)
