"""The safety tests' figures for the full campaign's record (benchmarks/safety_campaign.py)."""

import json
import os


def report(campaign, **figures):
    """Append one JSON line of measured figures to the file AGRIQ_SAFETY_REPORT names (the full
    campaign's record, benchmarks/safety_campaign.py sums them); nothing without it."""
    path = os.environ.get("AGRIQ_SAFETY_REPORT")
    if path:
        with open(path, "a", encoding="utf-8") as file:
            file.write(json.dumps({"campaign": campaign, **figures}) + "\n")
