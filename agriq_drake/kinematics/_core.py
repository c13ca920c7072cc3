"""The compiled kinematics core: every per-pose kernel of the Jaco2 and the whole body.

The equations are those of :mod:`agriq_drake.kinematics.jaco2` (its module
docstring derives the IK), :mod:`~agriq_drake.kinematics.manipulability` (eq. 21-26)
and :mod:`~agriq_drake.kinematics.whole_body` (eq. 14-18). Each kernel works on one
pose in scalar arithmetic and is compiled by numba (:func:`njit`: machine code,
cached next to this file after the first call of an install); the batched
entry points loop over a range of rows with the GIL released, and ``run`` shares
a large batch between one thread per core. The public modules check their
arguments and call these; nothing here validates.

Why numba: the kernels are short scalar code with branches (singular families,
limits), which numpy can only run as whole-array passes with masks and which
Python runs one operation at a time. numba compiles the same Python source, ships
as pure wheels (no compiler at install) and keeps one implementation for one
pose and for a million. Batches are shared between threads rather than with
numba's ``prange``: measured, every ``parallel=True`` entry point added seconds
of compile time to a cold cache, and threads over ``nogil`` kernels run the maps
on both cores just as well. docs/kinematics_core.md gives the measured figures.

A model is passed as one float array (``pack_model``); a geometry as a float
array of ``GEOMETRY_SIZE`` (indices ``G_*``). numba compiles a kernel once per
distinct argument type, and a constant int or bool passed from one kernel to another
is typed by its value: such constants are passed as ``np.int64(...)`` or
``np.bool_(...)``, so each kernel is compiled once (tests/kinematics/test_core.py).
"""

import concurrent.futures
import math
import os

import numpy as np
from numba import njit as _numba_njit
from numba.core import config as _numba_config
from numba.core.compiler import Compiler as _NumbaCompiler

# LLVM's optimization level for the kernels' IR passes (_LightPasses).
PASS_LEVEL = 1


class _LightPasses(_NumbaCompiler):
    """numba's default pipeline, with LLVM's optimization passes over the IR at ``PASS_LEVEL``.

    At numba's default, 3, a cold cache compiled every kernel in 13.7 s on the project's
    2-core machine; at 1, in 8.4-12.0 s, and the kernels run as fast (docs/kinematics_core.md):
    they are short scalar code in which -O3's loop passes find nothing to unroll or
    vectorize. Only these kernels' compiles are affected (numba compiles under one lock,
    and the level is restored after each); the target machine's code generation keeps
    numba's level. With ``NUMBA_OPT`` set in the environment numba's own setting is used
    throughout.
    """

    def _compile_core(self):
        if "NUMBA_OPT" in os.environ:
            return super()._compile_core()
        saved = _numba_config.OPT
        _numba_config.OPT = type(saved)(PASS_LEVEL)
        try:
            return super()._compile_core()
        finally:
            _numba_config.OPT = saved


def njit(**options):
    """numba's ``njit`` with the machine code cached next to this file and compiled by :class:`_LightPasses`."""
    return _numba_njit(cache=True, pipeline_class=_LightPasses, **options)


TWO_PI = 2.0 * math.pi
INV_TWO_PI = 1.0 / TWO_PI
# |SW| may exceed the reach by this much (rounding of a pose that FK produced) and
# still be solved, at the edge.
REACH_TOLERANCE = 1e-10  # m
# Below this the sine of q2 or q6 is taken as zero (singular family).
SINGULAR_TOLERANCE = 1e-12
BRANCH_COUNT = 8
REACHABLE, TOO_FAR, TOO_CLOSE, JOINT_LIMITS = 0, 1, 2, 3
# best_swivel_ik sampling: coarse grid, then nested zoom grids of ZOOM_POINTS
# (odd: keeps the centre), ZOOM_STAGES times, down to a bracket below 1e-6 rad.
BEST_GRID = 48
BEST_LOCAL_MAXIMA = 2
ZOOM_STAGES, ZOOM_POINTS = 11, 7
# Segment ends are sampled this far inside the analytic boundary, rad.
END_INSET = 1e-9

# Packed model layout (pack_model).
M_D, M_LOWER, M_UPPER, M_OFFSET, M_LIMITED = 0, 7, 14, 21, 28
M_SHOULDER_Z, M_UPPER_ARM, M_FOREARM_SQ, M_REACH_MAX, M_REACH_MIN, M_FLIP_SYMMETRIC = 35, 36, 37, 38, 39, 40
M_COS2, M_COS6 = 41, 57  # (8, 2) each: interval of cos q2, cos q6 per branch
M_WHOLE = 73  # whole body: module distance, hinge (3), mount (3), articulation limit, pitch range (2)
MODEL_SIZE = 83

# Geometry layout.
G_P, G_Z, G_X, G_W, G_N, G_U, G_V = 0, 3, 6, 9, 12, 15, 18
G_CA, G_SA, G_COS_Q4, G_REASON = 21, 22, 23, 24
GEOMETRY_SIZE = 25

# Branch b from the primary-shoulder, primary-wrist solution: q_b = q * SIGN + OFFSET.
BRANCH_SIGN = np.ones((BRANCH_COUNT, 7))
BRANCH_OFFSET = np.zeros((BRANCH_COUNT, 7))
for _b in range(BRANCH_COUNT):
    if _b >> 2:
        BRANCH_SIGN[_b, 1] = -1.0
        BRANCH_OFFSET[_b, [0, 2]] = math.pi
    if _b & 1:
        BRANCH_SIGN[_b, 5] = -1.0
        BRANCH_OFFSET[_b, [4, 6]] = math.pi
del _b
# The DH twists: alpha_i = -pi/2 for i = 1..6, -pi for i = 7.
COS_ALPHA = np.cos(np.array([-math.pi / 2] * 6 + [-math.pi]))
SIN_ALPHA = np.sin(np.array([-math.pi / 2] * 6 + [-math.pi]))
GRID_ANGLES = np.arange(BEST_GRID) * (TWO_PI / BEST_GRID)
ZOOM_OFFSETS = np.linspace(-1.0, 1.0, ZOOM_POINTS)


def _zoom_steps():
    """cos and sin of every zoom step half * offset, stage by stage (ZOOM_STAGES, ZOOM_POINTS)."""
    steps = np.empty((ZOOM_STAGES, ZOOM_POINTS))
    half = TWO_PI / BEST_GRID
    for stage in range(ZOOM_STAGES):
        steps[stage] = half * ZOOM_OFFSETS
        half *= 2.0 / (ZOOM_POINTS - 1)
    return np.cos(steps), np.sin(steps)


ZOOM_COS, ZOOM_SIN = _zoom_steps()


_core_count = {}


def _cores():
    """The cores this process may run on (looked up once per process)."""
    pid = os.getpid()
    if pid not in _core_count:
        try:
            _core_count[pid] = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            _core_count[pid] = os.cpu_count() or 1
    return _core_count[pid]


