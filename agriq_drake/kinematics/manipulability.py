"""Manipulability index and its joint-limit-penalised form (paper eq. 21-26).

c = 1/kappa, kappa the 2-norm condition number of the arm Jacobian (eq. 21-22);
c_mod = 1/kappa of the Jacobian whose column j is scaled by the Chan-Dubey
penalty p_j = 1/sqrt(1 + |grad h_j|) (eq. 23-26; Chan & Dubey 1995, as used by
Vahrenkamp et al. 2012).

Two readings of eq. 21-26 exist and both are provided by name:

``variant="paper"``
    eq. 21-26 as printed: the full 6x7 geometric Jacobian and the gradient term
    ``(qmax-qmin)^2 (2q-qmax-qmin)^2 / (alpha (qmax-q)^2 (q-qmin)^2)``.
``variant="authors_code"`` (the default)
    as in the authors' released Jaco2SwivelIK: the 3 linear-velocity rows only
    and Chan-Dubey's own gradient
    ``(qmax-qmin)^2 (2q-qmax-qmin) / (alpha (qmax-q)^2 (q-qmin)^2)`` (unsquared;
    their code has the factor 4, which is ``alpha=4``).

The default is ``authors_code``. With the full 6x7 Jacobian even the unpenalised
best c of a pose stays near 0.1, because linear (m) and angular (rad) rows differ
in scale, so the paper's own thresholds (c_mod > 0.5, 0.6 in Fig. 6,
c_mod_min = 0.4 in sec. 3.3) can only have come from the 3-row reading, whose best
c_mod reaches well above 0.4 (measured over random poses by
``tests/kinematics/test_manipulability.py::test_why_the_default_is_the_authors_code``).
The paper reading stays available by name.
Only joints with finite limits are penalised; at or beyond a limit p_j = 0.
"""

import numpy as np

from agriq_drake.kinematics import _ops

VARIANTS = ("paper", "authors_code")
DEFAULT_VARIANT = "authors_code"
# alpha = 4 as chosen in the paper after Vahrenkamp et al. [25] (sec. 3.1).
DEFAULT_ALPHA = 4.0


def check_variant(variant):
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {VARIANTS}, received {variant!r}")
    return variant


def _check_alpha(alpha):
    alpha = float(alpha)
    if not (np.isfinite(alpha) and alpha > 0.0):
        raise ValueError(f"alpha: expected a finite number > 0, received {alpha!r}")
    return alpha


def penalty_factors(q, lower, upper, *, alpha=DEFAULT_ALPHA, variant=DEFAULT_VARIANT):
    """Chan-Dubey joint-limit penalty p_j of eq. 24, one per joint.

    Parameters
    ----------
    q : array-like, shape (..., n)
        Joint positions, rad, in the same interval as the limits.
    lower, upper : array-like, shape (n,)
        Limits, rad; -inf/+inf for a continuous joint (p_j = 1).

    Returns
    -------
    p : ndarray, shape (..., n), in [0, 1]; 0 at or outside a limit.
    """
    check_variant(variant)
    alpha = _check_alpha(alpha)
    return _penalty(np.asarray(q, dtype=float), np.asarray(lower, float), np.asarray(upper, float),
                    alpha, variant)


def _penalty(q, lower, upper, alpha, variant):
    limited = np.isfinite(lower) & np.isfinite(upper)
    p = np.ones(q.shape)
    for j in np.flatnonzero(limited):
        p[..., j] = penalty_of(_ops.ARRAY, q[..., j], lower[j], upper[j], alpha, variant)
    return p


def penalty_of(ops, x, lo, hi, alpha, variant):
    """p_j of one limited joint at position x (float or array, per ``ops``)."""
    to_hi = hi - x
    to_lo = x - lo
    inside = (to_hi > 0.0) & (to_lo > 0.0) if ops is _ops.ARRAY else (to_hi > 0.0 and to_lo > 0.0)
    span = hi - lo
    product = ops.select(inside, to_hi * to_lo, 1.0)
    middle = 2.0 * x - hi - lo
    if variant == "paper":
        gradient = span * span * middle * middle / (alpha * product * product)
    else:
        gradient = span * span * abs(middle) / (alpha * product * product)
    return ops.select(inside, 1.0 / ops.sqrt(1.0 + gradient), 0.0)


