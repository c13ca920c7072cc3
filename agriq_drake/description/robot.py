"""The whole Agri.Q in SDFormat: :func:`robot_sdf` writes ``models/agriq.sdf``.

The whole robot ``agriq`` (the frames of :mod:`agriq_drake.kinematics.whole_body`)
-------------------------------------------------------------------------------
- Link ``front_module``: its frame is {F}, origin at the articulation joint on the
  ground plane (z = 0), i forward, z up; the module's box is offset upward by
  ``body.module_bottom_height``. The front module is the model's canonical link and
  is left FREE: the file has no joint to the world. :func:`add_robot` adds a
  PlanarJoint (x1, y1, phi1) by default, or a weld; a bare ``Parser`` leaves Drake to
  give it a floating joint.
- Link ``back_module``: frame {B}, on the ground, b = ``base.module_distance``
  behind {F} along -i_B. Joint ``articulation`` (revolute, passive: effort 0, so no
  actuator) at the origin of {F}, axis -z, so its position is delta = phi1 - phi2
  and ``X_FB(delta)`` of the kinematic model; limits +-``base.articulation_limit``.
- Link ``panel``: frame at the hinge p_BH in {B}, axes parallel to {B}'s at gamma = 0.
  Joint ``pitch`` (revolute, actuated: the panel motor) about +y, position gamma,
  limits ``pitch.limits``, velocity limit ``pitch.rate_limit``. The panel box
  (``body.panel_size``) has its lower face on the hinge; the sample container
  (``container``: an open box of outer size ``container.size``, a floor and four walls
  ``BaseBodyShapes.container_wall`` thick and walls between its ``container.cells``,
  visual and collision) stands on its top face, so a sample dropped into a cell from
  above lands inside and stays there when the panel pitches.
- The arm exactly as in ``jaco2_arm.sdf`` (same link, joint and frame names and the
  same XML, from the same generator), its ``base_link`` welded to the panel (fixed
  joint ``arm_mount``) at ``mount.offset``: frame ``arm_base`` = {R}, frame
  ``end_effector`` = {E}.
- Eight wheels, links ``<module>_<side>_<k>`` (module front/back, side left/right,
  k = 1 the wheel ahead of the module's frame origin, 2 the one behind), each on a
  ``continuous`` joint ``<wheel>_joint`` about the module's lateral axis +j (positive
  = rolling forward). The two wheels of a side sit at +-``body.wheel_spacing``/2
  along i from the module's frame origin, i.e. about the virtual axle of the
  kinematic model (the front module's instantaneous centre of rotation lies on j_F
  through the origin of {F}, the back module's on j_B through {B}), at
  +-``base.track_width``/2 along j (left = +j) and ``base.wheel_radius`` above the
  ground; cylinders ``body.wheel_width`` wide. The four front wheel joints are
  actuated (the drive; on the robot each side's two wheels share a motor) with the
  velocity limit ``base.wheel_speed_limit``; the four back ones are passive (effort
  0). No rockers: the model is for flat ground, every wheel is on its module.
- Geometry is primitive only (boxes, cylinders, capsules), the same for visual and
  collision. Masses are the parameter file's (``body``, estimated); inertias are
  those of the uniform solid primitives. Two shape-only extras (a support block
  under the hinge and the arm's riser from the panel's top face to {R}) are massless
  (:class:`BaseBodyShapes`).
- Self-collision: the collision filter group ``rover`` holds both modules, the eight
  wheels, the panel and the arm's base link, and ignores itself, so none of these
  collide with each other: with b = 0.70 m and the wheels about the virtual axles,
  the front module's rear wheels overlap the back module's front wheels, the module
  boxes meet when turning, and the hinge model swings the panel through the boxes at
  large gamma. Drake filters the arm's adjacent links itself; the arm's links still
  collide with the rover and with the world.
"""

import dataclasses
import math

from agriq_drake.description.arm import DEFAULT_SHAPES, ArmBodyShapes, arm_xml, check_arm_joint_names
from agriq_drake.description.names import (ARM_BASE_LINK, ARM_MOUNT_JOINT, ARTICULATION_JOINT, BACK_MODULE,
                                           FRONT_MODULE, PANEL, PITCH_JOINT, ROBOT_MODEL_NAME,
                                           ROVER_COLLISION_GROUP, SDF_VERSION, WHEEL_NAMES, wheel_joint_name,
                                           wheel_names)
from agriq_drake.description.sdf import (approx, box, box_inertia, cylinder, exact, inertial_xml, pose_exact,
                                         shape_xml)

