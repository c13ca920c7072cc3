"""Drake InverseKinematics baseline for the IK benchmark.

The closed-form swivel IK (:func:`agriq_drake.kinematics.jaco2.best_swivel_ik`) is
compared with what a Drake user would write by default: an
:class:`pydrake.multibody.inverse_kinematics.InverseKinematics` problem on the arm of
``models/jaco2_arm.sdf`` (base welded to the world), one position and one
orientation constraint on the frame ``end_effector``, solved with SNOPT from the
candle pose.

Per pose, :func:`solve_with_drake_ik` builds the IK problem, solves it, and checks
convergence twice: the solver must report success AND the achieved pose, computed
with the project's DH forward kinematics, must be within the requested tolerances
(Euclidean position error in m, rotation angle in rad).

Two choices, measured on seeded random poses, and why
-----------------------------------------------------
- ``AddOrientationConstraint`` imposes ``trace(R) >= 2 cos(theta_bound) + 1``, which
  is quadratic in the angle: with SNOPT's default feasibility tolerance (1e-6) the
  solver reports success with orientation errors up to about 1e-3 rad, so none of
  its answers meets a 1e-6 rad tolerance. We set SNOPT's "Major feasibility
  tolerance" to :data:`SNOPT_MAJOR_FEASIBILITY_TOLERANCE`.
- The problem has no cost, so SNOPT stops at the first feasible point, on the edge
  of the constraint set, and rounding puts it a hair outside. The constraints are
  therefore imposed at :data:`CONSTRAINT_MARGIN` times the requested tolerances
  (the position box has half-width ``margin * tol / sqrt 3`` so its corners are
  within ``margin * tol``), and the check uses the requested tolerances.
Pass ``snopt_options={}`` and ``constraint_margin=1.0`` to :class:`DrakeIkBaseline`
for Drake's defaults (the demo prints both).

Run ``python benchmarks/drake_ik_baseline.py`` for the 20-pose demo.
"""

import argparse
import functools
import math
import time

import numpy as np

from agriq_drake import description
from agriq_drake.kinematics import jaco2
from agriq_drake.params import load_robot_parameters

# The candle pose (docs/frames.md): arm straight up; the default seed.
CANDLE_DEG = (0.0, 180.0, 0.0, 180.0, 0.0, 180.0, 0.0)
CONSTRAINT_MARGIN = 0.5
SNOPT_MAJOR_FEASIBILITY_TOLERANCE = 1e-14
DEFAULT_SNOPT_OPTIONS = {"Major feasibility tolerance": SNOPT_MAJOR_FEASIBILITY_TOLERANCE}


def rotation_angle(R_a, R_b):
    """Angle of R_a^T R_b, rad; accurate for small angles (|R_a - R_b|_F = 2 sqrt 2 sin(theta / 2))."""
    return 2.0 * math.asin(min(1.0, float(np.linalg.norm(np.asarray(R_a) - np.asarray(R_b))) / (2.0 * math.sqrt(2.0))))


def pose_errors(q, X_RE_target):
    """(position error m, orientation error rad) of FK(q) against X_RE_target."""
    X = jaco2.forward_kinematics(q)
    return (float(np.linalg.norm(X[:3, 3] - X_RE_target[:3, 3])),
            rotation_angle(X[:3, :3], X_RE_target[:3, :3]))


