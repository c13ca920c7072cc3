"""The crop-sampling task of paper sec. 3 as a transition function over plain values.

For each target: first perception, base placement planning, base motion, second
perception, arm planning (IK and collision checks), the arm out to the pre-grasp with
the hand open, in to the grasp, the hand closed on the sample, back to the pre-grasp,
over the container on the rover, the hand opened, and home to the stowed pose; then the
next target. The hand's verdict (:mod:`agriq_drake.planning.hand`) decides: a grasp the
fingers missed is reported, the hand opens and the arm goes home without visiting the
container (no grasp is retried); a sample lost on the way (the fingers close on past it)
ends the transport, reported with its phase. An infeasible target is reported and
skipped with no arm motion; a phase that outlasts PHASE_TIMEOUT is reported as failed
and the task moves on after stowing the arm.

:func:`initial` is the state before the first tick, :func:`step` one tick
(``State``, ``Inputs``, time -> ``State``) and :func:`outputs` what a state
commands. :class:`~agriq_drake.systems.pick_supervisor.PickSupervisor` is the
LeafSystem that reads its ports into an :class:`Inputs` and calls these.
"""

import copy
import dataclasses
import enum
import types
import typing

import numpy as np

from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.planning.hand import HandCommand, Verdict
from agriq_drake.planning.pick import check_places, place_cell
from agriq_drake.values import FrozenValue

__all__ = ["SETTLE_TIME", "GRASP_DWELL", "RELEASE_DWELL", "HAND_SETTLE", "PHASE_TIMEOUT", "Phase", "ARM_MOVES", "LOOKING",
           "TargetOutcome", "Task", "Inputs", "State", "Outputs", "mean_pose", "initial", "step", "outputs",
           "report"]

# The planner and the IK system look at their requests in periodic updates (0.1 s by
# default): a result is read no sooner than this after its request (and once they are ready).
SETTLE_TIME = 0.25  # s
GRASP_DWELL = 0.5  # s, at the grasp before the hand closes
RELEASE_DWELL = 0.5  # s, at least, over the container with the hand opening
# s the hand is given to take a new command in before its verdict counts.
HAND_SETTLE = 0.05
PHASE_TIMEOUT = 60.0  # s


def mean_pose(poses):
    """The mean of rigid transforms (4 x 4): mean position, and the rotation nearest
    (Frobenius) to the mean rotation matrix, its projection onto SO(3) by SVD."""
    poses = np.asarray(poses, dtype=float)
    U, _, Vt = np.linalg.svd(poses[:, :3, :3].mean(axis=0))
    X = np.eye(4)
    X[:3, :3] = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    X[:3, 3] = poses[:, :3, 3].mean(axis=0)
    return X


class Phase(enum.IntEnum):
    START = 0
    PERCEIVE = 1
    PLAN_BASE = 2
    MOVE_BASE = 3
    CLEAR_PERCEPTION = 4
    PERCEIVE_AGAIN = 5
    SOLVE_ARM = 6
    MOVE_ARM = 7  # out to the pre-grasp
    APPROACH = 8  # in to the grasp
    GRASP = 9
    RETREAT = 10  # back to the pre-grasp
    PLACE = 11  # over the container
    RELEASE = 12
    STOW = 13
    DONE = 14


# Phases in which the arm carries out a move (the task waits for the arm to arrive).
ARM_MOVES = (Phase.MOVE_ARM, Phase.APPROACH, Phase.RETREAT, Phase.PLACE, Phase.STOW)
# Phases in which perception is asked for the current target: held from the first perception
# through the base motion (the observation stays), cleared once, then asked again.
LOOKING = (Phase.PERCEIVE, Phase.PLAN_BASE, Phase.MOVE_BASE, Phase.PERCEIVE_AGAIN)


@dataclasses.dataclass
class TargetOutcome:
    """What happened to one target."""

    index: int
    reached: bool = False
    placed: bool = False  # the sample was held to the container and released over it
    hand: str = ""  # the hand's last verdict on this target: "grasped", "missed", "lost", "released"
    reason: str = ""
    s: float = 0.0
    gamma: float = 0.0
    c_mod: float = 0.0
    position_error: float = float("nan")  # m, at the grasp, as the controller sees it
    orientation_error: float = float("nan")  # rad
    phase_times: dict = dataclasses.field(default_factory=dict)  # phase name -> s