@dataclasses.dataclass(frozen=True)
class BaseBodyShapes:
    """Shape-only numbers of the rover that the parameter file does not hold.

    The hinge support is a block on top of the back module under the pitch hinge,
    so the panel does not float in a viewer; the arm's riser is a cylinder of the
    arm base's radius from the panel's top face up to {R}. Neither enters the
    kinematics; both are massless extras of their link (its mass is the
    parameter file's, on its main box). [estimated]
    """

    hinge_support_length: float = 0.08  # m, along i_B [estimated]
    container_wall: float = 0.006       # m, thickness of the container's floor and walls [estimated]


DEFAULT_BASE_SHAPES = BaseBodyShapes()

_ROVER_COLOURS = {"module": "0.85 0.55 0.15 1", "wheel": "0.08 0.08 0.08 1",
                  "panel": "0.10 0.18 0.40 1", "support": "0.55 0.55 0.58 1",
                  "container": "0.15 0.45 0.20 1"}



def _module_xml(module, params, shapes):
    """Link of a module; its frame is {F} or {B} (on the ground, at the virtual axle)."""
    body, base = params.body, params.base
    name = FRONT_MODULE if module == "front" else BACK_MODULE
    size = (body.module_length, body.module_width, body.module_height)
    centre = (0.0, 0.0, body.module_bottom_height + 0.5 * body.module_height)
    lines = [f'    <link name="{name}">']
    if module == "front":
        lines += ["      <!-- {F}: origin at the articulation joint, on the ground plane. -->",
                  f'      {pose_exact((0, 0, 0), (0, 0, 0), "__model__")}']
    else:
        lines += ["      <!-- {B} at delta = 0: b behind {F} along -i_F, on the ground plane. -->",
                  f"      {pose_exact((-base.module_distance, 0, 0), (0, 0, 0), FRONT_MODULE)}"]
    lines += inertial_xml(body.module_mass, centre, box_inertia(body.module_mass, size),
                           "mass [estimated]; inertia of the body box, a uniform solid")
    lines += shape_xml("body", centre, (0, 0, 0), box(size), _ROVER_COLOURS["module"])
    if module == "back":
        top = body.module_bottom_height + body.module_height
        hinge = params.pitch.hinge_position
        gap = hinge[2] - top
        if gap > 0.0:
            support = (shapes.hinge_support_length, body.module_width, gap)
            lines += ["      <!-- Support under the pitch hinge (shape only, massless). -->"]
            lines += shape_xml("hinge_support", (hinge[0], hinge[1], top + 0.5 * gap), (0, 0, 0),
                                box(support), _ROVER_COLOURS["support"])
    lines.append("    </link>")
    return lines


def _wheel_xml(wheel, module_link, x, y, params, actuated):
    """A wheel link (frame at its centre, axes parallel to the module's) and its joint."""
    body, base = params.body, params.base
    radius = base.wheel_radius
    transverse = body.wheel_mass * (3.0 * radius * radius + body.wheel_width ** 2) / 12.0
    axial = 0.5 * body.wheel_mass * radius * radius
    lines = [
        f'    <link name="{wheel}">',
        f"      {pose_exact((x, y, radius), (0, 0, 0), module_link)}",
    ]
    lines += inertial_xml(body.wheel_mass, (0, 0, 0), (transverse, axial, transverse),
                           f"mass [estimated]; solid cylinder r = {approx(radius)} m, "
                           f"w = {approx(body.wheel_width)} m about y")
    # SDFormat cylinders run along z: turn by pi/2 about x to lie along y.
    lines += shape_xml("tyre", (0, 0, 0), (math.pi / 2, 0, 0), cylinder(radius, body.wheel_width),
                        _ROVER_COLOURS["wheel"])
    lines.append("    </link>")
    if actuated:
        note = "driven (each side's two wheels share one motor on the robot)"
        limit = f"<velocity>{exact(base.wheel_speed_limit)}</velocity>"
    else:
        note = "passive (effort 0: no actuator)"
        limit = "<effort>0</effort>"
    lines += [
        f"    <!-- Rolls about the module's lateral axis; positive = forward along +i; {note}. -->",
        f'    <joint name="{wheel_joint_name(wheel)}" type="continuous">',
        f"      <parent>{module_link}</parent>",
        f"      <child>{wheel}</child>",
        f"      {pose_exact((0, 0, 0), (0, 0, 0), wheel)}",
        "      <axis>",
        "        <xyz>0 1 0</xyz>",
        f"        <limit>{limit}</limit>",
        "      </axis>",
        "    </joint>",
    ]
    return lines


