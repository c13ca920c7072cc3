"""Robot descriptions generated from the parameter file.

Two SDFormat files in ``models/``, both written from ``models/agriq_parameters.yaml``:

- :func:`arm_sdf` -> ``jaco2_arm.sdf``, the Kinova Jaco2 (j2s7s300) alone;
- :func:`robot_sdf` -> ``agriq.sdf``, the whole Agri.Q: both modules, eight wheels,
  the panel on its pitch hinge and the arm on the panel.

``python -m agriq_drake.description`` regenerates both (``--check`` only reports
whether one is stale); tests compare the committed files with the generators, so
they never drift apart. :func:`add_arm` and :func:`add_robot` load them into a
MultibodyPlant through ``package://agriq/...``.

Why SDFormat (not URDF)
-----------------------
- Named frames: ``<frame>`` gives {R} (``arm_base``), DH frame 0 and {E}
  (``end_effector``) names of their own, attached to links; URDF has links only.
- Poses relative to any frame (``relative_to``): each arm link is written as its DH
  transform A_i(0) in the previous DH frame, the back module as b behind {F}, the
  panel at the hinge p_BH in {B}, exactly as the kinematic model states them, and the
  parser composes them. In URDF every pose is relative to the parent joint.
- Joint axes in any direction with the joint position as the model's coordinate
  (``articulation`` about -z so that its position is delta).
- Drake's SDFormat parser is its most complete one (libsdformat itself): it checks
  the frame graph, supports ``<drake:collision_filter_group>`` for the rover's
  self-collision filter, ``continuous`` joints, effort 0 for a passive joint (no
  actuator), static models for the world (``agriq_drake.world``) and nested models
  or ``<include>`` should a later file compose these.

The arm model ``jaco2`` (docs/frames.md, "Names in the robot description")
----------------------------------------------------------------
- Model ``jaco2``; link ``base_link`` whose frame is the Kinova base frame {R},
  with the frame ``arm_base`` on it (identity), and the frame ``dh_frame_0`` = {R}
  turned by pi about x (``X_b0`` of the Kinova DH convention).
- Links ``link_1`` .. ``link_7`` whose frames ARE DH frames 1..7 at every q.
- Joints ``arm_joint_1`` .. ``arm_joint_7``, raw Kinova angles with no offset:
  joint i turns ``link_i`` about z of DH frame i-1, and at q_i = 0 puts it at
  ``A_i(0) = Tz(d_i) Tx(a_i) Rx(alpha_i)``. So ``X_{i-1,i}(q) = Rz(q_i) A_i(0)``,
  the standard DH transform. In SDFormat: the joint frame sits on the parent link
  frame (DH frame i-1), its axis is z, and the child link's pose is ``A_i(0)``
  relative to the parent link.
- Frame ``end_effector`` = DH frame 7, on ``link_7``.
- Continuous joints (no limits in the parameter file) are SDFormat ``continuous``
  joints, which Drake parses as a RevoluteJoint with infinite position limits;
  limited joints are ``revolute`` with their limits in radians. Every joint has a
  velocity limit from ``speed_limit_deg_per_s``. No effort limit is written (the
  parameter file holds none), so Drake gives each joint an actuator with an
  infinite effort limit.
- The base is not welded to the world here: whoever loads the arm welds
  ``base_link`` (to the world, or to the rover's mount in the full robot).

Every kinematic number comes from :class:`agriq_drake.params.Jaco2Parameters`
through :class:`agriq_drake.kinematics.jaco2.Jaco2Model` (its DH table ``d`` and
``alpha``), written with ``repr`` so it parses back to the same double. The
primitive geometry (capsules and cylinders on the joint axes) and the inertias are
ours; the sizes below are not kinematic parameters, only the shape of the bodies.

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
  (``container``: a solid box, visual and collision) stands on its top face.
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

import argparse
import dataclasses
import importlib.resources
import math
import sys
from pathlib import Path

import numpy as np

from agriq_drake.kinematics.jaco2 import Jaco2Model

PACKAGE_NAME = "agriq"
ARM_SDF_FILENAME = "jaco2_arm.sdf"
ARM_SDF_URL = f"package://{PACKAGE_NAME}/{ARM_SDF_FILENAME}"
ARM_MODEL_NAME = "jaco2"
ARM_BASE_LINK = "base_link"
ARM_BASE_FRAME = "arm_base"
END_EFFECTOR_FRAME = "end_effector"
DH_FRAME_0 = "dh_frame_0"
ARM_JOINT_COUNT = 7
SDF_VERSION = "1.9"


def arm_link_name(i: int) -> str:
    """Name of the link whose frame is DH frame ``i`` (0 is the base link)."""
    return ARM_BASE_LINK if i == 0 else f"link_{i}"


# ----------------------------------------------------------------------------------
# Body shapes and masses. None of these enter the kinematics.
#
# Masses: Kinova's own ROS description of the j2s7s300, Kinovarobotics/kinova-ros,
# kinova_description/urdf/kinova_inertial.xacro (commit 0296c917c0410ca3ce70a26427389f21a8cced0c):
# base 0.46784 kg, shoulder 0.7477 kg, arm_half_1 / arm_half_2 / wrist_spherical_1 /
# wrist_spherical_2 0.441232 kg each (that file gives the four one shared value),
# hand_3finger 0.727 kg, each of the six finger segments 0.01 kg. Only the masses
# are taken from it; the centres of mass and the inertias here are ESTIMATED: each
# body is a uniform solid cylinder of its mass along its segment of the arm.
#
# Sizes: ESTIMATED from Kinova's published drawings of the Jaco2 (outer diameter of
# the large actuators about 9 cm, of the small ones about 7 cm), except the height
# of the base housing, 0.15675 m, which is where kinova-ros (j2s7s300.xacro, same
# repository) places joint 1's actuator above the base plate.
# ----------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class ArmBodyShapes:
    """Primitive geometry and masses of the arm's bodies (not kinematics)."""

    base_height: float = 0.15675        # m, base housing [kinova-ros]
    base_radius: float = 0.045          # m [estimated]
    large_radius: float = 0.042         # m, links 1-4 (KA-75+ actuators) [estimated]
    small_radius: float = 0.035         # m, links 5-6 (KA-58 actuators) [estimated]
    palm_radius: float = 0.040          # m, hand body [estimated]
    palm_length: float = 0.085          # m, from joint 7's actuator along the tool axis [estimated]
    finger_radius: float = 0.009        # m [estimated]
    finger_base_offset: float = 0.030   # m, finger root from the tool axis [estimated]
    finger_tip_offset: float = 0.012    # m, fingertip from the tool axis, half closed [estimated]
    # Azimuth of the fingers about z of DH frame 7: the thumb opposite two fingers.
    finger_azimuths_deg: tuple = (0.0, 160.0, 200.0)  # [estimated]
    # Masses, kg, in link order base, 1..7 [kinova-ros]; link 7 is the hand with
    # its six finger segments.
    masses: tuple = (0.46784, 0.7477, 0.441232, 0.441232, 0.441232, 0.441232, 0.441232,
                     0.727 + 6 * 0.01)


