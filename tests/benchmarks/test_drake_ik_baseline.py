"""The Drake InverseKinematics baseline of benchmarks/drake_ik_baseline.py."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from agriq_drake.kinematics import jaco2

pytest.importorskip("pydrake")

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "drake_ik_baseline.py"


@pytest.fixture(scope="module")
def baseline_module():
    # benchmarks/ is not a package on sys.path: load the file itself.
    spec = importlib.util.spec_from_file_location("drake_ik_baseline", _PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# Three arm configurations within the limits, away from singularities.
Q_TARGETS = np.radians([
    [20.0, 160.0, 10.0, 120.0, -30.0, 150.0, 45.0],
    [-60.0, 200.0, -40.0, 90.0, 60.0, 220.0, -90.0],
    [100.0, 140.0, 30.0, 250.0, 10.0, 110.0, 0.0],
])


def test_three_poses_solve_and_errors_are_what_fk_says(baseline_module):
    X_RE = jaco2.forward_kinematics(Q_TARGETS)
    tolerance = 1e-6
    results = baseline_module.solve_with_drake_ik(X_RE, position_tolerance=tolerance,
                                                  orientation_tolerance=tolerance)
    assert len(results) == 3
    for X_target, r in zip(X_RE, results):
        assert set(r) >= {"seconds", "success", "q", "position_error", "orientation_error"}
        assert r["success"] and r["solver_success"], r["solution_result"]
        assert 0.0 < r["seconds"] < math.inf  # a time was taken; how long is the benchmark's figure
        assert r["q"].shape == (7,)
        X = jaco2.forward_kinematics(r["q"])
        p_error = np.linalg.norm(X[:3, 3] - X_target[:3, 3])
        # Angle of R_target^T R by the trace; coarse near 0, but independent of the module's formula.
        cos_angle = np.clip((np.trace(X_target[:3, :3].T @ X[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
        assert r["position_error"] == pytest.approx(p_error, rel=1e-9, abs=1e-15)
        assert r["orientation_error"] == pytest.approx(math.acos(cos_angle), abs=2e-8)
        assert r["position_error"] <= tolerance and r["orientation_error"] <= tolerance
        lower, upper = baseline_module.load_robot_parameters().arm.position_limits_rad()
        assert np.all(r["q"] >= np.array(lower) - 1e-9) and np.all(r["q"] <= np.array(upper) + 1e-9)


def test_fk_check_rejects_what_the_solver_accepts(baseline_module):
    # With SNOPT's default feasibility tolerance and no margin, the solver reports
    # success with orientation errors far above 1e-6 rad (the trace constraint is
    # quadratic in the angle); the FK check must turn those into failures.
    untuned = baseline_module.DrakeIkBaseline(snopt_options={}, constraint_margin=1.0)
    X_RE = jaco2.forward_kinematics(Q_TARGETS[:1])
    (r,) = baseline_module.solve_with_drake_ik(X_RE, baseline=untuned)
    assert r["solver_success"]
    assert r["orientation_error"] > 1e-6
    assert not r["success"]
    # SNOPT's defaults with the margin are fine for a loose tolerance.
    loose_solver = baseline_module.DrakeIkBaseline(snopt_options={})
    (loose,) = baseline_module.solve_with_drake_ik(X_RE, position_tolerance=1e-2, orientation_tolerance=1e-2,
                                                   baseline=loose_solver)
    assert loose["success"]


def test_seed_and_input_checks(baseline_module):
    X_RE = jaco2.forward_kinematics(Q_TARGETS)
    # Seeded at the answer, SNOPT stays there (it may still drift by ~1e-6 and report
    # "cannot be improved": the orientation constraint has no gradient at zero error).
    for r, q in zip(baseline_module.solve_with_drake_ik(X_RE, q_seed=Q_TARGETS), Q_TARGETS):
        np.testing.assert_allclose(r["q"], q, atol=1e-4)
        assert r["position_error"] <= 1e-6
    with pytest.raises(ValueError, match="q_seed"):
        baseline_module.solve_with_drake_ik(X_RE, q_seed=np.zeros((2, 7)))
    with pytest.raises(ValueError, match="X_RE_list"):
        baseline_module.solve_with_drake_ik(np.zeros((3, 4, 4)))
    with pytest.raises(ValueError, match="position_tolerance"):
        baseline_module.solve_with_drake_ik(X_RE, position_tolerance=0.0)
