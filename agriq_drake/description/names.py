"""The names and counts of the robot description: files, models, frames, joints, wheels.

The single home of every name a tool or a test finds in ``models/*.sdf`` (docs/frames.md,
"Names in the robot description"); the generators, the plant loaders and the stations
take them from here, with the arm's joint count (defined in :mod:`agriq_drake.params`).
"""

from agriq_drake.params import ARM_JOINT_COUNT, HAND_FINGER_COUNT  # noqa: F401 - given with the names

PACKAGE_NAME = "agriq"
ARM_SDF_FILENAME = "jaco2_arm.sdf"
ARM_SDF_URL = f"package://{PACKAGE_NAME}/{ARM_SDF_FILENAME}"
ARM_MODEL_NAME = "jaco2"
ARM_BASE_LINK = "base_link"
ARM_BASE_FRAME = "arm_base"
END_EFFECTOR_FRAME = "end_effector"
DH_FRAME_0 = "dh_frame_0"
ARM_JOINT_NAMES = tuple(f"arm_joint_{i}" for i in range(1, ARM_JOINT_COUNT + 1))
SDF_VERSION = "1.9"


def arm_link_name(i: int) -> str:
    """Name of the link whose frame is DH frame ``i`` (0 is the base link)."""
    return ARM_BASE_LINK if i == 0 else f"link_{i}"


# The KG-3 hand's fingers, k = 1..HAND_FINGER_COUNT in the order of the finger ports
# (hand.finger_velocity_commanded, hand.finger_position_measured): link ``finger_<k>``
# on the revolute joint ``finger_joint_<k>`` of link_7.
FINGER_LINK_NAMES = tuple(f"finger_{k}" for k in range(1, HAND_FINGER_COUNT + 1))
FINGER_JOINT_NAMES = tuple(f"finger_joint_{k}" for k in range(1, HAND_FINGER_COUNT + 1))
# The collision filter group of link_7 and the fingers, which ignores itself.
HAND_COLLISION_GROUP = "hand"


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
