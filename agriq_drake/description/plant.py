"""Where the models live, and loading them into a MultibodyPlant through ``package://agriq/...``."""

import importlib.resources
from pathlib import Path

import numpy as np

from agriq_drake.description.names import (ARM_BASE_FRAME, ARM_JOINT_NAMES, ARM_SDF_FILENAME, ARM_SDF_URL,
                                           ARTICULATION_JOINT, FRONT_MODULE, PACKAGE_NAME, PITCH_JOINT,
                                           PLANAR_JOINT_NAME, ROBOT_SDF_FILENAME, ROBOT_SDF_URL)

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
              (ARTICULATION_JOINT, PITCH_JOINT, *ARM_JOINT_NAMES)]
    positions = [planar.position_start() + k for k in range(3)] + [j.position_start() for j in joints]
    velocities = [planar.velocity_start() + k for k in range(3)] + [j.velocity_start() for j in joints]
    return np.array(positions), np.array(velocities)
