"""Benchmark: the memory a campaign run leaves in its worker process.

Runs ``--runs`` runs of a campaign (``agriq_drake.campaign.run.run_one``, as a Dask worker
runs them, here in this one process), a full ``gc.collect()`` after each, and prints the
process's resident memory after each run and the growth per run over the second half
(the first runs also fill caches that are then kept: models, kinematics, compiled code).
docs/campaigns.md says why a run leaves memory behind (pydrake 1.51.1 never frees a Python
LeafSystem with a port) and what to do in a long campaign.

    python benchmarks/campaign_memory.py                        # 24 runs of Default
    python benchmarks/campaign_memory.py --campaign_name Smoke --runs 12
"""

import argparse
import gc
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import machine_info  # noqa: E402


def resident_mib():
    import psutil  # a dependency of distributed

    return psutil.Process().memory_info().rss / 2**20


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign_name", default="Default", help="campaign of diagrams/campaigns.yaml (Default)")
    parser.add_argument("--runs", type=int, default=24, help="runs in this process (default 24, at least 4)")
    args = parser.parse_args(argv)
    if args.runs < 4:
        parser.exit(2, f"campaign_memory.py: --runs: expected at least 4, received {args.runs}\n")
    from pydrake.common.yaml import yaml_dump_typed

    from agriq_drake.campaign.config import CampaignError, load_campaign
    from agriq_drake.campaign.run import run_one

    try:
        config = load_campaign(campaign_name=args.campaign_name, campaign_text=f"{{runs: {args.runs}}}")
    except CampaignError as error:
        parser.exit(2, f"campaign_memory.py: {error}\n")
    info = machine_info()
    print(f"campaign {args.campaign_name}: {args.runs} runs in one process; {info['cpu']}, Python {info['python']}, "
          f"drake {info['drake']}")
    text = yaml_dump_typed(config)
    resident = []
    for index in range(args.runs):
        started = time.perf_counter()
        record = run_one(text, index)
        gc.collect()
        resident.append(resident_mib())
        print(f"run {index:3d}: {record['status']:7s} {time.perf_counter() - started:5.1f} s, "
              f"resident {resident[-1]:7.1f} MiB", flush=True)
    half = args.runs // 2
    growth = (resident[-1] - resident[half]) / (args.runs - 1 - half)
    print(f"growth per run over runs {half}..{args.runs - 1}: {growth:.2f} MiB "
          f"({growth * 1000 / 1024:.1f} GiB per 1,000 runs of one worker)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