DEFAULT_SHAPES = ArmBodyShapes()


# ----------------------------------------------------------------------------------
# Small rigid-transform helpers (4x4 numpy arrays).

def _rot_x(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _transform(R=None, p=None):
    X = np.eye(4)
    if R is not None:
        X[:3, :3] = R
    if p is not None:
        X[:3, 3] = p
    return X


def _inverse(X):
    R = X[:3, :3]
    return _transform(R.T, -R.T @ X[:3, 3])


def _apply(X, p):
    return X[:3, :3] @ np.asarray(p, dtype=float) + X[:3, 3]


# ----------------------------------------------------------------------------------
# Number formatting. Kinematic numbers: shortest repr that round-trips the double.
# Geometry and inertia numbers: 10 significant digits, tiny rounding residue -> 0.

def _exact(x) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"expected a finite number, received {x!r}")
    return "0" if x == 0.0 else repr(x)


def _approx(x) -> str:
    x = float(x)
    if abs(x) < 1e-12:
        return "0"
    return f"{x:.10g}"


def _pose_exact(xyz, rpy, relative_to) -> str:
    values = " ".join(_exact(v) for v in (*xyz, *rpy))
    return f'<pose relative_to="{relative_to}">{values}</pose>'


def _pose_approx(xyz, rpy) -> str:
    return "<pose>" + " ".join(_approx(v) for v in (*xyz, *rpy)) + "</pose>"


# ----------------------------------------------------------------------------------
# Geometry of a segment between two points of one link.

@dataclasses.dataclass
class _Segment:
    """A capsule (visual and collision) from p0 to p1, both in the link frame."""

    name: str
    p0: np.ndarray
    p1: np.ndarray
    radius: float

    @property
    def length(self):
        return float(np.linalg.norm(self.p1 - self.p0))

    @property
    def centre(self):
        return 0.5 * (self.p0 + self.p1)

    @property
    def rpy(self):
        """Roll-pitch-yaw of a frame whose z runs from p0 to p1: Rz(yaw) Ry(pitch) z = u."""
        u = (self.p1 - self.p0) / self.length
        pitch = math.acos(max(-1.0, min(1.0, float(u[2]))))
        yaw = math.atan2(float(u[1]), float(u[0])) if math.hypot(u[0], u[1]) > 1e-12 else 0.0
        return (0.0, pitch, yaw)


