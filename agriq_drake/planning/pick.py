"""The arm's part of a pick: grasp and pre-grasp configurations whose motions are collision-free.

After the base is placed and the target perceived again (paper sec. 3), the arm
moves from where it is (its stowed pose) to a pre-grasp pose ``approach_distance``
behind the target along the gripper's axis z_E, then to the grasp, back to the
pre-grasp, on to a cell of the container on the rover (the place configuration of
that cell, :func:`plan_place`), and home.
Every one of those moves is a straight line in joint space
(:class:`~agriq_drake.planning.trajectories.JointMove`, continuous joints the short
way round), so checking a move means checking that segment.

:func:`plan_pick` chooses the grasp among the IK solutions of the target:

1. the best-c_mod solution over every branch and swivel angle
   (``Jaco2Model.best_swivel_ik``), which is the answer whenever it passes;
2. otherwise every valid (branch, swivel) of a grid of ``swivel_step`` over the
   circle, in decreasing c_mod.

A candidate passes when its grasp and pre-grasp configurations (the pre-grasp on
the same branch at the same swivel angle, so the approach is short) are
collision-free and every move of the pick is, to and from the cells of the container
it is given: the controller gives the one cell this sample will go to (:func:`place_cell`:
the samples released before decide it, and none is released between the plan and the
release), a caller that does not know gives every cell. The first candidate that passes is
taken, so among the collision-free solutions found the best c_mod wins, up to the
grid's resolution when the optimum itself collides.

The collision queries are injected (``is_free(q)`` and ``is_path_free(q_a, q_b)``
on arm configurations, the base fixed), so this layer needs neither pydrake nor a
world: the controller passes the checks of its own plant
(:class:`agriq_drake.collision.RobotCollisionChecker`); tests pass simple
functions.
"""

import dataclasses
import math

import numpy as np

from agriq_drake.kinematics.jaco2 import check_pose
from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.planning.trajectories import wrap_to_pi

__all__ = ["PickPlan", "plan_pick", "release_points", "release_poses", "plan_place", "check_places",
           "nearest_equivalent", "DEFAULT_APPROACH_DISTANCE", "DEFAULT_SWIVEL_STEP", "LIMIT_MARGIN"]

# m: the pre-grasp pose is this far behind the target along z_E. A choice: clear of
# a bunch of 6 cm radius with the gripper's fingers open.
DEFAULT_APPROACH_DISTANCE = 0.10
# rad: the swivel grid searched when the best solution collides (2 deg).
DEFAULT_SWIVEL_STEP = math.radians(2.0)
# Candidates examined at most before the target is declared blocked.
MAX_CANDIDATES = 400
# Gripper headings about the vertical tried for the release over the container.
RELEASE_HEADINGS = 8
# rad: configurations are chosen at least this far inside every joint limit. The
# SafetyLimiter (agriq_drake.systems.safety_limiter) refuses to move a joint
# further out than this, so a goal closer to a limit would never be reached.
LIMIT_MARGIN = math.radians(2.0)


@dataclasses.dataclass
class PickPlan:
    """The arm configurations of one pick (raw Kinova angles, rad).

    ``q_grasp`` and ``q_approach`` are zeros when not ``feasible``; ``reason``
    says why (or "reached" style text when feasible). ``candidates`` counts the
    IK solutions examined; ``collisions`` how many of them were refused because
    a configuration or a move collided.
    """

    feasible: bool
    reason: str
    q_grasp: np.ndarray
    q_approach: np.ndarray
    c_mod: float = 0.0
    branch: int = -1
    swivel: float = 0.0
    candidates: int = 0
    collisions: int = 0


def nearest_equivalent(q_from, q_to, continuous):
    """``q_to`` with each continuous joint moved by a multiple of 2 pi to within pi
    of ``q_from``: where a JointMove from ``q_from`` to ``q_to`` really ends."""
    q_from, q_to = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    return np.where(continuous, q_from + wrap_to_pi(q_to - q_from), q_to)


def _inside(arm, q, margin):
    """Every limited joint of q at least ``margin`` inside its limits."""
    q = np.asarray(q)
    limited = arm.limited
    return bool(np.all(q[limited] >= arm.lower[limited] + margin) and np.all(q[limited] <= arm.upper[limited] - margin))


