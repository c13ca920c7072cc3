"""The Scenario of a runnable diagram and its loader (``diagrams/scenarios.yaml``).

A Scenario is composed the way Drake's ``examples/hardware_sim`` composes its own:
Drake's config types where they exist (``SimulatorConfig``, ``MultibodyPlantConfig``,
``DrakeLcmParams`` under ``lcm_buses``), typed sub-configs for the rest, and a union of
typed configs where a scenario picks one of several kinds (the station, the base's
driver, where planning runs). In YAML a union member is written with its type as a tag::

    station: !Kinematic {}
    controller: {planning: !Background {}}

An untagged mapping is the union's first type (``station: {perception_noise: 0.01}`` is
a ``Dynamic`` station).

A scenario file holds named scenarios; each lists only the fields that differ from
the defaults below. :func:`load_scenario` reads one by name with ``yaml_load_typed``
and applies an override text on top (the command line's ``--scenario_text``). A
misspelt key is an error that names it; values are checked against their ranges.
"""

import dataclasses
import importlib.resources
import math
import os
import typing
from pathlib import Path

from pydrake.lcm import DrakeLcmParams
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

from agriq_drake._yaml import ParameterError, load_named
from agriq_drake.checks import check_time
from agriq_drake.params import ARM_JOINT_COUNT
from agriq_drake.timing import TIMING

__all__ = ["Scenario", "Task", "PlacementConfig", "ControllerConfig", "Inline", "Background", "Dynamic", "Kinematic",
           "Hardware", "BaseVelocityDriver", "BaseSetpointDriver", "ScenarioError", "load_scenario",
           "check_scenario", "initial_coordinates", "scenario_as_dict", "PLACEMENT_MODES", "DEFAULT_LCM_BUS",
           "SIMULATED_STATIONS", "ROBOT_PARAMETERS_URL", "WORLD_URL", "ScenarioFiles", "load_scenario_files",
           "resolve_file"]

PLACEMENT_MODES = ("exact", "barycenter")
# The bus the hardware station and the emulator use unless a scenario names another.
DEFAULT_LCM_BUS = "default"
# The parameter files shipped in models/ (the package ``agriq``; models/package.xml).
ROBOT_PARAMETERS_URL = "package://agriq/agriq_parameters.yaml"
WORLD_URL = "package://agriq/vineyard.yaml"


class ScenarioError(ParameterError):
    """A scenario file or override has an unknown key or a value out of range."""


def _factory(value):
    return dataclasses.field(default_factory=lambda: value() if callable(value) else list(value))


# ----------------------------------------------------------------------------- the task

@dataclasses.dataclass
class Task:
    """What the robot is asked to do and where it starts."""

    # Grape targets of the world to sample, by name; empty: all of them, in order.
    targets: typing.List[str] = _factory([])
    # Initial base state: x1 (m), y1 (m), phi1 (deg), delta (deg), gamma (deg).
    initial_base: typing.List[float] = _factory([0.0, 0.0, 90.0, 0.0, 5.73])
    # Initial arm joint angles, raw Kinova (deg): the stowed pose, elbow folded. The
    # arm returns here before every base motion.
    initial_arm: typing.List[float] = _factory([0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])


# ----------------------------------------------------------------------- the controller

@dataclasses.dataclass
class PlacementConfig:
    """Where the base stops for a target (agriq_drake.planning.base_placement)."""

    # "exact" (best c_mod at the target) or "barycenter" (the paper's).
    mode: str = "exact"
    # Threshold of the optimal area and of "reachable well enough". Lower than the
    # paper's 0.4 (agriq_drake.planning.manipulability_map.DEFAULT_C_MOD_MIN): the exact
    # placement's best c_mod for the row's bunches is 0.30-0.32, and the articulation's
    # drift under a real drive takes some of them just under 0.3.
    c_mod_min: float = 0.25
    # Allowed row travel of one placement, m (min, max).
    travel: typing.List[float] = _factory([-1.5, 1.5])


