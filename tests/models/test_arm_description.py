"""The Jaco2 description models/jaco2_arm.sdf: never stale, DH-exact, limits as the parameter file;
the KG-3 hand's fingers closed meet on the tool axis, open clear a bunch at the grasp pose."""

import math

import numpy as np
import pytest

from agriq_drake import description
from agriq_drake.kinematics import jaco2
from agriq_drake.params import load_robot_parameters

pydrake = pytest.importorskip("pydrake")
from pydrake.geometry import Role  # noqa: E402
from pydrake.multibody.parsing import Parser  # noqa: E402
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph  # noqa: E402
from pydrake.multibody.plant import MultibodyPlant  # noqa: E402
from pydrake.multibody.tree import RevoluteJoint  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402

SAMPLES = 1000
TOLERANCE = 1e-9  # m and rad
FINGERS_OPEN = np.zeros(3)


def with_fingers(q, fingers=FINGERS_OPEN):
    """The plant's positions: the 7 arm joints, then the 3 fingers."""
    return np.concatenate([q, fingers])


@pytest.fixture(scope="module")
def params():
    return load_robot_parameters()


@pytest.fixture(scope="module")
def arm(params):
    """The committed SDF loaded by URL through a package map pointing at models/."""
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    parser.SetStrictParsing()  # any parser warning is an error
    parser.package_map().Add(description.PACKAGE_NAME, str(description.models_directory()))
    (instance,) = parser.AddModels(url=description.ARM_SDF_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("arm_base", instance))
    plant.Finalize()
    return plant, instance, plant.CreateDefaultContext()


def random_q_within_limits(params, count, seed):
    """Uniform in the limits; continuous joints over two turns either way."""
    lower, upper = params.arm.position_limits_rad()
    lower = np.where(np.isfinite(lower), lower, -2.0 * math.tau)
    upper = np.where(np.isfinite(upper), upper, 2.0 * math.tau)
    return np.random.default_rng(seed).uniform(lower, upper, size=(count, 7))


def rotation_angle(R_a, R_b):
    """Angle of R_a^T R_b, accurate for small angles (|R_a - R_b|_F = 2 sqrt 2 sin(theta/2))."""
    return 2.0 * math.asin(min(1.0, np.linalg.norm(R_a - R_b) / (2.0 * math.sqrt(2.0))))