def _grid(arm, X, swivel_step, ik_options):
    """(q, branch, swivel, c_mod) of every valid branch at a grid of swivel angles, best c_mod first."""
    swivels = np.arange(0.0, 2.0 * math.pi, swivel_step)
    grid = arm.swivel_ik(np.broadcast_to(X, swivels.shape + (4, 4)), swivels, **ik_options)
    for flat in np.argsort(-grid.c_mod, axis=None, kind="stable"):
        k, branch = np.unravel_index(flat, grid.c_mod.shape)
        if not grid.valid[k, branch]:
            return  # c_mod is 0 where invalid: the rest are invalid too
        yield grid.q[k, branch], int(branch), float(swivels[k]), float(grid.c_mod[k, branch])


def _offset_pose(X_RT, distance):
    """X_RT moved by ``distance`` backwards along its own z axis."""
    X = np.array(X_RT, dtype=float)
    X[:3, 3] -= distance * X[:3, 2]
    return X


def _no_ik_reason(arm, X_RT, best):
    """Why ``X_RT`` has no IK solution, with the wrist centre's distance from the shoulder
    against the arm's reach (the wrist centre is -d7 behind the target along z_E)."""
    wrist = X_RT[:3, 3] + arm.d[6] * X_RT[:3, 2]
    distance = float(np.linalg.norm(wrist - arm.shoulder))
    reach = f"{arm.reach_min:.3f} to {arm.reach_max:.3f} m"
    if distance > arm.reach_max or distance < arm.reach_min:
        return (f"{best.reason_text()}: distance from the shoulder to the wrist centre: expected {reach}, "
                f"received {distance:.3f} m")
    return (f"{best.reason_text()}: no IK solution, though the wrist centre is within the arm's reach "
            f"({distance:.3f} m from the shoulder, in {reach})")


def _infeasible(reason, candidates=0, collisions=0):
    return PickPlan(False, reason, np.zeros(ARM_JOINT_COUNT), np.zeros(ARM_JOINT_COUNT), candidates=candidates,
                    collisions=collisions)


def plan_pick(arm, X_RT, q_start, *, q_place=None, approach_distance=DEFAULT_APPROACH_DISTANCE,
              is_free=None, is_path_free=None, swivel_step=DEFAULT_SWIVEL_STEP, max_candidates=MAX_CANDIDATES,
              margin=LIMIT_MARGIN, **ik_options):
    """Grasp and pre-grasp configurations for the target ``X_RT`` (4 x 4, DH frame 7 in {R}).

    Parameters
    ----------
    arm : Jaco2Model
    X_RT : array-like (4, 4)
    q_start : array-like (7,)
        Where the arm is now, and where it returns after the place.
    q_place : array-like (cells, 7) or (7,), optional
        The place configurations over the container's cells (:func:`plan_place`); the
        moves to each and home from each are checked too.
    approach_distance : float
        m, >= 0 (0: no separate approach; the pre-grasp is the grasp).
    is_free, is_path_free : callables, optional
        ``is_free(q) -> bool`` and ``is_path_free(q_a, q_b) -> bool`` (the
        straight joint-space segment). None: no collision checking.
    swivel_step : float
        rad, the fallback grid's spacing, in (0, pi].
    margin : float
        rad: grasp and pre-grasp stay this far inside every joint limit.
    ik_options : ``variant`` / ``alpha`` of the manipulability index.

    Returns
    -------
    PickPlan
        Never raises for an unreachable or blocked target; raises ValueError
        naming the argument for a malformed one.
    """
    X_RT = check_pose(X_RT, "X_RT")
    if X_RT.shape != (4, 4):
        raise ValueError(f"X_RT: expected one 4 x 4 pose, received shape {X_RT.shape}")
    q_start = np.asarray(q_start, dtype=float)
    if q_start.shape != (ARM_JOINT_COUNT,) or not np.all(np.isfinite(q_start)):
        raise ValueError(f"q_start: expected {ARM_JOINT_COUNT} finite joint angles (rad), received {q_start.tolist()}")
    if q_place is not None:
        q_place = check_places(q_place)
    approach_distance = float(approach_distance)
    if not (math.isfinite(approach_distance) and approach_distance >= 0.0):
        raise ValueError(f"approach_distance: expected a finite length >= 0 m, received {approach_distance!r}")
    swivel_step = float(swivel_step)
    if not (math.isfinite(swivel_step) and 0.0 < swivel_step <= math.pi):
        raise ValueError(f"swivel_step: expected a finite angle in (0, pi] rad, received {swivel_step!r}")
    if (is_free is None) != (is_path_free is None):
        raise ValueError("is_free, is_path_free: expected both collision checks or neither")

    best = arm.best_swivel_ik(X_RT, **ik_options)
    if not best.success:
        return _infeasible(_no_ik_reason(arm, X_RT, best))
    X_RA = _offset_pose(X_RT, approach_distance)
    continuous = ~arm.limited

    def candidates():
        yield np.asarray(best.q), int(best.branch), float(best.swivel), float(best.c_mod)
        yield from _grid(arm, X_RT, swivel_step, ik_options)

    examined = collided = 0
    no_approach = near_limit = 0
    for q_grasp, branch, swivel, c_mod in candidates():
        if examined >= max_candidates:
            break
        examined += 1
        if not _inside(arm, q_grasp, margin):
            near_limit += 1
            continue
        if approach_distance > 0.0:
            pre = arm.swivel_ik(X_RA, swivel, **ik_options)
            if not pre.valid[branch] or not _inside(arm, pre.q[branch], margin):
                no_approach += 1
                continue
            q_approach = pre.q[branch]
        else:
            q_approach = q_grasp
        # Where each move really ends (continuous joints the short way round).
        q_approach = nearest_equivalent(q_start, q_approach, continuous)
        q_grasp = nearest_equivalent(q_approach, q_grasp, continuous)
        if is_free is not None and not _moves_free(is_free, is_path_free, q_start, q_approach, q_grasp,
                                                   q_place, continuous):
            collided += 1
            continue
        return PickPlan(True, "feasible", np.array(q_grasp), np.array(q_approach), c_mod, branch, swivel,
                        examined, collided)
    if collided:
        reason = (f"blocked: all {examined} IK solutions examined collide or have a colliding move "
                  f"({collided} collided, {no_approach} had no pre-grasp solution, {near_limit} were within "
                  f"{math.degrees(margin):.3g} deg of a joint limit)")
    elif no_approach:
        reason = (f"no pre-grasp solution {approach_distance:.3g} m behind the target on any examined branch "
                  f"({near_limit} solutions within {math.degrees(margin):.3g} deg of a joint limit)")
    else:
        reason = f"every IK solution is within {math.degrees(margin):.3g} deg of a joint limit"
    return _infeasible(reason, examined, collided)


