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
- The KG-3 hand: ``link_7`` carries the palm (a cylinder on the tool axis, z of DH
  frame 7, ending in the palm's face) and three finger links ``finger_1`` ..
  ``finger_3``, each on a revolute joint ``finger_joint_<k>`` on the palm's face whose
  angle is Drake's finger convention: 0 open, positive closing the fingertip towards the
  tool axis, range [0, ``hand.closed_rad``] and velocity limit ``hand.speed_limit`` of
  the parameter file, no effort limit, and its motor's rotor inertia and gear ratio
  (reflected onto the joint by Drake). A finger is one rigid body: its two phalanges
  are capsules bent at the knuckle, so that it curls round what it closes on. Closed
  on nothing the fingertips meet near the tool axis at the height of ``end_effector``;
  open they clear a bunch of the world's grape radius centred on ``end_effector``
  (the grasp pose). Finger 1 (the thumb) is opposite fingers 2 and 3. The collision
  filter group ``hand`` keeps the hand's bodies from colliding with each other.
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
                                           ARM_MODEL_NAME, DH_FRAME_0, END_EFFECTOR_FRAME, FINGER_JOINT_NAMES,
                                           FINGER_LINK_NAMES, HAND_COLLISION_GROUP, HAND_FINGER_COUNT, SDF_VERSION,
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
    """Primitive geometry and masses of the arm's bodies (not kinematics).

    The fingers are given closed on nothing (at ``hand.closed_rad``): the root (the
    joint, on the palm's face) and the tip's centre, in the finger's plane through the
    tool axis; the knuckle, where the two phalanges meet, lies ``finger_bend`` outward
    of the root-to-tip chord at ``finger_knuckle`` of its length. The open finger is
    that shape turned back by ``hand.closed_rad`` about the joint.
    """

    base_height: float = 0.15675        # m, base housing [kinova-ros]
    base_radius: float = 0.045          # m [estimated]
    large_radius: float = 0.042         # m, links 1-4 (KA-75+ actuators) [estimated]
    small_radius: float = 0.035         # m, links 5-6 (KA-58 actuators) [estimated]
    palm_radius: float = 0.040          # m, hand body, a cylinder on the tool axis [estimated]
    palm_length: float = 0.085          # m, from joint 7's actuator along the tool axis to the palm's face [estimated]
    finger_radius: float = 0.009        # m, of the phalanges [estimated]
    finger_root_offset: float = 0.040   # m, a finger's joint from the tool axis, on the palm's face [estimated]
    finger_tip_offset: float = 0.012    # m, fingertip from the tool axis, closed on nothing [estimated]
    finger_tip_height: float = 0.0      # m, fingertip along the tool axis from {E}, closed on nothing [estimated]
    finger_knuckle: float = 0.55        # fraction of the root-to-tip chord at the knuckle [estimated]
    finger_bend: float = 0.015          # m, knuckle outward of the chord [estimated]
    # Azimuth of the fingers about z of DH frame 7 (from x), the thumb (finger 1) opposite
    # fingers 2 and 3 [kinova-ros, kinova_description/urdf/kinova_3fingers.xacro at
    # 2d4d3f8cc42fba7b689a1644b8a898e46d2b0cfa: the finger joints at (0.00279, 0.03126),
    # (-0.02226, -0.02707) and (0.02226, -0.02707) m in link_7, whose y is x of the end
    # effector (j2s7s300.xacro): the thumb at 5.1 deg, here on x; the fingers at 219.4 and
    # 140.6 deg]
    finger_azimuths_deg: tuple = (0.0, 219.4, 140.6)
    # Masses, kg, in link order base, 1..7 [kinova-ros]; link 7 is the hand without
    # its fingers.
    masses: tuple = (0.46784, 0.7477, 0.441232, 0.441232, 0.441232, 0.441232, 0.441232, 0.727)
    finger_mass: float = 2 * 0.01       # kg, a finger's two segments [kinova-ros]
    # A finger's motor as the plant sees it: rotor inertia and gearbox, reflected onto the
    # joint as rotor_inertia * gear_ratio^2 = 1e-3 kg m^2, twenty times the finger's own
    # inertia about its joint [estimated: a small DC motor and a 100:1 gearbox]
    finger_rotor_inertia: float = 1.0e-7  # kg m^2
    finger_gear_ratio: float = 100.0
    # Coulomb friction of the finger pads (rubber on fruit) [estimated]
    finger_friction: float = 0.8


DEFAULT_SHAPES = ArmBodyShapes()


# ----------------------------------------------------------------------------------
# Geometry of a segment between two points of one link.

@dataclasses.dataclass
class _Segment:
    """A capsule or a cylinder (visual and collision) from p0 to p1, both in the link frame."""

    name: str
    p0: np.ndarray
    p1: np.ndarray
    radius: float
    shape: str = "capsule"  # or "cylinder" (flat ends)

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

    def __init__(self, params, hand, shapes):
        model = Jaco2Model(params)
        L = params.lengths
        self.d = [float(v) for v in model.d]
        self.alpha = [float(v) for v in model.alpha]
        self.a = [0.0] * ARM_JOINT_COUNT  # Kinova DH table: a = 0 for every row
        self.shapes = shapes
        self.hand = hand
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
        self.palm_face = palm_start + np.array([0.0, 0.0, s.palm_length])
        self.segments[7] = [_Segment("palm", palm_start, self.palm_face, s.palm_radius, "cylinder")]
        # The body each link's mass is spread over: its first segment.
        self.mass_segments = {i: segs[0] for i, segs in self.segments.items()}
        self.fingers = [self._finger(azimuth) for azimuth in s.finger_azimuths_deg]

    def _finger(self, azimuth_deg):
        """(X_7F, segments, mass segment) of the finger at ``azimuth_deg``, open (angle 0).

        The finger's frame F is at its joint on the palm's face, x radial (away from the
        tool axis), z along the tool axis; the joint turns about -y of F, so that a
        positive angle takes the fingertip towards the tool axis. In F a point of the
        finger's plane is (r, 0, h): r outward from the joint, h along the tool axis.
        """
        s = self.shapes
        a = math.radians(azimuth_deg)
        radial = np.array([math.cos(a), math.sin(a), 0.0])
        X_7F = transform(np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                                   [0.0, 0.0, 1.0]]), self.palm_face + s.finger_root_offset * radial)
        # Closed on nothing, in F's (r, h): the tip, and the knuckle outward of the chord.
        tip = np.array([s.finger_tip_offset - s.finger_root_offset, s.finger_tip_height - self.palm_face[2]])
        outward = np.array([tip[1], -tip[0]]) / float(np.linalg.norm(tip))
        knuckle = s.finger_knuckle * tip + s.finger_bend * outward
        # Open: turned back by the closed angle (a positive angle turns (r, h) from r towards h).
        c, sn = math.cos(self.hand.closed_rad), math.sin(self.hand.closed_rad)

        def opened(p):
            return np.array([p[0] * c + p[1] * sn, 0.0, -p[0] * sn + p[1] * c])

        root, knuckle, tip = np.zeros(3), opened(knuckle), opened(tip)
        segments = [_Segment("proximal", root, knuckle, s.finger_radius),
                    _Segment("distal", knuckle, tip, s.finger_radius)]
        return X_7F, segments, _Segment("finger", root, tip, s.finger_radius)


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
    lines += _segments_xml(layout.segments[i], _COLOURS["arm"])
    lines.append("    </link>")
    return lines


