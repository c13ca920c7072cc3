"""Collision queries of the Agri.Q in its vineyard row, on a plant of the controller's own.

:class:`RobotCollisionChecker` builds a MultibodyPlant from ``models/`` (the robot
of :func:`agriq_drake.description.add_robot` and, by default, the vineyard row of
:func:`agriq_drake.world.add_vineyard`) and wraps Drake's
``SceneGraphCollisionChecker`` on it. It never looks at a station's plant: the
controller must be able to check a motion on the hardware just as in simulation.

What is checked, with ``padding`` of clearance:

- the arm's links and the hand's fingers against the rover (modules, wheels, panel,
  riser, container), against each other (Drake filters the pairs joined by a joint),
  and against the world's collision geometry (ground, posts, fruiting wire; the
  canopy is visual only, see :mod:`agriq_drake.world`);
- not the robot against the grape bunches (welded where they hang): the hand closes
  round one, and the planner does not steer clear of them;
- not the rover's own bodies against each other (the model's collision filter
  group) nor its wheels and modules against the ground they stand on.

Configurations are the 12 coordinates q = (x1, y1, phi1, delta, gamma, q1..q7) of
the kinematic model; the wheels' angles do not matter, and the fingers are open (0). :meth:`arm_checks` gives the
two functions that :func:`agriq_drake.planning.pick.plan_pick` takes, with the base
held where it is.
"""

import functools

import numpy as np

from agriq_drake.description import ARM_JOINT_COUNT, add_robot, coordinate_indices, wheel_names
from agriq_drake.kinematics.base import PLATFORM_COUNT

__all__ = ["RobotCollisionChecker", "DEFAULT_PADDING", "DEFAULT_EDGE_STEP"]

# m of clearance required between a robot body and anything it may hit. A choice:
# covers the primitive shapes' approximation of the links and the tracking error.
DEFAULT_PADDING = 0.01
# rad between the configurations checked along a move (joint space, Euclidean):
# with the arm's 1 m reach a point on it moves at most ~3 cm between two checks.
DEFAULT_EDGE_STEP = 0.03
COORDINATE_COUNT = PLATFORM_COUNT + ARM_JOINT_COUNT


def _check_coordinates(q, name):
    q = np.asarray(q, dtype=float)
    if q.shape != (COORDINATE_COUNT,) or not np.all(np.isfinite(q)):
        raise ValueError(f"{name}: expected {COORDINATE_COUNT} finite coordinates (x1, y1, phi1, delta, gamma, "
                         f"q1..q7), received {np.asarray(q).tolist()}")
    return q


class RobotCollisionChecker:
    """Collision checks of the whole robot, built from ``models/``.

    Parameters
    ----------
    with_world : bool
        Include the vineyard row of ``models/vineyard.yaml`` (default True);
        False: the robot on its own (self-collisions only; no ground either).
    padding : float
        m, >= 0: clearance required (robot-robot and robot-world).
    edge_step : float
        rad, > 0: spacing of the checks along a joint-space move.
    """

    def __init__(self, *, with_world=True, padding=DEFAULT_PADDING, edge_step=DEFAULT_EDGE_STEP):
        from pydrake.planning import RobotDiagramBuilder, SceneGraphCollisionChecker

        padding, edge_step = float(padding), float(edge_step)
        if not (np.isfinite(padding) and padding >= 0.0):
            raise ValueError(f"padding: expected a finite clearance >= 0 m, received {padding!r}")
        if not (np.isfinite(edge_step) and edge_step > 0.0):
            raise ValueError(f"edge_step: expected a finite step > 0 rad, received {edge_step!r}")
        builder = RobotDiagramBuilder(time_step=0.0)
        plant = builder.plant()
        robot = add_robot(plant)
        ground, bunches = None, []
        if with_world:
            from agriq_drake.world import GROUND_LINK, add_vineyard, bunch_bodies

            world = add_vineyard(plant)
            ground = plant.GetBodyByName(GROUND_LINK, world)
            bunches = bunch_bodies(plant, world)
        plant.Finalize()
        self._diagram = builder.Build()
        self._plant = plant
        self._checker = SceneGraphCollisionChecker(
            model=self._diagram, robot_model_instances=[robot], edge_step_size=edge_step,
            env_collision_padding=padding, self_collision_padding=padding)
        if ground is not None:  # the rover stands on the ground; its arm must not touch it
            for name in ("front_module", "back_module", *wheel_names("front"), *wheel_names("back")):
                self._checker.SetCollisionFilteredBetween(plant.GetBodyByName(name, robot), ground, True)
        for bunch in bunches:
            for index in plant.GetBodyIndices(robot):
                self._checker.SetCollisionFilteredBetween(plant.get_body(index), bunch, True)
        self._positions, _ = coordinate_indices(plant, robot)
        self._zero = np.zeros(plant.num_positions())
        self._padding, self._edge_step, self._with_world = padding, edge_step, bool(with_world)

    def __reduce__(self):
        # Pickled (a job for the planning worker, agriq_drake/systems/planning_worker.py): rebuilt in the
        # receiving process from models/ with the same arguments, once per process.
        return shared_checker, (self._with_world, self._padding, self._edge_step)

    @property
    def padding(self):
        return self._padding

    @property
    def edge_step(self):
        return self._edge_step

    def _plant_q(self, q):
        full = self._zero.copy()
        full[self._positions] = q
        return full

    def is_free(self, q):
        """Whether the configuration q (12) is collision-free with the padding."""
        return bool(self._checker.CheckConfigCollisionFree(self._plant_q(_check_coordinates(q, "q"))))

    def colliding_bodies(self, q):
        """Names of the robot's bodies that collide at q (12), for messages and tests."""
        from pydrake.multibody.tree import BodyIndex
        from pydrake.planning import RobotCollisionType

        kinds = self._checker.ClassifyBodyCollisions(self._plant_q(_check_coordinates(q, "q")))
        return [self._plant.get_body(BodyIndex(i)).name() for i, kind in enumerate(kinds)
                if kind != RobotCollisionType.kNoCollision]

    def is_path_free(self, q_a, q_b):
        """Whether the straight joint-space segment from q_a to q_b (12 each) is collision-free."""
        a = self._plant_q(_check_coordinates(q_a, "q_a"))
        b = self._plant_q(_check_coordinates(q_b, "q_b"))
        return bool(self._checker.CheckEdgeCollisionFree(a, b))

    def arm_checks(self, q_P):
        """(is_free(q_arm), is_path_free(q_arm_a, q_arm_b)) with the base held at q_P (5)."""
        q_P = np.asarray(q_P, dtype=float)
        if q_P.shape != (PLATFORM_COUNT,) or not np.all(np.isfinite(q_P)):
            raise ValueError(f"q_P: expected {PLATFORM_COUNT} finite base coordinates (x1, y1, phi1, delta, "
                             f"gamma), received {q_P.tolist()}")

        def whole(q_arm):
            return np.concatenate([q_P, np.asarray(q_arm, dtype=float)])

        return (lambda q: self.is_free(whole(q))), (lambda a, b: self.is_path_free(whole(a), whole(b)))


@functools.lru_cache(maxsize=4)
def shared_checker(with_world=True, padding=DEFAULT_PADDING, edge_step=DEFAULT_EDGE_STEP):
    """The process's RobotCollisionChecker for these arguments, built on first use (what an
    unpickled checker is)."""
    return RobotCollisionChecker(with_world=with_world, padding=padding, edge_step=edge_step)
