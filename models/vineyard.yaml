# A simulation world: flat ground and one vineyard row with grape-bunch targets.
# Loaded by agriq_drake.world.load_vineyard() into dataclasses with
# pydrake.common.yaml.yaml_load_typed; an unknown, misspelt or missing key is an
# error that names it. `python -m agriq_drake.world` writes models/vineyard_row.sdf
# from this file.
#
# Frame: {O}, the world, z up. The row runs along j_O; the robot drives along the
# j_O axis through the origin (the base does not move along i_O during placement,
# paper sec. 3.3), so the row's lateral offset is its distance from that path.
# Every number here is [estimated]: typical of a vertical-shoot-positioned (VSP)
# trellis, not a survey of a real vineyard.

ground:
  size: [20.0, 40.0]         # m, along i_O and j_O, centred on the origin
  thickness: 0.10            # m; the top face is the plane z = 0

row:
  lateral_offset: 0.75       # m, x of the row's centre line in {O}: the canopy's face 0.55 m from the path
  first_post_y: -5.0         # m, y of the first post
  post_count: 5              # posts at first_post_y + k post_spacing
  post_spacing: 5.0          # m (4-6 m typical)
  post_height: 1.8           # m above the ground
  post_radius: 0.04          # m
  wire_height: 1.0           # m, the fruiting (cordon) wire, at the top of the fruit zone
  wire_radius: 0.003         # m
  canopy_bottom_height: 0.55 # m; the canopy volume is visual only (no collision)
  canopy_top_height: 1.8     # m
  canopy_thickness: 0.40     # m, across the row, centred on its centre line

# Grape bunches: spheres, each a free body whose frame (named as the target) is at
# the bunch's centre, axes parallel to {O}'s, hanging from its stem. Five within reach
# along 4 m of the row, on the canopy's face towards the path, at 0.6-0.9 m, each
# needing base travel and pitch from where the last left the robot; the sixth, at
# 1.5 m, is out of the arm's reach with a horizontal approach (the infeasible one).
grapes:
  radius: 0.06               # m
  # kg: a wine-grape cluster typically weighs 0.1-0.3 kg; the middle of that range
  mass: 0.2
  friction: 0.8              # Coulomb friction of the berries' skin on a finger pad
  # The stem (peduncle): an axial spring-damper from the bunch's top up to its hang
  # point on the cane; it pulls, never pushes, and breaks for good above break_tension.
  stem:
    length: 0.04             # m, bunch top to hang point
    # N/m: the peduncle and the cane it hangs from together; a 2 mm stretch under the
    # bunch's weight, 5 mm more under the break pull. sqrt(k/m) = 71 rad/s keeps the
    # force, applied explicitly, well resolved by the plant's 2 ms step
    stiffness: 1000.0
    damping: 10.0            # N s/m: damping ratio 0.35 on the bunch alone
    # N: the bunch's 2 N weight plus a 5 N pull; a picker's tug, not a cut
    break_tension: 7.0
  targets:
    - name: grape_0
      position: [0.50, -1.60, 0.70]
    - name: grape_1
      position: [0.55, -0.40, 0.85]
    - name: grape_2
      position: [0.50, 0.20, 0.65]
    - name: grape_3
      position: [0.50, 0.80, 0.60]
    - name: grape_4
      position: [0.55, 1.40, 0.90]
    - name: grape_5
      position: [0.50, 2.40, 1.50]
