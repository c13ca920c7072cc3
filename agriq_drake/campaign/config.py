"""A campaign's configuration: how many rows, and the distribution of everything that varies.

Loaded like a scenario (:func:`agriq_drake.scenario.load_scenario`): a YAML file maps names
to campaigns (``diagrams/campaigns.yaml`` by default), every key checked against
:class:`CampaignConfig` (an unknown or misspelt key is an error that names it), and
``campaign_text`` applies YAML over the named entry.

Each run of a campaign is one vineyard row, drawn from a generator seeded with
(``seed``, run index), so a run's row is the same whoever runs it and however many
workers there are (:mod:`agriq_drake.campaign.draws`). What is drawn:

- ``row``: the number of bunches, and for each its place along the row, its height, its
  distance from the robot's path and its approach orientation (uniform in each range;
  bunches at least ``min_spacing`` apart along the row);
- ``perception_noise``: the station's perception error (m RMS, uniform in the range);
- ``mismatch``: the simulated robot's dimensions, each estimated parameter of
  ``models/agriq_parameters.yaml`` drawn about its nominal value (normal, the standard
  deviation given), while the controller plans with the nominal ones.
"""

import dataclasses
import importlib.resources
import math
import typing
from pathlib import Path

from agriq_drake._yaml import ParameterError, load_named

__all__ = ["CampaignConfig", "RowDistribution", "Mismatch", "CampaignError", "load_campaign",
           "default_campaign_file", "check_campaign"]


class CampaignError(ParameterError):
    """A campaign file or value that cannot be used (the message names the field)."""


def _factory(value):
    if dataclasses.is_dataclass(value) or callable(value):
        return dataclasses.field(default_factory=value)
    return dataclasses.field(default_factory=lambda: list(value))


@dataclasses.dataclass
class RowDistribution:
    """The bunches of one row: how many, and where (uniform in each [low, high] range)."""

    # How many bunches the row has: uniform over [low, high], integers.
    bunches: typing.List[int] = _factory([3, 3])
    # m, y in {O}: the bunch's place along the row (the robot's path is the j_O axis).
    along: typing.List[float] = _factory([-2.0, 2.0])
    # m, z in {O}: the bunch's centre above the ground (the fruit zone of models/vineyard.yaml).
    height: typing.List[float] = _factory([0.55, 0.95])
    # m, x in {O}: the bunch's centre from the robot's path (the canopy's face is at 0.55 m).
    distance: typing.List[float] = _factory([0.45, 0.58])
    # deg: the approach turned about the vertical from straight across the row.
    approach_yaw_deg: typing.List[float] = _factory([-15.0, 15.0])
    # m: the least distance along the row between two bunches of a row.
    min_spacing: float = 0.3


@dataclasses.dataclass
class Mismatch:
    """The simulated robot's estimated dimensions about their nominal values: the standard
    deviation of a normal draw for each (0: the nominal value). The controller always plans
    with the nominal parameters."""

    # m, base.module_distance (b of eq. 4-5) [estimated].
    module_distance: float = 0.0
    # m, each axis of pitch.hinge_position (p_BH) [estimated].
    hinge_position: float = 0.0
    # m, each axis of mount.offset (the arm's base on the panel) [estimated].
    mount_offset: float = 0.0
    # m, base.wheel_radius (the tyre's rolling radius under load).
    wheel_radius: float = 0.0


@dataclasses.dataclass
class CampaignConfig:
    """One campaign: ``runs`` rows of the scenario ``scenario_name`` of ``scenario_file``
    (with ``scenario_text`` over it), each drawn from these distributions."""

    # How many runs (rows).
    runs: int = 40
    # The seed of every draw: run k draws from numpy's generator seeded with [seed, k].
    seed: int = 0
    # The scenario every run starts from ("" : diagrams/scenarios.yaml), its name and YAML over it.
    scenario_file: str = ""
    scenario_name: str = "Default"
    scenario_text: str = "{station: !Kinematic {}}"
    # s of wall-clock time after which a run is stopped and recorded as timed out.
    run_timeout: float = 900.0
    row: RowDistribution = _factory(RowDistribution)
    # m RMS: the perception's error, uniform over [low, high].
    perception_noise: typing.List[float] = _factory([0.0, 0.0])
    mismatch: Mismatch = _factory(Mismatch)


def default_campaign_file() -> Path:
    """Path of ``diagrams/campaigns.yaml`` (installed as ``agriq_drake.diagrams``)."""
    return Path(str(importlib.resources.files("agriq_drake.diagrams").joinpath("campaigns.yaml")))


def load_campaign(filename=None, *, campaign_name="Default", campaign_text="{}"):
    """The campaign ``campaign_name`` of ``filename`` (``diagrams/campaigns.yaml`` by default),
    ``campaign_text`` (YAML) applied over it; CampaignError naming the field otherwise."""
    path = Path(filename) if filename is not None else default_campaign_file()
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise CampaignError(f"campaign file {path}: expected a readable YAML file, received "
                            f"{type(error).__name__}: {error}") from None
    config = load_named(CampaignConfig, text, path, campaign_name, campaign_text, kind="campaign",
                        error=CampaignError)
    check_campaign(config)
    return config


def _range(where, value, *, low=-math.inf, high=math.inf, integer=False):
    kind = "integers" if integer else "numbers"
    ok = (len(value) == 2 and all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
          and value[0] <= value[1] and low <= value[0] and value[1] <= high
          and (not integer or all(float(v).is_integer() for v in value)))
    if not ok:
        raise CampaignError(f"campaign.{where}: expected [low, high], two finite {kind} with "
                            f"{low:g} <= low <= high <= {high:g}, received {list(value)}")


def check_campaign(config):
    """CampaignError naming the first field of ``config`` out of its range."""
    if not (isinstance(config.runs, int) and config.runs >= 1):
        raise CampaignError(f"campaign.runs: expected an integer >= 1, received {config.runs!r}")
    if not (isinstance(config.seed, int) and config.seed >= 0):
        raise CampaignError(f"campaign.seed: expected an integer >= 0, received {config.seed!r}")
    if not (math.isfinite(config.run_timeout) and config.run_timeout > 0.0):
        raise CampaignError(f"campaign.run_timeout: expected a finite time > 0 s, received {config.run_timeout!r}")
    row = config.row
    _range("row.bunches", row.bunches, low=1, high=50, integer=True)
    _range("row.along", row.along)
    _range("row.height", row.height, low=0.0)
    _range("row.distance", row.distance, low=0.0)
    _range("row.approach_yaw_deg", row.approach_yaw_deg, low=-90.0, high=90.0)
    if not (math.isfinite(row.min_spacing) and row.min_spacing >= 0.0):
        raise CampaignError(f"campaign.row.min_spacing: expected a finite distance >= 0 m, received "
                            f"{row.min_spacing!r}")
    room = row.along[1] - row.along[0]
    if row.min_spacing * (row.bunches[1] - 1) > room:
        raise CampaignError(f"campaign.row: expected room for {row.bunches[1]} bunches {row.min_spacing} m apart, "
                            f"received row.along {list(row.along)} ({room:g} m)")
    _range("perception_noise", config.perception_noise, low=0.0)
    for field in dataclasses.fields(Mismatch):
        value = getattr(config.mismatch, field.name)
        if not (math.isfinite(value) and value >= 0.0):
            raise CampaignError(f"campaign.mismatch.{field.name}: expected a finite standard deviation >= 0 m, "
                                f"received {value!r}")
