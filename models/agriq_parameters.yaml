# Parameters of the Agri.Q mobile manipulator. Every number the code uses about
# the robot lives here; the code holds none of them as literals.
# Loaded by agriq_drake.params.load_robot_parameters() into dataclasses with
# pydrake.common.yaml.yaml_load_typed; an unknown, misspelt or missing key is an
# error that names it.
#
# Each value says where it comes from:
#   [kinova]  Kinova Jaco2 (Gen2) 7-dof spherical-wrist user guide, DH table and
#             actuator specification; the same figures appear in the authors'
#             Jaco2SwivelIK (Colucci & Tagliavini, 2022).

arm:
  # Kinova model code: Jaco2, spherical wrist, 7 joints, 3-finger hand.
  model: j2s7s300
  # Link lengths of the Kinova DH convention, metres [kinova].
  # The DH table built from them (agriq_drake.kinematics.jaco2):
  #   d = (-D1, 0, -(D2+D3), -e2, -(D4+D5), 0, -(D6+D7)),
  #   alpha = (-pi/2 x 6, -pi), a = 0; base rotation X_b0 = rotation pi about x.
  lengths:
    D1: 0.2755   # base to shoulder
    D2: 0.2050   # first half of the upper arm
    D3: 0.2050   # second half of the upper arm
    D4: 0.2073   # first part of the forearm
    D5: 0.1038   # forearm to the first wrist joint
    D6: 0.1038   # first to second wrist joint
    D7: 0.1600   # wrist to the end-effector frame (DH frame 7)
    e2: 0.0098   # elbow offset, along the axis of joint 4
  # Joint position limits in degrees of the raw Kinova angles; null = continuous
  # joint [kinova, arch]. Speed limits in degrees per second [kinova, arch].
  joints:
    - name: arm_joint_1
      lower_deg: null
      upper_deg: null
      speed_limit_deg_per_s: 36.0
    - name: arm_joint_2
      lower_deg: 47.0
      upper_deg: 313.0
      speed_limit_deg_per_s: 36.0
    - name: arm_joint_3
      lower_deg: null
      upper_deg: null
      speed_limit_deg_per_s: 36.0
    - name: arm_joint_4
      lower_deg: 30.0
      upper_deg: 330.0
      speed_limit_deg_per_s: 36.0
    - name: arm_joint_5
      lower_deg: null
      upper_deg: null
      speed_limit_deg_per_s: 48.0
    - name: arm_joint_6
      lower_deg: 65.0
      upper_deg: 295.0
      speed_limit_deg_per_s: 48.0
    - name: arm_joint_7
      lower_deg: null
      upper_deg: null
      speed_limit_deg_per_s: 48.0

# The Kinova KG-3 hand of the j2s7s300 (its "s300"): three fingers, each one joint
# whose angle follows Drake's finger convention (0 open; the closing direction
# positive), the same numbers as the LCM driver's finger units times
# kFingerSdkToUrdf.
hand:
  # rad, a finger closed on nothing [Drake, manipulation/kinova_jaco/jaco_constants.h:
  # kFingerSdkToUrdf = 1.34 / 118.68 maps the SDK's whole 0-6800 range, 118.68 as
  # the driver sends it, onto 0-1.34 rad]
  closed_rad: 1.34
  speed_limit: 1.0   # rad/s, |finger velocity| [estimated: open to closed in 1.34 s]

# The articulated base (paper sec. 2.2). Sources:
#   [firmware]   the Agri.Q robot's low-level firmware;
#   [estimated]  not published; a plausible value, to be replaced by a measurement.
base:
  wheel_radius: 0.2032               # m, 16 in tyre [firmware]
  track_width: 0.845                 # m, i of eq. 10 [firmware]
  # m, b of eq. 4-5, {F} to {B} [estimated; 0.5-0.9 plausible]. An estimate of
  # 0.70 is also in use, but with two 16 in wheels per side on each module (centres
  # 0.44 m apart) the modules' wheels would overlap by 12 cm; 0.90 leaves 5 cm.
  module_distance: 0.90
  articulation_limit_deg: 40.0       # |delta| <= this [firmware]
  wheel_speed_limit: 6.32            # rad/s, |omega_L|, |omega_R| (1.285 m/s) [firmware]
  yaw_rate_limit: 1.08               # rad/s, |phi1_dot| (teleoperation cap) [firmware]
  control_period: 0.01               # s, the base's wheel-speed loop [firmware]

# The panel pitch mechanism (paper Fig. 4), modelled as a hinge about j_B.
pitch:
  hinge_position: [0.0, 0.0, 0.45]   # m, p_BH in {B} [estimated]
  lower_deg: -5.44                   # gamma range [firmware, sensor calibration]
  upper_deg: 33.0
  rate_limit: 0.1                    # rad/s, |gamma_dot| [estimated]

# The arm's base frame {R} on the panel: offset (x0, y0, z0) from the hinge in the
# panel frame, axes parallel to the panel's.
mount:
  offset: [0.0, 0.0, 0.08]           # m [estimated: puts {R} about 0.53 m above the ground]

# Shapes and masses of the base for the robot description (models/agriq.sdf).
# They do not enter the kinematics. All [estimated] from photographs of the
# prototype (paper Fig. 2): replace with measurements when available.
body:
  module_length: 0.60          # m, along i of each module, centred on its virtual axle
  module_width: 0.60           # m
  module_height: 0.22          # m
  module_bottom_height: 0.20   # m above the ground
  wheel_spacing: 0.44          # m, between the two wheels of one side, along i (3 cm between tyres)
  wheel_width: 0.10            # m
  module_mass: 55.0            # kg, each module without wheels
  wheel_mass: 3.0              # kg, each of the 8 wheels
  panel_size: [1.00, 0.80, 0.04]  # m, along i, j, k of the panel frame; its lower face on the hinge
  panel_mass: 8.0              # kg

# The sample container, on the panel beside the arm on the side away from the row
# (the row is on the robot's right, -j): a long open box along i, divided into cells
# in a line. The gripper releases a sample into it from above, pointing down.
# [estimated: a choice of layout, not the prototype's]
# Five walled cells of 19 x 18 cm (inside: 2.4 to 3.2 cm to spare on each side of a
# 12 cm bunch, vineyard.yaml): samples stay apart, none is dropped on another, and none
# rolls out of its cell when the panel pitches.
container:
  position: [0.0, 0.30, 0.04]    # m, centre of its bottom face in the panel frame (on the panel's top face)
  size: [0.95, 0.18, 0.12]       # m, along i, j, k of the panel frame
  release_height: 0.10           # m, {E} above the container's top face at the release
  cells: [5, 1]                  # along i and j; the k-th sample released goes to cell k mod 5
