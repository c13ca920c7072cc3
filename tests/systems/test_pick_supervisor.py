"""Tests of the PickSupervisor LeafSystem alone.

A small fake world (``World``) plays the other systems by re-fixing the
supervisor's inputs after every tick from its outputs: perception answers the
request one tick later, the base and the arm report busy for a few ticks after
their goal changes and then done (the arm then measures its goal), the planner
and the IK system give fixed answers per target.
"""

import math
import re

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from agriq_drake.kinematics import jaco2
from agriq_drake.planning.base_placement import Placement
from agriq_drake.planning import pick_sequence
from agriq_drake.planning.pick_sequence import GRASP_DWELL, RELEASE_DWELL, SETTLE_TIME, Phase
from agriq_drake.planning.hand import HandCommand, Verdict
from agriq_drake.systems.pick_supervisor import PickSupervisor

PERIOD = 0.01  # s, the supervisor's (its default)
BUSY_TICKS = 3  # ticks a fake motion reports busy before done
Q_STOW = np.radians([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])
Q_PLACE = np.radians([0.0, 200.0, 0.0, 60.0, 0.0, 150.0, 0.0])
Q_APPROACH = np.radians([10.0, 140.0, 20.0, 90.0, 30.0, 120.0, 40.0])


def _grasp():
    """(X_RT, q): a reachable target in {R} and a swivel IK solution of it (its FK is the target)."""
    X_RT = jaco2.forward_kinematics(np.radians([10.0, 150.0, 20.0, 100.0, 30.0, 120.0, 40.0]))
    ik = jaco2.swivel_ik(X_RT, 0.3)
    q = ik.q[int(np.argmax(ik.valid))]
    assert ik.valid.any() and np.allclose(jaco2.forward_kinematics(q), X_RT, atol=1e-9)
    return X_RT, q


# The target in {R} after the base motion, and the grasp configuration.
X_RT_AFTER, Q_GRASP = _grasp()
# ... and before it (seen by the first perception), 0.3 m further along the row.
X_RT_BEFORE = X_RT_AFTER.copy()
X_RT_BEFORE[:3, 3] += [0.0, 0.3, 0.05]
Q_P0 = np.array([1.0, 2.0, math.pi / 2, 0.05, 0.1])  # x1, y1, phi1, delta, gamma
X_OR = RigidTransform(RotationMatrix.MakeZRotation(0.2), [1.0, 2.0, 0.6])
C_MOD = 0.42
EXPECTED_REQUEST_PHASES = (Phase.PERCEIVE, Phase.PLAN_BASE, Phase.MOVE_BASE, Phase.PERCEIVE_AGAIN)
FULL_SEQUENCE = [Phase.PERCEIVE, Phase.PLAN_BASE, Phase.MOVE_BASE, Phase.CLEAR_PERCEPTION, Phase.PERCEIVE_AGAIN,
                 Phase.SOLVE_ARM, Phase.MOVE_ARM, Phase.APPROACH, Phase.GRASP, Phase.RETREAT, Phase.PLACE,
                 Phase.RELEASE, Phase.STOW, Phase.DONE]


def placement(feasible=True, s=0.3, gamma=0.2, reason="barycenter moved onto the target"):
    """A Placement as BasePlacementPlanner gives it (only feasible, s, gamma, reason are read)."""
    return Placement(feasible=feasible, mode="barycenter", reason=reason, s=s, gamma=gamma,
                     q_P_initial=Q_P0.copy(), q_P_final=Q_P0.copy(), c_mod=0.5 if feasible else 0.0,
                     branch=0 if feasible else -1, swivel=0.0, q=np.zeros(7), X_RT=np.eye(4))


