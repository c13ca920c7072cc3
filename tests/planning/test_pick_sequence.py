"""The task's transition function (agriq_drake.planning.pick_sequence) on plain values, with no Diagram.

``Robot`` plays the rest of the controller from the outputs of each state: perception
answers the current request, the planner and the IK give fixed answers, motions arrive
after a few ticks. The property tests drive ``step`` with arbitrary inputs instead.
"""

import pickle
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agriq_drake.kinematics import jaco2
from agriq_drake.planning import pick_sequence as mut
from agriq_drake.planning.hand import HandCommand, Verdict
from agriq_drake.planning.pick_sequence import Inputs, Phase, Task

PERIOD = 0.01  # s
BUSY_TICKS = 3
ARM = jaco2.default_model()
Q_STOW = np.radians([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])
Q_PLACE = np.radians([0.0, 200.0, 0.0, 60.0, 0.0, 150.0, 0.0])
Q_APPROACH = np.radians([10.0, 140.0, 20.0, 90.0, 30.0, 120.0, 40.0])
Q_GRASP = np.radians([10.0, 150.0, 20.0, 100.0, 30.0, 120.0, 40.0])
X_RT = ARM.forward_kinematics(Q_GRASP)  # the arm at Q_GRASP is exactly on the target
Q_P0 = np.array([1.0, 2.0, np.pi / 2, 0.05, 0.1])
X_OR = np.eye(4)
X_OR[:3, 3] = [1.0, 2.0, 0.6]


def placement(feasible=True, s=0.3, gamma=0.2, reason="placed"):
    """What step reads of a Placement."""
    return types.SimpleNamespace(feasible=feasible, s=s, gamma=gamma, reason=reason)


def inputs(**changes):
    values = dict(perceived_X_RT=np.eye(4), perceived_id=-1.0, X_OR=X_OR, q_P=Q_P0, q_arm=Q_STOW, placement=None,
                  placement_ready=True, base_arrived=True, q_goal=Q_GRASP, q_approach=Q_APPROACH,
                  grasp_feasible=False, c_mod=0.0, grasp_ready=True, arm_arrived=True,
                  hand_verdict=float(Verdict.OPENED), status_valid=True)
    values.update(changes)
    return Inputs(**values)


class Robot:
    """The rest of the controller as plain values, answering each state's outputs."""

    def __init__(self, count=1, *, q_place=Q_PLACE, feasible=(True,), ik_feasible=(True,), samples=1,
                 grasps=(True,), lose_in=None):
        self.task = Task(count, ARM, q_place, samples)
        self.feasible, self.ik_feasible = feasible, ik_feasible
        # The hand: whether its fingers find each target's sample, and the phase it slips out in (None: never).
        self.grasps, self.lose_in = grasps, lose_in
        self.hand_command, self.hand_busy, self.verdict = HandCommand.OPEN, 0, Verdict.OPENED
        self.now = 0.0
        self.state = mut.initial(self.task, self.now)
        self.q_arm, self.arm_goal, self.arm_busy = Q_STOW.copy(), None, 0
        self.base_goal, self.base_busy = None, 0
        self.request = 0.0
        self.phases = [self.state.phase]

    def step(self):
        out = mut.outputs(self.state)
        target = int(out.target)
        if not np.array_equal(out.base_goal, self.base_goal):
            self.base_goal, self.base_busy = out.base_goal.copy(), BUSY_TICKS
        if out.arm_goal_valid and not np.array_equal(out.arm_goal, self.arm_goal):
            self.arm_goal, self.arm_busy = out.arm_goal.copy(), BUSY_TICKS
        if out.hand_command != self.hand_command:
            self.hand_command, self.hand_busy, self.verdict = HandCommand(int(out.hand_command)), BUSY_TICKS, Verdict.MOVING
        self.hand_busy = max(self.hand_busy - 1, 0)
        if not self.hand_busy and self.verdict == Verdict.MOVING:
            found = self.grasps[min(target, len(self.grasps) - 1)]
            self.verdict = (Verdict.OPENED if self.hand_command == HandCommand.OPEN
                            else Verdict.GRASPED if found else Verdict.MISSED)
        if self.verdict == Verdict.GRASPED and self.state.phase == self.lose_in:
            self.verdict = Verdict.LOST
        self.base_busy, self.arm_busy = max(self.base_busy - 1, 0), max(self.arm_busy - 1, 0)
        if self.arm_goal is not None and not self.arm_busy:
            self.q_arm = self.arm_goal
        seen = self.request  # perception answers last tick's request
        self.request = out.perception_request
        here = inputs(perceived_id=seen - 1.0, perceived_X_RT=X_RT if seen else np.eye(4), q_arm=self.q_arm,
                      placement=placement(self.feasible[min(target, len(self.feasible) - 1)]),
                      base_arrived=not self.base_busy, arm_arrived=not self.arm_busy,
                      grasp_feasible=self.ik_feasible[min(target, len(self.ik_feasible) - 1)], c_mod=0.42,
                      hand_verdict=float(self.verdict))
        self.now = round(self.now + PERIOD, 10)
        before = pickle.dumps(self.state)
        new = mut.step(self.task, self.state, here, self.now)
        assert pickle.dumps(self.state) == before  # step never changes the state it is given
        self.state = new
        if new.phase != self.phases[-1]:
            self.phases.append(new.phase)

    def run(self, seconds=60.0):
        while self.state.phase != Phase.DONE and self.now < seconds:
            self.step()
        return self.state