def _wheels_xml(module, params):
    module_link = FRONT_MODULE if module == "front" else BACK_MODULE
    half_spacing = 0.5 * params.body.wheel_spacing
    half_track = 0.5 * params.base.track_width
    lines = []
    for wheel in wheel_names(module):
        side, k = wheel.split("_")[1:]
        x = half_spacing if k == "1" else -half_spacing
        y = half_track if side == "left" else -half_track
        lines += _wheel_xml(wheel, module_link, x, y, params, actuated=(module == "front"))
    return lines


def _panel_xml(params, arm_shapes, base_shapes):
    body, pitch, mount = params.body, params.pitch, params.mount
    size = tuple(body.panel_size)
    centre = (0.0, 0.0, 0.5 * size[2])
    lines = [
        f'    <link name="{PANEL}">',
        "      <!-- The panel frame: at the hinge p_BH, axes parallel to {B}'s at gamma = 0. -->",
        f"      {pose_exact(pitch.hinge_position, (0, 0, 0), BACK_MODULE)}",
    ]
    lines += inertial_xml(body.panel_mass, centre, box_inertia(body.panel_mass, size),
                           "mass [estimated]; inertia of the panel box, a uniform solid")
    lines += shape_xml("panel", centre, (0, 0, 0), box(size), _ROVER_COLOURS["panel"])
    riser = mount.offset[2] - size[2]
    if riser > 0.0:
        lines += ["      <!-- The arm's riser, from the panel's top face to {R} (shape only, massless). -->"]
        lines += shape_xml("riser", (mount.offset[0], mount.offset[1], size[2] + 0.5 * riser), (0, 0, 0),
                            cylinder(arm_shapes.base_radius, riser), _ROVER_COLOURS["support"])
    lines += _container_xml(params.container, base_shapes.container_wall)
    lines.append("    </link>")
    return lines


def _container_xml(container, wall):
    """The sample container: an open box (floor and four walls, shape only, massless) whose
    bottom face is centred at ``container.position`` in the panel frame, divided into
    ``container.cells`` by walls as high as its own, so that a sample stays in its cell
    when the panel pitches."""
    (x, y, z), (sx, sy, sz) = container.position, container.size
    if not 2.0 * wall < min(sx, sy) or not wall < sz:
        raise ValueError(f"container.size: expected more than twice the wall ({wall!r} m) across and more than "
                         f"the wall high, received {list(container.size)!r}")
    parts = [("floor", (x, y, z + 0.5 * wall), (sx, sy, wall))]
    height, centre = sz - wall, z + wall + 0.5 * (sz - wall)
    parts += [("wall_front", (x + 0.5 * (sx - wall), y, centre), (wall, sy, height)),
              ("wall_back", (x - 0.5 * (sx - wall), y, centre), (wall, sy, height)),
              ("wall_left", (x, y + 0.5 * (sy - wall), centre), (sx - 2.0 * wall, wall, height)),
              ("wall_right", (x, y - 0.5 * (sy - wall), centre), (sx - 2.0 * wall, wall, height))]
    n_i, n_j = container.cells
    parts += [(f"divider_i{k}", (x - 0.5 * sx + k * sx / n_i, y, centre), (wall, sy - 2.0 * wall, height))
              for k in range(1, n_i)]
    parts += [(f"divider_j{k}", (x, y - 0.5 * sy + k * sy / n_j, centre), (sx - 2.0 * wall, wall, height))
              for k in range(1, n_j)]
    lines = ["      <!-- The sample container on the panel: an open box, a floor, four walls and the walls",
             "           between its cells (the arm must stay clear of it; a sample released above a cell",
             "           falls in). -->"]
    for name, centre_xyz, size in parts:
        lines += shape_xml(f"container_{name}", centre_xyz, (0, 0, 0), box(size), _ROVER_COLOURS["container"])
    return lines