class World:
    """PickSupervisor in a Simulator, its inputs re-fixed after every tick.

    placements, ik_feasible: per target index. base_stuck: target indices for
    which base.arrived stays 0. arm_stuck_in: phases in which the arm stays busy.
    grasp_offset: added to the measured arm angles once at the grasp.
    """

    def __init__(self, target_count=1, *, q_place=Q_PLACE, placements=None, ik_feasible=None, base_stuck=(),
                 arm_stuck_in=(), grasp_offset=None, samples=1, seen_offsets=((0.0, 0.0, 0.0),),
                 status_valid=(1.0, 1.0)):
        self.dut = PickSupervisor(target_count, period=PERIOD, q_place=q_place, samples=samples)
        self.seen_offsets, self.observations, self.seen = np.array(seen_offsets), 0, None
        self.count = target_count
        self.placements = placements if placements is not None else [placement()] * target_count
        self.ik_feasible = ik_feasible if ik_feasible is not None else [True] * target_count
        self.base_stuck, self.arm_stuck_in = set(base_stuck), set(arm_stuck_in)
        self.grasp_offset = grasp_offset
        self.context = self.dut.CreateDefaultContext()
        self.q_P = Q_P0.copy()
        self.q_arm = Q_STOW.copy()
        self.moved = set()  # targets for which the base finished a motion (perception sees X_RT_AFTER)
        self.base_goal = self.arm_goal = None  # the last goals seen
        self.base_busy = self.arm_busy = 0
        self.base_done, self.arm_done = 1.0, 1.0  # at rest
        self.fix("perception.X_RT", RigidTransform())
        self.fix("perception.target_id", [-1.0])
        self.fix("X_OR_estimated", X_OR)
        self.fix("q_P_estimated", self.q_P)
        self.fix("arm.position_measured", self.q_arm)
        self.fix("placement", AbstractValue.Make(None))
        self.fix("base.arrived", [self.base_done])
        self.fix("grasp.q_goal", Q_GRASP)
        self.fix("grasp.q_approach", Q_APPROACH)
        self.fix("grasp.feasible", [0.0])
        self.fix("grasp.c_mod", [0.0])
        self.fix("arm.arrived", [self.arm_done])
        self.fix("arm.status_valid", [status_valid[0]])
        self.fix("base.status_valid", [status_valid[1]])
        # The hand: it carries out a new command in a few ticks and then grasps whatever it closes on.
        self.hand_command, self.hand_busy, self.verdict = HandCommand.OPEN, 0, Verdict.OPENED
        self.fix("hand.verdict", [float(self.verdict)])
        self.simulator = Simulator(self.dut, self.context)
        self.simulator.Initialize()
        self.ticks = 0
        self.last_request = 0
        self.log = [self.record()]

    def fix(self, name, value):
        self.dut.GetInputPort(name).FixValue(self.context, value)

    def out(self, name):
        value = self.dut.GetOutputPort(name).Eval(self.context)
        return value.copy() if isinstance(value, np.ndarray) else value

    def record(self):
        return dict(time=self.context.get_time(), phase=Phase(int(self.out("phase")[0])),
                    target=int(self.out("target")[0]), request=float(self.out("perception.request")[0]),
                    base_goal=self.out("base.goal"), arm_go=float(self.out("arm.goal_valid")[0]),
                    arm_goal=self.out("arm.goal"), X_OT=self.out("target.X_OT").GetAsMatrix4(),
                    ik_X_RT=self.out("target.X_RT").GetAsMatrix4(), hand=HandCommand(int(self.out("hand.command")[0])),
                    released=float(self.out("place.released")[0]))

    def step(self):
        """One supervisor tick, then the other systems answer its outputs."""
        self.ticks += 1
        self.simulator.AdvanceTo(self.ticks * PERIOD)
        entry = self.record()
        self.log.append(entry)
        self.respond(entry)
        return entry

    def run(self, until=Phase.DONE, max_ticks=2000):
        for _ in range(max_ticks):
            if self.step()["phase"] == until:
                return self.log
        raise AssertionError(f"{until.name} not reached in {max_ticks} ticks; phases {self.phases()}")

    def respond(self, entry):
        target, phase = entry["target"], entry["phase"]
        # perception: the requested target, as seen now (before or after the base motion)
        k = int(entry["request"])
        if 1 <= k <= self.count:
            if k != self.last_request:  # a new observation when the request changes, as the station's
                self.seen = (X_RT_AFTER if k - 1 in self.moved else X_RT_BEFORE).copy()
                if k - 1 in self.moved:
                    self.seen[:3, 3] += self.seen_offsets[self.observations % len(self.seen_offsets)]
                    self.observations += 1
            self.fix("perception.X_RT", RigidTransform(self.seen))
            self.fix("perception.target_id", [k - 1.0])
        else:
            self.fix("perception.X_RT", RigidTransform())
            self.fix("perception.target_id", [-1.0])
        self.last_request = k
        # the planner and the IK system: fixed answers for the current target
        if target < self.count:
            self.fix("placement", AbstractValue.Make(self.placements[target]))
            feasible = self.ik_feasible[target]
            self.fix("grasp.feasible", [1.0 if feasible else 0.0])
            self.fix("grasp.c_mod", [C_MOD if feasible else 0.0])
        # the base: busy for a few ticks after its goal changes, then there
        goal = entry["base_goal"]
        if self.base_goal is None or not np.array_equal(goal, self.base_goal):
            self.base_goal, self.base_busy, self.base_done = goal, BUSY_TICKS, 0.0
        elif self.base_done == 0.0 and target not in self.base_stuck:
            self.base_busy -= 1
            if self.base_busy <= 0:
                self.base_done = 1.0
                self.q_P = np.array([goal[0], goal[1], self.q_P[2], self.q_P[3], goal[2]])
                self.moved.add(target)
                self.fix("q_P_estimated", self.q_P)
        self.fix("base.arrived", [self.base_done])
        # the arm: moves only with go; busy for a few ticks after its goal changes, then there
        goal = entry["arm_goal"]
        if entry["arm_go"] > 0.5:
            if self.arm_goal is None or not np.array_equal(goal, self.arm_goal):
                self.arm_goal, self.arm_busy, self.arm_done = goal, BUSY_TICKS, 0.0
            elif self.arm_done == 0.0 and phase not in self.arm_stuck_in:
                self.arm_busy -= 1
                if self.arm_busy <= 0:
                    self.arm_done = 1.0
                    self.q_arm = goal.copy()
                    if self.grasp_offset is not None and phase == Phase.APPROACH:
                        self.q_arm += self.grasp_offset
                    self.fix("arm.position_measured", self.q_arm)
        self.fix("arm.arrived", [self.arm_done])
        if entry["hand"] != self.hand_command:
            self.hand_command, self.hand_busy, self.verdict = entry["hand"], BUSY_TICKS, Verdict.MOVING
        elif self.verdict == Verdict.MOVING:
            self.hand_busy -= 1
            if self.hand_busy <= 0:
                self.verdict = Verdict.OPENED if self.hand_command == HandCommand.OPEN else Verdict.GRASPED
        self.fix("hand.verdict", [float(self.verdict)])

    def phases(self, target=None):
        """The phases in order (consecutive repeats dropped), of one target or all."""
        sequence = []
        for entry in self.log[1:]:
            if target is not None and entry["target"] != target:
                continue
            if not sequence or sequence[-1] != entry["phase"]:
                sequence.append(entry["phase"])
        return sequence

    def entries(self, phase=None, target=None):
        return [e for e in self.log[1:] if (phase is None or e["phase"] == phase)
                and (target is None or e["target"] == target)]

    def report(self):
        return self.out("report")