def _cylinder_inertia(mass, radius, length):
    """Principal moments (Ixx = Iyy, Izz) of a uniform solid cylinder along z."""
    transverse = mass * (3.0 * radius * radius + length * length) / 12.0
    axial = 0.5 * mass * radius * radius
    return transverse, transverse, axial


class _ArmLayout:
    """Where each body's segments lie, computed from the DH table at q = 0.

    Each link's segments lie on the axis of its own joint or on the z axis of its
    own frame, so they are fixed in the link and valid at every q.
    """

    def __init__(self, params, shapes):
        model = Jaco2Model(params)
        L = params.lengths
        self.d = [float(v) for v in model.d]
        self.alpha = [float(v) for v in model.alpha]
        self.a = [0.0] * ARM_JOINT_COUNT  # Kinova DH table: a = 0 for every row
        self.shapes = shapes
        s = shapes
        # A_i(0) = Tz(d) Tx(a) Rx(alpha): pose of DH frame i in DH frame i-1 at q_i = 0.
        self.A0 = [_transform(_rot_x(al), (a, 0.0, d)) for a, al, d in zip(self.a, self.alpha, self.d)]
        # Points on the axis of joint i (z of DH frame i-1), at coordinate t along
        # that axis measured in frame i-1, expressed in frame i.
        def on_joint_axis(i, t):
            return _apply(_inverse(self.A0[i - 1]), (0.0, 0.0, t))

        def on_own_z(t):
            return np.array([0.0, 0.0, t])

        big, small = s.large_radius, s.small_radius
        self.segments = {
            0: [_Segment("base", on_own_z(0.0), on_own_z(s.base_height), s.base_radius)],
            # Shoulder: from the top of the base housing to joint 2 (origin of frame 1).
            # Frame 0 has z pointing down ({R} turned by pi about x), so heights are -t.
            1: [_Segment("shoulder", on_joint_axis(1, -s.base_height), on_joint_axis(1, -L.D1), big)],
            # Upper arm, first half: along joint 3's axis (z of frame 2) for D2.
            2: [_Segment("arm_half_1", on_own_z(0.0), on_own_z(-L.D2), big)],
            # Upper arm, second half: on joint 3's axis from D2 to the elbow (frame 3).
            3: [_Segment("arm_half_2", on_joint_axis(3, -L.D2), on_joint_axis(3, -(L.D2 + L.D3)), big)],
            # Forearm: from the elbow along joint 5's axis (z of frame 4) for D4,
            # plus the elbow offset e2 along joint 4's axis.
            4: [_Segment("forearm", on_own_z(0.0), on_own_z(-L.D4), big),
                _Segment("elbow", on_joint_axis(4, 0.0), on_joint_axis(4, -L.e2), big)],
            # First wrist link: on joint 5's axis from D4 to the wrist centre (frame 5).
            5: [_Segment("wrist_spherical_1", on_joint_axis(5, -L.D4), on_joint_axis(5, -(L.D4 + L.D5)), small)],
            # Second wrist link: from the wrist centre along joint 7's axis for D6.
            6: [_Segment("wrist_spherical_2", on_own_z(0.0), on_own_z(-L.D6), small)],
        }
        # Hand, on link 7: z of DH frame 7 is the approach direction (alpha_7 = -pi
        # turns it away from the wrist); joint 7's actuator ends D7 behind frame 7.
        palm_start = on_joint_axis(7, -L.D6)
        palm_end = palm_start + np.array([0.0, 0.0, s.palm_length])
        hand = [_Segment("palm", palm_start, palm_end, s.palm_radius)]
        for k, azimuth in enumerate(s.finger_azimuths_deg):
            c, sn = math.cos(math.radians(azimuth)), math.sin(math.radians(azimuth))
            root = palm_end + np.array([s.finger_base_offset * c, s.finger_base_offset * sn, 0.0])
            tip = np.array([s.finger_tip_offset * c, s.finger_tip_offset * sn, 0.0])  # in the plane of frame 7
            hand.append(_Segment(f"finger_{k + 1}", root, tip, s.finger_radius))
        self.segments[7] = hand
        # The body each link's mass is spread over: its first segment, except the
        # hand, whose mass runs from joint 7's actuator to frame 7.
        self.mass_segments = {i: segs[0] for i, segs in self.segments.items()}
        self.mass_segments[7] = _Segment("hand", palm_start, np.zeros(3), s.palm_radius)


# ----------------------------------------------------------------------------------
# SDFormat writer.

_COLOURS = {"arm": "0.25 0.25 0.28 1", "ring": "0.75 0.75 0.78 1"}