@dataclasses.dataclass(frozen=True)
class Task:
    """What stays fixed over a run.

    ``count`` targets; ``arm`` the arm model whose ``forward_kinematics`` gives the
    gripper's pose for the grasp error; ``q_place`` (cells, 7) the release configuration
    over each cell of the container (the k-th sample released goes to cell k modulo
    their number), or None to go home from the pre-grasp; ``samples`` observations of
    each target after the base motion, averaged by :func:`mean_pose`.
    """

    count: int
    arm: typing.Any
    q_place: np.ndarray | None = None
    samples: int = 1

    def __post_init__(self):
        if self.q_place is not None:
            object.__setattr__(self, "q_place", check_places(self.q_place))


class Inputs(typing.NamedTuple):
    """What the task reads at one tick, as the ports carry it."""

    perceived_X_RT: np.ndarray  # 4 x 4, the last observation of the target in {R}
    perceived_id: float  # the target index it is of, -1 none
    X_OR: np.ndarray  # 4 x 4, {R} in {O}, estimated
    q_P: np.ndarray  # (5,) the estimated base state
    q_arm: np.ndarray  # (7,) the measured arm
    placement: typing.Any  # the planner's Placement, or None
    placement_ready: bool  # the placement answers the current target.X_OT
    base_arrived: bool
    q_goal: np.ndarray  # (7,) the grasp, from the IK
    q_approach: np.ndarray  # (7,) the pre-grasp
    grasp_feasible: bool
    c_mod: float
    grasp_ready: bool  # the IK's outputs answer the current target.X_RT
    arm_arrived: bool
    hand_verdict: float  # the hand's Verdict
    status_valid: bool  # both stations' measurements are a valid status


@dataclasses.dataclass(frozen=True)
class State(FrozenValue):
    """Where the task is: a :class:`~agriq_drake.values.FrozenValue` (PickSupervisor's
    abstract state). :func:`step` works on a draft of its own and returns a new State;
    ``outcomes`` is a tuple whose TargetOutcomes a step copies before it changes one.
    """

    phase: Phase = Phase.START
    target: int = 0  # index into the target list
    entered: float = 0.0  # time the phase was entered
    stow: np.ndarray = None  # the arm's pose at start
    base_goal: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    arm_goal: np.ndarray = None
    q_approach: np.ndarray = None
    q_grasp: np.ndarray = None
    X_OT: np.ndarray = None
    X_RT: np.ndarray = None
    observations: tuple = ()  # X_RT of the second perception so far
    seen_busy: bool = False
    hand: HandCommand = HandCommand.OPEN  # what the hand is asked to do
    hand_since: float = 0.0  # time it was last asked something new
    carrying: bool = False  # the hand holds the current target's sample
    outcomes: tuple = ()


def _draft(state):
    """A mutable copy of ``state``'s fields for one step."""
    draft = types.SimpleNamespace(**vars(state))
    # A tick changes only the outcome of the target it started on: that one is copied, the
    # others are shared with ``state``.
    draft.outcomes = list(state.outcomes)
    if state.target < len(draft.outcomes):
        current = draft.outcomes[state.target]
        draft.outcomes[state.target] = dataclasses.replace(current, phase_times=dict(current.phase_times))
    return draft


def _made(draft):
    """The State a finished draft describes."""
    return State(**vars(draft))


class Outputs(typing.NamedTuple):
    """What a state commands."""

    perception_request: float  # k asks for target k - 1; 0 asks for none
    X_OT: np.ndarray  # 4 x 4, the target in {O} for the placement planner (identity before one)
    base_goal: np.ndarray  # (x_row, y1, gamma); NaN before the start
    X_RT: np.ndarray  # 4 x 4, the target in {R} for the IK (identity before one)
    arm_goal: np.ndarray  # (7,) meaningful only with arm_goal_valid
    arm_goal_valid: float  # 1 once the arm has a goal
    hand_command: float  # a HandCommand
    phase: float
    target: float
    released: float  # samples released by the targets before this one (it goes to place_cell(released, cells))


def initial(task, now):
    """The state before the first tick: START, with an empty outcome per target."""
    return State(entered=now, outcomes=tuple(TargetOutcome(index=k) for k in range(task.count)))


def outputs(state):
    """The commands of ``state`` (arrays shared with it: copy one before changing it)."""
    X_OT = state.X_OT if state.X_OT is not None else np.eye(4)
    X_RT = state.X_RT if state.X_RT is not None else np.eye(4)
    arm_goal = (state.arm_goal if state.arm_goal is not None
                else state.stow if state.stow is not None else np.zeros(ARM_JOINT_COUNT))
    return Outputs(float(state.target + 1) if state.phase in LOOKING else 0.0, X_OT, state.base_goal, X_RT,
                   arm_goal, 1.0 if state.arm_goal is not None else 0.0, float(state.hand), float(state.phase),
                   float(state.target), float(_released(state)))