@dataclasses.dataclass
class Inline:
    """Placement and IK are solved in the control tick that asks: reproducible, the
    simulation's default."""


@dataclasses.dataclass
class Background:
    """Placement and IK are solved in a worker process while the control loop keeps its
    100 Hz: the robot's (agriq_drake/systems/planning_worker.py)."""


@dataclasses.dataclass
class ControllerConfig:
    """The controller Diagram (agriq_drake.builders.MakeController)."""

    # The control period, s: the Jaco2 expects commands at 100 Hz.
    control_period: float = TIMING.control_period
    # The base placement.
    placement: PlacementConfig = _factory(PlacementConfig)
    # Observations of the target averaged after the base motion (the arm aims at
    # their mean pose): the supervisor looks this many times from where the base stopped.
    perception_samples: int = 4
    # Where the base placement and the arm's IK are solved.
    planning: typing.Union[Inline, Background] = _factory(Inline)


# -------------------------------------------------------------------------- the station

def _sap_plant():
    return MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="sap")


@dataclasses.dataclass
class Dynamic:
    """The simulated robot as a discrete MultibodyPlant in the vineyard row."""

    # Drake's MultibodyPlantConfig: the plant's time step (s) and contact model.
    plant_config: MultibodyPlantConfig = _factory(_sap_plant)
    # Simulated perception's error: root-mean-square length of the target position's
    # error, m (Gaussian, the same on each axis: standard deviation noise / sqrt(3) per axis).
    perception_noise: float = 0.0


@dataclasses.dataclass
class Kinematic:
    """The simulated robot as integrated kinematics (no dynamics): fast."""

    # As Dynamic.perception_noise, m.
    perception_noise: float = 0.0


@dataclasses.dataclass
class BaseVelocityDriver:
    """The base firmware's wheel-speed loop: wheel speeds and pitch rate on
    AGRIQ_BASE_COMMAND, status on AGRIQ_BASE_STATUS (docs/lcm_contract.md)."""


@dataclasses.dataclass
class BaseSetpointDriver:
    """The placement on AGRIQ_BASE_SETPOINT for ``agriq base-bridge``; no status comes back."""


@dataclasses.dataclass
class Realtime:
    """The real-time settings of ``agriq deploy``'s control thread (agriq_drake.runtime.realtime),
    as ros2_control's real-time guidance sets a controller's thread."""

    # Enter real-time at all (agriq deploy --realtime sets it).
    enabled: bool = False
    # SCHED_FIFO priority of the control thread, 1 to 99 (ros2_control's default, 50).
    priority: int = 50
    # Lock every page of the process in RAM (mlockall).
    lock_memory: bool = True
    # CPUs the control thread may run on; empty: any.
    cpus: typing.List[int] = dataclasses.field(default_factory=list)
    # While the controller runs, no CPU sleeps in an idle state slower than this to leave (us;
    # a PM QoS request on /dev/cpu_dma_latency, as cyclictest makes): 0 keeps idle CPUs
    # polling; -1 leaves the idle states alone.
    cpu_dma_latency_us: int = 0


@dataclasses.dataclass
class Hardware:
    """The real robot (or its emulator) over LCM: the Kinova driver, the base and perception."""

    # The bus of the robot's drivers: a key of Scenario.lcm_buses.
    lcm_bus: str = DEFAULT_LCM_BUS
    # How the base is driven.
    base_driver: typing.Union[BaseVelocityDriver, BaseSetpointDriver] = _factory(BaseVelocityDriver)
    # Where agriq deploy keeps a latched e-stop across its own restarts (a path; "" is
    # $XDG_STATE_HOME/agriq_drake/estop_latched, ~/.local/state/... without it): the file
    # exists while an e-stop is latched, and a deploy that finds it starts latched.
    estop_latch_file: str = ""
    # The control thread's real-time scheduling (off unless enabled).
    realtime: Realtime = _factory(Realtime)