# Rows per thread below which a batch runs on one thread: about where a second
# thread starts to pay (measured on the 2-core VM: one thread against two, swivel_ik
# on 512 poses 1.0 / 0.76 ms, best_swivel_ik on 16 poses 3.3 / 2.4 ms, FK on 8,192 q
# 3.4 / 1.9 ms; each call to the thread pool costs about 0.1 ms). FAST_ROWS is for
# the light kernels (FK, the swivel angle, penalties, c, the whole body).
FAST_ROWS = 4096
IK_ROWS = 512
BEST_ROWS = 8


_pool = None
_pool_pid = None
_threads = None


def set_threads(count):
    """Share batches between at most ``count`` threads (None: one per core). A
    process that is itself one of several workers per core sets 1."""
    global _threads
    if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 1):
        raise ValueError(f"threads: expected a count >= 1 or None, received {count!r}")
    _threads = count


def run(kernel, count, min_per_thread, *args, threads=None):
    """Call ``kernel(*args, start, stop)`` over rows 0..count, shared between
    ``threads`` (by default set_threads's, else one per core) when there are at
    least ``min_per_thread`` rows per thread (the kernels release the GIL and
    write disjoint rows)."""
    global _pool, _pool_pid
    limit = threads or _threads or _cores()
    threads = min(limit, count // max(min_per_thread, 1))
    if threads <= 1:
        kernel(*args, 0, count)
        return
    if _pool is None or _pool_pid != os.getpid():  # a forked child has no threads of its parent's pool
        _pool, _pool_pid = concurrent.futures.ThreadPoolExecutor(max_workers=max(_cores(), limit)), os.getpid()
    bounds = np.linspace(0, count, threads + 1).astype(np.int64)
    futures = []
    try:
        for i in range(threads):
            futures.append(_pool.submit(kernel, *args, int(bounds[i]), int(bounds[i + 1])))
    except RuntimeError:  # the pool is shut down (the interpreter is exiting): the rest on this thread
        kernel(*args, int(bounds[len(futures)]), count)
    for future in futures:
        future.result()


def kernel_array(x):
    """x as the kernels take it: float64, C-contiguous and writable (a read-only or
    strided array is copied), so that each kernel is compiled for one array type."""
    return np.require(x, dtype=np.float64, requirements=("C", "W"))


def pack_model(arm, whole=None):
    """The float array the kernels read: a Jaco2Model and, optionally, the whole
    body's (module distance, hinge, mount, articulation limit, pitch range)."""
    m = np.zeros(MODEL_SIZE)
    m[M_D:M_D + 7] = arm.d
    m[M_LOWER:M_LOWER + 7] = arm.lower
    m[M_UPPER:M_UPPER + 7] = arm.upper
    m[M_OFFSET:M_OFFSET + 7] = arm._wrap_offset
    m[M_LIMITED:M_LIMITED + 7] = arm.limited
    m[M_SHOULDER_Z] = arm.shoulder[2]
    m[M_UPPER_ARM] = arm.upper_arm
    m[M_FOREARM_SQ] = arm.forearm_sq
    m[M_REACH_MAX] = arm.reach_max
    m[M_REACH_MIN] = arm.reach_min
    m[M_FLIP_SYMMETRIC] = arm.flip_symmetric
    m[M_COS2:M_COS2 + 16] = np.asarray(arm._cos_bounds_2).ravel()
    m[M_COS6:M_COS6 + 16] = np.asarray(arm._cos_bounds_6).ravel()
    if whole is not None:
        module_distance, hinge, mount, articulation_limit, pitch_range = whole
        m[M_WHOLE] = module_distance
        m[M_WHOLE + 1:M_WHOLE + 4] = hinge
        m[M_WHOLE + 4:M_WHOLE + 7] = mount
        m[M_WHOLE + 7] = articulation_limit
        m[M_WHOLE + 8:M_WHOLE + 10] = pitch_range
    return m


# ----------------------------------------------------------------------------------
# Scalar helpers.

@njit()
def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


@njit()
def _wrap(x, offset):
    """x into [offset, offset + 2 pi)."""
    w = x - TWO_PI * math.floor((x - offset) * INV_TWO_PI)
    if w >= offset + TWO_PI or w < offset:
        return offset
    return w


@njit()
def _mod_two_pi(x):
    return x % TWO_PI


@njit()
def penalty(x, lo, hi, alpha, paper):
    """Chan-Dubey p_j of one limited joint (eq. 24), in either variant."""
    to_hi = hi - x
    to_lo = x - lo
    if not (to_hi > 0.0 and to_lo > 0.0):
        return 0.0
    span = hi - lo
    product = to_hi * to_lo
    middle = 2.0 * x - hi - lo
    if paper:
        gradient = span * span * middle * middle / (alpha * product * product)
    else:
        gradient = span * span * abs(middle) / (alpha * product * product)
    return 1.0 / math.sqrt(1.0 + gradient)


@njit()
def inverse_condition_sym3(a00, a11, a22, a01, a02, a12):
    """sqrt(lambda_min / lambda_max) of a symmetric 3 x 3 Gram matrix, from the
    trigonometric solution of its characteristic cubic (Smith 1961)."""
    mean = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - mean, a11 - mean, a22 - mean
    off = a01 * a01 + a02 * a02 + a12 * a12
    scale = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    safe = scale if scale > 0.0 else 1.0
    det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
           + a02 * (a01 * a12 - b11 * a02))
    r = _clip(det / (2.0 * safe * safe * safe), -1.0, 1.0)
    angle = math.acos(r) / 3.0
    largest = mean + 2.0 * scale * math.cos(angle)
    smallest = mean + 2.0 * scale * math.cos(angle + 2.0 * np.pi / 3.0)
    if not largest > 0.0:
        return 0.0
    return math.sqrt(max(smallest, 0.0) / largest)


@njit()
def _extreme_eigenvalues_jacobi(A):
    """Largest and smallest eigenvalue of a symmetric matrix (overwritten), by
    cyclic Jacobi rotations until the off-diagonal part is below rounding."""
    n = A.shape[0]
    for _ in range(50):
        off = 0.0
        scale = 0.0
        for a in range(n):
            scale += A[a, a] * A[a, a]
            for b in range(a + 1, n):
                off += A[a, b] * A[a, b]
        if off <= 1e-32 * scale or off == 0.0:
            break
        for a in range(n - 1):
            for b in range(a + 1, n):
                if A[a, b] == 0.0:
                    continue
                theta = (A[b, b] - A[a, a]) / (2.0 * A[a, b])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # columns a, b
                    x, y = A[k, a], A[k, b]
                    A[k, a], A[k, b] = c * x - s * y, s * x + c * y
                for k in range(n):  # rows a, b
                    x, y = A[a, k], A[b, k]
                    A[a, k], A[b, k] = c * x - s * y, s * x + c * y
    largest, smallest = A[0, 0], A[0, 0]
    for a in range(1, n):
        largest = max(largest, A[a, a])
        smallest = min(smallest, A[a, a])
    return largest, smallest


