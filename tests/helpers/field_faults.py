"""The field faults of docs/safety.md rule 8 and the arm's path error, shared by the faulty-link
tests over LCM (tests/builders/test_fault_injection.py) and on the direct wiring
(tests/testing/test_fault_injection_direct.py)."""

import os

import numpy as np

from agriq_drake.kinematics import jaco2
from agriq_drake.planning.trajectories import wrap_to_pi

# 10 % of datagrams lost: 7 % one at a time, 3 % in bursts of 1-3 (mean 2: a burst
# starts with probability 1.5 %).
FIELD_FAULTS = dict(loss=0.07, burst=0.015, burst_ticks=3, delay=0.02, jitter=0.01, duplicate=0.05, reorder=0.05)
# Targets of the faulty-link task: two in CI; the full campaign (AGRIQ_SAFETY_FULL=1) runs the default row.
FULL = os.environ.get("AGRIQ_SAFETY_FULL") == "1"
TARGETS = (["grape_0", "grape_1", "grape_2", "grape_3", "grape_4", "grape_5"] if FULL else ["grape_0", "grape_2"])


def path_error(move, q_arm, tip):
    """Gripper distance from the nearest point (in joint space) of the move's straight path."""
    if move is None:
        return 0.0
    relative = q_arm - move.q_start
    relative = np.where(move.continuous_mask, wrap_to_pi(relative), relative)
    length = float(move.delta @ move.delta)
    s = 0.0 if length == 0.0 else float(np.clip(relative @ move.delta / length, 0.0, 1.0))
    return float(np.linalg.norm(tip - jaco2.forward_kinematics(move.q_start + s * move.delta)[:3, 3]))