# MultibodyPlantConfig.discrete_contact_approximation values solved by SAP, the only
# discrete solver of Drake that runs the joint actuators' PD controllers.
SAP_APPROXIMATIONS = ("sap", "similar", "lagged")
# The station kinds a simulation may run.
SIMULATED_STATIONS = (Dynamic, Kinematic)


def _default_buses():
    return {DEFAULT_LCM_BUS: DrakeLcmParams(lcm_url="memq://null")}


@dataclasses.dataclass
class Scenario:
    # Seed of the scenario's random draws (the simulated perception's noise).
    random_seed: int = 0
    # Simulated time the task may take at most, s (agriq deploy: wall time).
    simulation_duration: float = 300.0
    # Drake's SimulatorConfig of a simulation (agriq_drake.runtime.simulate).
    simulator_config: SimulatorConfig = _factory(SimulatorConfig)
    # The robot's parameter file (package://agriq/... or a path): read once per build.
    robot_parameters: str = ROBOT_PARAMETERS_URL
    # The world's parameter file, with its grape targets (package://agriq/... or a path).
    world: str = WORLD_URL
    # What to do.
    task: Task = _factory(Task)
    # The controller's settings.
    controller: ControllerConfig = _factory(ControllerConfig)
    # Which station the controller drives.
    station: typing.Union[Dynamic, Kinematic, Hardware] = _factory(Dynamic)
    # LCM buses by name ("memq://null": no LCM). The hardware station uses its
    # lcm_bus; the emulator uses DEFAULT_LCM_BUS.
    lcm_buses: typing.Dict[str, DrakeLcmParams] = _factory(_default_buses)
    # Folder for the report, the replay and the diagram picture.
    output_folder: str = "out/sim"

    def lcm_url(self, bus=None):
        """The URL of the bus ``bus`` (the hardware station's, else DEFAULT_LCM_BUS)."""
        if bus is None:
            bus = self.station.lcm_bus if isinstance(self.station, Hardware) else DEFAULT_LCM_BUS
        return self.lcm_buses[bus].lcm_url


def initial_coordinates(scenario):
    """q (12) at the start: the scenario's base state and arm, in the model's units (m, rad)."""
    import numpy as np

    from agriq_drake.poses import base_state_from_degrees

    return np.concatenate([base_state_from_degrees(scenario.task.initial_base), np.radians(scenario.task.initial_arm)])