FULL_SEQUENCE = [Phase.START, Phase.PERCEIVE, Phase.PLAN_BASE, Phase.MOVE_BASE, Phase.CLEAR_PERCEPTION,
                 Phase.PERCEIVE_AGAIN, Phase.SOLVE_ARM, Phase.MOVE_ARM, Phase.APPROACH, Phase.GRASP, Phase.RETREAT,
                 Phase.PLACE, Phase.RELEASE, Phase.STOW, Phase.DONE]


def test_a_feasible_target_goes_through_every_phase_and_is_placed():
    robot = Robot()
    state = robot.run()
    assert robot.phases == FULL_SEQUENCE
    (outcome,) = state.outcomes
    assert outcome.reached and outcome.placed and outcome.reason == "reached and placed"
    assert outcome.hand == "released"
    assert (outcome.s, outcome.gamma, outcome.c_mod) == (0.3, 0.2, 0.42)
    assert outcome.position_error < 1e-9 and outcome.orientation_error < 1e-6
    assert outcome.phase_times["grasp"] >= mut.GRASP_DWELL and outcome.phase_times["release"] >= mut.RELEASE_DWELL
    np.testing.assert_array_equal(state.base_goal, [Q_P0[0], Q_P0[1] + 0.3, 0.2])
    np.testing.assert_array_equal(state.arm_goal, Q_STOW)  # home at the end


def test_the_hand_is_open_on_the_way_closed_from_the_grasp_to_the_release_and_open_after():
    robot = Robot()
    commands = {}
    while robot.state.phase != Phase.DONE:
        commands.setdefault(robot.state.phase, set()).add(mut.outputs(robot.state).hand_command)
        robot.step()
    for phase in (Phase.PERCEIVE, Phase.MOVE_BASE, Phase.MOVE_ARM, Phase.APPROACH, Phase.STOW):
        assert commands[phase] == {HandCommand.OPEN}, phase
    assert commands[Phase.RETREAT] == commands[Phase.PLACE] == {HandCommand.CLOSE}
    assert HandCommand.CLOSE in commands[Phase.GRASP] and HandCommand.OPEN in commands[Phase.RELEASE]


def test_a_missed_grasp_is_reported_the_hand_opens_and_the_next_target_is_still_placed():
    robot = Robot(2, grasps=(False, True))
    state = robot.run()
    first, second = state.outcomes
    assert first.reached and not first.placed and first.hand == "missed" and "missed" in first.reason
    assert "place" not in first.phase_times and "release" not in first.phase_times  # straight home
    assert second.placed and second.hand == "released"
    assert robot.phases.count(Phase.GRASP) == 2  # no retry of the missed grasp


@pytest.mark.parametrize("phase", [Phase.RETREAT, Phase.PLACE])
def test_a_sample_lost_in_transport_ends_the_transport_and_is_reported_with_its_phase(phase):
    robot = Robot(lose_in=phase)
    state = robot.run()
    (outcome,) = state.outcomes
    assert outcome.reached and not outcome.placed and outcome.hand == "lost"
    assert outcome.reason == f"reached; the sample was lost in phase {phase.name.lower()}"
    assert Phase.RELEASE not in robot.phases and robot.phases[-2:] == [Phase.STOW, Phase.DONE]


