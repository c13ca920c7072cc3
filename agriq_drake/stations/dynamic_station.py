"""DynamicStation: the Agri.Q as a discrete MultibodyPlant (SAP) in the vineyard row.

The station contract of :mod:`agriq_drake.stations.contract` (with the sim-only
``state.q`` and ``query_object``), as the kinematic station,
but the robot is a multibody model of ``models/agriq.sdf`` whose front module is
FREE (a 6-dof floating body) on the ground of ``models/vineyard_row.sdf``; it moves
only through wheel-ground contact.

Actuation (joint actuators' implicit PD controllers, which only a discrete SAP plant
honours):

- the four front wheels: velocity control (kp = 0, kd > 0), desired velocity
  omega_L for the left wheels and omega_R for the right ones (positive = rolling
  forward, the sign of the wheel joints in ``agriq.sdf``); saturated to the wheel
  speed limit as the drivers do. The back wheels and the articulation are passive.
- the pitch joint: tracks a desired angle integrated from
  ``base.pitch_rate_commanded`` (rate-limited, clipped to the pitch range), with
  the rate as desired velocity.
- the arm: each joint tracks a desired angle integrated from
  ``arm.velocity_commanded`` every ``period`` (100 Hz; speed-limited, clipped to
  the joint limits), with the command as desired velocity: a zero command holds.

- the fingers of the KG-3 hand (joints ``finger_joint_1..3``): each tracks a desired
  angle that :class:`~agriq_drake.stations.fingers.FingerDrive` integrates from
  ``hand.finger_velocity_commanded`` every ``period`` (speed-limited, clipped to
  [0, ``hand.closed_rad``] and to ``FINGER_LEAD`` of the measured angle), so a finger
  closing on an object stalls on it and presses with at most ``FINGER_KP *
  FINGER_LEAD``; ``hand.finger_position_measured`` is the plant's finger angles.

The grape bunches of the vineyard are free bodies, each hanging from its stem
(:class:`~agriq_drake.stations.stems.GrapeStems`, an external force on the plant) until
a pull breaks it. Sim-only outputs beside ``state.q``: ``samples.stem_intact`` (N),
``samples.position`` and ``samples.velocity`` (3N, bunch k at 3k..3k+2, in {O}), the
bunches in the order of the world's targets.

Measured outputs come from the plant's state: ``base.wheel_velocity_measured`` is
the mean of each side's two front wheel speeds. Perception sees the TRUE arm base
pose X_OR (body pose of the arm's base link, on which frame ``arm_base`` sits).
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.multibody.tree import PdControllerGains
from pydrake.geometry import CollisionFilterDeclaration
from pydrake.systems.framework import DiagramBuilder, LeafSystem, ValueProducer

from agriq_drake.description import (ARM_BASE_FRAME, ARM_JOINT_COUNT, ARM_JOINT_NAMES, ARTICULATION_JOINT,
                                     FINGER_JOINT_NAMES, FRONT_MODULE, HAND_FINGER_COUNT, PITCH_JOINT, add_robot,
                                     wheel_joint_name, wheel_names)
from agriq_drake.kinematics.base import PLATFORM_COUNT
from agriq_drake.stations.contract import export_station_ports
from agriq_drake.stations.fingers import FingerDrive
from agriq_drake.stations.kinematic_station import COORDINATE_COUNT
from agriq_drake.stations.perception import SimulatedPerception, vineyard_grasp_poses
from agriq_drake.stations.stems import GrapeStems
from agriq_drake.timing import TIMING
from agriq_drake.world import add_vineyard, bunch_bodies, load_vineyard

# The dynamic station's sim-only outputs of the grape bunches (GrapeStems'), beside state.q.
SAMPLE_OUTPUTS = ("samples.stem_intact", "samples.position", "samples.velocity")


# Actuator PD gains (N m/rad, N m s/rad). Wheels: velocity control only. The pitch
# and the arm: stiff enough that gravity sags them by well under 1 mrad.
WHEEL_KD = 300.0
PITCH_KP, PITCH_KD = 2.0e5, 2.0e3
ARM_KP, ARM_KD = 1.0e5, 1.0e3
# The fingers [choice]: a stalled finger presses with FINGER_KP * FINGER_LEAD = 1.4 N m,
# about 20 N on an object 7 cm from its joint (the KG-3 grips with a few tens of
# newtons); with the motor's reflected inertia (1.05e-3 kg m^2 about the joint, the
# model's) the damping is critical, and a free finger lags its desired angle by 0.014
# rad at the hand's speed limit, well inside FINGER_LEAD.
FINGER_KP, FINGER_KD = 14.0, 0.25

# DriveCommand's discrete state.
_GAMMA = 0
_ARM = slice(1, 1 + ARM_JOINT_COUNT)
_WHEEL_RATES = slice(1 + ARM_JOINT_COUNT, 3 + ARM_JOINT_COUNT)
_GAMMA_DOT = 3 + ARM_JOINT_COUNT
_ARM_DOT = slice(4 + ARM_JOINT_COUNT, 4 + 2 * ARM_JOINT_COUNT)
_TIME = 4 + 2 * ARM_JOINT_COUNT
_DRIVE_SIZE = 5 + 2 * ARM_JOINT_COUNT


class DriveCommand(LeafSystem):
    """The commands turned into the desired state of the robot's actuators.

    Every ``period`` the commands are read (non-finite components as zero),
    saturated as the drivers do (wheel speed, pitch rate, arm joint speeds) and
    held for the period; the desired pitch and arm angles ramp at those rates from
    where the last ramp ended (a continuous reference, so the stiff PD does not
    chase a staircase), their end points clipped to the joint ranges. Output
    ``x_desired``: the desired state of the robot model instance's actuated joints
    in actuator order, positions then velocities (a wheel's desired position is 0:
    its kp is 0); the fingers' ramp as the input ``fingers.ramp`` gives it
    (FingerDrive's: the desired angles at the ramp's start, the rates, the start time).
    The output is one numpy expression of the time and a cache of the two ramps, so the
    plant's step, which reads it, makes one Python call here and none in FingerDrive.
    """

    def __init__(self, initial_q, *, period, kinematics, layout):
        super().__init__()
        self._period = float(period)
        self._base = kinematics.base
        self._arm = kinematics.arm
        # layout: for each actuated joint of the instance, in actuator order, a role:
        # ("left"|"right", None), ("pitch", None), ("arm", k) or ("finger", k).
        self._layout = layout
        # The output is one gather from (0, wheels (2), gamma, gamma_dot, q (7), qdot (7),
        # the fingers' desired angles (3) and rates (3)): for each actuator in order, where
        # its desired position and its desired velocity are in that vector.
        arm, finger = 5, 5 + 2 * ARM_JOINT_COUNT
        where = {"left": (0, 1), "right": (0, 2), "pitch": (3, 4)}
        source = [where[role] if role in where else
                  (arm + j, arm + ARM_JOINT_COUNT + j) if role == "arm" else
                  (finger + j, finger + HAND_FINGER_COUNT + j) for role, j in layout]
        gather = np.array([p for p, _ in source] + [v for _, v in source], dtype=int)
        # The desired state at time t is base + slope * clip(t - start, 0, period): each
        # actuator's entry of (0, wheels, gamma, gamma_dot, q, qdot) and of its rates
        # (gamma_dot for gamma, qdot for q), from the drive's state, ramping from the
        # drive's last update; the fingers' from FingerDrive's ramp (angle and rate for a
        # position, rate and 0 for a velocity), ramping from the finger drive's update.
        self._from_state = np.full(gather.shape, -1)  # state index of each entry, -1: 0
        self._slope_from = np.full(gather.shape, -1)  # state index of its rate, -1: 0
        state_of = {0: -1, 1: _WHEEL_RATES.start, 2: _WHEEL_RATES.start + 1, 3: _GAMMA, 4: _GAMMA_DOT}
        state_of.update({arm + j: _ARM.start + j for j in range(ARM_JOINT_COUNT)})
        state_of.update({arm + ARM_JOINT_COUNT + j: _ARM_DOT.start + j for j in range(ARM_JOINT_COUNT)})
        rate_of = {3: _GAMMA_DOT, **{arm + j: _ARM_DOT.start + j for j in range(ARM_JOINT_COUNT)}}
        fingers = gather >= finger
        for k, g in enumerate(gather):
            if not fingers[k]:
                self._from_state[k], self._slope_from[k] = state_of[g], rate_of.get(g, -1)
        # The fingers' entries: where they go, and from where in the ramp (angles 0..2, rates
        # 3..5, -1 the zero slope of a velocity entry).
        self._finger_at = np.flatnonzero(fingers)
        finger_from = gather[fingers] - finger
        self._finger_base = finger_from
        self._finger_slope = np.where(finger_from < HAND_FINGER_COUNT, finger_from + HAND_FINGER_COUNT, -1)
        self._wheels = self.DeclareVectorInputPort("base.wheel_velocity_commanded", 2)
        self._pitch_rate = self.DeclareVectorInputPort("base.pitch_rate_commanded", 1)
        self.DeclareVectorInputPort("arm.position_commanded", ARM_JOINT_COUNT)  # contract only (see kinematic station)
        self._arm_velocity = self.DeclareVectorInputPort("arm.velocity_commanded", ARM_JOINT_COUNT)
        self._fingers = self.DeclareVectorInputPort("fingers.ramp", 2 * HAND_FINGER_COUNT + 1)
        q0 = np.asarray(initial_q, dtype=float)
        # (gamma_k, q_k (7), then the rates applied from t_k: wheels (2), gamma_dot,
        # qdot (7), then t_k): the desired angles ramp from their value at t_k.
        x0 = np.zeros(_DRIVE_SIZE)
        x0[_GAMMA] = q0[4]
        x0[_ARM] = q0[PLATFORM_COUNT:]
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._step)
        self._ramps = self.DeclareCacheEntry(
            "ramps", ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=lambda c, v: v.set_value(
                self._ramp(c.get_discrete_state(self._state).value(), self._fingers.Eval(c)))),
            prerequisites_of_calc={self.xd_ticket(), self._fingers.ticket()})
        self.DeclareVectorOutputPort("x_desired", 2 * len(layout), self._output,
                                     prerequisites_of_calc={self._ramps.ticket(), self.time_ticket()})

    def _step(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value()
        # Where the ramps of the last period ended (the initial rates are zero).
        gamma = x[_GAMMA] + x[_GAMMA_DOT] * self._period
        q = x[_ARM] + x[_ARM_DOT] * self._period
        wheels = np.array(self._wheels.Eval(context), dtype=float)
        pitch_rate = float(self._pitch_rate.Eval(context)[0])
        arm_rate = np.array(self._arm_velocity.Eval(context), dtype=float)
        wheels = np.where(np.isfinite(wheels), wheels, 0.0)
        pitch_rate = pitch_rate if np.isfinite(pitch_rate) else 0.0
        arm_rate = np.where(np.isfinite(arm_rate), arm_rate, 0.0)
        u, _ = self._base.saturate(np.array([wheels[0], wheels[1], pitch_rate]))
        gamma_next = float(np.clip(gamma + u[2] * self._period, self._base.pitch_lower, self._base.pitch_upper))
        limits = self._arm.speed_limits
        q_next = q + np.clip(arm_rate, -limits, limits) * self._period
        q_next = np.where(self._arm.limited, np.clip(q_next, self._arm.lower, self._arm.upper), q_next)
        x_next = np.empty(_DRIVE_SIZE)
        x_next[_GAMMA], x_next[_ARM] = gamma, q
        x_next[_WHEEL_RATES] = u[:2]
        x_next[_GAMMA_DOT] = (gamma_next - gamma) / self._period
        x_next[_ARM_DOT] = (q_next - q) / self._period
        x_next[_TIME] = context.get_time()
        discrete_state.set_value(self._state, x_next)

    def _ramp(self, x, fingers):
        """(base, slope, start) of the desired state's entries, from the drive's state and the
        fingers' ramp."""
        padded = np.append(x, 0.0)  # index -1: the zero
        base, slope = padded[self._from_state], padded[self._slope_from]
        start = np.full(base.shape, x[_TIME])
        padded = np.append(fingers[:2 * HAND_FINGER_COUNT], 0.0)
        base[self._finger_at] = padded[self._finger_base]
        slope[self._finger_at] = padded[self._finger_slope]
        start[self._finger_at] = fingers[2 * HAND_FINGER_COUNT]
        return base, slope, start

    def _output(self, context, output):
        base, slope, start = self._ramps.Eval(context)
        output.SetFromVector(base + slope * np.clip(context.get_time() - start, 0.0, self._period))


