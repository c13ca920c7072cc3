"""The Scenario of a runnable diagram and its loader (``diagrams/scenarios.yaml``).

A scenario file holds named scenarios; each lists only the fields that differ
from the defaults below. ``load_scenario`` reads one by name with
``yaml_load_typed`` and applies an optional override text on top (the command
line's ``--scenario_text``), as Drake's hardware_sim does. A misspelt key is an
error that names it; values are checked against their ranges.
"""

import dataclasses
import importlib.resources
import math
import typing
from pathlib import Path

from agriq_drake._yaml import ParameterError
from agriq_drake.checks import check_time
from agriq_drake.timing import TIMING

STATIONS = ("dynamic", "kinematic", "hardware")
PLACEMENT_MODES = ("exact", "barycenter")
BASE_INTERFACES = ("velocity", "setpoint")
PLANNING = ("inline", "background")  # agriq_drake.systems.planning_worker.PLANNING_MODES


class ScenarioError(ParameterError):
    """A scenario file or override has an unknown key or a value out of range."""


@dataclasses.dataclass
class Scenario:
    # Which station the controller drives: "dynamic" (MultibodyPlant, SAP),
    # "kinematic" (integrated kinematics) or "hardware" (LCM drivers).
    station: str = "dynamic"
    # Simulated time the task may take at most, s.
    simulation_duration: float = 300.0
    # The MultibodyPlant's discrete time step, s (dynamic station).
    plant_time_step: float = 0.002
    # The controller's period, s: the Jaco2 expects commands at 100 Hz.
    control_period: float = TIMING.control_period
    # Grape targets of the world to sample, by name; empty: all of them, in order.
    targets: typing.List[str] = dataclasses.field(default_factory=list)
    # Initial base state: x1 (m), y1 (m), phi1 (deg), delta (deg), gamma (deg).
    initial_base: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 90.0, 0.0, 5.73])
    # Initial arm joint angles, raw Kinova (deg): the stowed pose, elbow folded. The
    # arm returns here before every base motion.
    initial_arm: typing.List[float] = dataclasses.field(
        default_factory=lambda: [0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])
    # Base placement: "exact" (best c_mod at the target) or "barycenter" (the paper's).
    placement_mode: str = "exact"
    # Threshold of the optimal area and of "reachable well enough". Lower than the
    # paper's 0.4 (agriq_drake.planning.manipulability_map.DEFAULT_C_MOD_MIN): the exact
    # placement's best c_mod for the row's bunches is 0.30-0.32, and the articulation's
    # drift under a real drive takes some of them just under 0.3.
    c_mod_min: float = 0.25
    # Allowed row travel of one placement, m (min, max).
    travel: typing.List[float] = dataclasses.field(default_factory=lambda: [-1.5, 1.5])
    # Perception noise: root-mean-square length of the target position's error, m
    # (Gaussian, the same on each axis: standard deviation noise / sqrt(3) per axis).
    perception_noise: float = 0.0
    # Observations of the target averaged after the base motion (the arm aims at
    # their mean pose): the supervisor looks this many times from where the base
    # stopped.
    perception_samples: int = 4
    # Seed of the perception noise.
    seed: int = 0
    # How the hardware station drives the base: "velocity" (wheel speeds and pitch
    # rate on AGRIQ_BASE_COMMAND, status on AGRIQ_BASE_STATUS) or "setpoint" (the
    # placement on AGRIQ_BASE_SETPOINT for `agriq base-bridge`; no status comes back).
    base_interface: str = "velocity"
    # Where the base placement and the arm's IK are solved: "inline" (in the control
    # tick that asks: reproducible, the simulation's default) or "background" (a
    # worker process, while the control loop keeps its 100 Hz: the robot's, see
    # agriq_drake/systems/planning_worker.py).
    planning: str = "inline"
    # LCM bus of the hardware station ("memq://null": no LCM).
    lcm_url: str = "memq://null"
    # Folder for the report, the replay and the diagram picture.
    output_folder: str = "out/sim"