def _segments_xml(segments, colour, friction=None):
    """The visual and collision elements of ``segments``; ``friction``: the collisions'
    Coulomb friction (Drake's default when None)."""
    lines = []
    for seg in segments:
        size = f"<radius>{approx(seg.radius)}</radius><length>{approx(seg.length)}</length>"
        geometry = f"<geometry><{seg.shape}>{size}</{seg.shape}></geometry>"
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
        ]
        if friction is not None:
            lines.append(f"        <drake:proximity_properties><drake:mu_dynamic>{approx(friction)}</drake:mu_dynamic>"
                         f"<drake:mu_static>{approx(friction)}</drake:mu_static></drake:proximity_properties>")
        lines.append("      </collision>")
    return lines


def _finger_xml(k, layout):
    """Link ``finger_<k>`` (k from 1) and its joint ``finger_joint_<k>`` on link 7."""
    shapes, hand = layout.shapes, layout.hand
    X_7F, segments, body = layout.fingers[k - 1]
    name, joint, hand_link = FINGER_LINK_NAMES[k - 1], FINGER_JOINT_NAMES[k - 1], arm_link_name(ARM_JOINT_COUNT)
    azimuth = shapes.finger_azimuths_deg[k - 1]
    lines = [
        f'    <link name="{name}">',
        f"      <!-- At its joint on the palm's face, azimuth {azimuth:g} deg about the tool axis; x away",
        "           from the tool axis, z along it. Drawn open (angle 0). -->",
        f"      {pose_exact(X_7F[:3, 3], (0.0, 0.0, math.radians(azimuth)), hand_link)}",
    ]
    lines += inertial_xml(shapes.finger_mass, body.centre,
                          cylinder_inertia(shapes.finger_mass, body.radius, body.length),
                          f"mass [kinova-ros]; centre of mass and inertia [estimated]: solid cylinder "
                          f"r = {approx(body.radius)} m, l = {approx(body.length)} m, root to tip", rpy=body.rpy)
    lines += _segments_xml(segments, _COLOURS["ring"], friction=shapes.finger_friction)
    lines += [
        "    </link>",
        f"    <!-- Finger {k}: Drake's finger angle, 0 open, positive closing the tip towards the tool",
        f"         axis, [0, {hand.closed_rad:g}] rad (hand.closed_rad), {hand.speed_limit:g} rad/s. -->",
        f'    <joint name="{joint}" type="revolute">',
        f"      <parent>{hand_link}</parent>",
        f"      <child>{name}</child>",
        f'      {pose_exact((0, 0, 0), (0, 0, 0), name)}',
        "      <axis>",
        "        <xyz>0 -1 0</xyz>",
        f"        <limit><lower>0</lower><upper>{exact(hand.closed_rad)}</upper>"
        f"<velocity>{exact(hand.speed_limit)}</velocity></limit>",
        "      </axis>",
        f"      <drake:rotor_inertia>{approx(shapes.finger_rotor_inertia)}</drake:rotor_inertia>",
        f"      <drake:gear_ratio>{approx(shapes.finger_gear_ratio)}</drake:gear_ratio>",
        "    </joint>",
    ]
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
    """SDFormat text of the Jaco2 arm and its hand described by ``params``.

    Parameters
    ----------
    params : RobotParameters
        The loaded parameter file (``load_robot_parameters()``): its ``arm`` and ``hand``.
    shapes : ArmBodyShapes
        Primitive geometry and masses (defaults documented in this module).

    Returns
    -------
    str
        The model ``jaco2``, deterministic for given parameters.
    """
    lines = [
        '<?xml version="1.0"?>',
        "<!--",
        "  Kinova Jaco2 7-dof spherical wrist, 3-finger hand (j2s7s300), alone.",
        "  GENERATED by agriq_drake.description.arm_sdf from models/agriq_parameters.yaml;",
        "  do not edit: run `python -m agriq_drake.description` to regenerate.",
        "",
        "  Link frames link_1..link_7 are DH frames 1..7 of the Kinova convention; the",
        "  joints arm_joint_1..7 take the raw Kinova angles (no offsets). base_link is the",
        "  Kinova base frame {R} (frame arm_base); end_effector is DH frame 7. The KG-3",
        "  hand's fingers finger_1..3 turn on finger_joint_1..3 (0 open).",
        "  Geometry is primitive and ours; masses from Kinova's kinova-ros description",
        "  (kinova_description/urdf/kinova_inertial.xacro), centres of mass and inertias",
        "  estimated (solid cylinders).",
        "-->",
        f'<sdf xmlns:drake="http://drake.mit.edu" version="{SDF_VERSION}">',
        f'  <model name="{ARM_MODEL_NAME}" canonical_link="{ARM_BASE_LINK}">',
    ]
    lines += arm_xml(params, shapes)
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


