"""The whole robot models/agriq.sdf and the world models/vineyard_row.sdf.

Never stale; the plant's kinematics equal agriq_drake.kinematics.whole_body (pose and
Jacobian of {E}, and every intermediate frame); limits as the parameter file; the
world loads with the robot and puts the targets where vineyard.yaml says; the rover's
self-collision filter holds at the nominal pose and at the joint limits, and does not
hide the arm hitting the rover.
"""

import math

import numpy as np
import pytest

from agriq_drake import description, world
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.params import ParameterError, load_robot_parameters

pydrake = pytest.importorskip("pydrake")
from pydrake.geometry import Role  # noqa: E402
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant  # noqa: E402
from pydrake.multibody.tree import JacobianWrtVariable, PlanarJoint, RevoluteJoint  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402

SAMPLES = 250
TOLERANCE = 1e-9  # m and rad
# A folded transport pose of the arm (raw Kinova angles, deg): upper arm leaning back,
# forearm folded over it, hand above the panel. Its closest pairs: the open fingers 2 and
# 3 and the panel, 1.25 cm apart; the forearm and the second wrist link, 2.7 cm.
FOLDED_DEG = (0.0, 240.0, 0.0, 60.0, 0.0, 240.0, 0.0)
# The arm leaning further back: the wrist and hand go through the panel.
INTO_PANEL_DEG = (0.0, 270.0, 0.0, 70.0, 0.0, 250.0, 0.0)
ARM_JOINTS = [f"arm_joint_{i}" for i in range(1, 8)]


@pytest.fixture(scope="module")
def params():
    return load_robot_parameters()


@pytest.fixture(scope="module")
def vineyard():
    return world.load_vineyard()