class DrakeIkBaseline:
    """The arm plant (built once) and the SNOPT solver used for every pose.

    Parameters
    ----------
    snopt_options : dict, optional
        SNOPT options by name; :data:`DEFAULT_SNOPT_OPTIONS` by default, ``{}`` for
        SNOPT's own defaults.
    constraint_margin : float
        The constraints are imposed at this fraction of the requested tolerances.
    """

    def __init__(self, snopt_options=None, constraint_margin=CONSTRAINT_MARGIN):
        from pydrake.multibody.plant import MultibodyPlant
        from pydrake.solvers import SnoptSolver, SolverOptions

        if not 0.0 < constraint_margin <= 1.0:
            raise ValueError(f"constraint_margin: expected a fraction in (0, 1], received {constraint_margin!r}")
        self.plant = MultibodyPlant(time_step=0.0)
        instance = description.add_arm(self.plant)
        self.plant.Finalize()
        self.arm_base = self.plant.GetFrameByName(description.ARM_BASE_FRAME, instance)
        self.end_effector = self.plant.GetFrameByName(description.END_EFFECTOR_FRAME, instance)
        # The plant's positions are the arm's joints and the hand's fingers; the fingers,
        # which do not move {E}, are held at 0 (open).
        self.arm_positions = np.array([self.plant.GetJointByName(name, instance).position_start()
                                       for name in description.ARM_JOINT_NAMES])
        self.finger_positions = np.array([self.plant.GetJointByName(name, instance).position_start()
                                          for name in description.FINGER_JOINT_NAMES])
        self.solver = SnoptSolver()
        if not self.solver.available() or not self.solver.enabled():
            raise RuntimeError("SnoptSolver is not available in this pydrake build")
        self.options = SolverOptions()
        for name, value in (DEFAULT_SNOPT_OPTIONS if snopt_options is None else snopt_options).items():
            self.options.SetOption(self.solver.solver_id(), name, value)
        self.constraint_margin = float(constraint_margin)

    def solve(self, X_RE, q_seed, position_tolerance, orientation_tolerance):
        """Solve one pose; see :func:`solve_with_drake_ik` for the returned dict."""
        from pydrake.math import RotationMatrix
        from pydrake.multibody.inverse_kinematics import InverseKinematics

        p_RE = X_RE[:3, 3]
        half_width = self.constraint_margin * position_tolerance / math.sqrt(3.0)
        R_RE = RotationMatrix(X_RE[:3, :3])  # check_pose has made sure it is a rotation
        start = time.perf_counter()
        ik = InverseKinematics(self.plant)  # with the plant's joint limits
        ik.AddPositionConstraint(frameB=self.end_effector, p_BQ=np.zeros(3), frameA=self.arm_base,
                                 p_AQ_lower=p_RE - half_width, p_AQ_upper=p_RE + half_width)
        ik.AddOrientationConstraint(frameAbar=self.arm_base, R_AbarA=R_RE,
                                    frameBbar=self.end_effector, R_BbarB=RotationMatrix(),
                                    theta_bound=self.constraint_margin * orientation_tolerance)
        fingers = ik.q()[self.finger_positions]
        ik.prog().AddBoundingBoxConstraint(np.zeros(len(fingers)), np.zeros(len(fingers)), fingers)
        seed = np.zeros(self.plant.num_positions())
        seed[self.arm_positions] = q_seed
        solve_start = time.perf_counter()
        result = self.solver.Solve(ik.prog(), seed, self.options)
        end = time.perf_counter()
        q = np.asarray(result.GetSolution(ik.q()), dtype=float)[self.arm_positions]
        position_error, orientation_error = pose_errors(q, X_RE)
        solver_success = bool(result.is_success())
        return {
            "seconds": end - start,
            "success": solver_success and position_error <= position_tolerance
            and orientation_error <= orientation_tolerance,
            "q": q,
            "position_error": position_error,
            "orientation_error": orientation_error,
            "solver_success": solver_success,
            "solution_result": result.get_solution_result().name,
            "snopt_info": int(result.get_solver_details().info),
            "solve_seconds": end - solve_start,
        }


@functools.lru_cache(maxsize=1)
def default_baseline():
    """The plant and solver of :func:`solve_with_drake_ik`, built on first use."""
    return DrakeIkBaseline()


