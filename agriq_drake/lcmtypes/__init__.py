"""LCM message types and channel names of the Agri.Q hardware contract (docs/lcm_contract.md).

The ``.lcm`` sources in this folder (LCM package ``agriq``) are the definition; the
Python classes in :mod:`agriq_drake.lcmtypes.agriq` are generated from them by
``lcm-gen -p --ppath agriq_drake/lcmtypes agriq_drake/lcmtypes/*.lcm`` and committed
(tests/stations/test_lcmtypes.py checks that regenerating yields the same bytes). The arm
uses Drake's own ``lcmt_jaco_command`` and ``lcmt_jaco_status`` (Python module
``drake``).

>>> lcmt_agriq_base_command().encode()[:8] == lcmt_agriq_base_command._get_packed_fingerprint()
True
"""

from agriq_drake.lcmtypes.agriq import (
    lcmt_agriq_base_command,
    lcmt_agriq_base_setpoint,
    lcmt_agriq_base_status,
    lcmt_agriq_estop,
    lcmt_agriq_perception_request,
    lcmt_agriq_target,
)
from agriq_drake.timing import TIMING

__all__ = [
    "AGRIQ_BASE_COMMAND",
    "AGRIQ_BASE_SETPOINT",
    "AGRIQ_BASE_STATUS",
    "AGRIQ_ESTOP",
    "AGRIQ_PERCEPTION_REQUEST",
    "AGRIQ_TARGET",
    "KINOVA_JACO_COMMAND",
    "KINOVA_JACO_STATUS",
    "LCM_PERIOD",
    "lcmt_agriq_base_command",
    "lcmt_agriq_base_setpoint",
    "lcmt_agriq_base_status",
    "lcmt_agriq_estop",
    "lcmt_agriq_perception_request",
    "lcmt_agriq_target",
]

# Channels (docs/lcm_contract.md gives the type, direction and rate of each).
KINOVA_JACO_COMMAND = "KINOVA_JACO_COMMAND"    # drake.lcmt_jaco_command, controller -> arm driver
KINOVA_JACO_STATUS = "KINOVA_JACO_STATUS"      # drake.lcmt_jaco_status, arm driver -> controller
AGRIQ_BASE_COMMAND = "AGRIQ_BASE_COMMAND"      # lcmt_agriq_base_command, controller -> base driver
AGRIQ_BASE_STATUS = "AGRIQ_BASE_STATUS"        # lcmt_agriq_base_status, base driver -> controller
AGRIQ_TARGET = "AGRIQ_TARGET"                  # lcmt_agriq_target, perception -> controller
AGRIQ_PERCEPTION_REQUEST = "AGRIQ_PERCEPTION_REQUEST"  # lcmt_agriq_perception_request, controller -> perception
AGRIQ_ESTOP = "AGRIQ_ESTOP"                    # lcmt_agriq_estop, operator -> controller
AGRIQ_BASE_SETPOINT = "AGRIQ_BASE_SETPOINT"    # lcmt_agriq_base_setpoint, controller -> base bridge

# s; the streamed channels (commands and status) run at 100 Hz: the rate the Jaco2
# expects joint velocities at (Drake's kJacoLcmStatusPeriod, 0.010 s, in
# manipulation/kinova_jaco/jaco_constants.h) and the base's 10 ms control period: the
# controller's period (agriq_drake.timing).
LCM_PERIOD = TIMING.control_period
