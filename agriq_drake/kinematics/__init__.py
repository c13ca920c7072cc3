"""Kinematics of the Agri.Q: Jaco2 arm (FK, Jacobian, swivel IK), manipulability and the whole
body; the arithmetic in the compiled core, agriq_drake.kinematics._core."""