def test_one_feasible_target_goes_through_every_phase_with_the_outputs_of_each():
    world = World(1)
    start = world.log[0]  # after initialization: waiting for the first tick to latch (nothing asked yet)
    assert start["phase"] == Phase.START and start["request"] == 0.0 and start["arm_go"] == 0.0
    world.run()
    assert world.phases() == FULL_SEQUENCE
    base_before = np.array([Q_P0[0], Q_P0[1], Q_P0[4]])
    base_after = np.array([Q_P0[0], Q_P0[1] + 0.3, 0.2])
    arm_phases = FULL_SEQUENCE[FULL_SEQUENCE.index(Phase.MOVE_ARM):]
    for entry in world.log[1:]:
        phase = entry["phase"]
        # perception.request: k = target + 1 while looking; 0 to clear and once the observation is taken
        assert entry["request"] == (1.0 if phase in EXPECTED_REQUEST_PHASES else 0.0), phase
        # base.goal: the current position until the placement, then y + s and gamma
        before = phase in (Phase.PERCEIVE, Phase.PLAN_BASE)
        np.testing.assert_allclose(entry["base_goal"], base_before if before else base_after, err_msg=phase.name)
        # arm.goal_valid: 0 until the first arm goal
        assert entry["arm_go"] == (1.0 if phase in arm_phases else 0.0), phase
    for entry in world.entries():
        np.testing.assert_allclose(entry["arm_goal"], {
            Phase.MOVE_ARM: Q_APPROACH, Phase.APPROACH: Q_GRASP, Phase.GRASP: Q_GRASP,
            Phase.RETREAT: Q_APPROACH, Phase.PLACE: Q_PLACE, Phase.RELEASE: Q_PLACE,
            Phase.STOW: Q_STOW, Phase.DONE: Q_STOW}.get(entry["phase"], Q_STOW), err_msg=entry["phase"].name)
    # the first observation, in {O}, goes to the planner; the second, in {R}, to the IK system
    X_OT = X_OR.GetAsMatrix4() @ X_RT_BEFORE
    for entry in world.entries(Phase.PLAN_BASE) + world.entries(Phase.SOLVE_ARM):
        np.testing.assert_allclose(entry["X_OT"], X_OT, atol=1e-12)
    for entry in world.entries(Phase.SOLVE_ARM) + world.entries(Phase.GRASP):
        np.testing.assert_allclose(entry["ik_X_RT"], X_RT_AFTER, atol=1e-12)
    # after the target, the latched poses are dropped
    done = world.log[-1]
    assert done["target"] == 1
    np.testing.assert_allclose(done["X_OT"], np.eye(4))
    np.testing.assert_allclose(done["ik_X_RT"], np.eye(4))
    # DONE holds
    for _ in range(5):
        assert world.step()["phase"] == Phase.DONE