def scenario_as_dict(scenario):
    """The scenario as plain data (for a JSON report): what ``yaml_dump_typed`` writes."""
    from pydrake.common.yaml import yaml_dump_typed, yaml_load

    return yaml_load(data=yaml_dump_typed(scenario))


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
        YAML mapping applied over the loaded scenario (e.g. "{station: !Kinematic {}}").

    Raises
    ------
    ScenarioError
        Unknown scenario name, unknown or misspelt key, or a value out of range.
    """
    path = Path(filename) if filename is not None else default_scenario_file()
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario file {path}: expected YAML text, received bytes that are not UTF-8") from None
    scenario = load_named(Scenario, text, path, scenario_name, scenario_text, kind="scenario", error=ScenarioError)
    check_scenario(scenario)
    return scenario


# The LCM library's URL providers (lcm's lcm.c: udpm, mpudpm, file, memq, tcpq).
LCM_PROVIDERS = ("udpm", "mpudpm", "memq", "file", "tcpq")


def is_lcm_url(url):
    """Whether ``url`` names one of LCM's providers (``provider://...``). An empty URL is LCM's
    default (``LCM_DEFAULT_URL`` or its multicast default). LCM itself takes anything else
    without an error and then neither sends nor receives."""
    return isinstance(url, str) and (url == "" or url.split("://", 1)[0] in LCM_PROVIDERS and "://" in url)


def check_scenario(scenario):
    """Raise ScenarioError naming the first field out of its range."""
    def fail(field, expected, value):
        raise ScenarioError(f"scenario.{field}: expected {expected}, received {value!r}")

    def time(field, value):
        try:
            check_time(f"scenario.{field}", value)
        except ValueError as error:
            raise ScenarioError(str(error)) from None

    task, controller, station = scenario.task, scenario.controller, scenario.station
    placement = controller.placement
    time("simulation_duration", scenario.simulation_duration)
    time("controller.control_period", controller.control_period)
    if placement.mode not in PLACEMENT_MODES:
        fail("controller.placement.mode", f"one of {PLACEMENT_MODES}", placement.mode)
    if not (0.0 <= placement.c_mod_min < 1.0):
        fail("controller.placement.c_mod_min", "a number in [0, 1)", placement.c_mod_min)
    travel = placement.travel
    if len(travel) != 2 or not all(math.isfinite(x) for x in travel) or not travel[0] <= 0.0 <= travel[1]:
        fail("controller.placement.travel", "(min, max) finite m with min <= 0 <= max", travel)
    if not 1 <= controller.perception_samples <= 100:
        fail("controller.perception_samples", "an integer in [1, 100]", controller.perception_samples)
    if isinstance(station, Dynamic):
        time("station.plant_config.time_step", station.plant_config.time_step)
        approximation = station.plant_config.discrete_contact_approximation
        if approximation not in SAP_APPROXIMATIONS:
            fail("station.plant_config.discrete_contact_approximation",
                 f"one of {SAP_APPROXIMATIONS} (the actuators' implicit PD controllers need a SAP solver)",
                 approximation)
    if isinstance(station, SIMULATED_STATIONS):
        noise = station.perception_noise
        if not (math.isfinite(noise) and noise >= 0.0):
            fail("station.perception_noise", "a finite length >= 0 m", noise)
    for name, bus in scenario.lcm_buses.items():
        if not is_lcm_url(bus.lcm_url):
            fail(f"lcm_buses[{name!r}].lcm_url", f"an LCM URL ({', '.join(p + '://...' for p in LCM_PROVIDERS)})",
                 bus.lcm_url)
    if isinstance(station, Hardware):
        realtime = station.realtime
        if not 1 <= realtime.priority <= 99:
            fail("station.realtime.priority", "a SCHED_FIFO priority in [1, 99]", realtime.priority)
        cpus = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()
        if isinstance(realtime.cpu_dma_latency_us, bool) or not isinstance(realtime.cpu_dma_latency_us, int) \
                or not -1 <= realtime.cpu_dma_latency_us <= 2**31 - 1:
            fail("station.realtime.cpu_dma_latency_us", "an integer number of us in [0, 2**31 - 1], or -1 (leave "
                 "the idle states alone)", realtime.cpu_dma_latency_us)
        if any(cpu not in cpus for cpu in realtime.cpus):
            fail("station.realtime.cpus", f"CPUs of this machine (of {sorted(cpus)})", realtime.cpus)
    if isinstance(station, Hardware) and station.lcm_bus not in scenario.lcm_buses:
        fail("station.lcm_bus", f"a key of scenario.lcm_buses {sorted(scenario.lcm_buses)}", station.lcm_bus)
    if DEFAULT_LCM_BUS not in scenario.lcm_buses and not isinstance(station, Hardware):
        fail("lcm_buses", f"a bus named {DEFAULT_LCM_BUS!r}", sorted(scenario.lcm_buses))
    base = task.initial_base
    if len(base) != 5 or not all(math.isfinite(x) for x in base):
        fail("task.initial_base", "5 finite numbers (x1 m, y1 m, phi1 deg, delta deg, gamma deg)", base)
    arm = task.initial_arm
    if len(arm) != ARM_JOINT_COUNT or not all(math.isfinite(x) for x in arm):
        fail("task.initial_arm", f"{ARM_JOINT_COUNT} finite joint angles (deg, raw Kinova)", arm)
    if len(set(task.targets)) != len(task.targets):
        fail("task.targets", "distinct names", task.targets)


# ------------------------------------------------------------------ the scenario's files

@dataclasses.dataclass(frozen=True)
class ScenarioFiles:
    """What a scenario's files hold, read once by a builder and passed to every system."""

    # The robot (agriq_drake.params.RobotParameters of Scenario.robot_parameters).
    parameters: typing.Any
    # The whole-body kinematics of those parameters (agriq_drake.kinematics.whole_body.AgriQKinematics).
    kinematics: typing.Any
    # The world (agriq_drake.world.VineyardParameters of Scenario.world).
    vineyard: typing.Any
    # The task's targets, by name, in the order of Task.targets (every target when it names none).
    target_names: typing.List[str]
    # Their grasp poses X_OT (N, 4, 4).
    target_poses: typing.Any