def _link_xml(i, layout, base_pose=None):
    shapes = layout.shapes
    name = arm_link_name(i)
    lines = [f'    <link name="{name}">']
    if i == 0:
        lines.append(f"      {base_pose or _pose_exact((0, 0, 0), (0, 0, 0), '__model__')}")
    else:
        A = layout.A0[i - 1]
        parent = DH_FRAME_0 if i == 1 else arm_link_name(i - 1)
        lines.append(f"      <!-- DH frame {i}: A_{i}(0) = Tz(d) Tx(a) Rx(alpha) in DH frame {i - 1} -->")
        lines.append(f'      {_pose_exact(A[:3, 3], (layout.alpha[i - 1], 0.0, 0.0), parent)}')
    body = layout.mass_segments[i]
    mass = shapes.masses[i]
    lines += _inertial_xml(mass, body.centre, _cylinder_inertia(mass, body.radius, body.length),
                           f"mass [kinova-ros]; centre of mass and inertia [estimated]: solid cylinder "
                           f"r = {_approx(body.radius)} m, l = {_approx(body.length)} m", rpy=body.rpy)
    for seg in layout.segments[i]:
        colour = _COLOURS["ring"] if seg.name.startswith("finger") else _COLOURS["arm"]
        geometry = (f"<geometry><capsule><radius>{_approx(seg.radius)}</radius>"
                    f"<length>{_approx(seg.length)}</length></capsule></geometry>")
        pose = _pose_approx(seg.centre, seg.rpy)
        lines += [
            f'      <visual name="{seg.name}_visual">',
            f"        {pose}",
            f"        {geometry}",
            f"        <material><diffuse>{colour}</diffuse></material>",
            "      </visual>",
            f'      <collision name="{seg.name}_collision">',
            f"        {pose}",
            f"        {geometry}",
            "      </collision>",
        ]
    lines.append("    </link>")
    return lines


def _joint_xml(i, params):
    joint = params.joints[i - 1]
    parent = arm_link_name(i - 1)
    frame = DH_FRAME_0 if i == 1 else parent
    kind = "continuous" if joint.continuous else "revolute"
    limit = []
    if not joint.continuous:
        limit += [f"<lower>{_exact(math.radians(joint.lower_deg))}</lower>",
                  f"<upper>{_exact(math.radians(joint.upper_deg))}</upper>"]
    limit.append(f"<velocity>{_exact(math.radians(joint.speed_limit_deg_per_s))}</velocity>")
    if joint.continuous:
        note = "continuous (no position limits)"
    else:
        note = f"limits [{joint.lower_deg:g}, {joint.upper_deg:g}] deg"
    return [
        f"    <!-- Joint {i}: about z of DH frame {i - 1}, raw Kinova angle, {note}, "
        f"{joint.speed_limit_deg_per_s:g} deg/s -->",
        f'    <joint name="{joint.name}" type="{kind}">',
        f"      <parent>{parent}</parent>",
        f"      <child>{arm_link_name(i)}</child>",
        f'      {_pose_exact((0, 0, 0), (0, 0, 0), frame)}',
        "      <axis>",
        "        <xyz>0 0 1</xyz>",
        "        <limit>" + "".join(limit) + "</limit>",
        "      </axis>",
        "    </joint>",
    ]


def arm_sdf(params, shapes: ArmBodyShapes = DEFAULT_SHAPES) -> str:
    """SDFormat text of the Jaco2 arm described by ``params``.

    Parameters
    ----------
    params : RobotParameters or Jaco2Parameters
        The loaded parameter file (``load_robot_parameters()``) or its ``arm``.
    shapes : ArmBodyShapes
        Primitive geometry and masses (defaults documented in this module).

    Returns
    -------
    str
        The model ``jaco2``, deterministic for given parameters.
    """
    arm = getattr(params, "arm", params)
    _check_arm_joint_names(arm)
    lines = [
        '<?xml version="1.0"?>',
        "<!--",
        "  Kinova Jaco2 7-dof spherical wrist, 3-finger hand (j2s7s300), alone.",
        "  GENERATED by agriq_drake.description.arm_sdf from models/agriq_parameters.yaml;",
        "  do not edit: run `python -m agriq_drake.description` to regenerate.",
        "",
        "  Link frames link_1..link_7 are DH frames 1..7 of the Kinova convention; the",
        "  joints arm_joint_1..7 take the raw Kinova angles (no offsets). base_link is the",
        "  Kinova base frame {R} (frame arm_base); end_effector is DH frame 7.",
        "  Geometry is primitive and ours; masses from Kinova's kinova-ros description",
        "  (kinova_description/urdf/kinova_inertial.xacro), centres of mass and inertias",
        "  estimated (solid cylinders).",
        "-->",
        f'<sdf version="{SDF_VERSION}">',
        f'  <model name="{ARM_MODEL_NAME}" canonical_link="{ARM_BASE_LINK}">',
    ]
    lines += _arm_xml(arm, shapes)
    lines += [
        "  </model>",
        "</sdf>",
    ]
    return "\n".join(lines) + "\n"