@njit()
def inverse_condition(J):
    """sigma_min / sigma_max of an m x n matrix (m <= n), from the Gram matrix's
    eigenvalues: closed form for m = 3, Jacobi rotations otherwise."""
    m, n = J.shape
    gram = np.zeros((m, m))
    for a in range(m):
        for b in range(a, m):
            total = 0.0
            for j in range(n):
                total += J[a, j] * J[b, j]
            gram[a, b] = total
            gram[b, a] = total
    if m == 3:
        return inverse_condition_sym3(gram[0, 0], gram[1, 1], gram[2, 2], gram[0, 1], gram[0, 2], gram[1, 2])
    largest, smallest = _extreme_eigenvalues_jacobi(gram)
    if not largest > 0.0:
        return 0.0
    return math.sqrt(max(smallest, 0.0) / largest)


@njit()
def c_mod_of_columns(linear, angular, pen, paper):
    """c_mod from the Jacobian's columns (7, 3) each and the penalties (7,).

    Negating a column (what a shoulder or wrist flip does) leaves J J^T as it is,
    so the flipped branches share the columns of their elbow solution.
    """
    if not paper:
        a00 = a11 = a22 = a01 = a02 = a12 = 0.0
        for j in range(6):  # the 7th linear column is zero
            lx, ly, lz = linear[j, 0], linear[j, 1], linear[j, 2]
            wj = pen[j] * pen[j]
            wx, wy = wj * lx, wj * ly
            a00 += wx * lx
            a11 += wy * ly
            a22 += wj * lz * lz
            a01 += wx * ly
            a02 += wx * lz
            a12 += wy * lz
        return inverse_condition_sym3(a00, a11, a22, a01, a02, a12)
    J = np.empty((6, 7))
    for j in range(7):
        for r in range(3):
            J[r, j] = linear[j, r] * pen[j]
            J[3 + r, j] = angular[j, r] * pen[j]
    return inverse_condition(J)


@njit(nogil=True)
def penalty_batch(q, lower, upper, alpha, paper, out, start, stop):
    """p_j of rows start..stop of q (N, n); 1 where a joint is not limited."""
    for k in range(start, stop):
        for j in range(q.shape[1]):
            if math.isfinite(lower[j]) and math.isfinite(upper[j]):
                out[k, j] = penalty(q[k, j], lower[j], upper[j], alpha, paper)
            else:
                out[k, j] = 1.0


@njit(nogil=True)
def inverse_condition_batch(J, out, start, stop):
    """sigma_min / sigma_max of rows start..stop of J (N, m, n)."""
    for k in range(start, stop):
        out[k] = inverse_condition(J[k])


@njit()
def _penalties(m, q, alpha, paper, pen):
    for j in range(7):
        if m[M_LIMITED + j] != 0.0:
            pen[j] = penalty(q[j], m[M_LOWER + j], m[M_UPPER + j], alpha, paper)
        else:
            pen[j] = 1.0


# ----------------------------------------------------------------------------------
# Argument checks of one pose or one q (the public modules raise the message).

POSE_OK, POSE_NOT_FINITE, POSE_LAST_ROW, POSE_NOT_ROTATION = 0, 1, 2, 3


@njit()
def pose_problem(X, tolerance):
    """What is wrong with X (4, 4) as a rigid transform: (POSE_OK, ...) when it is
    finite, has the last row (0, 0, 0, 1) and a rotation block whose rows are
    orthonormal within ``tolerance`` with det >= 0; otherwise the first problem. Also
    returns the rows' orthonormality error and the determinant (for the message)."""
    for r in range(4):
        for k in range(4):
            if not math.isfinite(X[r, k]):
                return POSE_NOT_FINITE, 0.0, 0.0
    if X[3, 0] != 0.0 or X[3, 1] != 0.0 or X[3, 2] != 0.0 or X[3, 3] != 1.0:
        return POSE_LAST_ROW, 0.0, 0.0
    a0, a1, a2 = X[0, 0], X[0, 1], X[0, 2]
    b0, b1, b2 = X[1, 0], X[1, 1], X[1, 2]
    c0, c1, c2 = X[2, 0], X[2, 1], X[2, 2]
    error = max(abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0), abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0),
                abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0), abs(a0 * b0 + a1 * b1 + a2 * b2),
                abs(a0 * c0 + a1 * c1 + a2 * c2), abs(b0 * c0 + b1 * c1 + b2 * c2))
    determinant = a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)
    if error <= tolerance and determinant >= 0.0:
        return POSE_OK, error, determinant
    return POSE_NOT_ROTATION, error, determinant


@njit()
def coordinates_ok(q, articulation_limit, pitch_lower, pitch_upper):
    """Whether the whole body's q (12,) is finite with delta and gamma in their ranges."""
    for k in range(q.shape[0]):
        if not math.isfinite(q[k]):
            return False
    return -articulation_limit <= q[3] <= articulation_limit and pitch_lower <= q[4] <= pitch_upper


# ----------------------------------------------------------------------------------
# Forward kinematics and the arm's geometric Jacobian.

@njit()
def arm_frames(m, q, R, p):
    """Rotations R (8, 3, 3) and origins p (8, 3) of DH frames 0..7 in {R}."""
    for r in range(3):  # X_b0: rotation pi about x
        for k in range(3):
            R[0, r, k] = 0.0
        p[0, r] = 0.0
    R[0, 0, 0], R[0, 1, 1], R[0, 2, 2] = 1.0, -1.0, -1.0
    for i in range(7):
        c, s = math.cos(q[i]), math.sin(q[i])
        ca, sa = COS_ALPHA[i], SIN_ALPHA[i]
        for r in range(3):
            x, y, z = R[i, r, 0], R[i, r, 1], R[i, r, 2]
            R[i + 1, r, 0] = x * c + y * s
            R[i + 1, r, 1] = x * (-s * ca) + y * (c * ca) + z * sa
            R[i + 1, r, 2] = x * (s * sa) + y * (-c * sa) + z * ca
            p[i + 1, r] = p[i, r] + m[M_D + i] * z


@njit()
def forward_kinematics_pose(m, q, X, J, want_jacobian):
    """X (4, 4) or, with ``want_jacobian``, J (6, 7) of q (7,)."""
    R = np.empty((8, 3, 3))
    p = np.empty((8, 3))
    arm_frames(m, q, R, p)
    if not want_jacobian:
        _end_effector_pose(R, p, X)
        return
    for j in range(7):
        ax, ay, az = R[j, 0, 2], R[j, 1, 2], R[j, 2, 2]
        rx, ry, rz = p[7, 0] - p[j, 0], p[7, 1] - p[j, 1], p[7, 2] - p[j, 2]
        J[0, j] = ay * rz - az * ry
        J[1, j] = az * rx - ax * rz
        J[2, j] = ax * ry - ay * rx
        J[3, j], J[4, j], J[5, j] = ax, ay, az


@njit(nogil=True)
def forward_kinematics_batch(m, q, X, J, want_jacobian, start, stop):
    """X (N, 4, 4) or, with ``want_jacobian``, J (N, 6, 7) of q (N, 7), rows start..stop."""
    for k in range(start, stop):
        if want_jacobian:
            forward_kinematics_pose(m, q[k], X[0], J[k], want_jacobian)
        else:
            forward_kinematics_pose(m, q[k], X[k], J[0], want_jacobian)


# ----------------------------------------------------------------------------------
# Swivel IK.

