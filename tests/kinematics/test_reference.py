"""The kinematics hold the numbers of the committed reference fixture.

``reference/kinematics_reference.npz`` (written by ``reference/make_reference.py``)
holds FK, the Jacobian, the swivel angle, every branch of ``swivel_ik`` and the
batched ``best_swivel_ik`` on 2,000 seeded poses, singular families included, and
the whole body's pose and Jacobian on 500 q. Whatever implements the equations
must return them: to 1e-12 in every number, exactly in validity, branch and reason.
"""

import importlib.util
import pathlib

import numpy as np
import pytest

from agriq_drake.kinematics import jaco2

REFERENCE = pathlib.Path(__file__).parent / "reference" / "kinematics_reference.npz"
TOLERANCE = 1e-12
# Exact outputs (integers and booleans).
EXACT = ("ik_valid", "ik_reason", "best_branch", "best_success", "best_reason", "best_segment_valid")
# Angles, compared modulo 2 pi (a joint wrapped at 0 may come back at 2 pi - ulp).
ANGLES = ("ik_q", "best_q", "best_swivel", "swivel_angle")


def _angle_error(a, b):
    d = np.mod(a - b + np.pi, 2 * np.pi) - np.pi
    return np.abs(d)


def compare(reference, got):
    """{name: largest error} of ``got`` against ``reference`` (dicts of arrays)."""
    errors = {}
    for name, value in got.items():
        expected = reference[name]
        assert value.shape == expected.shape, f"{name}: shape {value.shape}, reference {expected.shape}"
        if name in EXACT:
            errors[name] = float(np.count_nonzero(value != expected))
        elif name in ANGLES:
            errors[name] = float(_angle_error(value, expected).max(initial=0.0))
        else:
            errors[name] = float(np.abs(value - expected).max(initial=0.0))
    return errors


def _generator():
    spec = importlib.util.spec_from_file_location("make_reference", REFERENCE.with_name("make_reference.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


def test_every_output_matches_the_reference(reference):
    errors = compare(reference, _generator().compute(reference))
    bad = {k: v for k, v in errors.items() if v > (0.0 if k in EXACT else TOLERANCE)}
    assert not bad, f"differs from the reference: {bad}"


def test_single_pose_swivel_ik_matches_the_reference(reference):
    for i in range(0, reference["X"].shape[0], 10):
        one = jaco2.swivel_ik(reference["X"][i], float(reference["swivel"][i]))
        np.testing.assert_array_equal(one.valid, reference["ik_valid"][i])
        assert int(one.reason) == reference["ik_reason"][i]
        assert _angle_error(one.q, reference["ik_q"][i]).max() <= TOLERANCE
        assert np.abs(one.c_mod - reference["ik_c_mod"][i]).max() <= TOLERANCE


def test_the_comparison_sees_a_difference(reference):
    """The check itself: one changed number, one flipped validity are caught."""
    got = {"ik_c_mod": reference["ik_c_mod"].copy(), "ik_valid": reference["ik_valid"].copy()}
    got["ik_c_mod"][5, 0] += 1e-11
    got["ik_valid"][7, 3] = ~got["ik_valid"][7, 3]
    errors = compare(reference, got)
    assert errors["ik_c_mod"] > TOLERANCE and errors["ik_valid"] == 1.0
