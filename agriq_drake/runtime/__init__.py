"""The real-time layer: the controller Diagram run against the robot's clock and stopped safely.

:mod:`~agriq_drake.runtime.status_loop` (the status-driven loop), :mod:`~agriq_drake.runtime.deploy`
(a whole run on the robot, as ``agriq deploy`` starts it) and :mod:`~agriq_drake.runtime.stop`
(the stop path). The timing values are :mod:`agriq_drake.timing`'s.
"""
