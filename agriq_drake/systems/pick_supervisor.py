"""PickSupervisor: the paper's pipeline (sec. 3) as a state machine over a list of targets.

For each target: first perception, base placement planning, base motion, second
perception, arm planning (IK and collision checks), the arm out to the pre-grasp,
in to the grasp, a dwell for the grasp, back to the pre-grasp, over the container
on the rover, a dwell for the release, and home to the stowed pose; then the next
target. An infeasible target is reported and skipped with no arm motion; a phase
that outlasts its timeout is reported as failed and the supervisor moves on after
stowing the arm.
"""

import copy
import dataclasses
import enum

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from agriq_drake.checks import check_time
from agriq_drake.kinematics.base import PLATFORM_COUNT
from agriq_drake.kinematics.jaco2 import default_model
from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.systems.faults import GuardedLeafSystem, SharedState
from agriq_drake.timing import TIMING

# The planner and the IK system look at their requests in periodic updates (0.1 s by
# default): a result is read no sooner than this after its request (and once they are ready).
SETTLE_TIME = 0.25  # s
GRASP_DWELL = 0.5  # s
RELEASE_DWELL = 0.5  # s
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


# Phases in which the arm carries out a move (the supervisor waits for arm.arrived).
ARM_MOVES = (Phase.MOVE_ARM, Phase.APPROACH, Phase.RETREAT, Phase.PLACE, Phase.STOW)


@dataclasses.dataclass
class TargetOutcome:
    """What happened to one target."""

    index: int
    reached: bool = False
    placed: bool = False  # the sample was released over the container
    reason: str = ""
    s: float = 0.0
    gamma: float = 0.0
    c_mod: float = 0.0
    position_error: float = float("nan")  # m, at the grasp, as the controller sees it
    orientation_error: float = float("nan")  # rad
    phase_times: dict = dataclasses.field(default_factory=dict)  # phase name -> s


@dataclasses.dataclass
class _Memory(SharedState):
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
    outcomes: list = dataclasses.field(default_factory=list)


