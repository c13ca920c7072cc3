"""Stations: what the controller drives (the dynamic and kinematic simulations, and the robot over
LCM), all exporting the ports of the station contract (:mod:`agriq_drake.stations.contract`)."""