def _check_arm_joint_names(arm):
    names = [j.name for j in arm.joints]
    expected = [f"arm_joint_{i}" for i in range(1, ARM_JOINT_COUNT + 1)]
    if names != expected:
        raise ValueError(f"params.arm.joints: expected joints named {expected}, received {names}")


def _arm_xml(arm, shapes, base_pose=None):
    """The arm's frames, links and joints (the body of the ``jaco2`` model).

    ``base_pose`` is the ``<pose>`` element of ``base_link`` (the model frame by
    default); :func:`robot_sdf` passes the mount on the panel.
    """
    _check_arm_joint_names(arm)
    layout = _ArmLayout(arm, shapes)
    lines = [
        f'    <frame name="{ARM_BASE_FRAME}" attached_to="{ARM_BASE_LINK}">',
        f'      {_pose_exact((0, 0, 0), (0, 0, 0), ARM_BASE_LINK)}',
        "    </frame>",
        "    <!-- X_b0 of the Kinova DH convention: {R} turned by pi about x. -->",
        f'    <frame name="{DH_FRAME_0}" attached_to="{ARM_BASE_LINK}">',
        f'      {_pose_exact((0, 0, 0), (math.pi, 0, 0), ARM_BASE_LINK)}',
        "    </frame>",
    ]
    for i in range(ARM_JOINT_COUNT + 1):
        lines += _link_xml(i, layout, base_pose if i == 0 else None)
        if i >= 1:
            lines += _joint_xml(i, arm)
    lines += [
        "    <!-- {E}: DH frame 7. -->",
        f'    <frame name="{END_EFFECTOR_FRAME}" attached_to="{arm_link_name(ARM_JOINT_COUNT)}">',
        f'      {_pose_exact((0, 0, 0), (0, 0, 0), arm_link_name(ARM_JOINT_COUNT))}',
        "    </frame>",
    ]
    return lines


# ----------------------------------------------------------------------------------
# The whole robot: the two modules, eight wheels, the panel and the arm.

ROBOT_SDF_FILENAME = "agriq.sdf"
ROBOT_SDF_URL = f"package://{PACKAGE_NAME}/{ROBOT_SDF_FILENAME}"
ROBOT_MODEL_NAME = "agriq"
FRONT_MODULE = "front_module"
BACK_MODULE = "back_module"
PANEL = "panel"
ARTICULATION_JOINT = "articulation"
PITCH_JOINT = "pitch"
ARM_MOUNT_JOINT = "arm_mount"
ROVER_COLLISION_GROUP = "rover"
MODULES = ("front", "back")
SIDES = ("left", "right")
# Joint that add_robot(base_joint="planar") puts between the world and {F}.
PLANAR_JOINT_NAME = "ground_plane"


def wheel_names(module: str) -> list:
    """The four wheels of ``module`` ("front" or "back"): ``<module>_<side>_<k>``, k = 1
    the wheel ahead of the module's virtual axle (+i), k = 2 the one behind it."""
    if module not in MODULES:
        raise ValueError(f"module: expected one of {MODULES}, received {module!r}")
    return [f"{module}_{side}_{k}" for side in SIDES for k in (1, 2)]


WHEEL_NAMES = tuple(wheel_names("front") + wheel_names("back"))


def wheel_joint_name(wheel: str) -> str:
    """The continuous joint of a wheel: ``<wheel>_joint``."""
    return f"{wheel}_joint"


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


DEFAULT_BASE_SHAPES = BaseBodyShapes()

_ROVER_COLOURS = {"module": "0.85 0.55 0.15 1", "wheel": "0.08 0.08 0.08 1",
                  "panel": "0.10 0.18 0.40 1", "support": "0.55 0.55 0.58 1",
                  "container": "0.15 0.45 0.20 1"}


def _box_inertia(mass, size):
    """Principal moments of a uniform solid box (sizes along x, y, z)."""
    x, y, z = size
    return mass * (y * y + z * z) / 12.0, mass * (x * x + z * z) / 12.0, mass * (x * x + y * y) / 12.0