class PickSupervisor(GuardedLeafSystem):
    """The crop-sampling pipeline over ``target_count`` targets.

    .. pydrake_system::

        name: PickSupervisor
        input_ports:
        - perception.X_RT
        - perception.target_id
        - X_OR_estimated
        - q_P_estimated
        - arm.position_measured
        - placement
        - base.arrived
        - grasp.q_goal
        - grasp.q_approach
        - grasp.feasible
        - grasp.c_mod
        - arm.arrived
        - placement.ready (optional)
        - grasp.ready (optional)
        - arm.status_valid (optional)
        - base.status_valid (optional)
        output_ports:
        - perception.request
        - target.X_OT
        - base.goal
        - target.X_RT
        - arm.goal
        - arm.goal_valid
        - phase
        - target
        - report

    Wiring (each port meets the port of the same name): ``perception.*`` from
    the station; ``X_OR_estimated`` and ``q_P_estimated`` from BaseOdometry;
    ``target.X_OT`` to and ``placement*`` from BasePlacementPlanner;
    ``base.goal`` to and ``base.arrived`` from BaseMotionController;
    ``target.X_RT`` to and ``grasp.*`` from SwivelIkSystem; ``arm.goal`` and
    ``arm.goal_valid`` to and ``arm.arrived`` from ArmTrajectory. With
    ``q_place`` (7, the release configuration over the container) the sample is
    placed after the retreat; without, the arm goes home from the pre-grasp.
    Perception requests follow the station's contract: k asks for target k - 1;
    to look again, 0 for one period and then k. After the base motion the
    target is observed ``samples`` times and the arm aims at the
    :func:`mean_pose` of those observations (independent errors shrink by
    sqrt(samples); an error the camera repeats does not). A target abandoned
    during the base motion stops the base where it is. Results of the planner
    and the IK system are read once they answer the request
    (``placement.ready`` and ``grasp.ready``; unconnected: always ready) and no
    sooner than SETTLE_TIME after it. Until both ``*.status_valid`` inputs are 1
    (unconnected: valid) the supervisor stays in START and latches nothing:
    ``base.goal`` is NaN (no goal) and ``arm.goal_valid`` 0. Until the base has
    a goal, ``base.goal`` holds the current position (no motion); until the arm
    has one, ``arm.goal_valid`` is 0. ``report`` is the list of
    :class:`TargetOutcome` (a copy: editing it does not touch the state);
    ``phase`` the current :class:`Phase`; ``target`` the index of the target
    being worked on.
    """

    def __init__(self, target_count, *, period=TIMING.control_period, arm=None, q_place=None, samples=1):
        super().__init__()
        if not (isinstance(target_count, (int, np.integer)) and target_count >= 0):
            raise ValueError(f"target_count: expected an integer >= 0, received {target_count!r}")
        period = check_time("period", period)
        if not (isinstance(samples, (int, np.integer)) and samples >= 1):
            raise ValueError(f"samples: expected an integer >= 1, received {samples!r}")
        self._samples = int(samples)
        if q_place is not None:
            q_place = np.asarray(q_place, dtype=float)
            if q_place.shape != (ARM_JOINT_COUNT,) or not np.all(np.isfinite(q_place)):
                raise ValueError(f"q_place: expected {ARM_JOINT_COUNT} finite joint angles (rad), "
                                 f"received {q_place.tolist()}")
        self._q_place = q_place
        self._count = int(target_count)
        self._arm = arm or default_model()
        self._perceived = self.DeclareAbstractInputPort("perception.X_RT", AbstractValue.Make(RigidTransform()))
        self._perceived_id = self.DeclareVectorInputPort("perception.target_id", 1)
        self._X_OR = self.DeclareAbstractInputPort("X_OR_estimated", AbstractValue.Make(RigidTransform()))
        self._q_P = self.DeclareVectorInputPort("q_P_estimated", PLATFORM_COUNT)
        self._q_arm = self.DeclareVectorInputPort("arm.position_measured", ARM_JOINT_COUNT)
        self._placement = self.DeclareAbstractInputPort("placement", AbstractValue.Make(None))
        self._base_done = self.DeclareVectorInputPort("base.arrived", 1)
        self._q_goal = self.DeclareVectorInputPort("grasp.q_goal", ARM_JOINT_COUNT)
        self._q_approach = self.DeclareVectorInputPort("grasp.q_approach", ARM_JOINT_COUNT)
        self._ik_feasible = self.DeclareVectorInputPort("grasp.feasible", 1)
        self._ik_c_mod = self.DeclareVectorInputPort("grasp.c_mod", 1)
        self._arm_done = self.DeclareVectorInputPort("arm.arrived", 1)
        self._planner_ready = self.DeclareVectorInputPort("placement.ready", 1)
        self._ik_ready = self.DeclareVectorInputPort("grasp.ready", 1)
        self._arm_valid = self.DeclareVectorInputPort("arm.status_valid", 1)
        self._base_valid = self.DeclareVectorInputPort("base.status_valid", 1)
        self._memory = self.DeclareAbstractState(AbstractValue.Make(_Memory()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._tick)
        state = {self.abstract_state_ticket(self._memory)}

        def vector(name, size, calc):
            self.DeclareVectorOutputPort(name, size, lambda c, o: o.SetFromVector(calc(self._get(c))),
                                         prerequisites_of_calc=state)

        def abstract(name, model, calc):
            self.DeclareAbstractOutputPort(name, lambda: AbstractValue.Make(model),
                                           lambda c, o: o.set_value(calc(self._get(c))),
                                           prerequisites_of_calc=state)

        vector("perception.request", 1, lambda m: [self._request(m)])
        abstract("target.X_OT", RigidTransform(), lambda m: RigidTransform(m.X_OT if m.X_OT is not None
                                                                             else np.eye(4)))
        vector("base.goal", 3, lambda m: m.base_goal)
        abstract("target.X_RT", RigidTransform(), lambda m: RigidTransform(m.X_RT if m.X_RT is not None else np.eye(4)))
        vector("arm.goal", ARM_JOINT_COUNT, lambda m: m.arm_goal if m.arm_goal is not None
               else m.stow if m.stow is not None else np.zeros(ARM_JOINT_COUNT))  # with arm.goal_valid = 0: not a goal
        vector("arm.goal_valid", 1, lambda m: [1.0 if m.arm_goal is not None else 0.0])
        vector("phase", 1, lambda m: [float(m.phase)])
        vector("target", 1, lambda m: [float(m.target)])
        abstract("report", [], lambda m: copy.deepcopy(m.outcomes))

    def _get(self, context):
        return context.get_abstract_state(self._memory).get_value()

    def _request(self, memory):
        # Held from the first perception through the base motion (the observation
        # stays), cleared once, then asked again: a new observation after the move.
        looking = (Phase.PERCEIVE, Phase.PLAN_BASE, Phase.MOVE_BASE, Phase.PERCEIVE_AGAIN)
        return float(memory.target + 1) if memory.phase in looking else 0.0

    @staticmethod
    def _finished(memory, done_port, context, waited):
        """A motion system reports done after this phase began: it was seen busy,
        or it stayed done past SETTLE_TIME (a motion with nothing to do)."""
        done = done_port.Eval(context)[0] > 0.5
        memory.seen_busy |= not done
        return done and (memory.seen_busy or waited >= SETTLE_TIME)

    @staticmethod
    def _answered(port, context, waited):
        """A planner's result is there for this phase's request: SETTLE_TIME has passed (it has
        seen the request) and it says it is ready (unconnected: it is)."""
        return waited >= SETTLE_TIME and (not port.HasValue(context) or port.Eval(context)[0] > 0.5)

    def _status_valid(self, context):
        """Both stations' measurements are a valid status (unconnected ports count as valid)."""
        return all(not port.HasValue(context) or port.Eval(context)[0] > 0.5
                   for port in (self._arm_valid, self._base_valid))

    def _initialize(self, context, state):
        """Wait in START: the latch happens at the first tick (the odometry's own
        initialization, which latches the measured angles, runs at the same
        instant as this one and is not visible to it)."""
        memory = _Memory(outcomes=[TargetOutcome(index=k) for k in range(self._count)])
        memory.entered = context.get_time()
        state.get_mutable_abstract_state(self._memory).set_value(memory)

    def _start(self, context, state):
        """Latch the stowed pose and the base's position, once the status is valid."""
        memory = _Memory(outcomes=[TargetOutcome(index=k) for k in range(self._count)])
        if self._status_valid(context):
            q_P = self._q_P.Eval(context)
            memory.stow = np.array(self._q_arm.Eval(context))
            memory.base_goal = np.array([q_P[0], q_P[1], q_P[4]])
            memory.phase = Phase.PERCEIVE if self._count > 0 else Phase.DONE
        memory.entered = context.get_time()
        state.get_mutable_abstract_state(self._memory).set_value(memory)

    def _enter(self, memory, phase, now):
        outcome = memory.outcomes[memory.target] if memory.target < self._count else None
        if outcome is not None:
            name = memory.phase.name.lower()
            outcome.phase_times[name] = outcome.phase_times.get(name, 0.0) + now - memory.entered
        memory.phase, memory.entered, memory.seen_busy = phase, now, False

    def _finish_target(self, memory, now, reached, reason):
        outcome = memory.outcomes[memory.target]
        outcome.reached, outcome.reason = reached, reason
        self._stow(memory, now)

    def _stow(self, memory, now):
        """Home before the base moves again (straight to the next target if the arm never left)."""
        if memory.arm_goal is not None and not np.array_equal(memory.arm_goal, memory.stow):
            self._move_arm(memory, Phase.STOW, memory.stow, now)
            return
        self._next(memory, now)

    def _move_arm(self, memory, phase, goal, now):
        memory.arm_goal = np.array(goal)
        self._enter(memory, phase, now)

    def _next(self, memory, now):
        self._enter(memory, Phase.PERCEIVE, now)
        memory.target += 1
        memory.X_OT = memory.X_RT = memory.q_approach = memory.q_grasp = None
        memory.observations = ()
        if memory.target >= self._count:
            memory.phase = Phase.DONE

    def _tick(self, context, state):
        memory = dataclasses.replace(self._get(context))
        memory.outcomes = [dataclasses.replace(o, phase_times=dict(o.phase_times)) for o in memory.outcomes]
        now = context.get_time()
        waited = now - memory.entered
        phase = memory.phase
        if phase == Phase.DONE:
            return
        if phase == Phase.START:  # waiting for the first valid status
            self._start(context, state)
            return
        outcome = memory.outcomes[memory.target]
        if waited > PHASE_TIMEOUT and phase == Phase.STOW:
            outcome.reason += "; the arm did not reach its stowed pose in time"
            self._next(memory, now)
        elif waited > PHASE_TIMEOUT and outcome.reached:  # after the grasp: the sample is not placed
            outcome.reason = f"reached; timeout in phase {phase.name.lower()}"
            self._stow(memory, now)
        elif waited > PHASE_TIMEOUT:
            if phase == Phase.MOVE_BASE:  # abandon the placement: the base holds where it is
                q_P = self._q_P.Eval(context)
                memory.base_goal = np.array([q_P[0], q_P[1], q_P[4]])
            self._finish_target(memory, now, False, f"timeout in phase {phase.name.lower()}")
        elif phase == Phase.PERCEIVE:
            if int(round(self._perceived_id.Eval(context)[0])) == memory.target:
                X_OR = self._X_OR.Eval(context).GetAsMatrix4()
                memory.X_OT = X_OR @ self._perceived.Eval(context).GetAsMatrix4()
                self._enter(memory, Phase.PLAN_BASE, now)
        elif phase == Phase.PLAN_BASE:
            if self._answered(self._planner_ready, context, waited):
                placement = self._placement.Eval(context)
                if placement is None or not placement.feasible:
                    reason = placement.reason if placement is not None else "no placement"
                    self._finish_target(memory, now, False, f"infeasible: {reason}")
                else:
                    outcome.s, outcome.gamma = placement.s, placement.gamma
                    q_P = self._q_P.Eval(context)
                    memory.base_goal = np.array([q_P[0], q_P[1] + placement.s, placement.gamma])
                    self._enter(memory, Phase.MOVE_BASE, now)
        elif phase == Phase.MOVE_BASE:
            if self._finished(memory, self._base_done, context, waited):
                self._enter(memory, Phase.CLEAR_PERCEPTION, now)
        elif phase == Phase.CLEAR_PERCEPTION:
            if int(round(self._perceived_id.Eval(context)[0])) == -1:
                self._enter(memory, Phase.PERCEIVE_AGAIN, now)
        elif phase == Phase.PERCEIVE_AGAIN:
            if int(round(self._perceived_id.Eval(context)[0])) == memory.target:
                memory.observations += (self._perceived.Eval(context).GetAsMatrix4(),)
                if len(memory.observations) < self._samples:
                    self._enter(memory, Phase.CLEAR_PERCEPTION, now)  # and look once more
                else:
                    memory.X_RT = mean_pose(memory.observations)
                    self._enter(memory, Phase.SOLVE_ARM, now)
        elif phase == Phase.SOLVE_ARM:
            if self._answered(self._ik_ready, context, waited):
                if self._ik_feasible.Eval(context)[0] > 0.5:
                    memory.q_grasp = np.array(self._q_goal.Eval(context))
                    memory.q_approach = np.array(self._q_approach.Eval(context))
                    outcome.c_mod = float(self._ik_c_mod.Eval(context)[0])
                    self._move_arm(memory, Phase.MOVE_ARM, memory.q_approach, now)
                else:
                    self._finish_target(memory, now, False, "infeasible: no collision-free IK solution "
                                                            "after the placement")
        elif phase in ARM_MOVES:
            if self._finished(memory, self._arm_done, context, waited):
                self._after_move(memory, phase, now)
        elif phase == Phase.GRASP:
            if waited >= GRASP_DWELL:  # the error is read at the end of the dwell, once the arm settled
                X_RE = self._arm.forward_kinematics(self._q_arm.Eval(context))
                outcome.position_error = float(np.linalg.norm(X_RE[:3, 3] - memory.X_RT[:3, 3]))
                R = X_RE[:3, :3].T @ memory.X_RT[:3, :3]
                outcome.orientation_error = float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
                outcome.reached, outcome.reason = True, "reached"
                self._move_arm(memory, Phase.RETREAT, memory.q_approach, now)
        elif phase == Phase.RELEASE:
            if waited >= RELEASE_DWELL:
                outcome.placed, outcome.reason = True, "reached and placed"
                self._stow(memory, now)
        state.get_mutable_abstract_state(self._memory).set_value(memory)

    def _after_move(self, memory, phase, now):
        if phase == Phase.MOVE_ARM:
            self._move_arm(memory, Phase.APPROACH, memory.q_grasp, now)
        elif phase == Phase.APPROACH:
            self._enter(memory, Phase.GRASP, now)
        elif phase == Phase.RETREAT and self._q_place is not None:
            self._move_arm(memory, Phase.PLACE, self._q_place, now)
        elif phase == Phase.PLACE:
            self._enter(memory, Phase.RELEASE, now)
        elif phase == Phase.RETREAT:
            self._stow(memory, now)
        else:  # STOW
            self._next(memory, now)
