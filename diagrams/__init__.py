"""Scenario files of the runnable diagrams (installed as ``agriq_drake.diagrams``)."""
