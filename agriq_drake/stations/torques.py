"""The arm's joint torques for a station without dynamics: what holds the arm against gravity.

drake-jaco-driver (``src/kinova_driver.cc``, ``PublishStatus``) fills ``joint_torque``
of every other status from the Kinova SDK's ``GetAngularForce``: the torque each
actuator measures. A robot standing still measures the torque that holds its links
against gravity. The kinematic station has no dynamics, so it reports exactly that
torque at its pose: tau = -g(q), the negated gravity generalized forces of
``models/agriq.sdf`` (Drake's ``MultibodyPlant.CalcGravityGeneralizedForces``) at the
station's coordinates, on the arm's joints. The base's pitch tilts the arm, so the
torques follow the panel too. Not modelled: the inertial torques of a moving arm, an
object in the hand, the fingers' angles (the plant's stay open).

The dynamic station measures the actuators' own efforts instead (its plant's net
actuation, PD controllers included): :mod:`agriq_drake.stations.dynamic_station`.
"""

from agriq_drake.description import ARM_JOINT_COUNT

__all__ = ["GravityHoldingTorques"]


class GravityHoldingTorques:
    """tau = -g(q) on the arm's joints of the robot at station coordinates q (12).

    The plant (a continuous MultibodyPlant of ``models/agriq.sdf`` on a planar base
    joint, no SceneGraph) is built on the first call, so a station whose torques nobody
    reads pays nothing for it.
    """

    def __init__(self):
        self._plant = None

    def _build(self):
        from pydrake.multibody.plant import MultibodyPlant

        from agriq_drake.description import add_robot, coordinate_indices

        plant = MultibodyPlant(time_step=0.0)
        robot = add_robot(plant, base_joint="planar")
        plant.Finalize()
        positions, velocities = coordinate_indices(plant, robot)
        self._plant, self._context = plant, plant.CreateDefaultContext()
        self._positions = positions
        self._arm = velocities[len(velocities) - ARM_JOINT_COUNT:]
        self._q = plant.GetPositions(self._context).copy()

    def __call__(self, q):
        """The arm's 7 holding torques (N m) at station coordinates ``q`` (12, finite)."""
        if self._plant is None:
            self._build()
        self._q[self._positions] = q
        self._plant.SetPositions(self._context, self._q)
        return -self._plant.CalcGravityGeneralizedForces(self._context)[self._arm]
