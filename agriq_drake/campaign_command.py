"""``agriq campaign``: many randomized rows of the task, on Dask, with the statistics a paper would print.

Runs the campaign ``--campaign_name`` of ``--campaign_file`` (``diagrams/campaigns.yaml``
by default; agriq_drake/campaign/config.py says what each field draws) on a Dask
``LocalCluster`` of ``--workers`` single-threaded worker processes (one per core by
default), or on the running cluster at ``--scheduler tcp://HOST:PORT``. Writes into
``--output`` (``out/campaign/<name>`` by default): ``campaign.yaml``, one record per run in
``runs/`` as each finishes, then ``targets.csv`` (one row per bunch), ``summary.json``,
``histograms.png`` and ``success.png``, and prints the summary. Started again on the same
folder it runs only the runs not there yet. ``--compare A B`` prints two campaign
folders side by side instead. Exits 0 when every run finished, 1 when one raised or timed
out (each is recorded, and the rest ran), 2 on a bad argument or campaign, 130 on Ctrl-C or
SIGTERM (the runs finished are kept).
"""

import argparse
import json
import signal
import sys
from pathlib import Path

__all__ = ["add_parser", "run"]


def _workers(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, received {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, received {text!r}")
    return value


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def add_parser(subparsers):
    parser = subparsers.add_parser("campaign", help="run many randomized rows and summarize them",
                                   description=__doc__.splitlines()[0])
    parser.add_argument("--campaign_file", default=None, help="campaign file (default diagrams/campaigns.yaml)")
    parser.add_argument("--campaign_name", default="Default", help="campaign in the file (default %(default)s)")
    parser.add_argument("--campaign_text", default="{}", help="YAML applied over the campaign, e.g. \"{runs: 8}\"")
    parser.add_argument("--output", default=None, help="the campaign's folder (default out/campaign/<name>)")
    parser.add_argument("--workers", type=_workers, default=None,
                        help="worker processes of the local cluster (default: one per core)")
    parser.add_argument("--scheduler", default=None,
                        help="address of a running Dask scheduler (tcp://HOST:PORT) instead of a local cluster")
    parser.add_argument("--compare", nargs=2, metavar=("A", "B"), default=None,
                        help="print the campaigns in folders A and B side by side, and run nothing")
    parser.set_defaults(run=run)


def _finished_folder(argument, path):
    from agriq_drake.campaign.engine import CampaignFolder

    records = CampaignFolder(path).finished()
    if not records:
        raise ValueError(f"{argument}: expected a campaign folder with finished runs (runs/run_*.json), "
                         f"received {path}")
    return records


def run(args):
    from agriq_drake.campaign import statistics

    if args.compare is not None:
        try:
            a, b = (_finished_folder("--compare", path) for path in args.compare)
        except ValueError as error:
            print(f"agriq campaign: {error}", file=sys.stderr)
            return 2
        names = [Path(path).name or str(path) for path in args.compare]
        for label, records in zip("AB", (a, b)):
            print(f"{label}: {args.compare['AB'.index(label)]}")
            for line in statistics.format_summary(statistics.summarize(records)):
                print(f"   {line}")
        for line in statistics.format_comparison(statistics.compare(a, b), *names):
            print(line)
        return 0
    from agriq_drake.campaign.config import CampaignError, load_campaign
    from agriq_drake.campaign.engine import FolderError, run_campaign
    from agriq_drake.campaign.pictures import write_pictures

    from agriq_drake.campaign.run import check_scenario_of

    try:
        config = load_campaign(args.campaign_file, campaign_name=args.campaign_name,
                               campaign_text=args.campaign_text)
        check_scenario_of(config)
    except CampaignError as error:
        print(f"agriq campaign: {error}", file=sys.stderr)
        return 2
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        print(f"agriq campaign: --scheduler: expected a Dask scheduler address (tcp://HOST:PORT), received "
              f"{args.scheduler!r}", file=sys.stderr)
        return 2
    output = Path(args.output if args.output is not None else Path("out") / "campaign" / args.campaign_name)
    from agriq_drake.campaign.engine import default_workers

    count = args.workers or default_workers()
    where = args.scheduler or f"a local cluster of {count} worker process{'es' if count > 1 else ''}"
    print(f"agriq campaign: {config.runs} runs of {args.campaign_name!r} on {where}, into {output}", file=sys.stderr)
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a batch system's stop, as Ctrl-C
    try:
        records = run_campaign(config, output, workers=args.workers, scheduler=args.scheduler)
    except FolderError as error:
        print(f"agriq campaign: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        from agriq_drake.campaign.engine import CampaignFolder

        done = len(CampaignFolder(output).finished())
        print(f"agriq campaign: interrupted; the {done} runs finished are in {output / 'runs'}; the same command "
              f"runs the rest", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    statistics.write_table(records, output / "targets.csv")
    summary = statistics.summarize(records)
    (output / "summary.json").write_text(json.dumps(summary, indent=1))
    pictures = write_pictures(records, output)
    for line in statistics.format_summary(summary, args.campaign_name):
        print(line)
    print(f"wrote {output}: {len(records)} runs in runs/, targets.csv, summary.json, "
          f"{', '.join(p.name for p in pictures)}")
    failed = sorted(i for i, r in records.items() if r["status"] != "ok")
    if failed:
        print(f"agriq campaign: {len(failed)} runs did not finish (recorded with their errors): runs {failed[:20]}",
              file=sys.stderr)
        return 1
    return 0