def test_each_released_sample_goes_to_the_next_cell_of_the_container_and_a_missed_one_uses_none():
    cells = np.stack([Q_PLACE + np.radians([10.0 * k, 0, 0, 0, 0, 0, 0]) for k in range(2)])
    robot = Robot(4, q_place=cells, grasps=(True, False, True, True))
    goals = []
    while robot.state.phase != Phase.DONE:
        robot.step()
        if robot.state.phase == Phase.PLACE and (not goals or goals[-1][0] != robot.state.target):
            goals.append((robot.state.target, robot.state.arm_goal.copy()))
    # Targets 0, 2 and 3 were grasped (1 missed, no visit): cells 0, 1 and then 0 again.
    assert [k for k, _ in goals] == [0, 2, 3]
    for (_, goal), cell in zip(goals, (0, 1, 0)):
        np.testing.assert_array_equal(goal, cells[cell])
    assert [o.placed for o in robot.state.outcomes] == [True, False, True, True]


def test_without_a_release_configuration_the_arm_goes_home_from_the_pre_grasp():
    robot = Robot(q_place=None)
    robot.run()
    assert Phase.PLACE not in robot.phases and Phase.RELEASE not in robot.phases
    assert robot.state.outcomes[0].reached and not robot.state.outcomes[0].placed


def test_an_infeasible_placement_is_reported_and_skipped_without_moving_anything():
    robot = Robot(2, feasible=(False, True))
    state = robot.run()
    first, second = state.outcomes
    assert first.reason == "infeasible: placed" and not first.reached and "move_base" not in first.phase_times
    assert "move_arm" not in first.phase_times and second.placed


def test_an_infeasible_ik_is_reported_with_no_arm_motion():
    robot = Robot(ik_feasible=(False,))
    state = robot.run()
    assert state.outcomes[0].reason.startswith("infeasible: no collision-free IK")
    assert state.arm_goal is None and mut.outputs(state).arm_goal_valid == 0.0


def test_the_arm_aims_at_the_mean_of_the_samples():
    robot = Robot(samples=3)
    robot.run()
    assert robot.phases.count(Phase.CLEAR_PERCEPTION) == 3 and robot.state.outcomes[0].placed


def test_nothing_is_latched_until_the_status_is_valid_and_no_target_means_done():
    task = Task(1, ARM)
    state = mut.step(task, mut.initial(task, 0.0), inputs(status_valid=False), 0.01)
    assert state.phase == Phase.START and state.stow is None and np.all(np.isnan(mut.outputs(state).base_goal))
    state = mut.step(task, state, inputs(), 0.02)
    assert state.phase == Phase.PERCEIVE and state.entered == 0.02
    np.testing.assert_array_equal(state.stow, Q_STOW)
    np.testing.assert_array_equal(mut.outputs(state).base_goal, [Q_P0[0], Q_P0[1], Q_P0[4]])
    assert mut.outputs(state).perception_request == 1.0
    none = Task(0, ARM)
    assert mut.step(none, mut.initial(none, 0.0), inputs(), 0.01).phase == Phase.DONE


def test_a_timeout_in_the_base_motion_stops_the_base_where_it_is(monkeypatch):
    monkeypatch.setattr(mut, "PHASE_TIMEOUT", 1.0)
    task = Task(1, ARM)
    state = mut.step(task, mut.initial(task, 0.0), inputs(), 0.0)
    state = mut.step(task, state, inputs(perceived_id=0.0), 0.01)
    state = mut.step(task, state, inputs(placement=placement()), 0.5)
    assert state.phase == Phase.MOVE_BASE
    moved = Q_P0 + [0.0, 0.1, 0.0, 0.0, 0.0]
    state = mut.step(task, state, inputs(base_arrived=False, q_P=moved), 1.4)
    assert state.phase == Phase.MOVE_BASE
    state = mut.step(task, state, inputs(base_arrived=False, q_P=moved), 1.6)
    assert state.phase == Phase.DONE and state.outcomes[0].reason == "timeout in phase move_base"
    np.testing.assert_array_equal(state.base_goal, [moved[0], moved[1], moved[4]])


def test_a_motion_with_nothing_to_do_is_finished_only_after_the_settle_time():
    state = mut.State(phase=Phase.MOVE_BASE, entered=0.0, outcomes=[mut.TargetOutcome(0)])
    task = Task(1, ARM)
    assert mut.step(task, state, inputs(), mut.SETTLE_TIME - 0.01).phase == Phase.MOVE_BASE
    assert mut.step(task, state, inputs(), mut.SETTLE_TIME).phase == Phase.CLEAR_PERCEPTION
    busy = mut.step(task, state, inputs(base_arrived=False), 0.01)
    assert busy.seen_busy and mut.step(task, busy, inputs(), 0.02).phase == Phase.CLEAR_PERCEPTION