def _released(state):
    """Samples released by the targets before the current one: the cell the current one's goes to
    (its own release does not move the count until the next target, so its plan stays valid)."""
    return sum(outcome.placed for outcome in state.outcomes[:state.target])


def report(state):
    """The outcome of each target so far (a list of copies: editing it does not touch ``state``)."""
    return list(copy.deepcopy(state.outcomes))


def step(task, state, inputs, now):
    """The state after one tick at time ``now`` with ``inputs``."""
    phase = state.phase
    if phase == Phase.DONE:
        return state
    if phase == Phase.START:  # waiting for the first valid status
        return _start(task, inputs, now)
    draft = _draft(state)
    _tick(task, draft, inputs, now)
    return _made(draft)


def _start(task, inputs, now):
    """Latch the stowed pose and the base's position, once the status is valid."""
    state = _draft(initial(task, now))
    if inputs.status_valid:
        q_P = inputs.q_P
        state.stow = np.array(inputs.q_arm)
        state.base_goal = np.array([q_P[0], q_P[1], q_P[4]])
        state.phase = Phase.PERCEIVE if task.count > 0 else Phase.DONE
    return _made(state)


def _finished(state, arrived, waited):
    """A motion reports arrival after this phase began: it was seen busy, or it stayed
    arrived past SETTLE_TIME (a motion with nothing to do)."""
    state.seen_busy |= not arrived
    return arrived and (state.seen_busy or waited >= SETTLE_TIME)


def _verdict(inputs):
    return Verdict(int(round(inputs.hand_verdict)))


def _answered(ready, waited):
    """A planner's result is there for this phase's request: SETTLE_TIME has passed (it has
    seen the request) and it says it is ready."""
    return waited >= SETTLE_TIME and ready


def _enter(task, state, phase, now):
    outcome = state.outcomes[state.target] if state.target < task.count else None
    if outcome is not None:
        name = state.phase.name.lower()
        outcome.phase_times[name] = outcome.phase_times.get(name, 0.0) + now - state.entered
    state.phase, state.entered, state.seen_busy = phase, now, False


def _finish_target(task, state, now, reached, reason):
    outcome = state.outcomes[state.target]
    outcome.reached, outcome.reason = reached, reason
    _stow(task, state, now)


def _let_go(state, outcome, verdict, reason, now):
    """The sample is not carried on: record why, open the hand."""
    outcome.hand, outcome.reason = verdict, reason
    state.carrying, state.hand, state.hand_since = False, HandCommand.OPEN, now


def _stow(task, state, now):
    """Home before the base moves again (straight to the next target if the arm never left)."""
    if state.arm_goal is not None and not np.array_equal(state.arm_goal, state.stow):
        _move_arm(task, state, Phase.STOW, state.stow, now)
        return
    _next(task, state, now)


def _move_arm(task, state, phase, goal, now):
    state.arm_goal = np.array(goal)
    _enter(task, state, phase, now)


def _next(task, state, now):
    _enter(task, state, Phase.PERCEIVE, now)
    state.target += 1
    state.X_OT = state.X_RT = state.q_approach = state.q_grasp = None
    state.observations = ()
    if state.target >= task.count:
        state.phase = Phase.DONE


