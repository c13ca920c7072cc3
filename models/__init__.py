"""Robot and world descriptions and the parameter file (installed as ``agriq_drake.models``)."""