def test_the_samples_fill_the_cells_in_turn_and_the_ik_is_told_the_count_released_before():
    cells = np.array([Q_PLACE, Q_PLACE + 0.1])
    world = World(3, q_place=cells)
    world.run()
    for k in range(3):
        # while the pick is planned and carried out, the samples released before it
        assert {e["released"] for e in world.entries(Phase.SOLVE_ARM, target=k)} == {float(k)}
        for entry in world.entries(Phase.PLACE, target=k):
            np.testing.assert_array_equal(entry["arm_goal"], cells[k % 2])
    assert world.log[-1]["released"] == 3.0


def test_the_report_of_a_reached_and_placed_target():
    world = World(1)
    world.run()
    [outcome] = world.report()
    assert outcome.index == 0
    assert outcome.reached and outcome.placed
    assert outcome.reason == "reached and placed"
    assert outcome.s == pytest.approx(0.3) and outcome.gamma == pytest.approx(0.2)
    assert outcome.c_mod == pytest.approx(C_MOD)
    # the arm measured the IK solution of the target: no error
    assert outcome.position_error < 1e-9
    assert outcome.orientation_error < 1e-6
    names = {phase.name.lower() for phase in FULL_SEQUENCE[:-1]}
    assert set(outcome.phase_times) == names
    assert all(t > 0.0 for t in outcome.phase_times.values())
    assert outcome.phase_times["plan_base"] == pytest.approx(SETTLE_TIME, abs=PERIOD + 1e-9)
    assert outcome.phase_times["solve_arm"] == pytest.approx(SETTLE_TIME, abs=PERIOD + 1e-9)
    # The dwell, then the hand closing: its verdict counts after HAND_SETTLE and comes in a few ticks.
    hand_time = pick_sequence.HAND_SETTLE + (BUSY_TICKS + 2) * PERIOD
    assert GRASP_DWELL + pick_sequence.HAND_SETTLE <= outcome.phase_times["grasp"] <= GRASP_DWELL + hand_time
    assert outcome.phase_times["release"] == pytest.approx(RELEASE_DWELL, abs=PERIOD + 1e-9)
    # the phases add up to the time of the last tick (the one that entered DONE)
    assert sum(outcome.phase_times.values()) == pytest.approx(world.log[-1]["time"] - PERIOD, abs=1e-9)


