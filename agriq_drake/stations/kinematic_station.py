"""KinematicStation: a kinematic simulation of the Agri.Q behind the station contract.

The base follows the kinematic model of paper eq. 11 (``BaseModel.step``: the exact
front-module arc, the towed back module, the pitch), the arm integrates its
velocity command; no dynamics, no contact. It exports the same port names as the
multibody and hardware stations (:mod:`agriq_drake.stations.contract`), so the
controller can be developed and tested against it quickly, plus sim-only ground
truth (``state.q``, ``query_object``) that tests and visualization may read and the
controller must not. :func:`MakeKinematicStation` wires it to
:class:`~agriq_drake.stations.perception.SimulatedPerception` and, for
visualization, to a SceneGraph holding the robot and the vineyard row.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from agriq_drake.checks import check_time
from agriq_drake.description import ARM_JOINT_COUNT, add_robot, coordinate_indices
from agriq_drake.kinematics.base import PLATFORM_COUNT
from agriq_drake.stations.contract import export_station_ports
from agriq_drake.stations.fingers import add_kinematic_hand
from agriq_drake.timing import TIMING
from agriq_drake.stations.perception import SimulatedPerception, vineyard_grasp_poses
from agriq_drake.stations.torques import GravityHoldingTorques
from agriq_drake.world import add_vineyard

COORDINATE_COUNT = PLATFORM_COUNT + ARM_JOINT_COUNT

# Discrete state layout: q (12), applied wheel speeds (2), applied arm velocity (7).
_Q = slice(0, COORDINATE_COUNT)
_WHEELS = slice(COORDINATE_COUNT, COORDINATE_COUNT + 2)
_ARM_VELOCITY = slice(COORDINATE_COUNT + 2, COORDINATE_COUNT + 2 + ARM_JOINT_COUNT)
_STATE_SIZE = COORDINATE_COUNT + 2 + ARM_JOINT_COUNT


class KinematicStation(LeafSystem):
    """The robot as its kinematic model, stepped at the drivers' period.

    .. pydrake_system::

        name: KinematicStation
        input_ports:
        - base.wheel_velocity_commanded
        - base.pitch_rate_commanded
        - arm.position_commanded
        - arm.velocity_commanded
        output_ports:
        - base.wheel_velocity_measured
        - base.articulation_measured
        - base.pitch_measured
        - arm.position_measured
        - arm.velocity_measured
        - arm.torque_measured
        - state.q
        - state.X_OR

    Discrete state: q = (x1, y1, phi1, delta, gamma, q1..q7) and the commands applied
    in the last step. Every ``period`` (default: the base's control period):

    - the base advances by ``BaseModel.step`` over one period with the commanded
      (omega_L, omega_R, gamma_dot), saturated to the wheel-speed and pitch-rate
      limits as the real drivers do; delta and gamma stop at the ends of their ranges;
    - the arm integrates ``arm.velocity_commanded`` (Euler, exact for a command held
      over the period) clipped to the joint speed limits, then the joints with
      limits (2, 4, 6) are clipped to their ranges; the continuous joints are not
      wrapped. A zero velocity command holds the arm where it is.
      ``arm.position_commanded`` is read by nothing here: the Jaco2 is streamed
      velocities, and the port exists for the station contract.

    A non-finite command component is applied as zero (the axis stops).

    Measured outputs copy the state: ``base.wheel_velocity_measured`` is the applied
    (saturated) wheel command, ``arm.velocity_measured`` the realised joint rate
    (zero on a joint held at its limit). ``state.q`` (12) and ``state.X_OR``
    (RigidTransform of the arm base {R} in {O}) are SIM-ONLY ground truth for
    tests, perception and visualization: the controller must not read them (the
    hardware station has no such ports). ``arm.torque_measured`` is the torque that
    holds the arm against gravity at the current pose
    (:class:`~agriq_drake.stations.torques.GravityHoldingTorques`: there are no
    dynamics to measure). No output has direct feedthrough.
    """

    def __init__(self, initial_q, *, kinematics, period=None):
        super().__init__()
        self._kinematics = kinematics
        self._base = self._kinematics.base
        self._arm = self._kinematics.arm
        self._period = check_time("period", period if period is not None else self._base.control_period)
        q0 = self._kinematics.check_coordinates(np.asarray(initial_q, dtype=float), "initial_q")
        if q0.shape != (COORDINATE_COUNT,):
            raise ValueError(f"initial_q: expected one vector of {COORDINATE_COUNT} coordinates, "
                             f"received shape {q0.shape}")
        arm = q0[PLATFORM_COUNT:]
        outside = self._arm.limited & ((arm < self._arm.lower) | (arm > self._arm.upper))
        if np.any(outside):
            j = int(np.flatnonzero(outside)[0])
            raise ValueError(f"initial_q[{PLATFORM_COUNT + j}] (q{j + 1}): expected within "
                             f"[{self._arm.lower[j]!r}, {self._arm.upper[j]!r}] rad, received {arm[j]!r}")
        self._wheels_commanded = self.DeclareVectorInputPort("base.wheel_velocity_commanded", 2)
        self._pitch_rate_commanded = self.DeclareVectorInputPort("base.pitch_rate_commanded", 1)
        self._arm_position_commanded = self.DeclareVectorInputPort("arm.position_commanded", ARM_JOINT_COUNT)
        self._arm_velocity_commanded = self.DeclareVectorInputPort("arm.velocity_commanded", ARM_JOINT_COUNT)
        x0 = np.zeros(_STATE_SIZE)
        x0[_Q] = q0
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._step)
        state_only = {self.xd_ticket()}
        for name, size, part in (("base.wheel_velocity_measured", 2, _WHEELS),
                                 ("base.articulation_measured", 1, slice(3, 4)),
                                 ("base.pitch_measured", 1, slice(4, 5)),
                                 ("arm.position_measured", ARM_JOINT_COUNT, slice(PLATFORM_COUNT, COORDINATE_COUNT)),
                                 ("arm.velocity_measured", ARM_JOINT_COUNT, _ARM_VELOCITY),
                                 ("state.q", COORDINATE_COUNT, _Q)):
            self.DeclareVectorOutputPort(name, size, self._copier(part), prerequisites_of_calc=state_only)
        self.DeclareAbstractOutputPort("state.X_OR", lambda: AbstractValue.Make(RigidTransform()),
                                       self._output_X_OR, prerequisites_of_calc=state_only)
        self._holding = GravityHoldingTorques()
        self.DeclareVectorOutputPort(
            "arm.torque_measured", ARM_JOINT_COUNT,
            lambda context, output: output.SetFromVector(
                self._holding(context.get_discrete_state(self._state).value()[_Q])),
            prerequisites_of_calc=state_only)

    @property
    def period(self):
        return self._period

    def _copier(self, part):
        def calc(context, output):
            output.SetFromVector(context.get_discrete_state(self._state).value()[part])
        return calc

    def _step(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value().copy()
        u_P = np.concatenate([self._wheels_commanded.Eval(context), self._pitch_rate_commanded.Eval(context)])
        qdot_R = np.array(self._arm_velocity_commanded.Eval(context), dtype=float)
        u_P = np.where(np.isfinite(u_P), u_P, 0.0)
        qdot_R = np.where(np.isfinite(qdot_R), qdot_R, 0.0)
        result = self._base.step(x[:PLATFORM_COUNT], u_P, self._period)
        q_R = x[PLATFORM_COUNT:COORDINATE_COUNT].copy()
        limits = self._arm.speed_limits
        q_R_next = q_R + np.clip(qdot_R, -limits, limits) * self._period
        q_R_next = np.where(self._arm.limited, np.clip(q_R_next, self._arm.lower, self._arm.upper), q_R_next)
        x[:PLATFORM_COUNT] = result.q_P
        x[PLATFORM_COUNT:COORDINATE_COUNT] = q_R_next
        x[_WHEELS] = result.u_applied[:2]
        x[_ARM_VELOCITY] = (q_R_next - q_R) / self._period
        discrete_state.set_value(self._state, x)

    def _output_X_OR(self, context, output):
        q_P = context.get_discrete_state(self._state).value()[:PLATFORM_COUNT]
        output.set_value(RigidTransform(self._kinematics.X_OR(q_P)))


def MakeKinematicStation(initial_q, *, kinematics, parameters, perception_noise=0.0, seed=0, period=None,
                         with_geometry=True, target_poses=None, sample_radius=None):
    """The kinematic station Diagram: a KinematicStation, its SimulatedPerception and
    (``with_geometry``) a SceneGraph showing the robot and the vineyard row.

    Parameters
    ----------
    initial_q : array-like (12,)
        (x1, y1, phi1, delta, gamma, q1..q7) at t = 0.
    kinematics : AgriQKinematics
        The robot's model (agriq_drake.kinematics.whole_body).
    parameters : RobotParameters
        The robot's parameters (agriq_drake.params), for the hand.
    perception_noise : float
        Standard deviation of the perceived target position, per axis, m.
    seed : int
        Seed of the perception error.
    period : float, optional
        Update period of the station and of perception; the base's control period
        (10 ms) by default.
    with_geometry : bool
        Add the SceneGraph (exported ``query_object``) for visualization and
        geometric queries. Off, the diagram has no geometry at all (faster to build).
    target_poses : array-like (N, 4, 4), optional
        Grasp poses X_OT in {O}; the vineyard's bunches (``vineyard_grasp_poses``) by
        default. Each is a bunch's centre: the bunches are :class:`KinematicSamples`.
    sample_radius : float, optional
        m, the bunches' radius; the shipped vineyard's by default.

    Returns
    -------
    Diagram
        Inputs ``STATION_INPUTS``, outputs ``STATION_OUTPUTS`` and the sim-only
        ``state.q`` (and ``query_object`` with geometry).

    The geometry plant is a continuous MultibodyPlant used only for its geometry: it
    is registered with the SceneGraph and owned (kept alive) by the
    MultibodyPositionToGeometryPose system, but it is not a subsystem of the
    diagram, since a simulator would otherwise integrate its dynamics. The robot's
    12 coordinates are placed in the plant's position vector by a MatrixGain
    (``coordinate_indices``); the wheel joints stay at 0.
    """
    if target_poses is None:
        _, target_poses = vineyard_grasp_poses()
    builder = DiagramBuilder()
    hand, samples = add_kinematic_hand(builder, target_poses, sample_radius, kinematics=kinematics,
                                       parameters=parameters, period=period or TIMING.control_period)
    station = builder.AddNamedSystem("kinematic_station", KinematicStation(initial_q, period=period,
                                                                                kinematics=kinematics))
    perception = builder.AddNamedSystem(
        "perception", SimulatedPerception(target_poses, noise=perception_noise, seed=seed, period=station.period))
    builder.Connect(station.GetOutputPort("state.X_OR"), perception.GetInputPort("state.X_OR"))
    builder.Connect(station.GetOutputPort("state.q"), samples.GetInputPort("state.q"))
    export_station_ports(builder, perception, commands=station, measurements=station, hand=hand)
    builder.ExportOutput(station.GetOutputPort("state.q"), "state.q")
    builder.ExportOutput(samples.GetOutputPort("samples.position"), "samples.position")
    if with_geometry:
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        plant = MultibodyPlant(time_step=0.0)
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        robot = add_robot(plant, base_joint="planar")
        add_vineyard(plant)
        plant.Finalize()
        positions, _ = coordinate_indices(plant, robot)
        selection = np.zeros((plant.num_positions(), COORDINATE_COUNT))
        selection[positions, np.arange(COORDINATE_COUNT)] = 1.0
        to_plant = builder.AddNamedSystem("q_to_plant_positions", MatrixGain(selection))
        to_pose = builder.AddNamedSystem("plant_positions_to_geometry_pose", MultibodyPositionToGeometryPose(plant))
        builder.Connect(station.GetOutputPort("state.q"), to_plant.get_input_port())
        builder.Connect(to_plant.get_output_port(), to_pose.get_input_port())
        builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
        builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    diagram = builder.Build()
    diagram.set_name("kinematic_station_diagram")
    return diagram
