"""The simulation world: flat ground, one vineyard row and grape-bunch targets.

``models/vineyard.yaml`` holds the world's numbers (all estimated: a typical
vertical-shoot-positioned trellis); :func:`load_vineyard` reads it into
:class:`VineyardParameters` with ``pydrake.common.yaml.yaml_load_typed`` and checks
it; :func:`vineyard_sdf` writes the SDFormat model ``vineyard_row``, committed as
``models/vineyard_row.sdf``. ``python -m agriq_drake.world`` regenerates that file
(``--check`` only reports whether it is stale); a test compares the two.

The model (frame {O}: the model frame is the world frame; the robot drives along
the j_O axis through the origin, the row runs along j_O at ``row.lateral_offset``):

- Link ``ground``: a box ``ground.size`` wide, ``ground.thickness`` thick, whose top
  face is the plane z = 0 (a box rather than a half space, so every viewer draws it),
  welded to the world (fixed joint ``ground_weld``).
- Link ``row``, its frame on the row's centre line at y = 0, welded to the world
  (``row_weld``): posts ``post_<k>`` (cylinders) every ``row.post_spacing`` from
  ``row.first_post_y``, the fruiting wire (a thin cylinder from the first post to the
  last) at ``row.wire_height``, and the canopy, a box ``row.canopy_thickness`` across
  the row between the first and the last post. The canopy is visual only: foliage does
  not stop the arm, and the bunches hang in its face. Posts and wire collide.
- One link per grape bunch, named as its target (``grapes.targets[k].name``, e.g.
  ``grape_0``): its frame is the target, at the bunch's centre with axes parallel to
  {O}'s; a solid sphere of ``grapes.radius`` and ``grapes.mass`` (visual and
  collision, Coulomb friction ``grapes.friction``). The file gives it no joint: it is
  a free body. Its stem (``grapes.stem``) is not in the model: it is a force between
  the bunch's top and its hang point, a ``stem.length`` above that top
  (:func:`stem_hang_point`), applied by the dynamic station
  (:mod:`agriq_drake.stations.stems`).

:func:`add_vineyard` loads it into a MultibodyPlant through ``package://agriq/``, with
the bunches welded where they hang (the kinematic world, the controller's collision
plant) or free (the dynamic station).
"""

import argparse
import dataclasses
import importlib.resources
import math
import re
import sys
import typing
from pathlib import Path

from agriq_drake._yaml import ParameterError, load_checked
from agriq_drake.description import PACKAGE_NAME, SDF_VERSION, make_parser, models_directory, write_or_check
from agriq_drake.description.sdf import approx, pose_approx, pose_exact

# m/s^2, the magnitude of MultibodyPlant's default gravity field (Drake's
# UniformGravityFieldElement::kDefaultStrength), which the stems hold.
GRAVITY = 9.81
VINEYARD_YAML_FILENAME = "vineyard.yaml"
VINEYARD_SDF_FILENAME = "vineyard_row.sdf"
VINEYARD_SDF_URL = f"package://{PACKAGE_NAME}/{VINEYARD_SDF_FILENAME}"
WORLD_MODEL_NAME = "vineyard_row"
GROUND_LINK = "ground"
ROW_LINK = "row"
BUNCHES = ("welded", "free")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclasses.dataclass
class GroundParameters:
    """Flat ground: a box whose top face is z = 0, centred on the origin."""

    size: typing.List[float] = dataclasses.field(default_factory=list)  # m, along i_O, j_O
    thickness: float = math.nan


@dataclasses.dataclass
class RowParameters:
    """One vineyard row along j_O."""

    lateral_offset: float = math.nan
    first_post_y: float = math.nan
    post_count: int = 0
    post_spacing: float = math.nan
    post_height: float = math.nan
    post_radius: float = math.nan
    wire_height: float = math.nan
    wire_radius: float = math.nan
    canopy_bottom_height: float = math.nan
    canopy_top_height: float = math.nan
    canopy_thickness: float = math.nan

    def post_positions_y(self):
        """y of each post in {O}."""
        return [self.first_post_y + k * self.post_spacing for k in range(self.post_count)]

    @property
    def length(self) -> float:
        """From the first post to the last, m."""
        return (self.post_count - 1) * self.post_spacing