def _rover_joints_xml(params):
    base, pitch = params.base, params.pitch
    limit = base.articulation_limit
    lower, upper = pitch.limits
    return [
        "    <!-- delta = phi1 - phi2: {B} is {F} turned by -delta about k, so the axis is -z and",
        f"         the joint position is delta. Passive (effort 0: no actuator); |delta| <= "
        f"{base.articulation_limit_deg:g} deg. -->",
        f'    <joint name="{ARTICULATION_JOINT}" type="revolute">',
        f"      <parent>{FRONT_MODULE}</parent>",
        f"      <child>{BACK_MODULE}</child>",
        f"      {pose_exact((0, 0, 0), (0, 0, 0), FRONT_MODULE)}",
        "      <axis>",
        "        <xyz>0 0 -1</xyz>",
        f"        <limit><lower>{exact(-limit)}</lower><upper>{exact(limit)}</upper>"
        "<effort>0</effort></limit>",
        "      </axis>",
        "    </joint>",
        "    <!-- gamma: the panel turns about +j_B through the hinge (positive takes i_B towards",
        f"         -k_B); limits [{pitch.lower_deg:g}, {pitch.upper_deg:g}] deg, "
        f"{pitch.rate_limit:g} rad/s; actuated (the panel motor). -->",
        f'    <joint name="{PITCH_JOINT}" type="revolute">',
        f"      <parent>{BACK_MODULE}</parent>",
        f"      <child>{PANEL}</child>",
        f"      {pose_exact((0, 0, 0), (0, 0, 0), PANEL)}",
        "      <axis>",
        "        <xyz>0 1 0</xyz>",
        f"        <limit><lower>{exact(lower)}</lower><upper>{exact(upper)}</upper>"
        f"<velocity>{exact(pitch.rate_limit)}</velocity></limit>",
        "      </axis>",
        "    </joint>",
        "    <!-- The arm's base link welded to the panel at the mount offset. -->",
        f'    <joint name="{ARM_MOUNT_JOINT}" type="fixed">',
        f"      <parent>{PANEL}</parent>",
        f"      <child>{ARM_BASE_LINK}</child>",
        "    </joint>",
    ]


def robot_sdf(params, arm_shapes: ArmBodyShapes = DEFAULT_SHAPES,
              base_shapes: BaseBodyShapes = DEFAULT_BASE_SHAPES) -> str:
    """SDFormat text of the whole Agri.Q (model ``agriq``), see the module docstring.

    Parameters
    ----------
    params : RobotParameters
        The loaded parameter file (``load_robot_parameters()``).
    arm_shapes, base_shapes
        Shape-only numbers of the arm and the rover (defaults documented here).

    Returns
    -------
    str
        Deterministic for given parameters.
    """
    check_arm_joint_names(params.arm)
    rover_links = [FRONT_MODULE, BACK_MODULE, PANEL, ARM_BASE_LINK, *WHEEL_NAMES]
    lines = [
        '<?xml version="1.0"?>',
        "<!--",
        "  The Agri.Q mobile manipulator: articulated two-module 8-wheel rover, panel pitch",
        "  mechanism and Kinova Jaco2 (j2s7s300).",
        "  GENERATED by agriq_drake.description.robot_sdf from models/agriq_parameters.yaml;",
        "  do not edit: run `python -m agriq_drake.description` to regenerate.",
        "",
        "  Frames: front_module = {F} (origin at the articulation joint, on the ground),",
        "  back_module = {B}, panel (at the pitch hinge, turned by gamma), arm_base = {R},",
        "  end_effector = {E} (DH frame 7). Joints: articulation (delta), pitch (gamma),",
        "  arm_joint_1..7 (raw Kinova angles), <wheel>_joint for the eight wheels. The front",
        "  module is the free root: whoever loads the model adds its joint to the world.",
        "  Flat ground, no rockers: each wheel is on its module. Geometry is primitive;",
        "  the rover's masses and shapes are estimated (parameter file, body:).",
        "-->",
        f'<sdf xmlns:drake="http://drake.mit.edu" version="{SDF_VERSION}">',
        f'  <model name="{ROBOT_MODEL_NAME}" canonical_link="{FRONT_MODULE}">',
    ]
    lines += _module_xml("front", params, base_shapes)
    lines += _wheels_xml("front", params)
    lines += _module_xml("back", params, base_shapes)
    lines += _wheels_xml("back", params)
    lines += _panel_xml(params, arm_shapes, base_shapes)
    lines += _rover_joints_xml(params)
    lines.append("    <!-- The Jaco2, as in jaco2_arm.sdf; base_link = {R} at the mount offset on the panel. -->")
    lines += arm_xml(params, arm_shapes, base_pose=pose_exact(params.mount.offset, (0, 0, 0), PANEL))
    lines += [
        "    <!-- The rover's own bodies never collide with each other (the modules would jam",
        "         when turning; the panel's hinge model and the wheels overlap the boxes).",
        "         The arm's links still collide with the rover and with each other. -->",
        f'    <drake:collision_filter_group name="{ROVER_COLLISION_GROUP}">',
        *(f"      <drake:member>{link}</drake:member>" for link in rover_links),
        f"      <drake:ignored_collision_filter_group>{ROVER_COLLISION_GROUP}"
        "</drake:ignored_collision_filter_group>",
        "    </drake:collision_filter_group>",
        "  </model>",
        "</sdf>",
    ]
    return "\n".join(lines) + "\n"
