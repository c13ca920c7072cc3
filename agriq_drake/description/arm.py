"""The Kinova Jaco2 (j2s7s300) in SDFormat: :func:`arm_sdf` writes ``models/jaco2_arm.sdf``.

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
"""

import dataclasses
import math

import numpy as np

from agriq_drake.description.names import (ARM_BASE_FRAME, ARM_BASE_LINK, ARM_JOINT_COUNT, ARM_JOINT_NAMES,
                                           ARM_MODEL_NAME, DH_FRAME_0, END_EFFECTOR_FRAME, SDF_VERSION,
                                           arm_link_name)
from agriq_drake.description.sdf import (apply, approx, cylinder_inertia, exact, inertial_xml, inverse,
                                         pose_approx, pose_exact, rot_x, transform)
from agriq_drake.kinematics.jaco2 import Jaco2Model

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
        self.A0 = [transform(rot_x(al), (a, 0.0, d)) for a, al, d in zip(self.a, self.alpha, self.d)]
        # Points on the axis of joint i (z of DH frame i-1), at coordinate t along
        # that axis measured in frame i-1, expressed in frame i.
        def on_joint_axis(i, t):
            return apply(inverse(self.A0[i - 1]), (0.0, 0.0, t))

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
        lines.append(f"      {base_pose or pose_exact((0, 0, 0), (0, 0, 0), '__model__')}")
    else:
        A = layout.A0[i - 1]
        parent = DH_FRAME_0 if i == 1 else arm_link_name(i - 1)
        lines.append(f"      <!-- DH frame {i}: A_{i}(0) = Tz(d) Tx(a) Rx(alpha) in DH frame {i - 1} -->")
        lines.append(f'      {pose_exact(A[:3, 3], (layout.alpha[i - 1], 0.0, 0.0), parent)}')
    body = layout.mass_segments[i]
    mass = shapes.masses[i]
    lines += inertial_xml(mass, body.centre, cylinder_inertia(mass, body.radius, body.length),
                           f"mass [kinova-ros]; centre of mass and inertia [estimated]: solid cylinder "
                           f"r = {approx(body.radius)} m, l = {approx(body.length)} m", rpy=body.rpy)
    for seg in layout.segments[i]:
        colour = _COLOURS["ring"] if seg.name.startswith("finger") else _COLOURS["arm"]
        geometry = (f"<geometry><capsule><radius>{approx(seg.radius)}</radius>"
                    f"<length>{approx(seg.length)}</length></capsule></geometry>")
        pose = pose_approx(seg.centre, seg.rpy)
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
        limit += [f"<lower>{exact(math.radians(joint.lower_deg))}</lower>",
                  f"<upper>{exact(math.radians(joint.upper_deg))}</upper>"]
    limit.append(f"<velocity>{exact(math.radians(joint.speed_limit_deg_per_s))}</velocity>")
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
        f'      {pose_exact((0, 0, 0), (0, 0, 0), frame)}',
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
    check_arm_joint_names(arm)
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
    lines += arm_xml(arm, shapes)
    lines += [
        "  </model>",
        "</sdf>",
    ]
    return "\n".join(lines) + "\n"


def check_arm_joint_names(arm):
    names = [j.name for j in arm.joints]
    expected = list(ARM_JOINT_NAMES)
    if names != expected:
        raise ValueError(f"params.arm.joints: expected joints named {expected}, received {names}")


def arm_xml(arm, shapes, base_pose=None):
    """The arm's frames, links and joints (the body of the ``jaco2`` model).

    ``base_pose`` is the ``<pose>`` element of ``base_link`` (the model frame by
    default); :func:`robot_sdf` passes the mount on the panel.
    """
    check_arm_joint_names(arm)
    layout = _ArmLayout(arm, shapes)
    lines = [
        f'    <frame name="{ARM_BASE_FRAME}" attached_to="{ARM_BASE_LINK}">',
        f'      {pose_exact((0, 0, 0), (0, 0, 0), ARM_BASE_LINK)}',
        "    </frame>",
        "    <!-- X_b0 of the Kinova DH convention: {R} turned by pi about x. -->",
        f'    <frame name="{DH_FRAME_0}" attached_to="{ARM_BASE_LINK}">',
        f'      {pose_exact((0, 0, 0), (math.pi, 0, 0), ARM_BASE_LINK)}',
        "    </frame>",
    ]
    for i in range(ARM_JOINT_COUNT + 1):
        lines += _link_xml(i, layout, base_pose if i == 0 else None)
        if i >= 1:
            lines += _joint_xml(i, arm)
    lines += [
        "    <!-- {E}: DH frame 7. -->",
        f'    <frame name="{END_EFFECTOR_FRAME}" attached_to="{arm_link_name(ARM_JOINT_COUNT)}">',
        f'      {pose_exact((0, 0, 0), (0, 0, 0), arm_link_name(ARM_JOINT_COUNT))}',
        "    </frame>",
    ]
    return lines