def _moves_free(is_free, is_path_free, q_start, q_approach, q_grasp, q_place, continuous):
    """Configurations first (cheap), then the moves: out, in, and on to the place and home."""
    if not (is_free(q_grasp) and is_free(q_approach)):
        return False
    if not (is_path_free(q_approach, q_grasp) and is_path_free(q_start, q_approach)):
        return False
    if q_place is None:
        return True
    for q in q_place:
        place = nearest_equivalent(q_approach, q, continuous)
        home = nearest_equivalent(place, q_start, continuous)
        if not (is_path_free(q_approach, place) and is_path_free(place, home)):
            return False
    return True


def check_places(q_place, name="q_place"):
    """``q_place`` as a (cells, 7) float array (one configuration (7,) is one cell);
    ValueError naming ``name`` unless it is at least one row of finite joint angles."""
    q = np.asarray(q_place, dtype=float)
    q = q.reshape(1, -1) if q.ndim == 1 else q
    if q.ndim != 2 or q.shape[0] < 1 or q.shape[1] != ARM_JOINT_COUNT or not np.all(np.isfinite(q)):
        raise ValueError(f"{name}: expected {ARM_JOINT_COUNT} finite joint angles (rad) per container cell, "
                         f"received {np.asarray(q_place).tolist()}")
    return q


def place_cell(released, cells):
    """The container cell (0 .. cells - 1) the next sample goes to when ``released``
    samples were released before it: they fill the cells in turn, cell k mod ``cells``.
    The supervisor releases by it and the pick planner checks the moves to it."""
    return int(released) % int(cells)


