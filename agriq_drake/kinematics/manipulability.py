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

import math

import numpy as np

from agriq_drake.kinematics import _core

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
    if not (math.isfinite(alpha) and alpha > 0.0):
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
    q = np.asarray(q, dtype=float)
    if q.ndim < 1:
        raise ValueError(f"q: expected shape (..., n), received shape {q.shape}")
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    for name, limit in (("lower", lower), ("upper", upper)):
        if limit.shape != q.shape[-1:]:
            raise ValueError(f"{name}: expected shape {q.shape[-1:]} (one limit per joint of q), "
                             f"received shape {limit.shape}")
    flat = _core.kernel_array(q.reshape(-1, q.shape[-1]))
    out = np.empty(flat.shape)
    _core.run(_core.penalty_batch, flat.shape[0], _core.FAST_ROWS, flat, _core.kernel_array(lower),
              _core.kernel_array(upper), alpha, variant == "paper", out)
    return out.reshape(q.shape)


def inverse_condition_number(J):
    """c = 1/kappa = sigma_min / sigma_max of each matrix (eq. 21-22), in [0, 1].

    Computed from the eigenvalues of the m x m Gram matrix J J^T: for m = 3 (the
    linear rows) in closed form (the trigonometric solution of the characteristic
    cubic, Smith 1961), otherwise by Jacobi rotations; both are several times
    faster than an SVD of J. The price is an absolute error of about sqrt(eps)
    in c where c itself is near 0, which no use of c in this project can see.

    Parameters
    ----------
    J : array-like, shape (..., m, n) with m <= n
    """
    J = np.asarray(J, dtype=float)
    if J.ndim < 2 or J.shape[-2] > J.shape[-1]:
        raise ValueError(f"J: expected shape (..., m, n) with m <= n, received {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ValueError("J: expected finite entries, received NaN or Inf")
    flat = _core.kernel_array(J.reshape((-1,) + J.shape[-2:]))
    out = np.empty(flat.shape[0])
    _core.run(_core.inverse_condition_batch, flat.shape[0], _core.FAST_ROWS, flat, out)
    return out.reshape(J.shape[:-2])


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
