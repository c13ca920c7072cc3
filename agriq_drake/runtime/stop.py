"""The stop path: zero velocities to the arm and the base, as the command senders pack them.

``agriq deploy`` calls :func:`publish_stop` on Ctrl-C, at the end of its run and on any error
(docs/lcm_contract.md, rule P4).
"""

import math
import time

import numpy as np

from agriq_drake.timing import TIMING

__all__ = ["publish_stop"]


def publish_stop(lcm, q_arm, *, start_time, arm_time=None, base_time=None, repeats=TIMING.stop_repeats,
                 period=TIMING.control_period):
    """Publish zero joint velocities (position reference ``q_arm``, or zeros if it is
    not finite) and zero wheel speeds and pitch rate, ``repeats`` times, one
    ``period`` apart in real time. Each message is stamped as every command is, in its
    status's clock (docs/lcm_contract.md section 1): ``arm_time`` and ``base_time`` (s,
    the receivers' ``sender_time`` at the end) plus one period per message, so each is
    newer than the last command; where that clock is unknown (None or NaN: no status
    ever came) the controller's, ``start_time``. The messages are the command senders'
    own (JacoCommandSender, BaseCommandSender), so they are packed exactly as every
    other command."""
    from agriq_drake.lcmtypes import AGRIQ_BASE_COMMAND, KINOVA_JACO_COMMAND
    from agriq_drake.stations.lcm.base import BaseCommandSender
    from agriq_drake.stations.lcm.jaco import JACO_JOINT_COUNT, JacoCommandSender

    q_arm = np.asarray(q_arm, dtype=float)
    if q_arm.shape != (JACO_JOINT_COUNT,) or not np.all(np.isfinite(q_arm)):
        q_arm = np.zeros(JACO_JOINT_COUNT)
    arm, base = JacoCommandSender(), BaseCommandSender()
    arm_context, base_context = arm.CreateDefaultContext(), base.CreateDefaultContext()
    arm.GetInputPort("position").FixValue(arm_context, q_arm)
    arm.GetInputPort("velocity").FixValue(arm_context, np.zeros(JACO_JOINT_COUNT))
    base.GetInputPort("base.wheel_velocity_commanded").FixValue(base_context, np.zeros(2))
    base.GetInputPort("base.pitch_rate_commanded").FixValue(base_context, np.zeros(1))
    known = lambda t: float(t) if t is not None and math.isfinite(t) else float(start_time)  # noqa: E731
    arm_time, base_time = known(arm_time), known(base_time)
    for k in range(repeats):
        arm.GetInputPort("time").FixValue(arm_context, [arm_time + (k + 1) * period])
        base.GetInputPort("time").FixValue(base_context, [base_time + (k + 1) * period])
        lcm.Publish(KINOVA_JACO_COMMAND, arm.get_output_port().Eval(arm_context).encode())
        lcm.Publish(AGRIQ_BASE_COMMAND, base.get_output_port().Eval(base_context).encode())
        if k + 1 < repeats:
            time.sleep(period)