@dataclasses.dataclass
class GrapeTarget:
    """A grape bunch: its name (the name of its link and frame) and centre in {O}."""

    name: str = ""
    position: typing.List[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class StemParameters:
    """A bunch's stem: an axial spring-damper from the bunch's top to its hang point,
    that pulls and never pushes, and breaks for good once its tension exceeds
    ``break_tension``."""

    length: float = math.nan        # m, from the bunch's top to its hang point
    stiffness: float = math.nan     # N/m, axial
    damping: float = math.nan       # N s/m, axial
    break_tension: float = math.nan  # N


@dataclasses.dataclass
class GrapeParameters:
    radius: float = math.nan
    mass: float = math.nan
    friction: float = math.nan
    stem: StemParameters = dataclasses.field(default_factory=StemParameters)
    targets: typing.List[GrapeTarget] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class VineyardParameters:
    """Everything in ``models/vineyard.yaml``."""

    ground: GroundParameters = dataclasses.field(default_factory=GroundParameters)
    row: RowParameters = dataclasses.field(default_factory=RowParameters)
    grapes: GrapeParameters = dataclasses.field(default_factory=GrapeParameters)


def default_vineyard_file() -> Path:
    """Path of the world parameter file shipped in ``models/``."""
    return Path(str(importlib.resources.files("agriq_drake.models").joinpath(VINEYARD_YAML_FILENAME)))


def vineyard_sdf_path() -> Path:
    return models_directory() / VINEYARD_SDF_FILENAME


# ----------------------------------------------------------------------------------
# Loading and checking.

def _finite(where, value, *, positive=False, minimum=None):
    if not math.isfinite(value) or (positive and value <= 0.0) or (minimum is not None and value < minimum):
        what = "a finite number" + (" > 0" if positive else "")
        if minimum is not None:
            what += f" >= {minimum:g}"
        raise ParameterError(f"{where}: expected {what}, received {value!r}")


def _check_values(p: VineyardParameters):
    g, r, grapes = p.ground, p.row, p.grapes
    if len(g.size) != 2:
        raise ParameterError(f"vineyard.ground.size: expected 2 sizes (m), received {g.size!r}")
    for k, v in enumerate(g.size):
        _finite(f"vineyard.ground.size[{k}]", v, positive=True)
    _finite("vineyard.ground.thickness", g.thickness, positive=True)
    _finite("vineyard.row.lateral_offset", r.lateral_offset)
    _finite("vineyard.row.first_post_y", r.first_post_y)
    if r.post_count < 2:
        raise ParameterError(f"vineyard.row.post_count: expected at least 2 posts, received {r.post_count!r}")
    for key in ("post_spacing", "post_height", "post_radius", "wire_height", "wire_radius",
                "canopy_top_height", "canopy_thickness"):
        _finite(f"vineyard.row.{key}", getattr(r, key), positive=True)
    _finite("vineyard.row.canopy_bottom_height", r.canopy_bottom_height, minimum=0.0)
    if not r.wire_height < r.post_height:
        raise ParameterError(f"vineyard.row.wire_height: expected below post_height = {r.post_height!r}, "
                             f"received {r.wire_height!r}")
    if not r.canopy_bottom_height < r.canopy_top_height:
        raise ParameterError(f"vineyard.row: expected canopy_bottom_height < canopy_top_height, received "
                             f"{r.canopy_bottom_height!r} and {r.canopy_top_height!r}")
    half_x, half_y = 0.5 * g.size[0], 0.5 * g.size[1]
    across = max(r.post_radius, 0.5 * r.canopy_thickness)
    ys = r.post_positions_y()
    if abs(r.lateral_offset) + across > half_x or min(ys) - r.post_radius < -half_y \
            or max(ys) + r.post_radius > half_y:
        raise ParameterError(f"vineyard.row: the row (x = {r.lateral_offset!r}, y from {min(ys)!r} to "
                             f"{max(ys)!r}) does not lie on the ground ({g.size[0]!r} x {g.size[1]!r} m)")
    _finite("vineyard.grapes.radius", grapes.radius, positive=True)
    _finite("vineyard.grapes.mass", grapes.mass, positive=True)
    _finite("vineyard.grapes.friction", grapes.friction, positive=True)
    stem = grapes.stem
    for key in ("length", "stiffness", "damping", "break_tension"):
        _finite(f"vineyard.grapes.stem.{key}", getattr(stem, key), positive=(key != "damping"),
                minimum=0.0 if key == "damping" else None)
    weight = grapes.mass * GRAVITY
    if not stem.break_tension > weight:
        raise ParameterError(f"vineyard.grapes.stem.break_tension: expected more than the bunch's weight "
                             f"({weight:.4g} N), received {stem.break_tension!r}")
    if not weight / stem.stiffness < stem.length:
        raise ParameterError(f"vineyard.grapes.stem.stiffness: expected the bunch's weight to stretch the stem "
                             f"by less than its length ({stem.length!r} m), received {stem.stiffness!r} N/m")
    if not grapes.targets:
        raise ParameterError("vineyard.grapes.targets: expected at least one target")
    seen = {GROUND_LINK, ROW_LINK}
    for k, target in enumerate(grapes.targets):
        where = f"vineyard.grapes.targets[{k}]"
        if not _NAME.match(target.name):
            raise ParameterError(f"{where}.name: expected a name of letters, digits and '_' (not starting "
                                 f"with a digit), received {target.name!r}")
        if target.name in seen:
            raise ParameterError(f"{where}.name: {target.name!r} is used twice (or is a link of the row)")
        seen.add(target.name)
        if len(target.position) != 3 or not all(math.isfinite(v) for v in target.position):
            raise ParameterError(f"{where}.position: expected 3 finite numbers (m, in {{O}}), "
                                 f"received {target.position!r}")
        x, y, z = target.position
        if z - grapes.radius < 0.0:
            raise ParameterError(f"{where}.position: the bunch ({target.name}) must be above the ground, "
                                 f"received z = {z!r} with radius {grapes.radius!r}")
        if abs(x) > half_x or abs(y) > half_y:
            raise ParameterError(f"{where}.position: ({x!r}, {y!r}) is off the ground")


def load_vineyard(filename: str | Path | None = None, *, data: str | None = None) -> VineyardParameters:
    """Load and check the world parameters.

    Parameters
    ----------
    filename : path, optional
        A YAML file; the shipped ``models/vineyard.yaml`` by default.
    data : str, optional
        YAML text instead of a file (used by tests).

    Raises
    ------
    ParameterError
        On a missing, unknown or misspelt key (named with its path, e.g.
        ``vineyard.row: missing key 'post_spacing'``) or a value out of its range.
    """
    if data is None:
        filename = Path(filename) if filename is not None else default_vineyard_file()
        data = filename.read_text()
    params = load_checked(VineyardParameters, data, "vineyard")
    _check_values(params)
    return params


# ----------------------------------------------------------------------------------
# SDFormat writer.

_COLOURS = {"ground": "0.45 0.36 0.25 1", "post": "0.50 0.38 0.22 1", "wire": "0.70 0.70 0.72 1",
            "canopy": "0.20 0.50 0.15 0.35", "grape": "0.35 0.10 0.40 1"}


def _shape(name, pose, geometry, colour, collision=True, friction=None):
    lines = [
        f'      <visual name="{name}_visual">',
        f"        {pose}",
        f"        <geometry>{geometry}</geometry>",
        f"        <material><diffuse>{colour}</diffuse></material>",
        "      </visual>",
    ]
    if collision:
        lines += [
            f'      <collision name="{name}_collision">',
            f"        {pose}",
            f"        <geometry>{geometry}</geometry>",
        ]
        if friction is not None:
            lines.append(f"        <drake:proximity_properties><drake:mu_dynamic>{approx(friction)}</drake:mu_dynamic>"
                         f"<drake:mu_static>{approx(friction)}</drake:mu_static></drake:proximity_properties>")
        lines.append("      </collision>")
    return lines


def _box(size):
    return "<box><size>" + " ".join(approx(v) for v in size) + "</size></box>"


def _cylinder(radius, length):
    return f"<cylinder><radius>{approx(radius)}</radius><length>{approx(length)}</length></cylinder>"


def _weld(link):
    return [f'    <joint name="{link}_weld" type="fixed">', "      <parent>world</parent>",
            f"      <child>{link}</child>", "    </joint>"]


def vineyard_sdf(params: VineyardParameters) -> str:
    """SDFormat text of the world model ``vineyard_row`` (see the module docstring)."""
    g, r, grapes = params.ground, params.row, params.grapes
    ys = r.post_positions_y()
    y_mid = 0.5 * (ys[0] + ys[-1])
    lines = [
        '<?xml version="1.0"?>',
        "<!--",
        "  A vineyard row on flat ground, with grape-bunch targets, for simulating the Agri.Q.",
        "  GENERATED by agriq_drake.world.vineyard_sdf from models/vineyard.yaml;",
        "  do not edit: run `python -m agriq_drake.world` to regenerate.",
        "  The model frame is the world frame {O}; the ground and the row are welded to the world.",
        "  Each grape bunch is a free link named as its target; its frame is at the bunch's centre.",
        "-->",
        f'<sdf xmlns:drake="http://drake.mit.edu" version="{SDF_VERSION}">',
        f'  <model name="{WORLD_MODEL_NAME}">',
        f'    <link name="{GROUND_LINK}">',
        "      <!-- Top face at z = 0. -->",
        f'      {pose_exact((0, 0, 0), (0, 0, 0), "__model__")}',
    ]
    lines += _shape("ground", pose_approx((0, 0, -0.5 * g.thickness), (0, 0, 0)),
                    _box((g.size[0], g.size[1], g.thickness)), _COLOURS["ground"])
    lines += [
        "    </link>",
        *_weld(GROUND_LINK),
        f'    <link name="{ROW_LINK}">',
        "      <!-- On the row's centre line at y = 0, axes parallel to {O}'s. -->",
        f'      {pose_exact((r.lateral_offset, 0, 0), (0, 0, 0), "__model__")}',
    ]
    for k, y in enumerate(ys):
        lines += _shape(f"post_{k}", pose_approx((0, y, 0.5 * r.post_height), (0, 0, 0)),
                        _cylinder(r.post_radius, r.post_height), _COLOURS["post"])
    lines += ["      <!-- The fruiting wire, from the first post to the last (cylinder turned onto j). -->"]
    lines += _shape("wire", pose_approx((0, y_mid, r.wire_height), (math.pi / 2, 0, 0)),
                    _cylinder(r.wire_radius, r.length), _COLOURS["wire"])
    canopy_height = r.canopy_top_height - r.canopy_bottom_height
    lines += ["      <!-- The canopy volume: visual only. -->"]
    lines += _shape("canopy", pose_approx((0, y_mid, r.canopy_bottom_height + 0.5 * canopy_height), (0, 0, 0)),
                    _box((r.canopy_thickness, r.length, canopy_height)), _COLOURS["canopy"], collision=False)
    lines.append("    </link>")
    lines += _weld(ROW_LINK)
    inertia = 0.4 * grapes.mass * grapes.radius ** 2
    for target in grapes.targets:
        lines += [
            f'    <link name="{target.name}">',
            f'      {pose_exact(target.position, (0, 0, 0), "__model__")}',
            "      <inertial>",
            f"        <!-- [estimated] a uniform solid sphere of grapes.mass, r = {approx(grapes.radius)} m -->",
            f"        <mass>{approx(grapes.mass)}</mass>",
            "        <inertia>",
            f"          <ixx>{approx(inertia)}</ixx><ixy>0</ixy><ixz>0</ixz>",
            f"          <iyy>{approx(inertia)}</iyy><iyz>0</iyz>",
            f"          <izz>{approx(inertia)}</izz>",
            "        </inertia>",
            "      </inertial>",
        ]
        lines += _shape("bunch", pose_approx((0, 0, 0), (0, 0, 0)),
                        f"<sphere><radius>{approx(grapes.radius)}</radius></sphere>", _COLOURS["grape"],
                        friction=grapes.friction)
        lines.append("    </link>")
    lines += ["  </model>", "</sdf>"]
    return "\n".join(lines) + "\n"


def stem_hang_point(grapes: GrapeParameters, target: GrapeTarget):
    """Where the stem of the bunch ``target`` hangs from, in {O} (3): ``grapes.stem.length``
    above the bunch's top."""
    x, y, z = target.position
    return [x, y, z + grapes.radius + grapes.stem.length]


def add_vineyard(plant, *, bunches="welded", vineyard=None):
    """Add ``models/vineyard_row.sdf`` to ``plant`` (not finalized); with ``vineyard`` (a
    VineyardParameters), the model generated from it (:func:`vineyard_sdf`) instead, as that
    file is from ``models/vineyard.yaml`` (a campaign's drawn row).

    Parameters
    ----------
    plant : MultibodyPlant
    bunches : {"welded", "free"}
        ``"welded"`` (default): each bunch welded to the world at its target, where it
        hangs (no coordinates: the kinematic station's geometry and the controller's
        collision plant); ``"free"``: each bunch a free body (the plant gives it a
        6-dof floating joint at Finalize), starting at its target (the dynamic station,
        which hangs it from its stem).

    Returns
    -------
    ModelInstanceIndex
    """
    if bunches not in BUNCHES:
        raise ValueError(f"bunches: expected one of {BUNCHES}, received {bunches!r}")
    parser = make_parser(plant)
    parser.SetStrictParsing()  # the generated file parses without a warning; keep it so
    if vineyard is None:
        (instance,) = parser.AddModels(url=VINEYARD_SDF_URL)
    else:
        (instance,) = parser.AddModelsFromString(vineyard_sdf(vineyard), "sdf")
    if bunches == "welded":
        for body in bunch_bodies(plant, instance):
            plant.WeldFrames(plant.world_frame(), body.body_frame(), plant.GetDefaultFloatingBaseBodyPose(body))
    return instance


def bunch_bodies(plant, instance):
    """The bunches of the world model ``instance`` in ``plant``: its bodies but the ground
    and the row, in the file's order (that of ``grapes.targets``)."""
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(instance)]
    return [body for body in bodies if body.name() not in (GROUND_LINK, ROW_LINK)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agriq_drake.world",
                                     description="Regenerate models/vineyard_row.sdf from models/vineyard.yaml.")
    parser.add_argument("--parameters", type=Path, default=None,
                        help="world parameter file (default: the shipped models/vineyard.yaml)")
    parser.add_argument("--output", type=Path, default=None, help=f"output file (default: {vineyard_sdf_path()})")
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if the output file differs from what would be written")
    args = parser.parse_args(argv)
    text = vineyard_sdf(load_vineyard(args.parameters))
    output = args.output if args.output is not None else vineyard_sdf_path()
    return write_or_check([(output, text)], args.check, "python -m agriq_drake.world")


if __name__ == "__main__":
    sys.exit(main())