@njit()
def geometry(m, X, g):
    """Fill g with the quantities of pose X that do not depend on the swivel angle."""
    d7, Sz = m[M_D + 6], m[M_SHOULDER_Z]
    reach_max, reach_min = m[M_REACH_MAX], m[M_REACH_MIN]
    p0, p1, p2 = X[0, 3], X[1, 3], X[2, 3]
    z0, z1, z2 = X[0, 2], X[1, 2], X[2, 2]
    W0, W1, W2 = p0 + d7 * z0, p1 + d7 * z1, p2 + d7 * z2
    S0, S1, S2 = W0, W1, W2 - Sz
    distance_sq = S0 * S0 + S1 * S1 + S2 * S2
    distance = math.sqrt(distance_sq)
    if distance > reach_max + REACH_TOLERANCE:
        reason = TOO_FAR
    elif distance < reach_min - REACH_TOLERANCE:
        reason = TOO_CLOSE
    else:
        reason = REACHABLE
    positive = distance > 0.0
    safe = distance if positive else 1.0
    n0, n1 = S0 / safe, S1 / safe
    n2 = S2 / safe if positive else 1.0
    # A wrist centre outside the reach by less than REACH_TOLERANCE (a pose that
    # FK itself produced at the edge) is moved onto the reach along n.
    clipped = _clip(distance, reach_min, reach_max)
    if clipped != distance:
        W0, W1, W2 = clipped * n0, clipped * n1, Sz + clipped * n2
        p0, p1, p2 = W0 - d7 * z0, W1 - d7 * z1, W2 - d7 * z2
        distance_sq = clipped * clipped
        safe = clipped
    d3, d5, U, F = m[M_D + 2], m[M_D + 4], m[M_UPPER_ARM], m[M_FOREARM_SQ]
    cos_q4 = _clip((d3 * d3 + F - distance_sq) / (2.0 * d3 * d5), -1.0, 1.0)
    ca = _clip((U * U + distance_sq - F) / (2.0 * U * safe), -1.0, 1.0)
    sa = math.sqrt(max(1.0 - ca * ca, 0.0))
    # u = x_R made normal to n, with no difference of near-equal numbers.
    rho = math.sqrt(n1 * n1 + n2 * n2)
    rho_y = math.sqrt(n0 * n0 + n2 * n2)
    if not rho_y > 0.0:
        rho_y = 1.0
    if rho > SINGULAR_TOLERANCE:
        u0, u1, u2 = rho, -n0 * n1 / rho, -n0 * n2 / rho
    else:
        u0, u1, u2 = -n1 * n0 / rho_y, rho_y, -n1 * n2 / rho_y
    g[G_P], g[G_P + 1], g[G_P + 2] = p0, p1, p2
    g[G_Z], g[G_Z + 1], g[G_Z + 2] = z0, z1, z2
    g[G_X], g[G_X + 1], g[G_X + 2] = X[0, 0], X[1, 0], X[2, 0]
    g[G_W], g[G_W + 1], g[G_W + 2] = W0, W1, W2
    g[G_N], g[G_N + 1], g[G_N + 2] = n0, n1, n2
    g[G_U], g[G_U + 1], g[G_U + 2] = u0, u1, u2
    g[G_V] = n1 * u2 - n2 * u1
    g[G_V + 1] = n2 * u0 - n0 * u2
    g[G_V + 2] = n0 * u1 - n1 * u0
    g[G_CA], g[G_SA], g[G_COS_Q4], g[G_REASON] = ca, sa, cos_q4, reason


@njit()
def _end_effector_pose(R, p, X):
    """X (4, 4) of DH frame 7 from the frames of arm_frames."""
    for r in range(3):
        X[r, 0], X[r, 1], X[r, 2], X[r, 3] = R[7, r, 0], R[7, r, 1], R[7, r, 2], p[7, r]
    X[3, 0], X[3, 1], X[3, 2], X[3, 3] = 0.0, 0.0, 0.0, 1.0


@njit()
def _insertion_sort(a):
    for i in range(1, a.shape[0]):
        x = a[i]
        k = i - 1
        while k >= 0 and a[k] > x:
            a[k + 1] = a[k]
            k -= 1
        a[k + 1] = x


@njit()
def _dot(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@njit()
def _direction(x, y):
    """(cos, sin) of atan2(y, x): (x, y) / hypot(x, y), or (1, 0) at the origin."""
    h = math.sqrt(x * x + y * y)
    if h > 0.0:
        return x / h, y / h
    return 1.0, 0.0


@njit()
def _next_axes(x, y, z, c, s):
    """Axes of DH frame i in {R} from those of frame i-1, for alpha_i = -pi/2, a_i = 0
    and q_i of cosine c and sine s."""
    return ((c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2]), (-z[0], -z[1], -z[2]),
            (c * y[0] - s * x[0], c * y[1] - s * x[1], c * y[2] - s * x[2]))