def inverse_condition_number(J):
    """c = 1/kappa = sigma_min / sigma_max of each matrix (eq. 21-22), in [0, 1].

    Parameters
    ----------
    J : array-like, shape (..., m, n) with m <= n
    """
    J = np.asarray(J, dtype=float)
    if J.ndim < 2 or J.shape[-2] > J.shape[-1]:
        raise ValueError(f"J: expected shape (..., m, n) with m <= n, received {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ValueError("J: expected finite entries, received NaN or Inf")
    return _inverse_condition(J)


def _inverse_condition(J):
    """sigma_min/sigma_max from the eigenvalues of the m x m Gram matrix J J^T.

    For m = 3 (the linear rows) the eigenvalues come in closed form (the
    trigonometric solution of the characteristic cubic), otherwise from
    ``eigvalsh``; both are several times faster than an SVD of J. The price is an
    absolute error of about sqrt(eps) in c where c itself is near 0, which no use
    of c in this project can see.
    """
    gram = J @ np.swapaxes(J, -1, -2)
    if gram.shape[-1] == 3:
        largest, smallest = _extreme_eigenvalues_3x3(gram)
    else:
        eigenvalues = np.linalg.eigvalsh(gram)
        largest, smallest = eigenvalues[..., -1], eigenvalues[..., 0]
    smallest = np.maximum(smallest, 0.0)
    positive = largest > 0.0
    return np.where(positive, np.sqrt(smallest / np.where(positive, largest, 1.0)), 0.0)


def _extreme_eigenvalues_3x3(A):
    """Largest and smallest eigenvalue of symmetric 3 x 3 matrices (..., 3, 3)."""
    return extreme_eigenvalues_sym3(_ops.ARRAY, A[..., 0, 0], A[..., 1, 1], A[..., 2, 2],
                                    A[..., 0, 1], A[..., 0, 2], A[..., 1, 2])


def extreme_eigenvalues_sym3(ops, a00, a11, a22, a01, a02, a12):
    """Largest and smallest eigenvalue of a symmetric 3 x 3 matrix given by entries.

    The trigonometric solution of the characteristic cubic (Smith 1961).
    """
    mean = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - mean, a11 - mean, a22 - mean
    off = a01 * a01 + a02 * a02 + a12 * a12
    scale = ops.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    safe = ops.select(scale > 0.0, scale, 1.0)
    det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
           + a02 * (a01 * a12 - b11 * a02))
    r = ops.clip(det / (2.0 * safe * safe * safe), -1.0, 1.0)
    angle = ops.acos(r) / 3.0
    largest = mean + 2.0 * scale * ops.cos(angle)
    smallest = mean + 2.0 * scale * ops.cos(angle + 2.0 * np.pi / 3.0)
    return largest, smallest


def inverse_condition_sym3(ops, a00, a11, a22, a01, a02, a12):
    """sqrt(lambda_min / lambda_max) of a 3 x 3 Gram matrix given by entries."""
    largest, smallest = extreme_eigenvalues_sym3(ops, a00, a11, a22, a01, a02, a12)
    positive = largest > 0.0
    return ops.select(positive, ops.sqrt(ops.nonnegative(smallest) / ops.select(positive, largest, 1.0)), 0.0)


def rows_for(variant):
    """Rows of the 6 x n geometric Jacobian [linear; angular] each variant uses."""
    return slice(0, 6) if check_variant(variant) == "paper" else slice(0, 3)


def modified_manipulability(J, q, lower, upper, *, alpha=DEFAULT_ALPHA, variant=DEFAULT_VARIANT):
    """c_mod of eq. 26 from the 6 x n geometric Jacobian and the joint positions.

    Parameters
    ----------
    J : array-like, shape (..., 6, n)
        Rows [linear velocity; angular velocity].
    q : array-like, shape (..., n)

    Returns
    -------
    c_mod : ndarray, shape (...), in [0, 1].
    """
    J = np.asarray(J, dtype=float)
    if J.ndim < 2 or J.shape[-2] != 6:
        raise ValueError(f"J: expected shape (..., 6, n), received {J.shape}")
    p = penalty_factors(q, lower, upper, alpha=alpha, variant=variant)
    return inverse_condition_number(J[..., rows_for(variant), :] * p[..., None, :])