def _tick(task, state, inputs, now):
    """One tick of a phase between START and DONE, on ``state`` (a copy of its own)."""
    waited = now - state.entered
    phase = state.phase
    outcome = state.outcomes[state.target]
    if waited > PHASE_TIMEOUT and phase == Phase.STOW:
        outcome.reason += "; the arm did not reach its stowed pose in time"
        _next(task, state, now)
    elif waited > PHASE_TIMEOUT and outcome.reached:  # after the grasp: the sample is not placed
        outcome.reason = f"reached; timeout in phase {phase.name.lower()}"
        state.carrying, state.hand, state.hand_since = False, HandCommand.OPEN, now
        _stow(task, state, now)
    elif waited > PHASE_TIMEOUT:
        if phase == Phase.MOVE_BASE:  # abandon the placement: the base holds where it is
            q_P = inputs.q_P
            state.base_goal = np.array([q_P[0], q_P[1], q_P[4]])
        _finish_target(task, state, now, False, f"timeout in phase {phase.name.lower()}")
    elif phase == Phase.PERCEIVE:
        if int(round(inputs.perceived_id)) == state.target:
            state.X_OT = inputs.X_OR @ inputs.perceived_X_RT
            _enter(task, state, Phase.PLAN_BASE, now)
    elif phase == Phase.PLAN_BASE:
        if _answered(inputs.placement_ready, waited):
            placement = inputs.placement
            if placement is None or not placement.feasible:
                reason = placement.reason if placement is not None else "no placement"
                _finish_target(task, state, now, False, f"infeasible: {reason}")
            else:
                outcome.s, outcome.gamma = placement.s, placement.gamma
                q_P = inputs.q_P
                state.base_goal = np.array([q_P[0], q_P[1] + placement.s, placement.gamma])
                _enter(task, state, Phase.MOVE_BASE, now)
    elif phase == Phase.MOVE_BASE:
        if _finished(state, inputs.base_arrived, waited):
            _enter(task, state, Phase.CLEAR_PERCEPTION, now)
    elif phase == Phase.CLEAR_PERCEPTION:
        if int(round(inputs.perceived_id)) == -1:
            _enter(task, state, Phase.PERCEIVE_AGAIN, now)
    elif phase == Phase.PERCEIVE_AGAIN:
        if int(round(inputs.perceived_id)) == state.target:
            state.observations += (np.array(inputs.perceived_X_RT),)
            if len(state.observations) < task.samples:
                _enter(task, state, Phase.CLEAR_PERCEPTION, now)  # and look once more
            else:
                state.X_RT = mean_pose(state.observations)
                _enter(task, state, Phase.SOLVE_ARM, now)
    elif phase == Phase.SOLVE_ARM:
        if _answered(inputs.grasp_ready, waited):
            if inputs.grasp_feasible:
                state.q_grasp = np.array(inputs.q_goal)
                state.q_approach = np.array(inputs.q_approach)
                outcome.c_mod = float(inputs.c_mod)
                _move_arm(task, state, Phase.MOVE_ARM, state.q_approach, now)
            else:
                _finish_target(task, state, now, False, "infeasible: no collision-free IK solution "
                                                        "after the placement")
    elif phase in ARM_MOVES:
        if state.carrying and _verdict(inputs) == Verdict.LOST:
            _let_go(state, outcome, "lost", f"reached; the sample was lost in phase {phase.name.lower()}", now)
            _stow(task, state, now)
        elif _finished(state, inputs.arm_arrived, waited):
            _after_move(task, state, phase, now)
    elif phase == Phase.GRASP:
        # The hand closes once the arm has settled at the grasp (GRASP_DWELL), and the fingers say what they found.
        if waited >= GRASP_DWELL and state.hand != HandCommand.CLOSE:
            X_RE = task.arm.forward_kinematics(inputs.q_arm)
            outcome.position_error = float(np.linalg.norm(X_RE[:3, 3] - state.X_RT[:3, 3]))
            R = X_RE[:3, :3].T @ state.X_RT[:3, :3]
            outcome.orientation_error = float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
            outcome.reached, outcome.reason = True, "reached"
            state.hand, state.hand_since = HandCommand.CLOSE, now
        elif state.hand == HandCommand.CLOSE and now - state.hand_since > HAND_SETTLE:
            verdict = _verdict(inputs)
            if verdict == Verdict.GRASPED:
                outcome.hand, state.carrying = "grasped", True
                _move_arm(task, state, Phase.RETREAT, state.q_approach, now)
            elif verdict in (Verdict.MISSED, Verdict.LOST):
                _let_go(state, outcome, "missed", "reached; the fingers closed on nothing (missed)", now)
                _move_arm(task, state, Phase.RETREAT, state.q_approach, now)
    elif phase == Phase.RELEASE:
        if state.hand != HandCommand.OPEN:
            state.hand, state.hand_since = HandCommand.OPEN, now
        elif (now - state.hand_since > HAND_SETTLE and _verdict(inputs) == Verdict.OPENED
              and waited >= RELEASE_DWELL):
            outcome.placed, outcome.hand, outcome.reason = True, "released", "reached and placed"
            state.carrying = False
            _stow(task, state, now)


def _after_move(task, state, phase, now):
    if phase == Phase.MOVE_ARM:
        _move_arm(task, state, Phase.APPROACH, state.q_grasp, now)
    elif phase == Phase.APPROACH:
        _enter(task, state, Phase.GRASP, now)
    elif phase == Phase.RETREAT and task.q_place is not None and state.carrying:
        _move_arm(task, state, Phase.PLACE, task.q_place[place_cell(_released(state), len(task.q_place))], now)
    elif phase == Phase.PLACE:
        _enter(task, state, Phase.RELEASE, now)
    elif phase == Phase.RETREAT:
        _stow(task, state, now)
    else:  # STOW
        _next(task, state, now)