def release_points(params):
    """Where {E} is at each release (cells, 3, in {R}): ``release_height`` above the
    container's top face, over the centre of each of its cells (``params``:
    RobotParameters; ``container.cells`` along i and j of the panel divide the
    container's footprint evenly). Cell k is the (k mod cells_i)-th along i of row
    k // cells_i."""
    c = params.container
    n_i, n_j = c.cells
    footprint = np.array(c.size[:2], dtype=float)
    u = (np.arange(n_i) + 0.5) / n_i - 0.5
    v = (np.arange(n_j) + 0.5) / n_j - 0.5
    points = np.zeros((n_i * n_j, 3))
    points[:, 0] = np.tile(u * footprint[0], n_j)
    points[:, 1] = np.repeat(v * footprint[1], n_i)
    points += (np.array(c.position, dtype=float) + [0.0, 0.0, c.size[2] + c.release_height]
               - np.array(params.mount.offset, dtype=float))
    return points


def release_poses(params, cell=0, headings=RELEASE_HEADINGS):
    """Poses X_RE (headings, 4, 4) of the gripper over cell ``cell`` of the container.

    From the parameter file (``params``: RobotParameters): {E} at
    :func:`release_points`' ``cell``, z_E pointing down (-k of the panel, whose axes
    {R} shares), turned about the vertical by ``headings`` evenly spaced angles (the
    heading does not matter to the sample).
    """
    p_R = release_points(params)[cell]
    psi = np.arange(headings) * (2.0 * math.pi / headings)
    X = np.zeros((headings, 4, 4))
    # x_E = (cos psi, sin psi, 0), z_E = -k, y_E = z_E x x_E.
    X[:, 0, 0], X[:, 1, 0] = np.cos(psi), np.sin(psi)
    X[:, 0, 1], X[:, 1, 1] = np.sin(psi), -np.cos(psi)
    X[:, 2, 2] = -1.0
    X[:, :3, 3] = p_R
    X[:, 3, 3] = 1.0
    return X


def plan_place(arm, params, *, is_free=None, near=None, margin=LIMIT_MARGIN, swivel_step=DEFAULT_SWIVEL_STEP,
               **ik_options):
    """(q_place (cells, 7), c_mod (cells,)): the release configuration over each cell.

    For each cell of :func:`release_points`, of the IK solutions over the headings of
    :func:`release_poses` (each heading's best, then a ``swivel_step`` grid of every
    heading) that are ``margin`` inside the joint limits and whose configuration
    ``is_free`` accepts (None: every one): the one whose largest joint change from
    ``near`` (7, rad; continuous joints the short way round) is smallest, or without
    ``near`` the one of best c_mod. The controller passes the stowed arm: every
    release is then a short move from home and back, and the cells' moves are alike,
    so a grasp whose move to one cell is free is seldom blocked towards another.
    Fixed configurations: the container rides on the panel with {R}, so they do not
    depend on the base.

    Raises
    ------
    ValueError
        Naming ``container`` when a cell has no (collision-free) solution: the
        parameter file puts the container where the arm cannot release into it.
    """
    cells = len(release_points(params))
    q_place, c_mods = np.zeros((cells, ARM_JOINT_COUNT)), np.zeros(cells)
    if near is not None:
        near = np.asarray(near, dtype=float)
        if near.shape != (ARM_JOINT_COUNT,) or not np.all(np.isfinite(near)):
            raise ValueError(f"near: expected {ARM_JOINT_COUNT} finite joint angles (rad), received {near.tolist()}")
        continuous = ~arm.limited

        def order(item):
            return (float(np.max(np.abs(nearest_equivalent(near, item[1], continuous) - near))), -item[0])
    else:
        def order(item):
            return -item[0]
    for cell in range(cells):
        poses = release_poses(params, cell)
        best = arm.best_swivel_ik(poses, **ik_options)
        candidates = [(float(best.c_mod[k]), best.q[k]) for k in range(len(poses)) if best.success[k]]
        for X in poses:
            candidates += [(c_mod, q) for q, _, _, c_mod in _grid(arm, X, swivel_step, ik_options)]
        candidates.sort(key=order)
        found = next(((c_mod, q) for c_mod, q in candidates
                      if _inside(arm, q, margin) and (is_free is None or is_free(q))), None)
        if found is None:
            c = params.container
            raise ValueError(
                f"container: expected a container the arm can release into from above, received position "
                f"{list(c.position)}, size {list(c.size)}, cells {list(c.cells)}, release_height "
                f"{c.release_height!r}: cell {cell} has no {'collision-free ' if is_free is not None else ''}IK "
                f"solution {math.degrees(margin):.3g} deg inside the joint limits at any of {len(poses)} headings")
        c_mods[cell], q_place[cell] = found[0], found[1]
    return q_place, c_mods