def solve_with_drake_ik(X_RE_list, q_seed=None, position_tolerance=1e-6, orientation_tolerance=1e-6,
                        *, baseline=None):
    """Solve each pose with Drake's InverseKinematics and SNOPT.

    Parameters
    ----------
    X_RE_list : array-like, shape (N, 4, 4) or a list of 4x4 poses
        Targets: DH frame 7 in the arm base frame {R}.
    q_seed : array-like, shape (7,) or (N, 7), optional
        Initial guess, rad; the candle pose by default.
    position_tolerance : float
        Allowed Euclidean position error, m.
    orientation_tolerance : float
        Allowed rotation angle between achieved and target orientation, rad.
    baseline : DrakeIkBaseline, optional
        Plant and solver settings; :func:`default_baseline` by default.

    Returns
    -------
    list of dict, one per pose, with keys
        ``seconds`` (wall time of building the IK problem and solving it, from
        ``time.perf_counter``), ``success`` (solver success and both errors within
        tolerance), ``q`` (7,), ``position_error`` (m) and ``orientation_error``
        (rad) of FK(q), and for diagnosis ``solver_success``, ``solution_result``,
        ``snopt_info`` and ``solve_seconds`` (the Solve call alone).
    """
    X = np.asarray(X_RE_list, dtype=float)
    if X.ndim == 2:
        X = X[None]
    X = jaco2.check_pose(X, "X_RE_list")
    if X.ndim != 3:
        raise ValueError(f"X_RE_list: expected shape (N, 4, 4), received shape {X.shape}")
    if q_seed is None:
        q_seed = np.radians(CANDLE_DEG)
    seeds = jaco2.check_joint_positions(q_seed, "q_seed")
    if seeds.ndim == 1:
        seeds = np.broadcast_to(seeds, (len(X), 7))
    if seeds.shape != (len(X), 7):
        raise ValueError(f"q_seed: expected shape (7,) or ({len(X)}, 7), received shape {seeds.shape}")
    for name, value in (("position_tolerance", position_tolerance), ("orientation_tolerance", orientation_tolerance)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name}: expected a finite tolerance > 0, received {value!r}")
    baseline = default_baseline() if baseline is None else baseline
    return [baseline.solve(X_RE, np.array(seed), float(position_tolerance), float(orientation_tolerance))
            for X_RE, seed in zip(X, seeds)]


def random_reachable_poses(count, seed):
    """FK of uniform random q within the limits (continuous joints in [-pi, pi])."""
    lower, upper = load_robot_parameters().arm.position_limits_rad()
    lower = np.where(np.isfinite(lower), lower, -math.pi)
    upper = np.where(np.isfinite(upper), upper, math.pi)
    q = np.random.default_rng(seed).uniform(lower, upper, size=(count, 7))
    return jaco2.forward_kinematics(q), q


def _summary(label, results):
    seconds = np.array([r["seconds"] for r in results])
    success = np.array([r["success"] for r in results])
    solver = np.array([r["solver_success"] for r in results])
    worst_p = max(r["position_error"] for r in results if r["solver_success"]) if solver.any() else math.nan
    worst_R = max(r["orientation_error"] for r in results if r["solver_success"]) if solver.any() else math.nan
    return (f"{label}: median {np.median(seconds) * 1e3:.2f} ms (solve only "
            f"{np.median([r['solve_seconds'] for r in results]) * 1e3:.2f} ms), success "
            f"{success.sum()}/{len(results)} ({100.0 * success.mean():.0f} %), solver reported success "
            f"{solver.sum()}/{len(results)}, worst error when the solver reported success "
            f"{worst_p:.2e} m, {worst_R:.2e} rad")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20, help="number of poses (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--tolerance", type=float, default=1e-6, help="position (m) and orientation (rad) tolerance")
    args = parser.parse_args(argv)
    X_RE, _ = random_reachable_poses(args.count, args.seed)
    default_baseline().solve(X_RE[0], np.radians(CANDLE_DEG), args.tolerance, args.tolerance)  # warm up SNOPT
    results = solve_with_drake_ik(X_RE, position_tolerance=args.tolerance, orientation_tolerance=args.tolerance)
    print(f"Drake InverseKinematics + SNOPT, {args.count} poses (seed {args.seed}), candle seed, "
          f"tolerance {args.tolerance:g} m / rad")
    print(_summary(f"this baseline (margin {CONSTRAINT_MARGIN}, SNOPT feasibility "
                   f"{SNOPT_MAJOR_FEASIBILITY_TOLERANCE:g})", results))
    untuned = DrakeIkBaseline(snopt_options={}, constraint_margin=1.0)
    results = solve_with_drake_ik(X_RE, position_tolerance=args.tolerance, orientation_tolerance=args.tolerance,
                                  baseline=untuned)
    print(_summary("Drake and SNOPT defaults (margin 1, SNOPT feasibility 1e-6)", results))


if __name__ == "__main__":
    main()