def resolve_file(field, url):
    """The path of ``url`` (``package://agriq/<file>`` is the models/ folder, else a path)."""
    from agriq_drake.description import PACKAGE_NAME, models_directory

    prefix = f"package://{PACKAGE_NAME}/"
    path = models_directory() / url[len(prefix):] if url.startswith(prefix) else Path(url)
    if not path.is_file():
        raise ScenarioError(f"scenario.{field}: expected a readable file ({prefix}... or a path), received {url!r}")
    return path


def _check_generated(field, regenerate, outputs):
    """ScenarioError unless each (path, text) matches the file in models/."""
    for path, text in outputs:
        if Path(path).read_text() != text:
            raise ScenarioError(f"scenario.{field}: expected a file the models in models/ were generated from "
                                f"({regenerate} FILE makes {Path(path).name} from it), received a file that "
                                f"changes {Path(path).name}")


def load_scenario_files(scenario):
    """Read the scenario's parameter and world files once (a :class:`ScenarioFiles`).

    The simulated plants and the collision checks use the models of ``models/``, which
    are generated from the shipped files; a file that would generate other models is
    refused, so the controller's numbers and the plants' never disagree.

    Raises ScenarioError naming the field of an unreadable file, a bad value in it or
    a target the world does not have.
    """
    from agriq_drake.kinematics.whole_body import AgriQKinematics
    from agriq_drake.params import load_robot_parameters
    from agriq_drake.stations.perception import vineyard_grasp_poses
    from agriq_drake.world import load_vineyard

    files = {}
    for field, load in (("robot_parameters", load_robot_parameters), ("world", load_vineyard)):
        path = resolve_file(field, getattr(scenario, field))
        try:
            files[field] = (path, load(path))
        except ParameterError as error:
            raise ScenarioError(f"scenario.{field}: {error}") from None
    (robot_path, parameters), (world_path, vineyard) = files["robot_parameters"], files["world"]
    if robot_path.resolve() != resolve_file("robot_parameters", ROBOT_PARAMETERS_URL).resolve():
        from agriq_drake.description.generate import generated_files

        _check_generated("robot_parameters", "python -m agriq_drake.description --parameters",
                         generated_files(parameters))
    if world_path.resolve() != resolve_file("world", WORLD_URL).resolve():
        from agriq_drake.world import vineyard_sdf, vineyard_sdf_path

        _check_generated("world", "python -m agriq_drake.world --parameters", [(vineyard_sdf_path(),
                                                                                vineyard_sdf(vineyard))])
    names, poses = vineyard_grasp_poses(vineyard)
    selection = scenario.task.targets
    if selection:
        unknown = [name for name in selection if name not in names]
        if unknown:
            raise ScenarioError(f"scenario.task.targets: expected names among {names}, received {unknown}")
        chosen = [names.index(name) for name in selection]
        names, poses = [names[k] for k in chosen], poses[chosen]
    return ScenarioFiles(parameters, AgriQKinematics(parameters), vineyard, list(names), poses)