def initial_coordinates(scenario):
    """q (12) at the start: the scenario's base state and arm, in the model's units (m, rad)."""
    import numpy as np

    from agriq_drake.poses import base_state_from_degrees

    return np.concatenate([base_state_from_degrees(scenario.initial_base), np.radians(scenario.initial_arm)])


def default_scenario_file() -> Path:
    """Path of ``diagrams/scenarios.yaml`` (installed as ``agriq_drake.diagrams``)."""
    return Path(str(importlib.resources.files("agriq_drake.diagrams").joinpath("scenarios.yaml")))


def load_scenario(filename=None, *, scenario_name="Default", scenario_text="{}"):
    """Load one named scenario and apply an override on top.

    Parameters
    ----------
    filename : path, optional
        The scenario file; ``diagrams/scenarios.yaml`` by default.
    scenario_name : str
        The top-level key of the scenario in the file.
    scenario_text : str
        YAML mapping applied over the loaded scenario (e.g. "{station: kinematic}").

    Raises
    ------
    ScenarioError
        Unknown scenario name, unknown or misspelt key, or a value out of range.
    """
    from pydrake.common.yaml import yaml_load, yaml_load_typed

    path = Path(filename) if filename is not None else default_scenario_file()
    text = path.read_text()
    names = yaml_load(data=text) or {}
    if scenario_name not in names:
        raise ScenarioError(f"scenario_name: expected one of {sorted(names)} in {path}, received {scenario_name!r}")
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text, child_name=scenario_name)
        scenario = yaml_load_typed(schema=Scenario, data=scenario_text, defaults=scenario)
    except RuntimeError as error:  # an unknown key: pydrake names it
        raise ScenarioError(f"scenario {scenario_name!r}: {error}") from None
    check_scenario(scenario)
    return scenario


def check_scenario(scenario):
    """Raise ScenarioError naming the first field out of its range."""
    def fail(field, expected):
        raise ScenarioError(f"scenario.{field}: expected {expected}, received {getattr(scenario, field)!r}")

    if scenario.station not in STATIONS:
        fail("station", f"one of {STATIONS}")
    if scenario.placement_mode not in PLACEMENT_MODES:
        fail("placement_mode", f"one of {PLACEMENT_MODES}")
    if scenario.base_interface not in BASE_INTERFACES:
        fail("base_interface", f"one of {BASE_INTERFACES}")
    if scenario.planning not in PLANNING:
        fail("planning", f"one of {PLANNING}")
    for field in ("simulation_duration", "plant_time_step", "control_period"):
        try:
            check_time(f"scenario.{field}", getattr(scenario, field))
        except ValueError as error:
            raise ScenarioError(str(error)) from None
    if not (0.0 <= scenario.c_mod_min < 1.0):
        fail("c_mod_min", "a number in [0, 1)")
    if not 1 <= scenario.perception_samples <= 100:
        fail("perception_samples", "an integer in [1, 100]")
    if not (math.isfinite(scenario.perception_noise) and scenario.perception_noise >= 0.0):
        fail("perception_noise", "a finite length >= 0 m")
    if len(scenario.initial_base) != 5 or not all(math.isfinite(x) for x in scenario.initial_base):
        fail("initial_base", "5 finite numbers (x1 m, y1 m, phi1 deg, delta deg, gamma deg)")
    if len(scenario.initial_arm) != 7 or not all(math.isfinite(x) for x in scenario.initial_arm):
        fail("initial_arm", "7 finite joint angles (deg, raw Kinova)")
    travel = scenario.travel
    if len(travel) != 2 or not all(math.isfinite(x) for x in travel) or not travel[0] <= 0.0 <= travel[1]:
        fail("travel", "(min, max) finite m with min <= 0 <= max")
    if len(set(scenario.targets)) != len(scenario.targets):
        fail("targets", "distinct names")
