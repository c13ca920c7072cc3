"""What one run of a campaign draws: its row of bunches, its perception noise and its robot.

Run k of a campaign seeded s draws everything from ``numpy.random.default_rng([s, k])``,
in a fixed order, so the run is the same on any worker and in any campaign of that seed
(:func:`draw_run`). The draw is plain data (a :class:`RunDraw`), recorded with the run.
"""

import copy
import dataclasses
import math
import typing

import numpy as np

__all__ = ["RunDraw", "Bunch", "draw_run", "true_parameters", "drawn_vineyard", "drawn_poses"]


@dataclasses.dataclass(frozen=True)
class Bunch:
    """One drawn bunch: its name, centre in {O} (m) and approach yaw (deg, about k_O)."""

    name: str
    position: typing.Tuple[float, float, float]
    approach_yaw_deg: float


@dataclasses.dataclass(frozen=True)
class RunDraw:
    """Everything run ``index`` of a campaign drew."""

    index: int
    # The scenario's random_seed for this run (the perception's error stream).
    scenario_seed: int
    bunches: typing.Tuple[Bunch, ...]
    perception_noise: float
    # The simulated robot's parameters that differ from the nominal ones: name -> value
    # (module_distance, wheel_radius: m; hinge_position, mount_offset: 3 values, m).
    mismatch: typing.Dict[str, typing.Any]

    def as_dict(self):
        return {"index": self.index, "scenario_seed": self.scenario_seed,
                "bunches": [dataclasses.asdict(b) | {"position": list(b.position)} for b in self.bunches],
                "perception_noise": self.perception_noise, "mismatch": dict(self.mismatch)}


def _uniform(rng, bounds):
    low, high = float(bounds[0]), float(bounds[1])
    return low if low == high else float(rng.uniform(low, high))


def _along(rng, count, bounds, spacing):
    """``count`` places in ``bounds`` (m), sorted, each at least ``spacing`` from the next."""
    low, high = float(bounds[0]), float(bounds[1])
    # Spaced draws: sort count uniform draws over the room left once the spacings are taken out,
    # then add k spacings to the k-th: uniform over the rows that keep the spacing, no retries.
    room = high - low - spacing * (count - 1)
    if room < 0.0:
        raise ValueError(f"row.along: expected room for {count} bunches {spacing} m apart, received {list(bounds)}")
    places = np.sort(rng.uniform(0.0, room, size=count)) if room > 0.0 else np.zeros(count)
    return [low + float(x) + k * spacing for k, x in enumerate(places)]


def draw_run(config, index):
    """The :class:`RunDraw` of run ``index`` of the campaign ``config`` (a CampaignConfig)."""
    rng = np.random.default_rng([config.seed, index])
    row = config.row
    count = int(rng.integers(int(row.bunches[0]), int(row.bunches[1]) + 1))
    along = _along(rng, count, row.along, row.min_spacing)
    bunches = []
    for k, y in enumerate(along):
        x = _uniform(rng, row.distance)
        z = _uniform(rng, row.height)
        yaw = _uniform(rng, row.approach_yaw_deg)
        bunches.append(Bunch(f"bunch_{k}", (x, y, z), yaw))
    noise = _uniform(rng, config.perception_noise)
    mismatch = {}
    m = config.mismatch
    # Always drawn, in this order, so that a zero deviation changes no other draw.
    module = float(rng.normal(0.0, 1.0))
    hinge = rng.normal(0.0, 1.0, size=3)
    mount = rng.normal(0.0, 1.0, size=3)
    wheel = float(rng.normal(0.0, 1.0))
    if m.module_distance > 0.0:
        mismatch["module_distance"] = module * m.module_distance
    if m.hinge_position > 0.0:
        mismatch["hinge_position"] = (hinge * m.hinge_position).tolist()
    if m.mount_offset > 0.0:
        mismatch["mount_offset"] = (mount * m.mount_offset).tolist()
    if m.wheel_radius > 0.0:
        mismatch["wheel_radius"] = wheel * m.wheel_radius
    seed = int(rng.integers(0, 2**31 - 1))
    return RunDraw(index, seed, tuple(bunches), noise, mismatch)


def true_parameters(nominal, draw):
    """The simulated robot's RobotParameters: ``nominal`` with ``draw``'s mismatch added
    (each a change from the nominal value, in m)."""
    if not draw.mismatch:
        return nominal
    true = copy.deepcopy(nominal)
    changes = draw.mismatch
    if "module_distance" in changes:
        true.base.module_distance = nominal.base.module_distance + changes["module_distance"]
    if "wheel_radius" in changes:
        true.base.wheel_radius = nominal.base.wheel_radius + changes["wheel_radius"]
    if "hinge_position" in changes:
        true.pitch.hinge_position = [a + b for a, b in zip(nominal.pitch.hinge_position, changes["hinge_position"])]
    if "mount_offset" in changes:
        true.mount.offset = [a + b for a, b in zip(nominal.mount.offset, changes["mount_offset"])]
    for name, value in (("base.module_distance", true.base.module_distance),
                        ("base.wheel_radius", true.base.wheel_radius)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"mismatch: expected a drawn {name} > 0 m, received {value!r} (a deviation too large "
                             f"for the nominal value)")
    return true


def drawn_vineyard(nominal, draw):
    """The world of ``nominal`` (VineyardParameters) with ``draw``'s bunches as its targets."""
    from agriq_drake.world import GrapeTarget

    world = copy.deepcopy(nominal)
    world.grapes.targets = [GrapeTarget(name=b.name, position=list(b.position)) for b in draw.bunches]
    return world


def drawn_poses(draw):
    """The grasp poses X_OT (N, 4, 4) of ``draw``'s bunches, each approached at its yaw."""
    from agriq_drake.stations.perception import grasp_pose

    return np.array([grasp_pose(b.position, math.radians(b.approach_yaw_deg)) for b in draw.bunches])
