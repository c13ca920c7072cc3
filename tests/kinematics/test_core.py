"""The compiled core's own guarantees: one compiled signature per kernel whatever arrays
the public functions are given, batches shared between threads give the numbers of one
thread, and a forked child still runs threaded batches."""

import json
import multiprocessing
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from agriq_drake.kinematics import _core, jaco2, manipulability, whole_body

MODEL = jaco2.default_model()
Q = np.radians([10.0, 150.0, 20.0, 100.0, 30.0, 120.0, 40.0])


def _read_only(x):
    x = np.array(x, dtype=float)
    x.setflags(write=False)
    return x


def _exercise_every_kernel():
    """Call every public kinematics function on every kind of array it may be given."""
    X = jaco2.forward_kinematics(Q)
    kinematics = whole_body.default_kinematics()
    q12 = np.r_[0.1, 0.2, 0.3, 0.1, 0.1, Q]
    many = np.tile(Q, (5, 1))
    for X_in in (X, _read_only(X), X.T.copy().T, X.tolist()):
        jaco2.swivel_ik(X_in, 0.3)
        jaco2.best_swivel_ik(X_in)
    for X_in in (np.broadcast_to(X, (3, 4, 4)), _read_only(np.stack([X, X]))):
        jaco2.swivel_ik(X_in, np.broadcast_to(0.3, X_in.shape[:-2]))
        jaco2.best_swivel_ik(X_in)
    for q in (Q, _read_only(Q), many, many[:, ::-1][:, ::-1], _read_only(many)):
        jaco2.forward_kinematics(q)
        jaco2.geometric_jacobian(q)
        jaco2.swivel_angle(q)
        manipulability.penalty_factors(q, MODEL.lower, MODEL.upper)
    manipulability.inverse_condition_number(_read_only(np.ones((2, 6, 7))))
    for q in (q12, _read_only(q12), np.tile(q12, (3, 1)), q12.tolist()):
        kinematics.X_OE(q)
        kinematics.jacobian(q)
    for variant in manipulability.VARIANTS:
        jaco2.swivel_ik(X, 0.3, variant=variant)
        jaco2.best_swivel_ik(X, variant=variant, objective="c")


def _compiled_more_than_once():
    return {name: len(f.signatures) for name in dir(_core)
            if isinstance(f := getattr(_core, name), numba.core.registry.CPUDispatcher) and len(f.signatures) > 1}


def test_every_entry_point_is_compiled_for_one_signature_whatever_the_arrays():
    """A second signature would be a compile of seconds in the middle of a run."""
    _exercise_every_kernel()
    assert _compiled_more_than_once() == {}


def test_compiled_from_nothing_every_kernel_has_one_signature(tmp_path):
    """With an empty cache every kernel is compiled, the inner ones too: each once (a
    constant passed between kernels as a literal would compile one copy per value)."""
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import test_core as t; "
            "t._exercise_every_kernel(); print(json.dumps(t._compiled_more_than_once()))")
    result = subprocess.run([sys.executable, "-c", code, os.path.dirname(os.path.abspath(__file__))],
                            env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads(result.stdout.strip().splitlines()[-1]) == {}


def test_a_batch_shared_between_threads_gives_the_numbers_of_one_thread():
    rng = np.random.default_rng(3)
    lower = np.where(MODEL.limited, MODEL.lower, 0.0)
    upper = np.where(MODEL.limited, MODEL.upper, 2 * np.pi)
    q = rng.uniform(lower, upper, size=(3 * _core.IK_ROWS, 7))
    X = jaco2.forward_kinematics(q)
    try:
        _core.set_threads(1)
        one = jaco2.swivel_ik(X, 0.7)
        _core.set_threads(3)
        three = jaco2.swivel_ik(X, 0.7)
    finally:
        _core.set_threads(None)
    for name in ("q", "valid", "c_mod", "reason"):
        np.testing.assert_array_equal(getattr(one, name), getattr(three, name))


def _threaded_in_child(X):
    return jaco2.swivel_ik(X, 0.7).c_mod.sum()


def test_a_forked_child_runs_threaded_batches():
    X = jaco2.forward_kinematics(np.tile(Q, (4 * _core.IK_ROWS, 1)))
    _core.set_threads(2)
    try:
        expected = _threaded_in_child(X)  # the parent's pool exists before the fork
        with multiprocessing.get_context("fork").Pool(1) as pool:
            assert pool.apply_async(_threaded_in_child, (X,)).get(timeout=600) == expected
    finally:
        _core.set_threads(None)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_a_bad_thread_count_is_named(bad):
    with pytest.raises(ValueError, match=rf"threads: expected a count >= 1 or None, received {bad!r}"):
        _core.set_threads(bad)


def test_a_batch_still_runs_when_the_thread_pool_is_shut_down():
    """At the interpreter's exit the pool refuses new work; the batch then runs on the
    calling thread and gives the same numbers."""
    X = jaco2.forward_kinematics(np.tile(Q, (4 * _core.IK_ROWS, 1)))
    _core.set_threads(2)
    try:
        expected = jaco2.swivel_ik(X, 0.7).c_mod
        _core._pool.shutdown()
        np.testing.assert_array_equal(jaco2.swivel_ik(X, 0.7).c_mod, expected)
    finally:
        _core._pool = None
        _core.set_threads(None)
