"""Stations: the systems the controller drives (a kinematic simulation now; later the
multibody simulation and the hardware adapters), all exporting the same port names."""