def arm_xml(params, shapes, base_pose=None):
    """The arm's frames, links and joints, and the hand's (the body of the ``jaco2`` model).

    ``params`` is the RobotParameters (its ``arm`` and ``hand``); ``base_pose`` is the
    ``<pose>`` element of ``base_link`` (the model frame by default); :func:`robot_sdf`
    passes the mount on the panel. The finger shapes need
    ``len(shapes.finger_azimuths_deg) == HAND_FINGER_COUNT``.
    """
    if not hasattr(params, "arm") or not hasattr(params, "hand"):
        raise ValueError(f"params: expected the RobotParameters (arm and hand), received {type(params).__name__}")
    arm = params.arm
    check_arm_joint_names(arm)
    if len(shapes.finger_azimuths_deg) != HAND_FINGER_COUNT:
        raise ValueError(f"shapes.finger_azimuths_deg: expected {HAND_FINGER_COUNT} azimuths, "
                         f"received {shapes.finger_azimuths_deg!r}")
    layout = _ArmLayout(arm, params.hand, shapes)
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
    for k in range(1, HAND_FINGER_COUNT + 1):
        lines += _finger_xml(k, layout)
    hand_link = arm_link_name(ARM_JOINT_COUNT)
    lines += [
        "    <!-- {E}: DH frame 7. -->",
        f'    <frame name="{END_EFFECTOR_FRAME}" attached_to="{hand_link}">',
        f'      {pose_exact((0, 0, 0), (0, 0, 0), hand_link)}',
        "    </frame>",
        "    <!-- The hand's own bodies never collide with each other: the fingers close into one",
        "         another on nothing, and two of them stand side by side. -->",
        f'    <drake:collision_filter_group name="{HAND_COLLISION_GROUP}">',
        *(f"      <drake:member>{link}</drake:member>" for link in (hand_link, *FINGER_LINK_NAMES)),
        f"      <drake:ignored_collision_filter_group>{HAND_COLLISION_GROUP}"
        "</drake:ignored_collision_filter_group>",
        "    </drake:collision_filter_group>",
    ]
    return lines