@njit()
def solve(m, g, cos_phi, sin_phi, elbow_sign, q, linear, angular, full):
    """The primary-shoulder, primary-wrist branch for one elbow sign (the module
    docstring of jaco2 derives it).

    Writes q (7,) and the Jacobian's linear and angular columns (7, 3) each. Each
    joint's cosine and sine come from the components its atan2 reads
    (cos atan2(y, x) = x / hypot(x, y)), not from the angle. With ``full=False``
    (what the best-swivel search scores) only the limited joints' angles are
    computed (the others are left 0), q7 is 0 and z6 = -z_E, which neither the
    limits nor the linear rows need.
    """
    d3, d4, d5 = m[M_D + 2], m[M_D + 3], m[M_D + 4]
    Sz = m[M_SHOULDER_Z]
    n0, n1, n2 = g[G_N], g[G_N + 1], g[G_N + 2]
    u0, u1, u2 = g[G_U], g[G_U + 1], g[G_U + 2]
    v0, v1, v2 = g[G_V], g[G_V + 1], g[G_V + 2]
    ca, sa = g[G_CA], g[G_SA]
    W0, W1, W2 = g[G_W], g[G_W + 1], g[G_W + 2]
    ec, es = sa * cos_phi, sa * sin_phi
    gx = -(ca * n0 + ec * u0 + es * v0)
    gy = ca * n1 + ec * u1 + es * v1
    gz = ca * n2 + ec * u2 + es * v2
    rho2 = math.sqrt(gx * gx + gy * gy)
    if rho2 > SINGULAR_TOLERANCE:
        c1, s1 = -gx / rho2, -gy / rho2
        q1 = math.atan2(-gy, -gx) if full or m[M_LIMITED] != 0.0 else 0.0
    else:
        c1, s1, q1 = 1.0, 0.0, 0.0
    norm = math.sqrt(rho2 * rho2 + gz * gz)
    c2, s2 = -gz / norm, rho2 / norm
    q2 = math.atan2(rho2, -gz) if full or m[M_LIMITED + 1] != 0.0 else 0.0
    z1 = (-s1, -c1, 0.0)
    x2 = (c2 * c1, -c2 * s1, s2)
    y2 = (s1, c1, 0.0)
    z2 = (-s2 * c1, s2 * s1, c2)
    o3 = (d3 * z2[0], d3 * z2[1], Sz + d3 * z2[2])
    r3 = (W0 - o3[0], W1 - o3[1], W2 - o3[2])
    cos_q4 = g[G_COS_Q4]
    sin_q4 = elbow_sign * math.sqrt(max(1.0 - cos_q4 * cos_q4, 0.0))
    ya = _dot(r3[0], r3[1], r3[2], y2[0], y2[1], y2[2])
    xa = _dot(r3[0], r3[1], r3[2], x2[0], x2[1], x2[2])
    ca3, sa3 = _direction(xa, ya)
    xb = -d5 * sin_q4
    hb = math.sqrt(xb * xb + d4 * d4)
    cb3, sb3 = xb / hb, d4 / hb
    c = ca3 * cb3 + sa3 * sb3  # q3 = atan2(ya, xa) - atan2(d4, xb)
    s = sa3 * cb3 - ca3 * sb3
    q3 = math.atan2(ya, xa) - math.atan2(d4, xb) if full or m[M_LIMITED + 2] != 0.0 else 0.0
    x3, y3, z3 = _next_axes(x2, y2, z2, c, s)
    o4 = (o3[0] + d4 * z3[0], o3[1] + d4 * z3[1], o3[2] + d4 * z3[2])
    inv_d5 = 1.0 / d5
    t = ((W0 - o4[0]) * inv_d5, (W1 - o4[1]) * inv_d5, (W2 - o4[2]) * inv_d5)
    y4c = -_dot(t[0], t[1], t[2], x3[0], x3[1], x3[2])
    x4c = _dot(t[0], t[1], t[2], y3[0], y3[1], y3[2])
    c, s = _direction(x4c, y4c)
    q4 = math.atan2(y4c, x4c) if full or m[M_LIMITED + 3] != 0.0 else 0.0
    x4, y4, z4 = _next_axes(x3, y3, z3, c, s)
    zE0, zE1, zE2 = g[G_Z], g[G_Z + 1], g[G_Z + 2]
    hx = -_dot(zE0, zE1, zE2, x4[0], x4[1], x4[2])
    hy = -_dot(zE0, zE1, zE2, y4[0], y4[1], y4[2])
    hz = -_dot(zE0, zE1, zE2, z4[0], z4[1], z4[2])
    rho6 = math.sqrt(hx * hx + hy * hy)
    if rho6 > SINGULAR_TOLERANCE:
        c, s = -hx / rho6, -hy / rho6
        q5 = math.atan2(-hy, -hx) if full or m[M_LIMITED + 4] != 0.0 else 0.0
    else:
        c, s, q5 = 1.0, 0.0, 0.0
    q6 = math.atan2(rho6, -hz) if full or m[M_LIMITED + 5] != 0.0 else 0.0
    x5, y5, z5 = _next_axes(x4, y4, z4, c, s)
    if full:
        norm6 = math.sqrt(rho6 * rho6 + hz * hz)
        x6, y6, z6 = _next_axes(x5, y5, z5, -hz / norm6, rho6 / norm6)
        xE0, xE1, xE2 = g[G_X], g[G_X + 1], g[G_X + 2]
        q7 = math.atan2(_dot(xE0, xE1, xE2, y6[0], y6[1], y6[2]), _dot(xE0, xE1, xE2, x6[0], x6[1], x6[2]))
    else:
        z6 = (-zE0, -zE1, -zE2)  # by construction
        q7 = 0.0
    q[0], q[1], q[2], q[3], q[4], q[5], q[6] = q1, q2, q3, q4, q5, q6, q7
    p0, p1, p2 = g[G_P], g[G_P + 1], g[G_P + 2]
    rS = (p0, p1, p2 - Sz)
    rW = (p0 - W0, p1 - W1, p2 - W2)
    linear[0, 0], linear[0, 1], linear[0, 2] = p1, -p0, 0.0
    linear[1, 0], linear[1, 1], linear[1, 2] = _cross(z1, rS)
    linear[2, 0], linear[2, 1], linear[2, 2] = _cross(z2, rS)
    linear[3, 0], linear[3, 1], linear[3, 2] = _cross(z3, (p0 - o3[0], p1 - o3[1], p2 - o3[2]))
    linear[4, 0], linear[4, 1], linear[4, 2] = _cross(z4, (p0 - o4[0], p1 - o4[1], p2 - o4[2]))
    linear[5, 0], linear[5, 1], linear[5, 2] = _cross(z5, rW)
    linear[6, 0], linear[6, 1], linear[6, 2] = 0.0, 0.0, 0.0
    angular[0, 0], angular[0, 1], angular[0, 2] = 0.0, 0.0, -1.0
    angular[1, 0], angular[1, 1], angular[1, 2] = z1
    angular[2, 0], angular[2, 1], angular[2, 2] = z2
    angular[3, 0], angular[3, 1], angular[3, 2] = z3
    angular[4, 0], angular[4, 1], angular[4, 2] = z4
    angular[5, 0], angular[5, 1], angular[5, 2] = z5
    angular[6, 0], angular[6, 1], angular[6, 2] = z6


@njit()
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit()
def _branch_joint(m, value, b, j):
    """Joint j of branch b from the primary branch's value, wrapped."""
    return _wrap(value * BRANCH_SIGN[b, j] + BRANCH_OFFSET[b, j], m[M_OFFSET + j])


@njit()
def _within(m, j, x):
    return m[M_LOWER + j] <= x <= m[M_UPPER + j]


@njit()
def swivel_ik_pose(m, X, phi, alpha, paper, q8, valid, c_mod):
    """All eight branches of pose X at swivel phi; returns the reason."""
    g = np.empty(GEOMETRY_SIZE)
    geometry(m, X, g)
    for b in range(BRANCH_COUNT):
        for j in range(7):
            q8[b, j] = 0.0
        valid[b] = False
        c_mod[b] = 0.0
    reason = int(g[G_REASON])
    if reason != REACHABLE:
        return reason
    cos_phi, sin_phi = math.cos(phi), math.sin(phi)
    qe = np.empty(7)
    linear = np.empty((7, 3))
    angular = np.empty((7, 3))
    pen = np.empty(7)
    any_valid = False
    for elbow in range(2):
        solve(m, g, cos_phi, sin_phi, 1.0 if elbow == 0 else -1.0, qe, linear, angular, np.bool_(True))
        shared = -1.0
        for flips in range(4):
            b = 4 * (flips >> 1) + 2 * elbow + (flips & 1)
            ok = True
            for j in range(7):
                x = _branch_joint(m, qe[j], b, j)
                q8[b, j] = x
                ok = ok and _within(m, j, x)
            valid[b] = ok
            if not ok:
                continue
            any_valid = True
            if shared < 0.0 or m[M_FLIP_SYMMETRIC] == 0.0:
                _penalties(m, q8[b], alpha, paper, pen)
                shared = c_mod_of_columns(linear, angular, pen, paper)
            c_mod[b] = shared
    return REACHABLE if any_valid else JOINT_LIMITS


