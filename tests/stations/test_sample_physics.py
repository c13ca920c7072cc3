"""The sample on the dynamic station, without the controller: hung, grasped, picked, carried, dropped.

The arm and the fingers are driven by scripted ``arm.velocity_commanded`` and
``hand.finger_velocity_commanded`` (joint moves of the controller's kind: straight in
joint space, trapezoidal at the arm's speed limits and ArmTrajectory's acceleration
limit, streamed every 10 ms). The base is where the controller would place it for
``grape_2``, the grasp and the release configurations are the planner's
(``plan_pick`` and ``plan_place`` with the controller's collision checks). One run,
its phases:

1. hold (1 s), the hand open before the bunch at the pre-grasp;
2. approach: the open hand slides round the bunch to the grasp;
3. close (1.5 s): the fingers close on the bunch and stall;
4. pull: back to the pre-grasp, pressing: the stem breaks;
5. carry: lift and swing to the release over the container, pressing;
6. open (1.5 s) and wait (1.5 s): the bunch falls into the container and rests.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.trajectories import PiecewisePolynomial

from agriq_drake.collision import RobotCollisionChecker
from agriq_drake.description import FINGER_LINK_NAMES
from agriq_drake.description.robot import DEFAULT_BASE_SHAPES
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.params import load_robot_parameters
from agriq_drake.planning.pick import plan_pick, plan_place
from agriq_drake.planning.trajectories import JointMove
from agriq_drake.scenario import Scenario
from agriq_drake.stations.dynamic_station import MakeDynamicStation
from agriq_drake.stations.perception import vineyard_grasp_poses
from agriq_drake.systems.arm_trajectory import DEFAULT_ACCELERATION_LIMIT
from agriq_drake.world import load_vineyard

pytestmark = pytest.mark.slow  # one simulated pick of 14 s, shared by the module's tests

KIN = default_kinematics()
PARAMS = load_robot_parameters()
VINEYARD = load_vineyard()
TARGET = 2  # grape_2
CELL = 2  # of the container: the nearest the arm, the most cramped release
TICK = 0.01  # s, the command stream's period
CLOSING = 0.8  # rad/s, the HandController's closing and opening speed (0.8 of the limit)


@dataclasses.dataclass
class Tick:
    """What the run looks like after one command tick."""

    time: float
    phase: str
    bunch: np.ndarray  # the target bunch's centre in {O}
    velocity: np.ndarray  # its velocity in {O}
    p_EB: np.ndarray  # its centre in {E}
    stems: np.ndarray  # every stem's intact flag
    others: np.ndarray  # the other bunches' centres (N-1, 3)
    fingers: np.ndarray  # measured finger angles
    grip: np.ndarray  # each finger's contact force on the bunch, N (magnitude)


def _script():
    """(phases, arm velocity and finger velocity PiecewisePolynomials, q0) of the run."""
    names, poses = vineyard_grasp_poses(VINEYARD)
    X_OT = poses[TARGET]
    # The base on the robot's path (x = 0) heading along the row, 0.4 m past the target,
    # the panel pitched by 0.1 rad: where the placement puts it for this bunch.
    q_P = np.array([0.0, X_OT[1, 3] + 0.4, np.pi / 2, 0.0, 0.1])
    is_free, is_path_free = RobotCollisionChecker().arm_checks(q_P)
    stow = np.radians(Scenario().task.initial_arm)
    q_place, _ = plan_place(KIN.arm, PARAMS, is_free=is_free, near=stow)
    plan = plan_pick(KIN.arm, np.linalg.inv(KIN.X_OR(q_P)) @ X_OT, stow, q_place=q_place, is_free=is_free,
                     is_path_free=is_path_free)
    assert plan.feasible, plan.reason
    speed, continuous = np.asarray(KIN.arm.speed_limits), ~np.asarray(KIN.arm.limited)
    ticks = []  # (phase, arm velocity, finger velocity) per tick

    def hold(phase, seconds, fingers=0.0):
        ticks.extend([(phase, np.zeros(7), fingers)] * int(round(seconds / TICK)))

    def move(phase, q_from, q_to, fingers=0.0):
        m = JointMove(q_from, q_to, speed, np.full(7, DEFAULT_ACCELERATION_LIMIT), continuous)
        for k in range(int(np.ceil(m.duration / TICK - 1e-9))):
            velocity = (m.position(min((k + 1) * TICK, m.duration)) - m.position(k * TICK)) / TICK
            ticks.append((phase, velocity, fingers))
        return m.q_end

    hold("hold", 1.0)
    q = move("approach", plan.q_approach, plan.q_grasp)
    hold("close", 1.5, CLOSING)
    q = move("pull", q, plan.q_approach, CLOSING)
    q = move("carry", q, q_place[CELL], CLOSING)
    hold("open", 1.5, -CLOSING)
    hold("rest", 1.5, -CLOSING)
    breaks = np.arange(len(ticks) + 1) * TICK
    arm = np.array([v for _, v, _ in ticks] + [np.zeros(7)]).T
    fingers = np.array([np.full(3, f) for _, _, f in ticks] + [np.zeros(3)]).T
    return ([p for p, _, _ in ticks], PiecewisePolynomial.ZeroOrderHold(breaks, arm),
            PiecewisePolynomial.ZeroOrderHold(breaks, fingers), np.concatenate([q_P, plan.q_approach]))


@pytest.fixture(scope="module")
def run():
    phases, arm, fingers, q0 = _script()
    station = MakeDynamicStation(q0, kinematics=KIN, parameters=PARAMS, vineyard=VINEYARD)
    simulator = Simulator(station)
    root = simulator.get_mutable_context()
    for k in range(station.num_input_ports()):
        port = station.get_input_port(k)
        if port.get_name() != "safety.estop_request":
            port.FixValue(root, np.zeros(port.size()))
    station.GetInputPort("arm.position_commanded").FixValue(root, q0[5:])
    plant = station.GetSubsystemByName("plant")
    context = plant.GetMyContextFromRoot(root)
    end_effector = plant.GetFrameByName("end_effector")
    bunch = plant.GetBodyByName(VINEYARD.grapes.targets[TARGET].name).index()
    finger_bodies = [plant.GetBodyByName(name).index() for name in FINGER_LINK_NAMES]
    others = [k for k in range(len(VINEYARD.grapes.targets)) if k != TARGET]
    log = []
    for k, phase in enumerate(phases):
        t = k * TICK
        station.GetInputPort("arm.velocity_commanded").FixValue(root, arm.value(t).ravel())
        station.GetInputPort("hand.finger_velocity_commanded").FixValue(root, fingers.value(t).ravel())
        simulator.AdvanceTo(t + TICK)
        positions = station.GetOutputPort("samples.position").Eval(root).reshape(-1, 3)
        X_OE = end_effector.CalcPoseInWorld(context)
        grip = np.zeros(3)
        contacts = plant.get_contact_results_output_port().Eval(context)
        for i in range(contacts.num_point_pair_contacts()):
            info = contacts.point_pair_contact_info(i)
            pair = {info.bodyA_index(), info.bodyB_index()}
            for f, body in enumerate(finger_bodies):
                if pair == {bunch, body}:
                    grip[f] += np.linalg.norm(info.contact_force())
        log.append(Tick(time=t + TICK, phase=phase, bunch=positions[TARGET].copy(),
                        velocity=station.GetOutputPort("samples.velocity").Eval(root)[3 * TARGET:3 * TARGET + 3].copy(),
                        p_EB=X_OE.inverse() @ positions[TARGET],
                        stems=station.GetOutputPort("samples.stem_intact").Eval(root).copy(),
                        others=positions[others].copy(),
                        fingers=station.GetOutputPort("hand.finger_position_measured").Eval(root).copy(), grip=grip))
    X_OP = plant.GetBodyByName("panel").EvalPoseInWorld(context)
    return log, X_OP


def phase(log, name):
    ticks = [tick for tick in log if tick.phase == name]
    assert ticks, name
    return ticks


def test_the_bunch_hangs_still_on_its_stem_while_the_open_hand_comes_round_it(run):
    log, _ = run
    start = VINEYARD.grapes.targets[TARGET].position
    for tick in phase(log, "hold") + phase(log, "approach"):
        assert np.linalg.norm(tick.bunch - start) < 1e-3, tick
        assert tick.stems[TARGET] == 1.0 and not np.any(tick.grip)
    assert np.linalg.norm(phase(log, "approach")[-1].p_EB) < 2e-3  # the hand is round the bunch


def test_the_fingers_close_on_the_bunch_and_stall_short_of_closed_with_a_firm_grip(run):
    log, _ = run
    closing = phase(log, "close")
    end, before = closing[-1], closing[-21]  # the last 0.2 s
    assert np.all(end.fingers < PARAMS.hand.closed_rad - 0.5), end.fingers
    assert np.all(np.abs(end.fingers - before.fingers) < 0.02), (before.fingers, end.fingers)  # stalled
    assert np.all((end.grip > 10.0) & (end.grip < 40.0)), end.grip  # N, each finger
    assert end.stems[TARGET] == 1.0  # the squeeze alone does not break the stem
    assert np.linalg.norm(end.p_EB) < 0.01


def test_pulling_the_arm_away_breaks_the_stem_and_only_that_stem(run):
    log, _ = run
    pull = phase(log, "pull")
    assert pull[0].stems[TARGET] == 1.0 and pull[-1].stems[TARGET] == 0.0
    for tick in log:
        assert np.all(np.delete(tick.stems, TARGET) == 1.0)
        assert np.max(np.linalg.norm(tick.others - [t.position for k, t in enumerate(VINEYARD.grapes.targets)
                                                    if k != TARGET], axis=1)) < 1e-3


def test_the_bunch_stays_in_the_hand_through_the_lift_and_the_swing(run):
    log, _ = run
    held = phase(log, "pull") + phase(log, "carry")
    errors = [np.linalg.norm(tick.p_EB) for tick in held]
    assert max(errors) < 0.01, max(errors)  # m from {E}
    carried = np.linalg.norm(held[-1].bunch - held[0].bunch)
    assert carried > 0.5  # it went somewhere: from the row to the container over the panel


def test_opened_over_the_container_the_bunch_lands_inside_its_walls_and_rests(run):
    log, X_OP = run
    end = log[-1]
    container, wall, radius = PARAMS.container, DEFAULT_BASE_SHAPES.container_wall, VINEYARD.grapes.radius
    p = X_OP.inverse() @ end.bunch - np.asarray(container.position)  # from the bottom face's centre, panel frame
    inner = 0.5 * np.asarray(container.size[:2]) - wall
    assert np.all(np.abs(p[:2]) <= inner - radius + 1e-3), p  # its centre within a radius of the inside walls
    assert p[2] == pytest.approx(wall + radius, abs=3e-3)  # on the floor
    assert np.linalg.norm(end.velocity) < 5e-3  # m/s: at rest
    assert np.all(end.fingers < 0.02) and not np.any(end.grip)