def test_the_grasp_error_is_read_from_the_measured_arm_angles():
    offset = np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    world = World(1, grasp_offset=offset)
    world.run()
    [outcome] = world.report()
    X_RE = jaco2.forward_kinematics(Q_GRASP + offset)
    assert outcome.position_error == pytest.approx(np.linalg.norm(X_RE[:3, 3] - X_RT_AFTER[:3, 3]), rel=1e-9)
    assert outcome.position_error > 1e-3
    assert outcome.orientation_error == pytest.approx(0.02, rel=1e-6)  # a rotation about one joint axis
    assert outcome.reached and outcome.placed  # an error is reported, not judged


@pytest.mark.parametrize("given, reason", [
    (placement(False, reason="the optimal area (c_mod > 0.3) of the target's orientation is empty"),
     "the optimal area (c_mod > 0.3) of the target's orientation is empty"),
    (None, "no placement"),
])
def test_an_infeasible_placement_is_reported_without_arm_motion_and_skipped(given, reason):
    world = World(2, placements=[given, placement()])
    world.run()
    assert world.phases(target=0) == [Phase.PERCEIVE, Phase.PLAN_BASE]
    assert world.phases(target=1) == FULL_SEQUENCE[:-1]
    first, second = world.report()
    assert not first.reached and not first.placed
    assert first.reason.startswith("infeasible:") and reason in first.reason
    assert first.reason == f"infeasible: {reason}"
    assert set(first.phase_times) == {"perceive", "plan_base"}
    for entry in world.entries(target=0):
        assert entry["arm_go"] == 0.0  # no arm motion
        np.testing.assert_allclose(entry["base_goal"], [Q_P0[0], Q_P0[1], Q_P0[4]])  # no base motion
    # the next target is asked for at once
    assert world.entries(target=1)[0]["request"] == 2.0
    assert second.reached and second.placed and second.reason == "reached and placed"


def _planned(position, z_E=(1.0, 0.0, 0.0)):
    """BasePlacementPlanner's placement (exact mode, c_mod_min 0.3) of a target at ``position`` in {O}."""
    from agriq_drake.planning.base_placement import plan_placement

    X = np.eye(4)
    z = np.array(z_E, dtype=float)
    x = np.array([0.0, 0.0, -1.0]) if abs(z[2]) < 0.5 else np.array([1.0, 0.0, 0.0])
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = position
    return plan_placement(X, [0.0, 0.0, math.pi / 2, 0.0, 0.1], mode="exact", c_mod_min=0.3)


@pytest.mark.parametrize("position, z_E, expected", [
    ([5.0, -0.9, 0.7], (1, 0, 0), r"out of the arm's workspace: target lateral position \(x in \{O\}, across the "
                                  r"row\): expected -?\d+\.\d+ to \d+\.\d+ m, received 5\.000 m"),
    ([0.5, -0.9, 3.0], (1, 0, 0), r"out of the arm's workspace: target height \(z in \{O\}\): expected "
                                  r"-?\d+\.\d+ to \d+\.\d+ m, received 3\.000 m"),
    ([0.5, 5.0, 0.7], (1, 0, 0), r"out of the arm's workspace: target position along the row \(y in \{O\}\): "
                                 r"expected -\d+\.\d+ to \d+\.\d+ m, received 5\.000 m"),
    ([0.3, -0.9, 0.5], (-1, 0, 0), r"reaches the target with its orientation: no IK solution within the joint "
                                   r"limits: the target's wrist centre is within the arm's reach at \d+ of the \d+ "
                                   r"placements searched"),
])
def test_the_planner_s_reason_for_a_refused_target_is_reported_behind_infeasible(position, z_E, expected):
    given = _planned(position, z_E)
    assert not given.feasible
    world = World(1, placements=[given])
    world.run()
    [outcome] = world.report()
    assert outcome.reason == f"infeasible: {given.reason}"
    assert re.search(expected, outcome.reason), outcome.reason
    assert "collision" not in outcome.reason
    assert world.phases() == [Phase.PERCEIVE, Phase.PLAN_BASE, Phase.DONE]
    assert all(entry["arm_go"] == 0.0 for entry in world.entries())  # no arm motion
    for entry in world.entries():  # no base motion
        np.testing.assert_allclose(entry["base_goal"], [Q_P0[0], Q_P0[1], Q_P0[4]])