@njit(nogil=True)
def swivel_ik_batch(m, X, phi, alpha, paper, q8, valid, c_mod, reason, start, stop):
    for k in range(start, stop):
        reason[k] = swivel_ik_pose(m, X[k], phi[k], alpha, paper, q8[k], valid[k], c_mod[k])


@njit()
def swivel_angle_pose(m, q):
    """Swivel angle (rad, in [0, 2 pi)) of configuration q."""
    R = np.empty((8, 3, 3))
    p = np.empty((8, 3))
    arm_frames(m, q, R, p)
    X = np.empty((4, 4))
    _end_effector_pose(R, p, X)
    g = np.empty(GEOMETRY_SIZE)
    geometry(m, X, g)
    e = (p[3, 0], p[3, 1], p[3, 2] - m[M_SHOULDER_Z])  # elbow point minus shoulder
    n = (g[G_N], g[G_N + 1], g[G_N + 2])
    along = e[0] * n[0] + e[1] * n[1] + e[2] * n[2]
    r = (e[0] - along * n[0], e[1] - along * n[1], e[2] - along * n[2])
    on_v = r[0] * g[G_V] + r[1] * g[G_V + 1] + r[2] * g[G_V + 2]
    on_u = r[0] * g[G_U] + r[1] * g[G_U + 1] + r[2] * g[G_U + 2]
    return _mod_two_pi(math.atan2(on_v, on_u))


@njit(nogil=True)
def swivel_angle_batch(m, q, out, start, stop):
    for k in range(start, stop):
        out[k] = swivel_angle_pose(m, q[k])


# ----------------------------------------------------------------------------------
# Feasible swivel set.

@njit()
def _forearm(m, g, elbow_sign, z4):
    """q4 and the forearm axis z4 at phi = 0 (the first half of solve)."""
    q = np.empty(7)
    linear = np.empty((7, 3))
    angular = np.empty((7, 3))
    solve(m, g, 1.0, 0.0, elbow_sign, q, linear, angular, np.bool_(False))
    z4[0], z4[1], z4[2] = angular[4, 0], angular[4, 1], angular[4, 2]
    return q[3]


@njit()
def _sinusoid_roots(A, B, C, lo, hi, out, start):
    """Angles in [0, 2 pi) where A + B cos phi + C sin phi equals lo, then hi:
    two roots per bound, or 0 twice where there is none (a harmless extra cut)."""
    amplitude = math.sqrt(B * B + C * C)
    safe = amplitude if amplitude > 0.0 else 1.0
    phase = math.atan2(C, B)
    for k in range(2):
        bound = lo if k == 0 else hi
        ratio = (bound - A) / safe
        if amplitude > 0.0 and abs(ratio) <= 1.0:
            spread = math.acos(_clip(ratio, -1.0, 1.0))
            out[start + 2 * k] = _mod_two_pi(phase - spread)
            out[start + 2 * k + 1] = _mod_two_pi(phase + spread)
        else:
            out[start + 2 * k] = 0.0
            out[start + 2 * k + 1] = 0.0


@njit()
def feasible_segments(m, g, cuts, segment_valid, special):
    """The analytic feasible swivel set of each branch (see Jaco2Model.best_swivel_ik).

    Over the swivel circle cos q2 = -e_z(phi) and cos q6 = z_E . z4(phi) are
    sinusoids A + B cos phi + C sin phi, and q4 does not change, so each limit
    cuts the circle at the roots of a sinusoid. Writes the sorted breaks
    cuts (8, 10), segment validity (8, 9) and special (8, 4): the angles where q2
    and q6 come nearest to pi.
    """
    n0, n1, n2 = g[G_N], g[G_N + 1], g[G_N + 2]
    ca, sa = g[G_CA], g[G_SA]
    A2, B2, C2 = -ca * n2, -sa * g[G_U + 2], -sa * g[G_V + 2]
    reachable = g[G_REASON] == REACHABLE
    zE0, zE1, zE2 = g[G_Z], g[G_Z + 1], g[G_Z + 2]
    z4 = np.empty(3)
    A6 = np.empty(2)
    B6 = np.empty(2)
    C6 = np.empty(2)
    q4_ok = np.empty(2, np.bool_)
    for elbow in range(2):
        q4 = _forearm(m, g, 1.0 if elbow == 0 else -1.0, z4)
        a6 = _dot(z4[0], z4[1], z4[2], n0, n1, n2) * _dot(zE0, zE1, zE2, n0, n1, n2)
        A6[elbow] = a6
        B6[elbow] = _dot(zE0, zE1, zE2, z4[0], z4[1], z4[2]) - a6
        C6[elbow] = _dot(zE0, zE1, zE2, n1 * z4[2] - n2 * z4[1], n2 * z4[0] - n0 * z4[2], n0 * z4[1] - n1 * z4[0])
        q4 = _wrap(q4, m[M_OFFSET + 3])
        q4_ok[elbow] = m[M_LOWER + 3] <= q4 <= m[M_UPPER + 3]
    phase2 = math.atan2(C2, B2)
    row = np.empty(10)
    for b in range(BRANCH_COUNT):
        e = (b >> 1) & 1
        lo2, hi2 = m[M_COS2 + 2 * b], m[M_COS2 + 2 * b + 1]
        lo6, hi6 = m[M_COS6 + 2 * b], m[M_COS6 + 2 * b + 1]
        row[0] = 0.0
        _sinusoid_roots(A2, B2, C2, lo2, hi2, row, np.int64(1))
        _sinusoid_roots(A6[e], B6[e], C6[e], lo6, hi6, row, np.int64(5))
        row[9] = TWO_PI
        _insertion_sort(row)
        for k in range(10):
            cuts[b, k] = row[k]
        for k in range(9):
            middle = 0.5 * (cuts[b, k + 1] + cuts[b, k])
            cm, sm = math.cos(middle), math.sin(middle)
            v2 = A2 + B2 * cm + C2 * sm
            v6 = A6[e] + B6[e] * cm + C6[e] * sm
            segment_valid[b, k] = (lo2 <= v2 <= hi2) and (lo6 <= v6 <= hi6) and q4_ok[e] and reachable
        phase6 = math.atan2(C6[e], B6[e])
        special[b, 0] = _mod_two_pi(phase2)
        special[b, 1] = _mod_two_pi(phase2 + math.pi)
        special[b, 2] = _mod_two_pi(phase6)
        special[b, 3] = _mod_two_pi(phase6 + math.pi)


# ----------------------------------------------------------------------------------
# Best swivel.

@njit()
def score(m, g, phi, branch, alpha, paper, qe, linear, angular, pen):
    """c_mod of ``branch`` at swivel phi; 0 where not valid (or unreachable)."""
    return score_at(m, g, math.cos(phi), math.sin(phi), branch, alpha, paper, qe, linear, angular, pen)


