"""Robot descriptions generated from the parameter file.

Two SDFormat files in ``models/``, both written from ``models/agriq_parameters.yaml``:

- :func:`arm_sdf` -> ``jaco2_arm.sdf``, the Kinova Jaco2 (j2s7s300) and its KG-3 hand, alone;
- :func:`robot_sdf` -> ``agriq.sdf``, the whole Agri.Q: both modules, eight wheels,
  the panel on its pitch hinge and the arm on the panel.

``python -m agriq_drake.description`` regenerates both (``--check`` only reports
whether one is stale); tests compare the committed files with the generators, so
they never drift apart. :func:`add_arm` and :func:`add_robot` load them into a
MultibodyPlant through ``package://agriq/...``.

The modules: :mod:`~agriq_drake.description.names` (every name and count),
:mod:`~agriq_drake.description.sdf` (SDFormat text), :mod:`~agriq_drake.description.arm` and
:mod:`~agriq_drake.description.robot` (the generators, with what each model holds),
:mod:`~agriq_drake.description.plant` (loaders) and
:mod:`~agriq_drake.description.generate` (the command).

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
"""

from agriq_drake.description.arm import DEFAULT_SHAPES, ArmBodyShapes, arm_sdf
from agriq_drake.description.generate import generated_files, main, write_or_check
from agriq_drake.description.names import (ARM_BASE_FRAME, ARM_BASE_LINK, ARM_JOINT_COUNT, ARM_JOINT_NAMES,
                                           ARM_MODEL_NAME, ARM_MOUNT_JOINT, ARM_SDF_FILENAME, ARM_SDF_URL,
                                           ARTICULATION_JOINT, BACK_MODULE, DH_FRAME_0, END_EFFECTOR_FRAME,
                                           FINGER_JOINT_NAMES, FINGER_LINK_NAMES, FRONT_MODULE, HAND_COLLISION_GROUP,
                                           HAND_FINGER_COUNT, MODULES, PACKAGE_NAME, PANEL, PITCH_JOINT,
                                           PLANAR_JOINT_NAME, ROBOT_MODEL_NAME, ROBOT_SDF_FILENAME, ROBOT_SDF_URL,
                                           ROVER_COLLISION_GROUP, SDF_VERSION, SIDES, WHEEL_NAMES, arm_link_name,
                                           wheel_joint_name, wheel_names)
from agriq_drake.description.plant import (add_arm, add_robot, arm_sdf_path, coordinate_indices, make_parser,
                                           models_directory, robot_sdf_path)
from agriq_drake.description.robot import DEFAULT_BASE_SHAPES, BaseBodyShapes, robot_sdf

__all__ = [
    # generators
    "arm_sdf", "robot_sdf", "ArmBodyShapes", "BaseBodyShapes", "DEFAULT_SHAPES", "DEFAULT_BASE_SHAPES",
    # loaders
    "add_arm", "add_robot", "make_parser", "coordinate_indices", "models_directory", "arm_sdf_path",
    "robot_sdf_path",
    # the command
    "main", "generated_files", "write_or_check",
    # names and counts
    "PACKAGE_NAME", "SDF_VERSION", "ARM_SDF_FILENAME", "ARM_SDF_URL", "ROBOT_SDF_FILENAME", "ROBOT_SDF_URL",
    "ARM_MODEL_NAME", "ROBOT_MODEL_NAME", "ARM_BASE_LINK", "ARM_BASE_FRAME", "DH_FRAME_0", "END_EFFECTOR_FRAME",
    "ARM_JOINT_COUNT", "ARM_JOINT_NAMES", "FRONT_MODULE", "BACK_MODULE", "PANEL", "ARTICULATION_JOINT",
    "PITCH_JOINT", "ARM_MOUNT_JOINT", "ROVER_COLLISION_GROUP", "PLANAR_JOINT_NAME", "MODULES", "SIDES",
    "WHEEL_NAMES", "wheel_names", "wheel_joint_name", "arm_link_name", "HAND_FINGER_COUNT", "FINGER_LINK_NAMES",
    "FINGER_JOINT_NAMES", "HAND_COLLISION_GROUP",
]