def dh_frames(params, q):
    """DH frames 0..7 in {R} from the table in docs/frames.md, independent of jaco2.py."""
    L = params.arm.lengths
    d = (-L.D1, 0.0, -(L.D2 + L.D3), -L.e2, -(L.D4 + L.D5), 0.0, -(L.D6 + L.D7))
    alpha = (-math.pi / 2,) * 6 + (-math.pi,)

    def rz(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def tz(z):
        X = np.eye(4)
        X[2, 3] = z
        return X

    frames = [rx(math.pi)]
    for i in range(7):
        frames.append(frames[-1] @ rz(q[i]) @ tz(d[i]) @ rx(alpha[i]))
    return frames


def test_committed_sdf_is_generated_from_the_parameter_file(params):
    committed = description.arm_sdf_path().read_text()
    assert committed == description.arm_sdf(params), (
        "models/jaco2_arm.sdf is stale: run `python -m agriq_drake.description`")


def test_generator_is_deterministic_and_follows_the_parameters(params):
    assert description.arm_sdf(params) == description.arm_sdf(params)
    with pytest.raises(ValueError, match=r"params: expected the RobotParameters \(arm and hand\), received "
                                         r"Jaco2Parameters"):
        description.arm_sdf(params.arm)
    # Change a length and a limit in the parameter text: the generated model follows.
    text = description.models_directory().joinpath("agriq_parameters.yaml").read_text()
    assert "D7: 0.1600" in text and "upper_deg: 313.0" in text
    changed = load_robot_parameters(data=text.replace("D7: 0.1600", "D7: 0.2000")
                                    .replace("upper_deg: 313.0", "upper_deg: 300.0"))
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    parser.SetStrictParsing()
    (instance,) = parser.AddModelsFromString(description.arm_sdf(changed), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("arm_base", instance))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    q = np.radians([10, 170, -20, 150, 30, 200, 40])
    plant.SetPositions(context, with_fingers(q))
    X = plant.CalcRelativeTransform(context, plant.GetFrameByName("arm_base", instance),
                                    plant.GetFrameByName("end_effector", instance)).GetAsMatrix4()
    np.testing.assert_allclose(X, jaco2.Jaco2Model(changed.arm).forward_kinematics(q), atol=TOLERANCE)
    assert not np.allclose(X, jaco2.forward_kinematics(q), atol=1e-3)
    assert plant.GetJointByName("arm_joint_2", instance).position_upper_limits()[0] == math.radians(300.0)


def test_names_frames_and_joint_types(arm, params):
    plant, instance, _ = arm
    assert plant.GetModelInstanceName(instance) == "jaco2"
    for name in ("arm_base", "end_effector", "dh_frame_0"):
        assert plant.HasFrameNamed(name, instance)
    assert plant.GetFrameByName("arm_base", instance).body().name() == "base_link"
    assert plant.GetFrameByName("end_effector", instance).body().name() == "link_7"
    # 7 arm joints, then the 3 fingers; every one actuated.
    assert plant.num_positions() == plant.num_velocities() == 10
    assert plant.num_actuators() == 10
    for k, joint_params in enumerate(params.arm.joints):
        joint = plant.GetJointByName(joint_params.name, instance)
        assert isinstance(joint, RevoluteJoint)
        assert joint.position_start() == k
        assert joint.parent_body().name() == description.arm_link_name(k)
        assert joint.child_body().name() == description.arm_link_name(k + 1)
    assert description.FINGER_JOINT_NAMES == ("finger_joint_1", "finger_joint_2", "finger_joint_3")
    for k, (name, link) in enumerate(zip(description.FINGER_JOINT_NAMES, description.FINGER_LINK_NAMES)):
        joint = plant.GetJointByName(name, instance)
        assert isinstance(joint, RevoluteJoint)
        assert joint.position_start() == 7 + k
        assert (joint.parent_body().name(), joint.child_body().name()) == ("link_7", link)


def test_end_effector_pose_equals_dh_forward_kinematics(arm, params):
    plant, instance, context = arm
    arm_base = plant.GetFrameByName("arm_base", instance)
    end_effector = plant.GetFrameByName("end_effector", instance)
    qs = random_q_within_limits(params, SAMPLES, seed=20220321)
    qs[0] = 0.0  # every joint at its zero (outside the limits of 2, 4, 6: kinematics only)
    qs[1] = np.radians([0, 180, 0, 180, 0, 180, 0])  # candle
    X_RE_fk = jaco2.forward_kinematics(qs)
    worst_p = worst_R = 0.0
    fingers = np.random.default_rng(3).uniform(0.0, params.hand.closed_rad, size=(SAMPLES, 3))  # must not matter
    for q, f, X_fk in zip(qs, fingers, X_RE_fk):
        plant.SetPositions(context, with_fingers(q, f))
        X = plant.CalcRelativeTransform(context, arm_base, end_effector).GetAsMatrix4()
        worst_p = max(worst_p, float(np.linalg.norm(X[:3, 3] - X_fk[:3, 3])))
        worst_R = max(worst_R, rotation_angle(X[:3, :3], X_fk[:3, :3]))
    assert worst_p < TOLERANCE, f"worst position error {worst_p:.3g} m"
    assert worst_R < TOLERANCE, f"worst orientation error {worst_R:.3g} rad"


def test_every_link_frame_is_its_dh_frame(arm, params):
    plant, instance, context = arm
    arm_base = plant.GetFrameByName("arm_base", instance)
    links = [plant.GetBodyByName(description.arm_link_name(i), instance).body_frame() for i in range(8)]
    for q in random_q_within_limits(params, 100, seed=7):
        plant.SetPositions(context, with_fingers(q))
        for i, X_R_dh in enumerate(dh_frames(params, q)):
            X = plant.CalcRelativeTransform(context, arm_base, links[i]).GetAsMatrix4()
            if i == 0:
                X = X @ np.diag([1.0, -1.0, -1.0, 1.0])  # base link is {R}; DH frame 0 is {R} turned by pi
            np.testing.assert_allclose(X, X_R_dh, rtol=0, atol=TOLERANCE, err_msg=f"DH frame {i}")


def test_joint_limits_equal_the_parameter_file(arm, params):
    plant, _, _ = arm
    lower, upper = params.arm.position_limits_rad()
    speeds = params.arm.speed_limits_rad_per_s()
    # The fingers: [0, hand.closed_rad], hand.speed_limit.
    lower, upper = lower + [0.0] * 3, upper + [params.hand.closed_rad] * 3
    speeds = speeds + [params.hand.speed_limit] * 3
    np.testing.assert_array_equal(plant.GetPositionLowerLimits(), lower)
    np.testing.assert_array_equal(plant.GetPositionUpperLimits(), upper)
    np.testing.assert_array_equal(plant.GetVelocityUpperLimits(), speeds)
    np.testing.assert_array_equal(plant.GetVelocityLowerLimits(), -np.asarray(speeds))
    continuous = [j.continuous for j in params.arm.joints] + [False] * 3
    assert np.all(np.isinf(plant.GetPositionLowerLimits()) == continuous)


def test_hand_is_on_link_7_and_bodies_have_mass():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    instance = description.add_arm(plant)
    plant.Finalize()
    inspector = scene_graph.model_inspector()

    def geometry_names(body, role):
        frame = plant.GetBodyFrameIdOrThrow(body.index())
        return {inspector.GetName(g).split("::")[-1] for g in inspector.GetGeometries(frame, role)}

    link_7 = plant.GetBodyByName("link_7", instance)
    assert geometry_names(link_7, Role.kProximity) == {"palm_collision"}
    assert geometry_names(link_7, Role.kIllustration) == {"palm_visual"}
    for name in description.FINGER_LINK_NAMES:
        finger = plant.GetBodyByName(name, instance)
        assert geometry_names(finger, Role.kProximity) == {"proximal_collision", "distal_collision"}
        assert finger.default_mass() == pytest.approx(0.02)  # two 0.01 kg segments [kinova-ros]
    for i in range(8):
        body = plant.GetBodyByName(description.arm_link_name(i), instance)
        assert geometry_names(body, Role.kProximity), f"{body.name()} has no collision geometry"
        assert body.default_mass() > 0.0
        assert body.default_rotational_inertia().CouldBePhysicallyValid()
    for name in description.FINGER_LINK_NAMES:
        assert plant.GetBodyByName(name, instance).default_rotational_inertia().CouldBePhysicallyValid()
    # The hand's bodies are filtered from each other; a finger still meets the arm's wrist links.
    hand = [plant.GetBodyByName(n, instance) for n in ("link_7", *description.FINGER_LINK_NAMES)]
    geometries = [g for b in hand for g in inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(b.index()),
                                                                     Role.kProximity)]
    for a in range(len(geometries)):
        for b in range(a + 1, len(geometries)):
            assert inspector.CollisionFiltered(geometries[a], geometries[b])
    (wrist,) = inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(plant.GetBodyByName("link_5", instance).index()),
                                       Role.kProximity)
    assert not inspector.CollisionFiltered(geometries[-1], wrist)