def _inertial_xml(mass, centre, moments, note, rpy=(0, 0, 0)):
    """<inertial> lines: principal moments (ixx, iyy, izz) about axes turned by rpy."""
    ixx, iyy, izz = moments
    return [
        "      <inertial>",
        f"        <!-- {note} -->",
        f"        {_pose_approx(centre, rpy)}",
        f"        <mass>{_approx(mass)}</mass>",
        "        <inertia>",
        f"          <ixx>{_approx(ixx)}</ixx><ixy>0</ixy><ixz>0</ixz>",
        f"          <iyy>{_approx(iyy)}</iyy><iyz>0</iyz>",
        f"          <izz>{_approx(izz)}</izz>",
        "        </inertia>",
        "      </inertial>",
    ]


def _shape_xml(name, centre, rpy, geometry, colour):
    """A visual and a collision of one primitive ``geometry`` at ``centre``/``rpy``."""
    pose = _pose_approx(centre, rpy)
    return [
        f'      <visual name="{name}_visual">',
        f"        {pose}",
        f"        <geometry>{geometry}</geometry>",
        f"        <material><diffuse>{colour}</diffuse></material>",
        "      </visual>",
        f'      <collision name="{name}_collision">',
        f"        {pose}",
        f"        <geometry>{geometry}</geometry>",
        "      </collision>",
    ]


def _box(size):
    return "<box><size>" + " ".join(_approx(v) for v in size) + "</size></box>"


def _cylinder(radius, length):
    return f"<cylinder><radius>{_approx(radius)}</radius><length>{_approx(length)}</length></cylinder>"


