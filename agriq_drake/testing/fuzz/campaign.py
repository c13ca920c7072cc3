"""The malformed-input campaign (docs/safety.md rule 5), both parts: :func:`run`.

``python benchmarks/safety_fuzz.py`` runs it from the command line and prints the report.
"""

import collections
import os
import warnings

from agriq_drake.testing.fuzz.channels import make_channels, schema_mismatches
from agriq_drake.testing.fuzz.part_a import part_a
from agriq_drake.testing.fuzz.part_b import part_b

FULL_N = 100_000     # payloads per channel, Part A (docs/safety.md rule 5)
FULL_M = 10_000      # malformed messages injected into the running loop, Part B
QUICK_N = 300
QUICK_M = 300
QUICK_DURATION = 8.0  # s of simulated time in the quick Part B (the full run goes to the end of the task)


def run(*, quick=False, n=None, m=None, seed=0, parts="AB", only=None, progress=print, duration=None):
    """The campaign: {"channels": [...], "part_a": [Tally], "part_b": record or None, "schema": [...]}."""
    n = (QUICK_N if quick else FULL_N) if n is None else n
    m = (QUICK_M if quick else FULL_M) if m is None else m
    if duration is None and quick:
        duration = QUICK_DURATION
    # Everything the campaign runs is imported now: a tree edited while the campaign runs cannot mix
    # modules of two versions into one run.
    import importlib

    for module in ("agriq_drake.builders", "agriq_drake.scenario", "agriq_drake.stations.contract",
                   "agriq_drake.stations.hardware_station", "agriq_drake.stations.perception",
                   "agriq_drake.systems.pick_supervisor"):
        importlib.import_module(module)

    channels = make_channels()
    result = {"n": n, "m": m, "seed": seed, "quick": quick, "channels": [c.key for c in channels],
              "schema": schema_mismatches(channels), "part_a": [], "part_b": None}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if "A" in parts:
            result["part_a"] = part_a(channels, n, seed, only=only, progress=progress)
        if "B" in parts:
            result["part_b"] = part_b(channels, m, seed, duration=duration, progress=progress)
    result["warnings"] = collections.Counter(f"{w.category.__name__}: {w.message} ({os.path.basename(w.filename)}:"
                                             f"{w.lineno})" for w in caught)
    result["ok"] = (not result["schema"] and all(t.ok for t in result["part_a"])
                    and (result["part_b"] is None or result["part_b"]["ok"]))
    return result
