"""agriq_drake: Drake-based controller for the Agri.Q mobile manipulator.

Implements Colucci et al., "Kinematic Modeling and Motion Planning of the Mobile
Manipulator Agri.Q for Precision Agriculture", Machines 10 (2022) 321.
"""

__version__ = "0.1.0"
