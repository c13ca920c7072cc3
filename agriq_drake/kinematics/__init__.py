"""Kinematics of the Agri.Q: Jaco2 arm (FK, Jacobian, swivel IK) and manipulability; numpy only."""
