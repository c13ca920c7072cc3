"""Robot parameters: dataclasses and the loader of ``models/agriq_parameters.yaml``.

The YAML file is the single home of the robot's numbers. It is read with
``pydrake.common.yaml.yaml_load_typed`` and then checked: every key of the schema
must be present (a misspelt key is rejected by the typed loader, a missing one by
:func:`_check_keys`), and the values must make physical sense.
"""


import dataclasses
import importlib.resources
import math
import typing
from pathlib import Path

from agriq_drake._yaml import ParameterError, load_checked

__all__ = ["ParameterError", "load_robot_parameters", "RobotParameters", "ARM_JOINT_COUNT", "HAND_FINGER_COUNT"]

# The Jaco2 j2s7s300: 7 joints (and 3 fingers). The one definition; agriq_drake.description.names
# gives it with the models' names.
ARM_JOINT_COUNT = 7
# The fingers of the Kinova KG-3 hand (Drake's kJacoDefaultArmNumFingers,
# manipulation/kinova_jaco/jaco_constants.h).
HAND_FINGER_COUNT = 3



@dataclasses.dataclass
class Jaco2Lengths:
    """Link lengths of the Kinova DH convention, metres."""

    D1: float = math.nan
    D2: float = math.nan
    D3: float = math.nan
    D4: float = math.nan
    D5: float = math.nan
    D6: float = math.nan
    D7: float = math.nan
    e2: float = math.nan


@dataclasses.dataclass
class ArmJointParameters:
    """One arm joint: position limits (None for a continuous joint), speed limit."""

    name: str = ""
    lower_deg: typing.Optional[float] = None
    upper_deg: typing.Optional[float] = None
    speed_limit_deg_per_s: float = math.nan

    @property
    def continuous(self) -> bool:
        return self.lower_deg is None


@dataclasses.dataclass
class Jaco2Parameters:
    """The Kinova Jaco2 arm (j2s7s300)."""

    model: str = ""
    lengths: Jaco2Lengths = dataclasses.field(default_factory=Jaco2Lengths)
    joints: typing.List[ArmJointParameters] = dataclasses.field(default_factory=list)

    def position_limits_rad(self):
        """(lower, upper) lists in radians; -inf/+inf for continuous joints."""
        lower = [-math.inf if j.continuous else math.radians(j.lower_deg) for j in self.joints]
        upper = [math.inf if j.continuous else math.radians(j.upper_deg) for j in self.joints]
        return lower, upper

    def speed_limits_rad_per_s(self):
        return [math.radians(j.speed_limit_deg_per_s) for j in self.joints]


@dataclasses.dataclass
class BaseParameters:
    """The articulated two-module base (paper sec. 2.2). SI units, angles as named."""

    wheel_radius: float = math.nan
    track_width: float = math.nan
    module_distance: float = math.nan
    articulation_limit_deg: float = math.nan
    wheel_speed_limit: float = math.nan
    yaw_rate_limit: float = math.nan
    control_period: float = math.nan

    @property
    def articulation_limit(self) -> float:
        """|delta| limit, rad."""
        return math.radians(self.articulation_limit_deg)


@dataclasses.dataclass
class PitchParameters:
    """The panel pitch hinge about j_B."""

    hinge_position: typing.List[float] = dataclasses.field(default_factory=list)
    lower_deg: float = math.nan
    upper_deg: float = math.nan
    rate_limit: float = math.nan

    @property
    def limits(self):
        """(lower, upper) of gamma, rad."""
        return math.radians(self.lower_deg), math.radians(self.upper_deg)


