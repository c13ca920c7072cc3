"""Benchmark: the campaign engine's scaling and overhead (issue 18).

One run of this suite runs the same kinematic campaign (``--runs`` rows of the
``--campaign_name`` campaign of diagrams/campaigns.yaml, 40 rows of Smoke by default) twice
through :func:`agriq_drake.campaign.engine.run_campaign`, into fresh folders: on a
LocalCluster of 1 worker, then of 2. It reports

- the scaling efficiency, T(1 worker) / (2 T(2 workers)), the wall times from the first
  submit to the last record written (target: at least 90 % on 2 cores);
- the engine's overhead per run: the campaign's wall time times its workers, less the sum
  of the runs' own wall times (each measured inside its task), per run, as a fraction of a
  run's mean time (target: under 2 %); with 1 worker, where nothing else competes for the core;
- the cluster's start-up (LocalCluster and its worker processes), apart;
- whether the two campaigns' records agree (they must: the same seed, any number of workers).

    python benchmarks/campaign.py                      # 40 one-bunch rows, 1 then 2 workers (~7 min on 2 cores)
    python benchmarks/campaign.py --runs 8             # a shorter look
"""

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import machine_info  # noqa: E402

TARGET_EFFICIENCY = 0.90
TARGET_OVERHEAD = 0.02


def timed_campaign(config, folder, workers):
    """(records, wall time from the first submit to the last record, the cluster's start-up), s."""
    from agriq_drake.campaign import engine

    marks = {}
    client = engine.campaign_client

    def timed_client(*args, **kwargs):
        started = time.perf_counter()
        made = client(*args, **kwargs)
        marks["cluster"] = time.perf_counter() - started
        marks["submit"] = time.perf_counter()
        return made

    engine.campaign_client = timed_client
    try:
        records = engine.run_campaign(config, folder, workers=workers, progress=False)
        marks["end"] = time.perf_counter()
    finally:
        engine.campaign_client = client
    return records, marks["end"] - marks["submit"], marks["cluster"]


def main(argv=None):
    from agriq_drake.campaign.config import load_campaign
    from agriq_drake.campaign.run import TIMING_KEYS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign_name", default="Smoke", help="campaign of diagrams/campaigns.yaml (default Smoke)")
    parser.add_argument("--runs", type=int, default=40, help="rows (default 40)")
    parser.add_argument("--json", help="also write the figures as JSON to this path")
    args = parser.parse_args(argv)
    if args.runs < 2:
        parser.error(f"--runs: expected at least 2, received {args.runs}")
    config = load_campaign(campaign_name=args.campaign_name, campaign_text=f"{{runs: {args.runs}}}")
    info = machine_info()
    print(f"campaign engine: {args.runs} rows of {args.campaign_name!r} (kinematic), 1 then 2 workers\n"
          f"machine: {info['cpu']}, {info['cores']} cores, Python {info['python']}, drake {info['drake']}")
    figures = {}
    with tempfile.TemporaryDirectory(prefix="agriq-campaign-bench-") as folder:
        for workers in (1, 2):
            records, wall, cluster = timed_campaign(config, Path(folder) / f"w{workers}", workers)
            runs = [r["wall_time_s"] for r in records.values()]
            failed = sum(r["status"] != "ok" for r in records.values())
            overhead = (wall * workers - sum(runs)) / len(runs)
            figures[workers] = {"wall_s": wall, "cluster_start_s": cluster, "run_mean_s": sum(runs) / len(runs),
                                "overhead_per_run_s": overhead, "failed": failed,
                                "records": {i: {k: v for k, v in r.items() if k not in TIMING_KEYS}
                                            for i, r in records.items()}}
            print(f"  {workers} worker{'s' if workers > 1 else ' '}: {wall:7.1f} s for {len(runs)} runs (cluster start "
                  f"{cluster:.1f} s apart); a run {sum(runs) / len(runs):.2f} s on average inside its task; engine "
                  f"{overhead:+.3f} s per run; {failed} failed")
    t1, t2 = figures[1]["wall_s"], figures[2]["wall_s"]
    efficiency = t1 / (2.0 * t2)
    overhead = figures[1]["overhead_per_run_s"] / figures[1]["run_mean_s"]
    same = figures[1]["records"] == figures[2]["records"]
    rows = [("scaling efficiency on 2 workers, T1 / (2 T2)", f"{100 * efficiency:.1f} %", f">= {100 * TARGET_EFFICIENCY:.0f} %",
             efficiency >= TARGET_EFFICIENCY),
            ("engine overhead per run / a run's time (1 worker)", f"{100 * overhead:.2f} %", f"< {100 * TARGET_OVERHEAD:.0f} %",
             overhead < TARGET_OVERHEAD),
            ("records of 1 and 2 workers identical", "yes" if same else "NO", "yes", same)]
    for name, value, target, ok in rows:
        print(f"  {name:52s} {value:>9}  {target:>7}  {'PASS' if ok else 'FAIL'}")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": info, "efficiency": efficiency, "overhead": overhead,
                                               "identical": same, "figures": {w: {k: v for k, v in f.items()
                                                                                  if k != "records"}
                                                                              for w, f in figures.items()}}, indent=1))
    return 0 if all(row[3] for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