class StationMeasurements(LeafSystem):
    """The measured station outputs and the sim-only ground truth from the plant.

    Inputs: the plant's full ``state``, its ``body_poses`` and the robot's
    ``net_actuation`` (the actuators' efforts, their PD controllers' included). Outputs:
    the contract's measured ports (``arm.torque_measured``: the arm actuators' efforts),
    ``state.q`` (12: x1, y1, phi1 of the front module's pose, yaw from its rotation,
    then delta, gamma, q1..q7) and ``state.X_OR`` (true pose of the arm base {R}).
    """

    def __init__(self, plant, robot):
        super().__init__()
        nq = plant.num_positions()
        actuated = [plant.get_joint_actuator(index).joint().name() for index in plant.GetJointActuatorIndices(robot)]
        self._arm_actuators = np.array([actuated.index(name) for name in ARM_JOINT_NAMES])
        joint = lambda name: plant.GetJointByName(name, robot)  # noqa: E731
        self._q_index = np.array([joint(n).position_start()
                                  for n in (ARTICULATION_JOINT, PITCH_JOINT, *ARM_JOINT_NAMES)])
        self._v_arm = nq + np.array([joint(n).velocity_start() for n in ARM_JOINT_NAMES])
        self._v_left = nq + np.array([joint(wheel_joint_name(w)).velocity_start()
                                      for w in wheel_names("front") if "_left_" in w])
        self._v_right = nq + np.array([joint(wheel_joint_name(w)).velocity_start()
                                       for w in wheel_names("front") if "_right_" in w])
        self._front = int(plant.GetBodyByName(FRONT_MODULE, robot).index())
        frame_R = plant.GetFrameByName(ARM_BASE_FRAME, robot)
        self._R_body = int(frame_R.body().index())
        self._X_BR = frame_R.GetFixedPoseInBodyFrame()
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._actuation = self.DeclareVectorInputPort("net_actuation", len(actuated))
        self.DeclareVectorOutputPort("base.wheel_velocity_measured", 2, self._wheels)
        self.DeclareVectorOutputPort("base.articulation_measured", 1, self._select(self._q_index[0:1]))
        self.DeclareVectorOutputPort("base.pitch_measured", 1, self._select(self._q_index[1:2]))
        self.DeclareVectorOutputPort("arm.position_measured", ARM_JOINT_COUNT, self._select(self._q_index[2:]))
        self.DeclareVectorOutputPort("arm.velocity_measured", ARM_JOINT_COUNT, self._select(self._v_arm))
        self.DeclareVectorOutputPort(
            "arm.torque_measured", ARM_JOINT_COUNT,
            lambda context, output: output.SetFromVector(self._actuation.Eval(context)[self._arm_actuators]))
        self.DeclareVectorOutputPort("state.q", COORDINATE_COUNT, self._output_q)
        self.DeclareAbstractOutputPort("state.X_OR", lambda: AbstractValue.Make(RigidTransform()), self._output_X_OR)

    def _select(self, indices):
        def calc(context, output):
            output.SetFromVector(self._state.Eval(context)[indices])
        return calc

    def _wheels(self, context, output):
        x = self._state.Eval(context)
        output.SetFromVector([np.mean(x[self._v_left]), np.mean(x[self._v_right])])

    def _output_q(self, context, output):
        x = self._state.Eval(context)
        X_WF = self._poses.Eval(context)[self._front]
        R = X_WF.rotation().matrix()
        p = X_WF.translation()
        output.SetFromVector(np.concatenate([[p[0], p[1], np.arctan2(R[1, 0], R[0, 0])], x[self._q_index]]))

    def _output_X_OR(self, context, output):
        output.set_value(self._poses.Eval(context)[self._R_body] @ self._X_BR)


