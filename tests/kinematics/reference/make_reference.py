"""Write ``kinematics_reference.npz``: the kinematics' outputs on 2,000 seeded inputs.

The fixture holds what the kinematics return for fixed inputs, so that any new
implementation of the same equations (the compiled core of
``agriq_drake.kinematics``) is held to the same numbers by
``tests/kinematics/test_reference.py``. Inputs, all stored in the file:

- 1,500 configurations q drawn uniformly within the Jaco2's joint limits
  (continuous joints in [0, 2 pi)), the pose X = FK(q) and a swivel angle: that of
  q for the first 750 (so a branch is valid), a uniform one for the rest;
- 400 from the singular families (80 each): q2 = pi, q4 = pi (the stretched arm),
  q6 = pi, the wrist centre in the base xz-plane, and the shoulder-wrist line
  along x_R (the reference u's fallback), each with a uniform swivel;
  (``make_inputs(scale)`` draws ``scale`` times as many of each, from another seed)
- 100 rigid poses at uniform positions in a 2.4 m cube about the shoulder (most
  of them out of reach or without an orientation within the limits).

Recorded: FK and the geometric Jacobian of the 1,500 + 400 configurations; the
swivel angle of each; ``swivel_ik`` (q, validity, c_mod, reason per branch, both
variants' c_mod); ``best_swivel_ik`` batched (q, swivel, branch, c_mod, success,
reason, the feasible set's breaks and segment validity); the whole body's X_OE and
6 x 12 Jacobian on 500 seeded q.

    python tests/kinematics/reference/make_reference.py   # rewrites the file

The committed file holds the outputs of the numpy implementation (commit 63d9f8a)
that the compiled core replaced; rewriting it makes the current code its own
reference.
"""

import math
import pathlib

import numpy as np

from agriq_drake.kinematics import jaco2, whole_body
from agriq_drake.params import load_robot_parameters

PATH = pathlib.Path(__file__).with_name("kinematics_reference.npz")
SEED = 20261221
RANDOM, FAMILY, RIGID, WHOLE_BODY = 1500, 80, 100, 500


def _configurations(rng, count):
    model = jaco2.default_model()
    lower = np.where(model.limited, model.lower, 0.0)
    upper = np.where(model.limited, model.upper, 2 * math.pi)
    return rng.uniform(lower, upper, size=(count, 7))


def _singular_families(rng, family):
    """q of four singular families, ``family`` each."""
    families = []
    for joint in (1, 3, 5):  # q2 = pi, q4 = pi, q6 = pi
        q = _configurations(rng, family)
        q[:, joint] = math.pi
        families.append(q)
    # Wrist centre in the xz-plane of {R}: joint 1 turned so that W_y = 0.
    model = jaco2.default_model()
    q = _configurations(rng, family)
    X = jaco2.forward_kinematics(q)
    W = X[:, :3, 3] + model.d[6] * X[:, :3, 2]
    q[:, 0] -= np.arctan2(W[:, 1], W[:, 0])  # joint 1 turns about -z_R
    q[:, 0] = np.mod(q[:, 0], 2 * math.pi)
    families.append(q)
    return np.concatenate(families)


def _along_x(rng, family):
    """Poses whose wrist centre lies exactly on the x_R line through the shoulder."""
    model = jaco2.default_model()
    X = np.tile(np.eye(4), (family, 1, 1))
    reach = rng.uniform(0.3, 0.8, family) * np.where(rng.uniform(size=family) < 0.5, 1.0, -1.0)
    X[:, :3, :3] = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # z_E = x_R
    W = np.column_stack([reach, np.zeros(family), np.full(family, model.shoulder[2])])
    X[:, :3, 3] = W - model.d[6] * X[:, :3, 2]
    return X


def _rigid_poses(rng, count):
    model = jaco2.default_model()
    X = np.tile(np.eye(4), (count, 1, 1))
    for i in range(count):
        angles = rng.uniform(-math.pi, math.pi, 3)
        cz, sz = math.cos(angles[0]), math.sin(angles[0])
        cy, sy = math.cos(angles[1]), math.sin(angles[1])
        cx, sx = math.cos(angles[2]), math.sin(angles[2])
        Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        X[i, :3, :3] = Rz @ Ry @ Rx
    X[:, :3, 3] = model.shoulder + rng.uniform(-1.2, 1.2, size=(count, 3))
    return X


def _whole_body_configurations(rng, count):
    params = load_robot_parameters()
    arm = _configurations(rng, count)
    delta = params.base.articulation_limit
    gamma_lower, gamma_upper = params.pitch.limits
    return np.column_stack([rng.uniform(-10, 10, count), rng.uniform(-10, 10, count),
                            rng.uniform(-math.pi, math.pi, count), rng.uniform(-delta, delta, count),
                            rng.uniform(gamma_lower, gamma_upper, count), arm])


def compute(inputs):
    """Every recorded output for ``inputs`` (a dict as stored in the file)."""
    q, X, swivel, wb_q = inputs["q"], inputs["X"], inputs["swivel"], inputs["wb_q"]
    out = {"fk": jaco2.forward_kinematics(q), "jacobian": jaco2.geometric_jacobian(q),
           "swivel_angle": jaco2.swivel_angle(q)}
    ik = jaco2.swivel_ik(X, swivel)
    out.update(ik_q=ik.q, ik_valid=ik.valid, ik_c_mod=ik.c_mod, ik_reason=ik.reason,
               ik_c_mod_paper=jaco2.swivel_ik(X, swivel, variant="paper").c_mod)
    best = jaco2.best_swivel_ik(X)
    out.update(best_q=best.q, best_swivel=best.swivel, best_branch=best.branch, best_c_mod=best.c_mod,
               best_success=best.success, best_reason=best.reason, best_breaks=best.swivel_breaks,
               best_segment_valid=best.swivel_segment_valid)
    kinematics = whole_body.default_kinematics()
    out.update(wb_X_OE=kinematics.X_OE(wb_q), wb_jacobian=kinematics.jacobian(wb_q))
    return out


def make_inputs(scale=1):
    """The fixture's inputs (``scale`` times as many of each kind: 2,000 poses each)."""
    rng = np.random.default_rng(SEED if scale == 1 else [SEED, scale])
    random, family = RANDOM * scale, FAMILY * scale
    q_random = _configurations(rng, random)
    q_family = _singular_families(rng, family)
    q = np.concatenate([q_random, q_family])
    X = np.concatenate([jaco2.forward_kinematics(q), _along_x(rng, family), _rigid_poses(rng, RIGID * scale)])
    swivel = rng.uniform(0, 2 * math.pi, X.shape[0])
    swivel[:random // 2] = jaco2.swivel_angle(q_random[:random // 2])
    return {"q": q, "X": X, "swivel": swivel, "wb_q": _whole_body_configurations(rng, WHOLE_BODY * scale)}


def main():
    inputs = make_inputs()
    np.savez_compressed(PATH, **inputs, **compute(inputs))
    print(f"wrote {PATH} ({PATH.stat().st_size / 1e6:.2f} MB, {inputs['X'].shape[0]} poses)")


if __name__ == "__main__":
    main()