@njit()
def score_at(m, g, cos_phi, sin_phi, branch, alpha, paper, qe, linear, angular, pen):
    """score, given the swivel angle's cosine and sine."""
    if g[G_REASON] != REACHABLE:
        return 0.0
    elbow = (branch >> 1) & 1
    solve(m, g, cos_phi, sin_phi, 1.0 if elbow == 0 else -1.0, qe, linear, angular, np.bool_(False))
    for j in range(7):
        if m[M_LIMITED + j] != 0.0:
            x = _branch_joint(m, qe[j], branch, j)
            if not _within(m, j, x):
                return 0.0
            pen[j] = penalty(x, m[M_LOWER + j], m[M_UPPER + j], alpha, paper)
        else:
            pen[j] = 1.0
    return c_mod_of_columns(linear, angular, pen, paper)


@njit(nogil=True)
def branch_scores(m, X, phis, branch, alpha, paper, out):
    """c_mod of one branch of pose X at each swivel angle of phis (0 where not
    valid): one branch over a grid, as the authors' 'optimize' method samples it."""
    g = np.empty(GEOMETRY_SIZE)
    geometry(m, X, g)
    qe = np.empty(7)
    linear = np.empty((7, 3))
    angular = np.empty((7, 3))
    pen = np.empty(7)
    for k in range(phis.shape[0]):
        out[k] = score(m, g, phis[k], branch, alpha, paper, qe, linear, angular, pen)


@njit()
def best_swivel_pose(m, X, alpha, paper, q_out, breaks, segment_valid):
    """The solution of highest c_mod over all branches and feasible swivel angles.

    Fills q_out (7,), breaks (8, 10) and segment_valid (8, 9); returns
    (swivel, branch, c_mod, success, reason). The search: per distinct branch the
    BEST_GRID uniform angles, the middle of every feasible segment, the angles
    nearest the shoulder and wrist singularities and just inside both ends of
    every segment; the two best grid peaks, the best middle of a segment too
    narrow for the grid, the best near-singular sample and the best segment end
    (each on a valid sample) are refined by ZOOM_STAGES nested grids; the highest
    wins, and among equal ones the lowest branch.
    """
    g = np.empty(GEOMETRY_SIZE)
    geometry(m, X, g)
    special = np.empty((BRANCH_COUNT, 4))
    feasible_segments(m, g, breaks, segment_valid, special)
    for j in range(7):
        q_out[j] = 0.0
    reason = int(g[G_REASON])
    feasible = False
    for b in range(BRANCH_COUNT):
        for k in range(9):
            feasible = feasible or segment_valid[b, k]
    if not feasible:
        return 0.0, -1, 0.0, False, (JOINT_LIMITS if reason == REACHABLE else reason)
    symmetric = m[M_FLIP_SYMMETRIC] != 0.0
    count = 2 if symmetric else BRANCH_COUNT
    qe = np.empty(7)
    linear = np.empty((7, 3))
    angular = np.empty((7, 3))
    pen = np.empty(7)
    starts = 2 + BEST_LOCAL_MAXIMA + 1
    center = np.empty(count * starts)
    value = np.zeros(count * starts)
    owner = np.empty(count * starts, np.int64)
    uniform = np.empty(BEST_GRID)
    inset = 2.0 * END_INSET
    narrow_width = 2.0 * TWO_PI / BEST_GRID
    for index in range(count):
        b = 2 * index if symmetric else index  # branches 0 and 2 stand for all eight
        for k in range(BEST_GRID):
            uniform[k] = score(m, g, GRID_ANGLES[k], b, alpha, paper, qe, linear, angular, pen)
        # The two best local maxima of the grid (ties: the lower index).
        first, second = -1, -1
        for k in range(BEST_GRID):
            s = uniform[k]
            if s >= uniform[(k - 1) % BEST_GRID] and s >= uniform[(k + 1) % BEST_GRID]:
                if first < 0 or s > uniform[first]:
                    second, first = first, k
                elif second < 0 or s > uniform[second]:
                    second = k
        w = index * starts
        for slot in range(BEST_LOCAL_MAXIMA):
            k = first if slot == 0 else second
            owner[w + slot] = b
            if k >= 0:
                center[w + slot] = GRID_ANGLES[k]
                value[w + slot] = uniform[k]
            else:
                center[w + slot] = 0.0
        # The best middle of a valid segment too narrow for the grid, the best
        # near-singular sample, the best end of a valid segment.
        best_middle, best_middle_phi = 0.0, 0.5 * (breaks[b, 1] + breaks[b, 0])
        best_special, best_special_phi = -1.0, 0.0
        best_end, best_end_phi = 0.0, breaks[b, 0] + END_INSET
        for k in range(9):
            width = breaks[b, k + 1] - breaks[b, k]
            if width > 0.0 and width < narrow_width and segment_valid[b, k]:
                phi = 0.5 * (breaks[b, k + 1] + breaks[b, k])
                s = score(m, g, phi, b, alpha, paper, qe, linear, angular, pen)
                if s > best_middle:
                    best_middle, best_middle_phi = s, phi
        for k in range(4):
            s = score(m, g, special[b, k], b, alpha, paper, qe, linear, angular, pen)
            if s > best_special:
                best_special, best_special_phi = s, special[b, k]
        for side in range(2):
            for k in range(9):
                if segment_valid[b, k] and breaks[b, k + 1] - breaks[b, k] > inset:
                    phi = breaks[b, k] + END_INSET if side == 0 else breaks[b, k + 1] - END_INSET
                    s = score(m, g, phi, b, alpha, paper, qe, linear, angular, pen)
                    if s > best_end:
                        best_end, best_end_phi = s, phi
        owner[w + 2], center[w + 2], value[w + 2] = b, best_middle_phi, best_middle
        owner[w + 3], center[w + 3], value[w + 3] = b, best_special_phi, best_special
        owner[w + 4], center[w + 4], value[w + 4] = b, best_end_phi, best_end
    # Every start with a valid sample is refined by nested grids.
    pick, pick_value = -1, 0.0
    zoom = np.empty(ZOOM_POINTS)
    middle = ZOOM_POINTS // 2
    for w in range(count * starts):
        if not value[w] > 0.0:
            continue
        c, v, half = center[w], value[w], TWO_PI / BEST_GRID
        # A stage's outermost points are one step of the stage before from its new
        # centre: the values of those two neighbours are known and reused.
        has_left = has_right = False
        left = right = 0.0
        for stage in range(ZOOM_STAGES):
            found, found_phi, found_k = -1.0, c, middle
            cc, sc = math.cos(c), math.sin(c)
            for k in range(ZOOM_POINTS):
                if k == middle:  # the centre: its value is v, which only a higher one replaces
                    zoom[k] = v
                    continue
                trial = c + half * ZOOM_OFFSETS[k]
                if k == 0 and has_left:
                    s = left
                elif k == ZOOM_POINTS - 1 and has_right:
                    s = right
                else:
                    # cos and sin of trial = c + step, from those of c and of the step.
                    ck, sk = ZOOM_COS[stage, k], ZOOM_SIN[stage, k]
                    s = score_at(m, g, cc * ck - sc * sk, sc * ck + cc * sk, owner[w], alpha, paper, qe, linear,
                                 angular, pen)
                zoom[k] = s
                if s > found:
                    found, found_phi, found_k = s, trial, k
            if found > v:
                c, v = found_phi, found
            else:
                found_k = middle
            has_left, has_right = found_k > 0, found_k < ZOOM_POINTS - 1
            if has_left:
                left = zoom[found_k - 1]
            if has_right:
                right = zoom[found_k + 1]
            half *= 2.0 / (ZOOM_POINTS - 1)
        if pick < 0 or v > pick_value or (v == pick_value and owner[w] < owner[pick]):
            pick, pick_value = w, v
            center[w] = c
        else:
            center[w] = c
    swivel, branch = 0.0, 0
    if pick >= 0:
        swivel, branch = _mod_two_pi(center[pick]), owner[pick]
    # The final solution at the chosen swivel, on the chosen branch.
    q8 = np.empty((BRANCH_COUNT, 7))
    valid8 = np.empty(BRANCH_COUNT, np.bool_)
    c8 = np.empty(BRANCH_COUNT)
    swivel_ik_pose(m, X, swivel, alpha, paper, q8, valid8, c8)
    if not (valid8[branch] and reason == REACHABLE):
        return 0.0, -1, 0.0, False, (JOINT_LIMITS if reason == REACHABLE else reason)
    for j in range(7):
        q_out[j] = q8[branch, j]
    return swivel, branch, c8[branch], True, REACHABLE