def hand_geometry(params, angle):
    """Each finger's capsules and the palm's cylinder, as (body, segment end a, end b, radius)
    in {E}, with every finger at ``angle`` (the arm in the candle pose)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    instance = description.add_arm(plant)
    plant.Finalize()
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    context = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(context, with_fingers(np.radians([0, 180, 0, 180, 0, 180, 0]), np.full(3, angle)))
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(root))
    inspector = scene_graph.model_inspector()
    X_EW = plant.GetFrameByName("end_effector", instance).CalcPoseInWorld(context).inverse()
    parts = []
    for name in ("link_7", *description.FINGER_LINK_NAMES):
        frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(name, instance).index())
        for g in inspector.GetGeometries(frame, Role.kProximity):
            X_EG = (X_EW @ query.GetPoseInWorld(g)).GetAsMatrix4()
            shape = inspector.GetShape(g)
            half = 0.5 * shape.length() * X_EG[:3, 2]
            parts.append((name, X_EG[:3, 3] - half, X_EG[:3, 3] + half, shape.radius()))
    return parts


def distance_to_segment(p, a, b):
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * (b - a))))


def test_closed_on_nothing_the_fingertips_meet_on_the_tool_axis_at_the_end_effector(params):
    tips = [b for name, a, b, r in hand_geometry(params, params.hand.closed_rad) if name != "link_7"][1::2]
    assert len(tips) == 3
    for tip in tips:
        assert np.hypot(tip[0], tip[1]) < 0.015  # m from the tool axis (z of {E})
        assert abs(tip[2]) < 0.005  # m from {E} along it
    # Half closed, each tip is on its way, further from the axis.
    for tip in [b for name, a, b, r in hand_geometry(params, 0.5 * params.hand.closed_rad)
                if name != "link_7"][1::2]:
        assert np.hypot(tip[0], tip[1]) > 0.04


def test_open_the_hand_clears_a_bunch_centred_on_the_end_effector(params):
    from agriq_drake.world import load_vineyard

    radius = load_vineyard().grapes.radius
    clearance = {}
    for name, a, b, r in hand_geometry(params, 0.0):
        if name == "link_7":  # the palm: a cylinder on the tool axis ending in its face
            assert abs(a[0]) + abs(a[1]) + abs(b[0]) + abs(b[1]) < 1e-12
            gap = -max(a[2], b[2]) - radius
        else:
            gap = distance_to_segment(np.zeros(3), a, b) - r - radius
        clearance[name] = min(clearance.get(name, np.inf), gap)
    assert all(gap > 0.01 for gap in clearance.values()), clearance  # m
    # The bunch comes in along the tool axis: no finger lies ahead of {E}.
    assert all(max(a[2], b[2]) < 0.0 for name, a, b, r in hand_geometry(params, 0.0))


def test_add_arm_welds_and_loads_by_package_url():
    plant = MultibodyPlant(time_step=0.0)
    instance = description.add_arm(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, with_fingers(np.radians([0, 180, 0, 180, 0, 180, 0])))
    X_WE = plant.CalcRelativeTransform(context, plant.world_frame(), plant.GetFrameByName("end_effector", instance))
    L = load_robot_parameters().arm.lengths
    assert X_WE.translation()[2] == pytest.approx(L.D1 + L.D2 + L.D3 + L.D4 + L.D5 + L.D6 + L.D7, abs=1e-12)


def test_description_cli_check(tmp_path, params):
    output = tmp_path / "arm.sdf"
    assert description.main(["--output", str(output)]) == 0
    assert output.read_text() == description.arm_sdf(params)
    assert description.main(["--output", str(output), "--check"]) == 0
    output.write_text("stale")
    assert description.main(["--output", str(output), "--check"]) == 1