def _bunch_of_each_target(vineyard, target_poses, target_names=None):
    """For each target, the index of the world's bunch it is: the bunch of that name in
    ``target_names``, else the bunch centred at the target pose's origin (-1: none)."""
    bunches = [t.name for t in vineyard.grapes.targets]
    if target_names is not None:
        names = list(target_names)
        unknown = [name for name in names if name not in bunches]
        if len(names) != len(np.asarray(target_poses).reshape(-1, 4, 4)) or unknown:
            raise ValueError(f"target_names: expected one bunch of the world ({bunches}) per target pose, "
                             f"received {names}")
        return [bunches.index(name) for name in names]
    centres = np.array([t.position for t in vineyard.grapes.targets], dtype=float)
    picked = []
    for X in np.asarray(target_poses, dtype=float).reshape(-1, 4, 4):
        distance = np.linalg.norm(centres - X[:3, 3], axis=1)
        picked.append(int(np.argmin(distance)) if distance.min() <= 1e-6 else -1)
    return picked


class TargetSamples(LeafSystem):
    """The bunches' ground truth in the order of the station's targets.

    .. pydrake_system::

        name: TargetSamples
        input_ports:
        - samples.stem_intact
        - samples.position
        - samples.velocity
        output_ports:
        - samples.stem_intact
        - samples.position
        - samples.velocity

    Inputs per bunch of the world's ``bunch_count`` (GrapeStems); outputs per target:
    target k is bunch ``picked[k]``, or NaN where no bunch of the world is at the target.
    """

    def __init__(self, picked, bunch_count):
        super().__init__()
        self._picked = np.asarray(picked, dtype=int).reshape(-1)
        count = len(self._picked)
        for name, width in (("samples.stem_intact", 1), ("samples.position", 3), ("samples.velocity", 3)):
            port = self.DeclareVectorInputPort(name, width * bunch_count)
            self.DeclareVectorOutputPort(name, width * count, self._selector(port, width))

    def _selector(self, port, width):
        def calc(context, output):
            values = np.full((len(self._picked), width), np.nan)
            known = self._picked >= 0
            if np.any(known):
                values[known] = np.asarray(port.Eval(context)).reshape(-1, width)[self._picked[known]]
            output.SetFromVector(values.reshape(-1))
        return calc