def _module_xml(module, params, shapes):
    """Link of a module; its frame is {F} or {B} (on the ground, at the virtual axle)."""
    body, base = params.body, params.base
    name = FRONT_MODULE if module == "front" else BACK_MODULE
    size = (body.module_length, body.module_width, body.module_height)
    centre = (0.0, 0.0, body.module_bottom_height + 0.5 * body.module_height)
    lines = [f'    <link name="{name}">']
    if module == "front":
        lines += ["      <!-- {F}: origin at the articulation joint, on the ground plane. -->",
                  f'      {_pose_exact((0, 0, 0), (0, 0, 0), "__model__")}']
    else:
        lines += ["      <!-- {B} at delta = 0: b behind {F} along -i_F, on the ground plane. -->",
                  f"      {_pose_exact((-base.module_distance, 0, 0), (0, 0, 0), FRONT_MODULE)}"]
    lines += _inertial_xml(body.module_mass, centre, _box_inertia(body.module_mass, size),
                           "mass [estimated]; inertia of the body box, a uniform solid")
    lines += _shape_xml("body", centre, (0, 0, 0), _box(size), _ROVER_COLOURS["module"])
    if module == "back":
        top = body.module_bottom_height + body.module_height
        hinge = params.pitch.hinge_position
        gap = hinge[2] - top
        if gap > 0.0:
            support = (shapes.hinge_support_length, body.module_width, gap)
            lines += ["      <!-- Support under the pitch hinge (shape only, massless). -->"]
            lines += _shape_xml("hinge_support", (hinge[0], hinge[1], top + 0.5 * gap), (0, 0, 0),
                                _box(support), _ROVER_COLOURS["support"])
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
        f"      {_pose_exact((x, y, radius), (0, 0, 0), module_link)}",
    ]
    lines += _inertial_xml(body.wheel_mass, (0, 0, 0), (transverse, axial, transverse),
                           f"mass [estimated]; solid cylinder r = {_approx(radius)} m, "
                           f"w = {_approx(body.wheel_width)} m about y")
    # SDFormat cylinders run along z: turn by pi/2 about x to lie along y.
    lines += _shape_xml("tyre", (0, 0, 0), (math.pi / 2, 0, 0), _cylinder(radius, body.wheel_width),
                        _ROVER_COLOURS["wheel"])
    lines.append("    </link>")
    if actuated:
        note = "driven (each side's two wheels share one motor on the robot)"
        limit = f"<velocity>{_exact(base.wheel_speed_limit)}</velocity>"
    else:
        note = "passive (effort 0: no actuator)"
        limit = "<effort>0</effort>"
    lines += [
        f"    <!-- Rolls about the module's lateral axis; positive = forward along +i; {note}. -->",
        f'    <joint name="{wheel_joint_name(wheel)}" type="continuous">',
        f"      <parent>{module_link}</parent>",
        f"      <child>{wheel}</child>",
        f"      {_pose_exact((0, 0, 0), (0, 0, 0), wheel)}",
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


def _panel_xml(params, arm_shapes):
    body, pitch, mount = params.body, params.pitch, params.mount
    size = tuple(body.panel_size)
    centre = (0.0, 0.0, 0.5 * size[2])
    lines = [
        f'    <link name="{PANEL}">',
        "      <!-- The panel frame: at the hinge p_BH, axes parallel to {B}'s at gamma = 0. -->",
        f"      {_pose_exact(pitch.hinge_position, (0, 0, 0), BACK_MODULE)}",
    ]
    lines += _inertial_xml(body.panel_mass, centre, _box_inertia(body.panel_mass, size),
                           "mass [estimated]; inertia of the panel box, a uniform solid")
    lines += _shape_xml("panel", centre, (0, 0, 0), _box(size), _ROVER_COLOURS["panel"])
    riser = mount.offset[2] - size[2]
    if riser > 0.0:
        lines += ["      <!-- The arm's riser, from the panel's top face to {R} (shape only, massless). -->"]
        lines += _shape_xml("riser", (mount.offset[0], mount.offset[1], size[2] + 0.5 * riser), (0, 0, 0),
                            _cylinder(arm_shapes.base_radius, riser), _ROVER_COLOURS["support"])
    container = params.container
    lines += ["      <!-- The sample container on the panel (a solid box: the arm must stay clear of it). -->"]
    lines += _shape_xml("container", tuple(container.position[:2]) + (container.position[2] + 0.5 * container.size[2],),
                        (0, 0, 0), _box(tuple(container.size)), _ROVER_COLOURS["container"])
    lines.append("    </link>")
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
        f"      {_pose_exact((0, 0, 0), (0, 0, 0), FRONT_MODULE)}",
        "      <axis>",
        "        <xyz>0 0 -1</xyz>",
        f"        <limit><lower>{_exact(-limit)}</lower><upper>{_exact(limit)}</upper>"
        "<effort>0</effort></limit>",
        "      </axis>",
        "    </joint>",
        "    <!-- gamma: the panel turns about +j_B through the hinge (positive takes i_B towards",
        f"         -k_B); limits [{pitch.lower_deg:g}, {pitch.upper_deg:g}] deg, "
        f"{pitch.rate_limit:g} rad/s; actuated (the panel motor). -->",
        f'    <joint name="{PITCH_JOINT}" type="revolute">',
        f"      <parent>{BACK_MODULE}</parent>",
        f"      <child>{PANEL}</child>",
        f"      {_pose_exact((0, 0, 0), (0, 0, 0), PANEL)}",
        "      <axis>",
        "        <xyz>0 1 0</xyz>",
        f"        <limit><lower>{_exact(lower)}</lower><upper>{_exact(upper)}</upper>"
        f"<velocity>{_exact(pitch.rate_limit)}</velocity></limit>",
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
    _check_arm_joint_names(params.arm)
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
    lines += _panel_xml(params, arm_shapes)
    lines += _rover_joints_xml(params)
    lines.append("    <!-- The Jaco2, as in jaco2_arm.sdf; base_link = {R} at the mount offset on the panel. -->")
    lines += _arm_xml(params.arm, arm_shapes, base_pose=_pose_exact(params.mount.offset, (0, 0, 0), PANEL))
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


# ----------------------------------------------------------------------------------
# Where the models live, and loading them into Drake.

def models_directory() -> Path:
    """The ``models/`` folder (installed as the resource package ``agriq_drake.models``)."""
    return Path(str(importlib.resources.files("agriq_drake.models")))


def arm_sdf_path() -> Path:
    return models_directory() / ARM_SDF_FILENAME


def robot_sdf_path() -> Path:
    return models_directory() / ROBOT_SDF_FILENAME


def make_parser(plant, **kwargs):
    """A pydrake Parser for ``plant`` that resolves ``package://agriq/...``."""
    from pydrake.multibody.parsing import Parser

    parser = Parser(plant, **kwargs)
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.AddPackageXml(str(models_directory() / "package.xml"))
    return parser


def add_arm(plant, *, weld_to=None, X_parent_base=None):
    """Add the Jaco2 of ``models/jaco2_arm.sdf`` to ``plant``; weld its base.

    Parameters
    ----------
    plant : MultibodyPlant (not finalized)
    weld_to : Frame, optional
        The frame the arm's ``base_link`` is welded to; the world frame by default.
        Pass ``False`` to leave the base free.
    X_parent_base : RigidTransform, optional
        Pose of the base frame {R} in ``weld_to`` (identity by default).

    Returns
    -------
    ModelInstanceIndex
    """
    from pydrake.math import RigidTransform

    parser = make_parser(plant)
    (instance,) = parser.AddModels(url=ARM_SDF_URL)
    if weld_to is not False:
        parent = plant.world_frame() if weld_to is None else weld_to
        plant.WeldFrames(parent, plant.GetFrameByName(ARM_BASE_FRAME, instance),
                         X_parent_base if X_parent_base is not None else RigidTransform())
    return instance


def add_robot(plant, *, base_joint="planar", X_WF=None):
    """Add the whole Agri.Q of ``models/agriq.sdf`` to ``plant`` (not finalized).

    The model's ``<drake:collision_filter_group>`` keeps the rover's own bodies
    (both modules, the eight wheels, the panel and the arm's base link) from
    colliding with each other; Drake itself filters the bodies next to each other
    along the arm. The arm still collides with the rover and with the world.

    Parameters
    ----------
    plant : MultibodyPlant
    base_joint : {"planar", "weld", None}
        How the front module (the model's free root) is attached to the world:
        ``"planar"`` (default) adds a PlanarJoint named ``PLANAR_JOINT_NAME``
        whose positions are (x1, y1, phi1) of the kinematic model; ``"weld"``
        welds {F} at ``X_WF``; ``None`` leaves it free (Drake then gives it a
        6-dof floating joint at Finalize).
    X_WF : RigidTransform, optional
        Pose of {F} in the world for ``"weld"`` (identity by default).

    Returns
    -------
    ModelInstanceIndex
    """
    from pydrake.math import RigidTransform
    from pydrake.multibody.tree import PlanarJoint

    if base_joint not in ("planar", "weld", None):
        raise ValueError(f"base_joint: expected 'planar', 'weld' or None, received {base_joint!r}")
    if X_WF is not None and base_joint != "weld":
        raise ValueError("X_WF: only used with base_joint='weld'")
    parser = make_parser(plant)
    parser.SetStrictParsing()  # the generated file parses without a warning; keep it so
    (instance,) = parser.AddModels(url=ROBOT_SDF_URL)
    front = plant.GetFrameByName(FRONT_MODULE, instance)
    if base_joint == "planar":
        plant.AddJoint(PlanarJoint(PLANAR_JOINT_NAME, plant.world_frame(), front, [0.0, 0.0, 0.0]))
    elif base_joint == "weld":
        plant.WeldFrames(plant.world_frame(), front, X_WF if X_WF is not None else RigidTransform())
    return instance


def coordinate_indices(plant, instance):
    """Where q = (x1, y1, phi1, delta, gamma, q1..q7) sits in the plant's state.

    For a robot added by ``add_robot(plant, base_joint="planar")``. Returns
    ``(positions, velocities)``, two integer arrays of 12 indices into the plant's
    generalized positions and velocities (its PlanarJoint has v = qdot: the
    translational rates in the world frame, then the yaw rate). The wheel joints
    are the plant's other coordinates.
    """
    planar = plant.GetJointByName(PLANAR_JOINT_NAME, instance)
    joints = [plant.GetJointByName(name, instance) for name in
              (ARTICULATION_JOINT, PITCH_JOINT, *(f"arm_joint_{i}" for i in range(1, ARM_JOINT_COUNT + 1)))]
    positions = [planar.position_start() + k for k in range(3)] + [j.position_start() for j in joints]
    velocities = [planar.velocity_start() + k for k in range(3)] + [j.velocity_start() for j in joints]
    return np.array(positions), np.array(velocities)


def generated_files(robot_params):
    """(path, text) of every file this module writes, for ``main``."""
    return [(arm_sdf_path(), arm_sdf(robot_params)), (robot_sdf_path(), robot_sdf(robot_params))]


def write_or_check(outputs, check, regenerate_command):
    """Write each (path, text), or with ``check`` only report stale ones; exit code."""
    stale = 0
    for output, text in outputs:
        output = Path(output)
        if check:
            current = output.read_text() if output.exists() else None
            if current != text:
                print(f"{output} is stale: run {regenerate_command}", file=sys.stderr)
                stale += 1
            else:
                print(f"{output} is up to date")
        else:
            output.write_text(text)
            print(f"wrote {output}")
    return 1 if stale else 0


def main(argv=None) -> int:
    from agriq_drake.params import load_robot_parameters

    parser = argparse.ArgumentParser(
        prog="python -m agriq_drake.description",
        description="Regenerate models/jaco2_arm.sdf and models/agriq.sdf from the parameter file.")
    parser.add_argument("--parameters", type=Path, default=None,
                        help="parameter file (default: the shipped models/agriq_parameters.yaml)")
    parser.add_argument("--output", type=Path, default=None,
                        help="write (or check) only the arm model, to this file")
    parser.add_argument("--robot-output", type=Path, default=None,
                        help="write (or check) only the whole robot, to this file")
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if an output file differs from what would be written")
    args = parser.parse_args(argv)
    params = load_robot_parameters(args.parameters)
    if args.output is None and args.robot_output is None:
        outputs = generated_files(params)
    else:
        outputs = []
        if args.output is not None:
            outputs.append((args.output, arm_sdf(params)))
        if args.robot_output is not None:
            outputs.append((args.robot_output, robot_sdf(params)))
    return write_or_check(outputs, args.check, "python -m agriq_drake.description")


if __name__ == "__main__":
    sys.exit(main())