def test_the_report_is_a_copy():
    robot = Robot()
    robot.run()
    report = mut.report(robot.state)
    report[0].reason = "edited"
    assert robot.state.outcomes[0].reason == "reached and placed"


# --- properties over arbitrary inputs --------------------------------------------------------------------------

PLACEMENTS = st.one_of(st.none(), st.builds(placement, st.booleans(), st.floats(-1.0, 1.0), st.floats(-0.5, 0.5)))
TICK = st.builds(
    lambda seen, placement_, ready, base, feasible, grasp_ready, arm, valid, dt: (
        inputs(perceived_id=float(seen), perceived_X_RT=X_RT, placement=placement_, placement_ready=ready,
               base_arrived=base, grasp_feasible=feasible, grasp_ready=grasp_ready, arm_arrived=arm,
               status_valid=valid, c_mod=0.5), dt),
    st.integers(-1, 3), PLACEMENTS, st.booleans(), st.booleans(), st.booleans(), st.booleans(), st.booleans(),
    st.booleans(), st.sampled_from([0.01, 0.1, 1.0, 30.0]))


@settings(max_examples=150)
@given(count=st.integers(0, 3), q_place=st.booleans(), samples=st.integers(1, 2),
       ticks=st.lists(TICK, min_size=1, max_size=80))
def test_any_input_sequence_keeps_the_task_consistent(count, q_place, samples, ticks):
    task = Task(count, ARM, Q_PLACE if q_place else None, samples)
    now = 0.0
    state = mut.initial(task, now)
    arm_goal_valid = 0.0
    for here, dt in ticks:
        now += dt
        before = pickle.dumps(state)
        new = mut.step(task, state, here, now)
        assert pickle.dumps(state) == before  # the given state is untouched
        assert new.target >= state.target and new.target <= count
        if new.phase != Phase.START:  # past the last target exactly when done
            assert (new.phase == Phase.DONE) == (new.target >= count)
        if state.phase == Phase.DONE:
            assert new is state
        if new.target == state.target and new.phase not in (Phase.START, Phase.DONE):
            assert new.phase >= state.phase or new.phase in (Phase.CLEAR_PERCEPTION, Phase.PERCEIVE)
        out = mut.outputs(new)
        assert out.perception_request in (0.0, new.target + 1.0)
        assert (out.perception_request > 0.0) == (new.phase in mut.LOOKING)
        assert out.arm_goal_valid >= arm_goal_valid  # once the arm has a goal, it keeps one
        arm_goal_valid = out.arm_goal_valid
        assert out.X_OT.shape == out.X_RT.shape == (4, 4) and out.arm_goal.shape == (7,)
        for outcome in new.outcomes:
            assert all(t >= 0.0 for t in outcome.phase_times.values())
            assert sum(outcome.phase_times.values()) <= now + 1e-9
            assert not outcome.placed or outcome.reached
        state = new


@settings(max_examples=100)
@given(ticks=st.lists(TICK, min_size=1, max_size=60))
def test_a_target_whose_placement_is_refused_never_moves_the_arm(ticks):
    task = Task(1, ARM, Q_PLACE)
    state, now = mut.initial(task, 0.0), 0.0
    for here, dt in ticks:
        now += dt
        state = mut.step(task, state, here._replace(placement=placement(feasible=False)), now)
        assert state.arm_goal is None and not state.outcomes[0].reached
        assert state.phase in (Phase.START, Phase.PERCEIVE, Phase.PLAN_BASE, Phase.DONE)


def test_step_keeps_what_it_is_given_apart_from_what_it_returns():
    task = Task(1, ARM, samples=1)
    state = mut.State(phase=Phase.PERCEIVE_AGAIN, entered=0.0, outcomes=[mut.TargetOutcome(0)])
    seen = X_RT.copy()
    new = mut.step(task, state, inputs(perceived_id=0.0, perceived_X_RT=seen), 0.01)
    seen[:] = 0.0  # the caller reuses its array
    np.testing.assert_array_equal(new.observations[0], X_RT)
    np.testing.assert_array_equal(new.X_RT, mut.mean_pose([X_RT]))
    assert new.phase == Phase.SOLVE_ARM


@pytest.mark.parametrize("poses", [np.stack([X_RT, X_RT]), X_RT[None]])
def test_the_mean_of_equal_poses_is_that_pose(poses):
    np.testing.assert_allclose(mut.mean_pose(poses), X_RT, atol=1e-12)