@dataclasses.dataclass
class MountParameters:
    """Offset of the arm base frame {R} from the pitch hinge, in the panel frame."""

    offset: typing.List[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class BodyParameters:
    """Shapes and masses of the base for the robot description (no kinematics)."""

    module_length: float = math.nan
    module_width: float = math.nan
    module_height: float = math.nan
    module_bottom_height: float = math.nan
    wheel_spacing: float = math.nan
    wheel_width: float = math.nan
    module_mass: float = math.nan
    wheel_mass: float = math.nan
    panel_size: typing.List[float] = dataclasses.field(default_factory=list)
    panel_mass: float = math.nan


@dataclasses.dataclass
class ContainerParameters:
    """The sample container on the panel, and where the gripper releases a sample into it."""

    # Centre of the container's bottom face, in the panel frame (m).
    position: typing.List[float] = dataclasses.field(default_factory=list)
    # Outer size along i, j, k of the panel frame (m).
    size: typing.List[float] = dataclasses.field(default_factory=list)
    # Height of {E} above the container's top face at the release, gripper pointing down (m).
    release_height: float = math.nan
    # The release spots: a grid of cells over the floor, [along i, along j]; the k-th
    # sample released goes to cell k modulo their number (see planning.pick.release_points).
    cells: typing.List[int] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class HandParameters:
    """The KG-3 hand's fingers, each one joint in Drake's finger convention (0 open)."""

    # Angle of a finger closed on nothing (rad).
    closed_rad: float = math.nan
    # |finger velocity| (rad/s).
    speed_limit: float = math.nan


@dataclasses.dataclass
class RobotParameters:
    """Everything in ``models/agriq_parameters.yaml``."""

    arm: Jaco2Parameters = dataclasses.field(default_factory=Jaco2Parameters)
    hand: HandParameters = dataclasses.field(default_factory=HandParameters)
    base: BaseParameters = dataclasses.field(default_factory=BaseParameters)
    pitch: PitchParameters = dataclasses.field(default_factory=PitchParameters)
    mount: MountParameters = dataclasses.field(default_factory=MountParameters)
    body: BodyParameters = dataclasses.field(default_factory=BodyParameters)
    container: ContainerParameters = dataclasses.field(default_factory=ContainerParameters)


def default_parameter_file() -> Path:
    """Path of the parameter file shipped in ``models/``."""
    return Path(str(importlib.resources.files("agriq_drake.models").joinpath("agriq_parameters.yaml")))


def _check_arm(arm: Jaco2Parameters) -> None:
    for key, value in dataclasses.asdict(arm.lengths).items():
        if not (math.isfinite(value) and value >= 0.0):
            raise ParameterError(f"arm.lengths.{key}: expected a finite length >= 0 m, received {value!r}")
    if len(arm.joints) != ARM_JOINT_COUNT:
        raise ParameterError(f"arm.joints: expected {ARM_JOINT_COUNT} joints, received {len(arm.joints)}")
    for k, joint in enumerate(arm.joints):
        where = f"arm.joints[{k}] ({joint.name})"
        if (joint.lower_deg is None) != (joint.upper_deg is None):
            raise ParameterError(f"{where}: expected both limits or neither (continuous), received "
                                 f"lower_deg={joint.lower_deg!r}, upper_deg={joint.upper_deg!r}")
        if not joint.continuous:
            lo, hi = joint.lower_deg, joint.upper_deg
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi <= 360.0):
                raise ParameterError(f"{where}: expected 0 <= lower_deg < upper_deg <= 360 (raw Kinova "
                                     f"angles), received lower_deg={lo!r}, upper_deg={hi!r}")
        if not (math.isfinite(joint.speed_limit_deg_per_s) and joint.speed_limit_deg_per_s > 0.0):
            raise ParameterError(f"{where}.speed_limit_deg_per_s: expected a finite speed > 0, "
                                 f"received {joint.speed_limit_deg_per_s!r}")


def _check_positive(where, value, what="a finite number > 0"):
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"{where}: expected {what}, received {value!r}")


def _check_vector(where, value):
    if len(value) != 3 or not all(math.isfinite(x) for x in value):
        raise ParameterError(f"{where}: expected 3 finite numbers (m), received {value!r}")


def _check_base(base: BaseParameters, pitch: PitchParameters, mount: MountParameters) -> None:
    for key, value in dataclasses.asdict(base).items():
        _check_positive(f"base.{key}", value)
    if base.articulation_limit_deg >= 90.0:
        raise ParameterError(f"base.articulation_limit_deg: expected < 90, received {base.articulation_limit_deg!r}")
    _check_vector("pitch.hinge_position", pitch.hinge_position)
    lo, hi = pitch.lower_deg, pitch.upper_deg
    if not (math.isfinite(lo) and math.isfinite(hi) and -90.0 < lo < hi < 90.0):
        raise ParameterError(f"pitch: expected -90 < lower_deg < upper_deg < 90, received "
                             f"lower_deg={lo!r}, upper_deg={hi!r}")
    _check_positive("pitch.rate_limit", pitch.rate_limit)
    _check_vector("mount.offset", mount.offset)


def _check_body(body: BodyParameters) -> None:
    for key, value in dataclasses.asdict(body).items():
        if key == "panel_size":
            if len(value) != 3 or not all(math.isfinite(x) and x > 0.0 for x in value):
                raise ParameterError(f"body.panel_size: expected 3 finite sizes > 0 (m), received {value!r}")
        else:
            _check_positive(f"body.{key}", value)


def _check_container(container: ContainerParameters) -> None:
    _check_vector("container.position", container.position)
    if len(container.size) != 3 or not all(math.isfinite(x) and x > 0.0 for x in container.size):
        raise ParameterError(f"container.size: expected 3 finite sizes > 0 (m), received {container.size!r}")
    _check_positive("container.release_height", container.release_height)
    if (len(container.cells) != 2 or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                                             for n in container.cells)):
        raise ParameterError(f"container.cells: expected 2 whole numbers >= 1 (cells along i and j), "
                             f"received {container.cells!r}")


def _check_hand(hand: HandParameters) -> None:
    _check_positive("hand.closed_rad", hand.closed_rad)
    _check_positive("hand.speed_limit", hand.speed_limit)


def load_robot_parameters(filename: str | Path | None = None, *, data: str | None = None) -> RobotParameters:
    """Load and check the robot parameters.

    Parameters
    ----------
    filename : path, optional
        A YAML file; the shipped ``models/agriq_parameters.yaml`` by default.
    data : str, optional
        YAML text instead of a file (used by tests).

    Raises
    ------
    ParameterError
        On an unknown, misspelt or missing key, or a value out of its range.
    """
    if data is None:
        filename = Path(filename) if filename is not None else default_parameter_file()
        data = filename.read_text()
    params = load_checked(RobotParameters, data, "parameters")
    _check_arm(params.arm)
    _check_base(params.base, params.pitch, params.mount)
    _check_body(params.body)
    _check_container(params.container)
    _check_hand(params.hand)
    return params