def MakeDynamicStation(initial_q, *, kinematics, parameters, plant_config=None, perception_noise=0.0, seed=0,
                       period=TIMING.control_period, target_poses=None, target_names=None, vineyard=None):
    """The dynamic station Diagram (see the module docstring).

    Parameters
    ----------
    initial_q : array-like (12,)
        (x1, y1, phi1, delta, gamma, q1..q7) at t = 0; the front module is placed on
        the ground plane (z = 0 at the articulation, wheels touching the ground).
    kinematics : AgriQKinematics
        The robot's model (agriq_drake.kinematics.whole_body): the drive's integration.
    parameters : RobotParameters
        The robot's parameters (agriq_drake.params), for the hand.
    vineyard : VineyardParameters, optional
        The world's parameters (agriq_drake.world) whose model ``models/vineyard_row.sdf``
        is: the bunches' stems. ``load_vineyard()`` by default.
    plant_config : MultibodyPlantConfig, optional
        Drake's config of the plant; a discrete one is required. By default the
        scenario's: a 2 ms step, SAP contact (agriq_drake.scenario.Dynamic).
    perception_noise, seed, target_poses :
        As for ``MakeKinematicStation``.
    target_names : list of str, optional
        The world's bunch each target is, by name: its ground truth is ``samples.*``'s
        row of that target even where perception sees it elsewhere (a bunch that
        moved after it was seen). By default the bunch centred at each target pose.
    period : float
        Update period of the drive commands (arm and pitch integration) and of
        perception, s.

    Returns
    -------
    Diagram
        Inputs ``STATION_INPUTS`` (and the sim-only ``safety.estop_request``), outputs
        ``STATION_OUTPUTS``, sim-only ``state.q``, ``query_object`` and
        ``SAMPLE_OUTPUTS``.
    """
    if plant_config is None:
        from agriq_drake.scenario import Dynamic

        plant_config = Dynamic().plant_config
    if not plant_config.time_step > 0.0:
        raise ValueError(f"plant_config.time_step: expected a discrete plant's step > 0 s, "
                         f"received {plant_config.time_step!r}")
    q0 = kinematics.check_coordinates(np.asarray(initial_q, dtype=float), "initial_q")
    if q0.shape != (COORDINATE_COUNT,):
        raise ValueError(f"initial_q: expected one vector of {COORDINATE_COUNT} coordinates, "
                         f"received shape {q0.shape}")
    if vineyard is None:
        vineyard = load_vineyard()
    if target_poses is None:
        _, target_poses = vineyard_grasp_poses(vineyard)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    robot = add_robot(plant, base_joint=None)
    world = add_vineyard(plant, bunches="free", vineyard=vineyard)  # the model of these bunches

    # Actuators: gains before Finalize (the no-argument index list works then).
    front_wheels = {wheel_joint_name(w): ("left" if "_left_" in w else "right") for w in wheel_names("front")}
    roles = {}
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        if actuator.model_instance() != robot:
            continue
        name = actuator.joint().name()
        if name in front_wheels:
            actuator.set_controller_gains(PdControllerGains(p=0.0, d=WHEEL_KD))
            roles[index] = (front_wheels[name], None)
        elif name == PITCH_JOINT:
            actuator.set_controller_gains(PdControllerGains(p=PITCH_KP, d=PITCH_KD))
            roles[index] = ("pitch", None)
        elif name in ARM_JOINT_NAMES:
            actuator.set_controller_gains(PdControllerGains(p=ARM_KP, d=ARM_KD))
            roles[index] = ("arm", ARM_JOINT_NAMES.index(name))
        elif name in FINGER_JOINT_NAMES:
            actuator.set_controller_gains(PdControllerGains(p=FINGER_KP, d=FINGER_KD))
            roles[index] = ("finger", FINGER_JOINT_NAMES.index(name))
        else:
            raise ValueError(f"unexpected actuated joint {name!r} in the robot model")

    # Initial pose: joints' defaults and the free front module on the ground.
    plant.GetJointByName(ARTICULATION_JOINT, robot).set_default_angle(q0[3])
    plant.GetJointByName(PITCH_JOINT, robot).set_default_angle(q0[4])
    for k, name in enumerate(ARM_JOINT_NAMES):
        plant.GetJointByName(name, robot).set_default_angle(q0[PLATFORM_COUNT + k])
    front = plant.GetBodyByName(FRONT_MODULE, robot)
    plant.SetDefaultFloatingBaseBodyPose(front, RigidTransform(RotationMatrix.MakeZRotation(q0[2]),
                                                               [q0[0], q0[1], 0.0]))
    plant.Finalize()

    # The robot's own bodies never collide with each other.
    bodies = plant.GetBodiesFromModelInstance(robot) if hasattr(plant, "GetBodiesFromModelInstance") else None
    if bodies is None:
        bodies = [plant.get_body(i) for i in plant.GetBodyIndices(robot)]
    geometries = plant.CollectRegisteredGeometries(list(bodies))
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(geometries))

    layout = [roles[i] for i in plant.GetJointActuatorIndices(robot)]
    drive = builder.AddNamedSystem("drive_command", DriveCommand(q0, period=period, kinematics=kinematics,
                                                                 layout=layout))
    measure = builder.AddNamedSystem("measurements", StationMeasurements(plant, robot))
    perception = builder.AddNamedSystem("perception", SimulatedPerception(
        target_poses, noise=perception_noise, seed=seed, period=period))
    hand = builder.AddNamedSystem("hand", FingerDrive(
        plant, [plant.GetJointByName(name, robot) for name in FINGER_JOINT_NAMES], parameters=parameters,
        period=period))
    stems = builder.AddNamedSystem("stems", GrapeStems(plant, bunch_bodies(plant, world), vineyard.grapes,
                                                       period=plant.time_step()))
    builder.Connect(drive.GetOutputPort("x_desired"), plant.get_desired_state_input_port(robot))
    builder.Connect(hand.GetOutputPort("ramp"), drive.GetInputPort("fingers.ramp"))
    builder.Connect(plant.get_state_output_port(), hand.GetInputPort("state"))
    builder.Connect(plant.get_state_output_port(), measure.GetInputPort("state"))
    builder.Connect(plant.get_state_output_port(), stems.GetInputPort("state"))
    builder.Connect(stems.GetOutputPort("applied_generalized_force"),
                    plant.get_applied_generalized_force_input_port())
    builder.Connect(plant.get_body_poses_output_port(), measure.GetInputPort("body_poses"))
    builder.Connect(plant.get_net_actuation_output_port(robot), measure.GetInputPort("net_actuation"))
    builder.Connect(measure.GetOutputPort("state.X_OR"), perception.GetInputPort("state.X_OR"))
    export_station_ports(builder, perception, commands=drive, measurements=measure, hand=hand)
    builder.ExportOutput(measure.GetOutputPort("state.q"), "state.q")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    picked = builder.AddNamedSystem("target_samples", TargetSamples(
        _bunch_of_each_target(vineyard, target_poses, target_names), len(vineyard.grapes.targets)))
    for name in SAMPLE_OUTPUTS:
        builder.Connect(stems.GetOutputPort(name), picked.GetInputPort(name))
        builder.ExportOutput(picked.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("dynamic_station_diagram")
    return diagram