def test_an_infeasible_ik_after_the_base_motion_is_reported_without_arm_motion_and_skipped():
    world = World(2, ik_feasible=[False, True])
    world.run()
    assert world.phases(target=0) == FULL_SEQUENCE[:FULL_SEQUENCE.index(Phase.SOLVE_ARM) + 1]
    first, second = world.report()
    assert not first.reached and not first.placed
    assert first.reason == "infeasible: no collision-free IK solution after the placement"
    assert first.s == pytest.approx(0.3)  # the base did move
    assert math.isnan(first.position_error)
    assert all(entry["arm_go"] == 0.0 for entry in world.entries(target=0))
    assert second.reached and second.placed


def test_without_q_place_the_arm_goes_home_after_the_retreat():
    world = World(1, q_place=None)
    world.run()
    assert world.phases() == [phase for phase in FULL_SEQUENCE if phase not in (Phase.PLACE, Phase.RELEASE)]
    [outcome] = world.report()
    assert outcome.reached and not outcome.placed
    assert outcome.reason == "reached"
    assert "place" not in outcome.phase_times and "release" not in outcome.phase_times
    np.testing.assert_allclose(world.entries(Phase.STOW)[0]["arm_goal"], Q_STOW)


def test_a_base_motion_with_nothing_to_do_finishes_after_the_settle_time():
    # s = 0 and the current pitch: base.goal does not change, base.arrived stays 1
    world = World(1, placements=[placement(s=0.0, gamma=Q_P0[4])])
    world.run()
    assert world.phases() == FULL_SEQUENCE
    [outcome] = world.report()
    assert outcome.phase_times["move_base"] == pytest.approx(SETTLE_TIME, abs=PERIOD + 1e-9)
    assert outcome.reached and outcome.placed


def test_a_timeout_in_the_base_motion_is_reported_and_the_next_target_follows(monkeypatch):
    monkeypatch.setattr(pick_sequence, "PHASE_TIMEOUT", 1.0)
    world = World(2, base_stuck={0})
    world.run()
    assert world.phases(target=0) == FULL_SEQUENCE[:FULL_SEQUENCE.index(Phase.MOVE_BASE) + 1]
    assert world.phases(target=1) == FULL_SEQUENCE[:-1]
    first, second = world.report()
    assert not first.reached and not first.placed
    assert first.reason == "timeout in phase move_base"
    assert first.phase_times["move_base"] == pytest.approx(1.0, abs=PERIOD + 1e-9)
    assert all(entry["arm_go"] == 0.0 for entry in world.entries(target=0))
    assert second.reached and second.placed
    # The abandoned placement stops the base where it is (it had not moved).
    np.testing.assert_allclose(world.entries(target=1)[0]["base_goal"], Q_P0[[0, 1, 4]])
    # The abandoned placement stops the base where it is (it had not moved).
    np.testing.assert_allclose(world.entries(target=1)[0]["base_goal"], Q_P0[[0, 1, 4]])


def test_a_timeout_after_the_grasp_keeps_the_target_reached_and_not_placed(monkeypatch):
    monkeypatch.setattr(pick_sequence, "PHASE_TIMEOUT", 1.0)
    world = World(1, arm_stuck_in={Phase.PLACE})
    world.run()
    assert world.phases() == [phase for phase in FULL_SEQUENCE if phase != Phase.RELEASE]
    [outcome] = world.report()
    assert outcome.reached and not outcome.placed
    assert outcome.reason == "reached; timeout in phase place"
    assert outcome.position_error < 1e-9  # read at the grasp, before the timeout
    np.testing.assert_allclose(world.entries(Phase.STOW)[0]["arm_goal"], Q_STOW)  # stowed all the same