@njit(nogil=True)
def best_swivel_batch(m, X, alpha, paper, q, swivel, branch, c_mod, success, reason, breaks, segment_valid,
                      start, stop):
    for k in range(start, stop):
        s, b, c, ok, r = best_swivel_pose(m, X[k], alpha, paper, q[k], breaks[k], segment_valid[k])
        swivel[k], branch[k], c_mod[k], success[k], reason[k] = s, b, c, ok, r


# ----------------------------------------------------------------------------------
# Whole body (eq. 14-18).

@njit()
def whole_body_pose(m, q, X, J, want_jacobian):
    """X_OE (4, 4) and, with ``want_jacobian``, J (6, 12) of q = (x1, y1, phi1,
    delta, gamma, q1..q7), in {O}: one pass over the base, the hinge and the
    seven DH frames."""
    x1, y1, phi1, delta, gamma = q[0], q[1], q[2], q[3], q[4]
    b = m[M_WHOLE]
    hx, hy, hz = m[M_WHOLE + 1], m[M_WHOLE + 2], m[M_WHOLE + 3]
    mx, my, mz = m[M_WHOLE + 4], m[M_WHOLE + 5], m[M_WHOLE + 6]
    c2, s2 = math.cos(phi1 - delta), math.sin(phi1 - delta)  # phi2 = phi1 - delta (eq. 2)
    cg, sg = math.cos(gamma), math.sin(gamma)
    # Hinge point H and the panel axes (= axes of {R}) in {O}.
    Hx = x1 - b * c2 + c2 * hx - s2 * hy
    Hy = y1 - b * s2 + s2 * hx + c2 * hy
    xR = (c2 * cg, s2 * cg, -sg)
    yR = (-s2, c2, 0.0)  # the hinge axis j_B
    zR = (c2 * sg, s2 * sg, cg)
    o = (Hx + mx * xR[0] + my * yR[0] + mz * zR[0],
         Hy + mx * xR[1] + my * yR[1] + mz * zR[1],
         hz + mx * xR[2] + mz * zR[2])
    # DH frame 0 = {R} turned by pi about x; then frames 1..7.
    x, y, z = xR, (-yR[0], -yR[1], 0.0), (-zR[0], -zR[1], -zR[2])
    axes = np.empty((7, 3))
    origins = np.empty((7, 3))
    axes[0, 0], axes[0, 1], axes[0, 2] = z[0], z[1], z[2]
    origins[0, 0], origins[0, 1], origins[0, 2] = o[0], o[1], o[2]
    for i in range(6):  # alpha_i = -pi/2
        d = m[M_D + i]
        o = (o[0] + d * z[0], o[1] + d * z[1], o[2] + d * z[2])
        c, s = math.cos(q[5 + i]), math.sin(q[5 + i])
        x, y, z = ((c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2]), (-z[0], -z[1], -z[2]),
                   (c * y[0] - s * x[0], c * y[1] - s * x[1], c * y[2] - s * x[2]))
        axes[i + 1, 0], axes[i + 1, 1], axes[i + 1, 2] = z[0], z[1], z[2]
        origins[i + 1, 0], origins[i + 1, 1], origins[i + 1, 2] = o[0], o[1], o[2]
    d = m[M_D + 6]
    pE = (o[0] + d * z[0], o[1] + d * z[1], o[2] + d * z[2])
    c, s = math.cos(q[11]), math.sin(q[11])  # alpha_7 = -pi
    xE = (c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2])
    yE = (s * x[0] - c * y[0], s * x[1] - c * y[1], s * x[2] - c * y[2])
    zE = (-z[0], -z[1], -z[2])
    for r in range(3):
        X[r, 0], X[r, 1], X[r, 2], X[r, 3] = xE[r], yE[r], zE[r], pE[r]
    X[3, 0], X[3, 1], X[3, 2], X[3, 3] = 0.0, 0.0, 0.0, 1.0
    if not want_jacobian:
        return
    for r in range(6):
        for k in range(12):
            J[r, k] = 0.0
    # x1, y1: translation in the ground plane. phi1 turns everything about k
    # through the origin of {F}; delta turns the back module the other way.
    J[0, 0] = 1.0
    J[1, 1] = 1.0
    rx, ry = pE[0] - x1, pE[1] - y1
    J[0, 2], J[1, 2], J[5, 2] = -ry, rx, 1.0
    J[0, 3], J[1, 3], J[5, 3] = ry, -rx, -1.0
    # gamma turns the panel about j_B through the hinge; then the arm's joints
    # 1..6 (joint 7 moves no point of z6).
    for k in range(7):
        if k == 0:
            a = yR
            r = (pE[0] - Hx, pE[1] - Hy, pE[2] - hz)
        else:
            a = (axes[k - 1, 0], axes[k - 1, 1], axes[k - 1, 2])
            r = (pE[0] - origins[k - 1, 0], pE[1] - origins[k - 1, 1], pE[2] - origins[k - 1, 2])
        col = 4 + k
        J[0, col] = a[1] * r[2] - a[2] * r[1]
        J[1, col] = a[2] * r[0] - a[0] * r[2]
        J[2, col] = a[0] * r[1] - a[1] * r[0]
        J[3, col], J[4, col], J[5, col] = a[0], a[1], a[2]
    J[3, 11], J[4, 11], J[5, 11] = axes[6, 0], axes[6, 1], axes[6, 2]


@njit()
def whole_body_checked(m, q, X, J, want_jacobian):
    """whole_body_pose of one q (12,) if it is finite with delta and gamma in their
    ranges (returns True); otherwise False and nothing written."""
    if not coordinates_ok(q, m[M_WHOLE + 7], m[M_WHOLE + 8], m[M_WHOLE + 9]):
        return False
    whole_body_pose(m, q, X, J, want_jacobian)
    return True


@njit(nogil=True)
def whole_body_batch(m, q, X, J, want_jacobian, start, stop):
    for k in range(start, stop):
        whole_body_pose(m, q[k], X[k], J[min(k, J.shape[0] - 1)], want_jacobian)