@pytest.fixture(scope="module")
def robot():
    """The committed robot by URL, strict parsing, a PlanarJoint (x1, y1, phi1) to the world."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    parser = description.make_parser(plant)
    parser.SetStrictParsing()
    (instance,) = parser.AddModels(url=description.ROBOT_SDF_URL)
    plant.AddJoint(PlanarJoint(description.PLANAR_JOINT_NAME, plant.world_frame(),
                               plant.GetFrameByName("front_module", instance), [0.0, 0.0, 0.0]))
    plant.Finalize()
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    return plant, scene_graph, instance, diagram, root


def random_q(params, count, seed):
    """(count, 12) q within every limit; continuous arm joints over two turns either way."""
    rng = np.random.default_rng(seed)
    lower, upper = params.arm.position_limits_rad()
    lower = np.where(np.isfinite(lower), lower, -2.0 * math.tau)
    upper = np.where(np.isfinite(upper), upper, 2.0 * math.tau)
    delta_limit = params.base.articulation_limit
    gamma_lower, gamma_upper = params.pitch.limits
    return np.column_stack([
        rng.uniform(-10.0, 10.0, count), rng.uniform(-10.0, 10.0, count),
        rng.uniform(-math.tau, math.tau, count),
        rng.uniform(-delta_limit, delta_limit, count), rng.uniform(gamma_lower, gamma_upper, count),
        rng.uniform(lower, upper, size=(count, 7)),
    ])


def rotation_angle(R_a, R_b):
    """Angle of R_a^T R_b, accurate for small angles (|R_a - R_b|_F = 2 sqrt 2 sin(theta/2))."""
    return 2.0 * math.asin(min(1.0, np.linalg.norm(R_a - R_b) / (2.0 * math.sqrt(2.0))))


def set_q(plant, context, q, wheel_angles):
    """Plant positions for q (12) with the wheels at ``wheel_angles`` (8), the fingers open."""
    positions, _ = description.coordinate_indices(plant, plant.GetModelInstanceByName("agriq"))
    x = np.zeros(plant.num_positions())
    x[positions] = q
    for name, angle in zip(description.WHEEL_NAMES, wheel_angles):
        x[plant.GetJointByName(description.wheel_joint_name(name)).position_start()] = angle
    plant.SetPositions(context, x)


# ----------------------------------------------------------------------------------
# (a) never stale

def test_committed_robot_sdf_is_generated_from_the_parameter_file(params):
    assert description.robot_sdf_path().read_text() == description.robot_sdf(params), (
        "models/agriq.sdf is stale: run `python -m agriq_drake.description`")


def test_committed_vineyard_sdf_is_generated_from_its_parameter_file(vineyard):
    assert world.vineyard_sdf_path().read_text() == world.vineyard_sdf(vineyard), (
        "models/vineyard_row.sdf is stale: run `python -m agriq_drake.world`")


def test_description_and_world_clis_check(tmp_path, params, vineyard):
    robot_out, world_out = tmp_path / "agriq.sdf", tmp_path / "world.sdf"
    assert description.main(["--robot-output", str(robot_out)]) == 0
    assert robot_out.read_text() == description.robot_sdf(params)
    assert description.main(["--robot-output", str(robot_out), "--check"]) == 0
    assert world.main(["--output", str(world_out)]) == 0
    assert world_out.read_text() == world.vineyard_sdf(vineyard)
    assert world.main(["--output", str(world_out), "--check"]) == 0
    robot_out.write_text("stale")
    world_out.write_text("stale")
    assert description.main(["--robot-output", str(robot_out), "--check"]) == 1
    assert world.main(["--output", str(world_out), "--check"]) == 1
    # With no output option, --check covers both committed models.
    assert description.main(["--check"]) == 0
    assert world.main(["--check"]) == 0


# ----------------------------------------------------------------------------------
# (b) the plant's kinematics are whole_body's

def test_names_joints_and_actuators(robot, params):
    plant, _, instance, _, _ = robot
    assert plant.GetModelInstanceName(instance) == "agriq"
    for name in ("front_module", "back_module", "panel", "arm_base", "end_effector", "dh_frame_0"):
        assert plant.HasFrameNamed(name, instance), name
    assert plant.GetFrameByName("end_effector", instance).body().name() == "link_7"
    assert plant.GetFrameByName("arm_base", instance).body().name() == "base_link"
    assert len(description.WHEEL_NAMES) == 8
    assert set(description.WHEEL_NAMES) == {f"{m}_{s}_{k}" for m in ("front", "back")
                                            for s in ("left", "right") for k in (1, 2)}
    # 3 (planar) + delta + gamma + 7 arm + 3 fingers + 8 wheels; v = qdot everywhere.
    assert plant.num_positions() == plant.num_velocities() == 23
    articulation = plant.GetJointByName("articulation", instance)
    pitch = plant.GetJointByName("pitch", instance)
    assert isinstance(articulation, RevoluteJoint) and isinstance(pitch, RevoluteJoint)
    np.testing.assert_array_equal(articulation.revolute_axis(), [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(pitch.revolute_axis(), [0.0, 1.0, 0.0])
    assert articulation.parent_body().name() == "front_module"
    assert articulation.child_body().name() == "back_module"
    assert (pitch.parent_body().name(), pitch.child_body().name()) == ("back_module", "panel")
    for wheel in description.WHEEL_NAMES:
        joint = plant.GetJointByName(description.wheel_joint_name(wheel), instance)
        assert isinstance(joint, RevoluteJoint)
        np.testing.assert_array_equal(joint.revolute_axis(), [0.0, 1.0, 0.0])
        assert joint.parent_body().name() == ("front_module" if wheel.startswith("front") else "back_module")
        assert joint.child_body().name() == wheel
    actuated = sorted(plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices())
    drives = [description.wheel_joint_name(w) for w in description.wheel_names("front")]
    expected = sorted(["pitch", *ARM_JOINTS, *description.FINGER_JOINT_NAMES, *drives])
    assert actuated == expected  # articulation and back wheels passive


def test_end_effector_pose_and_jacobian_equal_whole_body(robot, params):
    plant, _, instance, diagram, root = robot
    context = plant.GetMyMutableContextFromRoot(root)
    kinematics = default_kinematics()
    positions, velocities = description.coordinate_indices(plant, instance)
    assert sorted(positions) == sorted(velocities)  # nq = nv and the same layout here
    world_frame = plant.world_frame()
    end_effector = plant.GetFrameByName("end_effector", instance)
    qs = random_q(params, SAMPLES, seed=20220321)
    wheels = np.random.default_rng(3).uniform(-20.0, 20.0, size=(SAMPLES, 8))  # must not matter
    X_expected = kinematics.X_OE(qs)
    J_expected = kinematics.jacobian(qs)
    worst = dict(p=0.0, R=0.0, J=0.0, N=0.0)
    for q, w, X_e, J_e in zip(qs, wheels, X_expected, J_expected):
        set_q(plant, context, q, w)
        X = plant.CalcRelativeTransform(context, world_frame, end_effector).GetAsMatrix4()
        worst["p"] = max(worst["p"], float(np.linalg.norm(X[:3, 3] - X_e[:3, 3])))
        worst["R"] = max(worst["R"], rotation_angle(X[:3, :3], X_e[:3, :3]))
        # Drake's rows are [angular; translational]: reorder to [linear; angular].
        J_v = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, end_effector,
                                                [0.0, 0.0, 0.0], world_frame, world_frame)
        J_q = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kQDot, end_effector,
                                                [0.0, 0.0, 0.0], world_frame, world_frame)
        for J, columns in ((J_v, velocities), (J_q, positions)):
            J = np.vstack([J[3:], J[:3]])
            worst["J"] = max(worst["J"], float(np.abs(J[:, columns] - J_e).max()))
            others = np.setdiff1d(np.arange(J.shape[1]), columns)  # the wheels
            assert np.all(J[:, others] == 0.0)
        # v = qdot for these coordinates (so kV and kQDot agree).
        N = np.zeros((plant.num_positions(), plant.num_velocities()))
        for k in range(plant.num_velocities()):
            e = np.zeros(plant.num_velocities())
            e[k] = 1.0
            N[:, k] = plant.MapVelocityToQDot(context, e)
        worst["N"] = max(worst["N"], float(np.abs(N - np.eye(len(N))).max()))
    assert worst["p"] < TOLERANCE, f"worst position error {worst['p']:.3g} m"
    assert worst["R"] < TOLERANCE, f"worst orientation error {worst['R']:.3g} rad"
    assert worst["J"] < TOLERANCE, f"worst Jacobian error {worst['J']:.3g}"
    assert worst["N"] == 0.0


# ----------------------------------------------------------------------------------
# (c) every intermediate frame

def test_frames_equal_the_kinematic_chain(robot, params):
    plant, _, instance, _, root = robot
    context = plant.GetMyMutableContextFromRoot(root)
    k = default_kinematics()
    frames = {name: plant.GetFrameByName(name, instance)
              for name in ("front_module", "back_module", "panel", "arm_base")}
    T_R_panel = np.eye(4)
    T_R_panel[:3, 3] = -np.asarray(params.mount.offset)  # {R} is the panel frame moved by the offset
    wheels = np.random.default_rng(5).uniform(-20.0, 20.0, size=(60, 8))
    for q, w in zip(random_q(params, 60, seed=11), wheels):
        set_q(plant, context, q, w)
        X_OF = k.X_OF(q[0], q[1], q[2])
        X_OB = X_OF @ k.X_FB(q[3])
        expected = {"front_module": X_OF, "back_module": X_OB,
                    "panel": X_OB @ k.X_BR(q[4]) @ T_R_panel, "arm_base": k.X_OR(q[:5])}
        np.testing.assert_allclose(X_OB, X_OF @ k.X_FR(q[3], q[4]) @ np.linalg.inv(k.X_BR(q[4])), atol=1e-12)
        for name, frame in frames.items():
            X = plant.CalcRelativeTransform(context, plant.world_frame(), frame).GetAsMatrix4()
            np.testing.assert_allclose(X, expected[name], rtol=0, atol=TOLERANCE, err_msg=name)
        # Each wheel's centre is a wheel radius above the ground, about its module's axle.
        for wheel in description.WHEEL_NAMES:
            module = "front_module" if wheel.startswith("front") else "back_module"
            X_MW = plant.CalcRelativeTransform(context, frames[module], plant.GetFrameByName(wheel, instance))
            side = 1.0 if "_left_" in wheel else -1.0
            ahead = 1.0 if wheel.endswith("_1") else -1.0
            np.testing.assert_allclose(X_MW.translation(), [ahead * params.body.wheel_spacing / 2,
                                                            side * params.base.track_width / 2,
                                                            params.base.wheel_radius], atol=1e-12)


# ----------------------------------------------------------------------------------
# (d) limits

def test_joint_limits_equal_the_parameter_file(robot, params):
    plant, _, instance, _, _ = robot
    articulation = plant.GetJointByName("articulation", instance)
    assert articulation.position_lower_limits()[0] == -params.base.articulation_limit
    assert articulation.position_upper_limits()[0] == params.base.articulation_limit
    assert articulation.position_upper_limits()[0] == math.radians(params.base.articulation_limit_deg)
    pitch = plant.GetJointByName("pitch", instance)
    assert (pitch.position_lower_limits()[0], pitch.position_upper_limits()[0]) == params.pitch.limits
    assert pitch.velocity_upper_limits()[0] == params.pitch.rate_limit
    assert pitch.velocity_lower_limits()[0] == -params.pitch.rate_limit
    lower, upper = params.arm.position_limits_rad()
    speeds = params.arm.speed_limits_rad_per_s()
    for name, lo, hi, speed in zip(ARM_JOINTS, lower, upper, speeds):
        joint = plant.GetJointByName(name, instance)
        assert (joint.position_lower_limits()[0], joint.position_upper_limits()[0]) == (lo, hi), name
        assert joint.velocity_upper_limits()[0] == speed, name
    for wheel in description.WHEEL_NAMES:
        joint = plant.GetJointByName(description.wheel_joint_name(wheel), instance)
        assert np.isinf(joint.position_lower_limits()[0]) and np.isinf(joint.position_upper_limits()[0])
        speed = params.base.wheel_speed_limit if wheel.startswith("front") else math.inf
        assert joint.velocity_upper_limits()[0] == speed


def test_masses_are_the_parameter_files(robot, params):
    plant, _, instance, _, _ = robot
    body = params.body
    for name in ("front_module", "back_module"):
        assert plant.GetBodyByName(name, instance).default_mass() == body.module_mass
    assert plant.GetBodyByName("panel", instance).default_mass() == body.panel_mass
    for wheel in description.WHEEL_NAMES:
        assert plant.GetBodyByName(wheel, instance).default_mass() == body.wheel_mass
    rover = 2 * body.module_mass + 8 * body.wheel_mass + body.panel_mass
    arm = sum(description.DEFAULT_SHAPES.masses) + 3 * description.DEFAULT_SHAPES.finger_mass
    total = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(instance))
    assert total == pytest.approx(rover + arm, rel=1e-12)
    for b in plant.GetBodyIndices(instance):
        assert plant.get_body(b).default_rotational_inertia().CouldBePhysicallyValid()


def test_generator_follows_the_parameters(params):
    """A changed module distance and pitch limit reach the generated model."""
    text = description.models_directory().joinpath("agriq_parameters.yaml").read_text()
    assert "module_distance: 0.90" in text and "upper_deg: 33.0" in text
    changed = load_robot_parameters(data=text.replace("module_distance: 0.90", "module_distance: 0.85")
                                    .replace("upper_deg: 33.0", "upper_deg: 25.0"))
    plant = MultibodyPlant(time_step=0.0)
    parser = description.make_parser(plant)
    parser.SetStrictParsing()
    (instance,) = parser.AddModelsFromString(description.robot_sdf(changed), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("front_module", instance))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_FB = plant.CalcRelativeTransform(context, plant.GetFrameByName("front_module"),
                                       plant.GetFrameByName("back_module"))
    np.testing.assert_allclose(X_FB.translation(), [-0.85, 0.0, 0.0], atol=1e-15)
    assert plant.GetJointByName("pitch").position_upper_limits()[0] == math.radians(25.0)


# ----------------------------------------------------------------------------------
# (e) the world

def test_world_and_robot_load_together_and_targets_are_where_the_file_says(vineyard):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.001)
    world_instance = world.add_vineyard(plant)  # strict parsing: a parser warning would be an error
    description.add_robot(plant)  # strict too
    plant.Finalize()
    assert plant.GetModelInstanceName(world_instance) == "vineyard_row"
    assert plant.num_positions() == 23  # the bunches welded where they hang: the world has no coordinates
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    context = plant.GetMyMutableContextFromRoot(root)
    for target in vineyard.grapes.targets:
        frame = plant.GetFrameByName(target.name, world_instance)
        X = plant.CalcRelativeTransform(context, plant.world_frame(), frame)
        np.testing.assert_allclose(X.translation(), target.position, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(X.rotation().matrix(), np.eye(3))
    names = [t.name for t in vineyard.grapes.targets]
    assert len(names) == 6 and names == [f"grape_{k}" for k in range(6)]
    assert all(0.6 <= t.position[2] <= 1.0 for t in vineyard.grapes.targets[:5])  # the fruit zone
    assert vineyard.grapes.targets[5].position[2] > 1.2  # the one out of reach
    # The robot on its path (along j_O), arm folded, hand open: it touches nothing but the ground.
    q = np.zeros(12)
    q[2] = math.pi / 2
    q[5:] = np.radians(FOLDED_DEG)
    set_q(plant, context, q, np.zeros(8))
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(root))
    inspector = scene_graph.model_inspector()
    ground = plant.GetBodyByName("ground", world_instance)
    for pair in query.ComputePointPairPenetration():
        bodies = {plant.GetBodyFromFrameId(inspector.GetFrameId(g)).name() for g in (pair.id_A, pair.id_B)}
        assert "ground" in bodies and bodies - {"ground"} <= set(description.WHEEL_NAMES), bodies
        assert pair.depth < 1e-9
    assert ground.index() in [b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())]


def test_free_bunches_are_bodies_with_mass_and_collision_at_their_targets(vineyard):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.002)
    instance = world.add_vineyard(plant, bunches="free")
    plant.Finalize()
    grapes = vineyard.grapes
    assert plant.num_positions() == 7 * len(grapes.targets)  # a quaternion and a position each
    bodies = world.bunch_bodies(plant, instance)
    assert [b.name() for b in bodies] == [t.name for t in grapes.targets]
    context = plant.CreateDefaultContext()
    inspector = scene_graph.model_inspector()
    for body, target in zip(bodies, grapes.targets):
        assert body.is_floating_base_body() and body.default_mass() == grapes.mass
        np.testing.assert_allclose(body.EvalPoseInWorld(context).translation(), target.position, atol=1e-15)
        (g,) = inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body.index()), Role.kProximity)
        assert inspector.GetShape(g).radius() == grapes.radius
        friction = inspector.GetProximityProperties(g).GetProperty("material", "coulomb_friction")
        assert friction.dynamic_friction() == grapes.friction
        assert world.stem_hang_point(grapes, target)[2] == pytest.approx(
            target.position[2] + grapes.radius + grapes.stem.length)
    welded = {b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())}
    assert plant.GetBodyByName("ground", instance).index() in welded
    assert plant.GetBodyByName("row", instance).index() in welded
    with pytest.raises(ValueError, match=r"bunches: expected one of \('welded', 'free'\), received 'loose'"):
        world.add_vineyard(MultibodyPlant(time_step=0.0), bunches="loose")


@pytest.mark.parametrize("old, new, message", [
    ("  post_spacing: 5.0", "", r"vineyard\.row: missing key 'post_spacing'"),
    ("  radius: 0.06", "  raduis: 0.06", r"vineyard\.grapes: unknown key 'raduis' \(did you mean 'radius'\?\)"),
    ("      position: [0.55, -0.40, 0.85]\n", "", r"vineyard\.grapes\.targets\[1\]: missing key 'position'"),
    ("name: grape_1", "name: grape_0", r"targets\[1\]\.name: 'grape_0' is used twice"),
    ("[0.50, -1.60, 0.70]", "[0.50, -1.60, 0.03]", r"must be above the ground"),
    ("wire_height: 1.0", "wire_height: 2.0", r"wire_height"),
    ("  mass: 0.2\n", "", r"vineyard\.grapes: missing key 'mass'"),
    ("  mass: 0.2\n", "  mass: 0.0\n", r"vineyard\.grapes\.mass: expected a finite number > 0, received 0\.0"),
    ("    break_tension: 7.0\n", "", r"vineyard\.grapes\.stem: missing key 'break_tension'"),
    ("    break_tension: 7.0\n", "    break_tension: 1.5\n",
     r"vineyard\.grapes\.stem\.break_tension: expected more than the bunch's weight \(1\.962 N\), received 1\.5"),
    ("    stiffness: 1000.0\n", "    stiffness: 40.0\n",
     r"vineyard\.grapes\.stem\.stiffness: expected the bunch's weight"),
])
def test_vineyard_loader_names_a_missing_or_misspelt_key_and_bad_values(old, new, message):
    text = world.default_vineyard_file().read_text()
    assert old in text  # the shipped file still has the line the case changes
    with pytest.raises(ParameterError, match=message):
        world.load_vineyard(data=text.replace(old, new, 1))


# ----------------------------------------------------------------------------------
# (f) self-collision

def _colliding_pairs(robot, q, wheel_angles=np.zeros(8)):
    plant, scene_graph, _, _, root = robot
    set_q(plant, plant.GetMyMutableContextFromRoot(root), q, wheel_angles)
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(root))
    inspector = scene_graph.model_inspector()
    pairs = set()
    for pair in query.ComputePointPairPenetration():
        pairs.add(tuple(sorted(plant.GetBodyFromFrameId(inspector.GetFrameId(g)).name()
                               for g in (pair.id_A, pair.id_B))))
    return pairs, query


def test_no_self_collision_at_the_nominal_pose_nor_at_the_base_joint_limits(robot, params):
    q = np.zeros(12)
    q[5:] = np.radians(FOLDED_DEG)
    pairs, query = _colliding_pairs(robot, q)
    assert pairs == set() and not query.HasCollisions()
    gamma_lower, gamma_upper = params.pitch.limits
    for delta in (-params.base.articulation_limit, params.base.articulation_limit):
        for gamma in (gamma_lower, gamma_upper):
            q[3], q[4] = delta, gamma
            assert _colliding_pairs(robot, q)[0] == set(), (delta, gamma)


def test_rover_bodies_are_filtered_but_the_arm_still_collides_with_the_rover(robot):
    plant, scene_graph, instance, _, _ = robot
    inspector = scene_graph.model_inspector()

    def geometry(body_name, suffix):
        frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(body_name, instance).index())
        (g,) = [g for g in inspector.GetGeometries(frame) if inspector.GetName(g).endswith(suffix)]
        return g

    rover = [geometry(name, "body_collision") for name in ("front_module", "back_module")]
    rover += [geometry("panel", "panel_collision"), geometry("base_link", "base_collision")]
    rover += [geometry(w, "tyre_collision") for w in description.WHEEL_NAMES]
    for a in range(len(rover)):
        for b in range(a + 1, len(rover)):
            assert inspector.CollisionFiltered(rover[a], rover[b])
    palm = geometry("link_7", "palm_collision")
    for g in rover[:3] + rover[4:]:  # all but the arm's own base link
        assert not inspector.CollisionFiltered(palm, g)
    q = np.zeros(12)
    q[5:] = np.radians(INTO_PANEL_DEG)
    pairs, _ = _colliding_pairs(robot, q)
    assert ("link_5", "panel") in pairs or ("link_6", "panel") in pairs, pairs


def test_the_container_is_an_open_box_on_the_panel_walled_into_its_cells(robot, params):
    """A floor, four walls and the walls between the cells inside the container's outer
    size; each cell empty from the floor to the top; nothing over the opening."""
    plant, scene_graph, instance, _, _ = robot
    inspector = scene_graph.model_inspector()
    frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName("panel", instance).index())
    boxes = {}
    for g in inspector.GetGeometries(frame, Role.kProximity):
        name = inspector.GetName(g).split("::")[-1].removesuffix("_collision")
        if name.startswith("container"):
            X = inspector.GetPoseInFrame(g)
            np.testing.assert_array_equal(X.rotation().matrix(), np.eye(3))
            size = np.array([inspector.GetShape(g).width(), inspector.GetShape(g).depth(),
                             inspector.GetShape(g).height()])
            boxes[name] = (X.translation() - 0.5 * size, X.translation() + 0.5 * size)
    c, wall = params.container, description.DEFAULT_BASE_SHAPES.container_wall
    n_i, n_j = c.cells
    dividers = {f"container_divider_i{k}" for k in range(1, n_i)} | {f"container_divider_j{k}" for k in range(1, n_j)}
    walls = {"container_wall_front", "container_wall_back", "container_wall_left", "container_wall_right"}
    assert set(boxes) == {"container_floor"} | walls | dividers and len(dividers) == n_i + n_j - 2
    outer_low = np.array(c.position) - [0.5 * c.size[0], 0.5 * c.size[1], 0.0]
    outer_high = np.array(c.position) + [0.5 * c.size[0], 0.5 * c.size[1], c.size[2]]
    for low, high in boxes.values():  # every part within the outer box
        assert np.all(low >= outer_low - 1e-12) and np.all(high <= outer_high + 1e-12)
    floor_low, floor_high = boxes["container_floor"]
    np.testing.assert_allclose(floor_low, outer_low, atol=1e-12)
    np.testing.assert_allclose(floor_high, [outer_high[0], outer_high[1], outer_low[2] + wall], atol=1e-12)
    # Each cell's inside, from the floor to the top, between its walls, is empty: a bunch fits.
    width = (outer_high - outer_low)[:2] / [n_i, n_j]
    for i in range(n_i):
        for j in range(n_j):
            # The outer walls are ``wall`` thick inside the outer size, a divider half each side.
            cell_low = outer_low + [i * width[0] + (wall if i == 0 else wall / 2),
                                    j * width[1] + (wall if j == 0 else wall / 2), wall]
            cell_high = np.append(outer_low[:2] + [(i + 1) * width[0] - (wall if i == n_i - 1 else wall / 2),
                                                   (j + 1) * width[1] - (wall if j == n_j - 1 else wall / 2)],
                                  outer_high[2])
            for name, (low, high) in boxes.items():
                overlap = np.minimum(high, cell_high) - np.maximum(low, cell_low)
                assert np.any(overlap <= 1e-12), (name, i, j)
            assert np.all(cell_high[:2] - cell_low[:2] > 2 * 0.06 + 0.04)  # a 12 cm bunch, 2 cm to spare a side
    for name in walls | dividers:
        assert boxes[name][1][2] == pytest.approx(outer_high[2], abs=1e-12)  # full height