def test_a_timeout_while_stowing_is_added_to_the_reason(monkeypatch):
    monkeypatch.setattr(pick_sequence, "PHASE_TIMEOUT", 1.0)
    world = World(2, arm_stuck_in={Phase.STOW})
    world.run(max_ticks=3000)
    first, second = world.report()
    assert first.reached and first.placed
    assert first.reason == "reached and placed; the arm did not reach its stowed pose in time"
    assert world.phases(target=1)[0] == Phase.PERCEIVE  # moved on


def test_no_targets_is_done_at_once():
    world = World(0)
    assert world.log[0]["phase"] == Phase.START
    assert world.step()["phase"] == Phase.DONE  # at the first tick
    assert world.report() == []
    for _ in range(3):
        entry = world.step()
        assert entry["phase"] == Phase.DONE and entry["request"] == 0.0 and entry["arm_go"] == 0.0
        np.testing.assert_allclose(entry["base_goal"], [Q_P0[0], Q_P0[1], Q_P0[4]])


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"target_count: expected an integer >= 0, received -1"):
        PickSupervisor(-1)
    with pytest.raises(ValueError, match=r"q_place: expected 7 finite joint angles \(rad\) per container cell, "
                                         r"received \[0.0, nan"):
        PickSupervisor(1, q_place=[0.0, np.nan, 0.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"q_place: expected 7 finite joint angles"):
        PickSupervisor(1, q_place=np.zeros(6))
    with pytest.raises(ValueError, match=r"q_place: expected 7 finite joint angles"):
        PickSupervisor(1, q_place=np.zeros((7, 1)))
    with pytest.raises(ValueError, match=r"samples: expected an integer >= 1, received 0"):
        PickSupervisor(1, samples=0)


@pytest.mark.parametrize("period", [0.0, -1.0, float("nan")])
def test_bad_period_is_named(period):
    with pytest.raises(ValueError, match=r"period: expected a finite time > 0 s"):
        PickSupervisor(1, period=period)


@pytest.mark.parametrize("count", [2.5, float("nan")])
def test_non_integer_target_count_is_named(count):
    with pytest.raises(ValueError, match=r"target_count: expected an integer >= 0"):
        PickSupervisor(count)


def test_the_arm_aims_at_the_mean_of_several_observations_after_the_base_motion():
    offsets = [(0.004, 0.0, 0.0), (-0.004, 0.002, 0.0), (0.0, -0.002, 0.003), (0.0, 0.0, -0.003)]
    world = World(1, samples=4, seen_offsets=offsets)
    world.run()
    assert world.observations == 4
    sequence = world.phases()
    assert sequence.count(Phase.PERCEIVE_AGAIN) == 4 and sequence.count(Phase.CLEAR_PERCEPTION) == 4
    aimed = world.entries(Phase.MOVE_ARM)[0]["ik_X_RT"]
    np.testing.assert_allclose(aimed, X_RT_AFTER, atol=1e-12)  # the offsets cancel in the mean
    assert world.report()[0].reached


def test_mean_pose_averages_positions_and_projects_the_mean_rotation_onto_so3():
    from agriq_drake.planning.pick_sequence import mean_pose

    Rz = RotationMatrix.MakeZRotation
    poses = [RigidTransform(Rz(0.1), [1.0, 0.0, 0.0]).GetAsMatrix4(),
             RigidTransform(Rz(-0.1), [0.0, 1.0, 0.0]).GetAsMatrix4()]
    X = mean_pose(poses)
    np.testing.assert_allclose(X[:3, 3], [0.5, 0.5, 0.0])
    np.testing.assert_allclose(X[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(mean_pose(poses[:1]), poses[0], atol=1e-12)


def test_nothing_is_latched_before_both_statuses_are_valid():
    world = World(1, status_valid=(0.0, 1.0))
    for _ in range(20):
        entry = world.step()
        world.fix("arm.position_measured", np.zeros(7))
        assert entry["phase"] == Phase.START and entry["arm_go"] == 0.0
        assert np.all(np.isnan(entry["base_goal"])) and entry["request"] == 0.0
    world.fix("arm.status_valid", [1.0])
    world.fix("arm.position_measured", Q_STOW)
    world.run()
    assert world.report()[0].placed
    np.testing.assert_array_equal(world.entries(Phase.STOW)[0]["arm_goal"], Q_STOW)  # latched from the valid status
