"""The safety campaigns of docs/safety.md at full size, in one command.

    python benchmarks/safety_campaign.py            # everything: 46 CPU-min, about 25 min on 2 free cores
    python benchmarks/safety_campaign.py --quick    # the CI sizes (what `pytest` runs), about 2 min
    python benchmarks/safety_campaign.py --jobs 1   # one process at a time (about 47 min)
    python benchmarks/safety_campaign.py --scheduler tcp://HOST:8786   # on a running Dask cluster

(Measured on the 2-core Xeon, 2026-12-12: 36.5 min wall at nice 19 beside other
work, load average 2.3-4.0; 2,785 CPU-s in all, 2,012 of them the hypothesis
shards. benchmarks/SAFETY_RESULTS.md has the run.)

Runs, each as its own process, on the campaign engine's Dask cluster
(agriq_drake.campaign.engine: a LocalCluster of ``--jobs`` single-threaded workers, one per
core by default, or the running cluster at ``--scheduler``, whose workers need a checkout of
this commit at the same path), and prints a table of what passed and how long it took, then the figures the tests
measured:

1. the malformed-input campaign (benchmarks/safety_fuzz.py): 100,000 generated
   payloads per subscribed channel through decode and validation, and 10,000
   malformed messages injected into a running LCM loop;
2. the safety tests with their full sizes (environment variables the tests read),
   one process per file of TESTS:
   AGRIQ_SAFETY_TRIALS=1000 randomized trials of each watchdog (the limiter's base
   and arm watchdogs, the LCM station's arm and base status watchdogs), of bad
   targets refused before any motion and of malformed target messages
   (tests/systems/test_safety_limiter.py, tests/builders/test_safety_controller.py);
   AGRIQ_SAFETY_FULL=1: the whole default row through the faulty link, the LCM
   one and the direct wiring (tests/builders/test_fault_injection.py,
   tests/testing/test_fault_injection_direct.py);
3. AGRIQ_SAFETY_EXAMPLES=100000 hypothesis examples of adversarial requests for
   the limits on the published commands
   (tests/systems/test_safety_limiter.py::test_every_published_command_is_within_the_limits),
   in ``--shards`` processes of 100,000 / shards examples each, shard k with
   ``--hypothesis-seed=k`` (reproducible; and hypothesis keeps every example's
   choices, about 0.1 MB each, so one process of 100,000 would grow to ~11 GB).

Each test process appends the figures it measured (trials, misses, violations,
observed ages and limits used) as JSON lines to the file AGRIQ_SAFETY_REPORT
names; this script sums them per campaign. The job logs, the JSON lines and the
summary (summary.json) are kept in out/safety_campaign/. The figures of the last
full run are in benchmarks/SAFETY_RESULTS.md.
"""

import argparse
import datetime
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FULL_SIZES = {"AGRIQ_SAFETY_EXAMPLES": "100000", "AGRIQ_SAFETY_TRIALS": "1000", "AGRIQ_SAFETY_FULL": "1"}
TESTS = ["tests/systems/test_safety_limiter.py", "tests/builders/test_safety_controller.py", "tests/builders/test_fault_injection.py",
         "tests/testing/test_fault_injection_direct.py"]
PROPERTY = "tests/systems/test_safety_limiter.py::test_every_published_command_is_within_the_limits"
OUT = ROOT / "out" / "safety_campaign"
PYTEST = ["-m", "pytest", "-q", "-p", "no:cacheprovider", "-s", "--durations=5"]


def jobs(quick, shards):
    """(title, command, extra environment), the longest first."""
    python = sys.executable
    found = [test for test in TESTS if (ROOT / test).exists()]
    listed = [("malformed-input campaign", [python, "benchmarks/safety_fuzz.py"] + (["--quick"] if quick else []), {})]
    for test in found:
        deselect = [] if quick or test != PROPERTY.split("::")[0] else ["--deselect", PROPERTY]
        listed.append((Path(test).stem, [python, *PYTEST, test, *deselect], {}))
    if not quick:
        examples = int(FULL_SIZES["AGRIQ_SAFETY_EXAMPLES"])
        for k in range(shards):
            size = examples // shards + (1 if k < examples % shards else 0)
            listed.append((f"limits property {k + 1}/{shards}", [python, *PYTEST, f"--hypothesis-seed={k}", PROPERTY],
                           {"AGRIQ_SAFETY_EXAMPLES": str(size)}))
    return listed


def run_job(title, command, env, root, out):
    """One job, as a campaign worker runs it (agriq_drake.campaign.engine's cluster): its process
    in ``root``, its log and figures in ``out`` (both the worker's paths: on a cluster, a shared
    filesystem or a checkout of the same commit). Returns (title, exit code, wall s, CPU s, last
    line, the figures' JSON lines, the log's lines)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    slug = re.sub(r"[^a-z0-9]+", "_", title.lower()).strip("_")
    log, report = out / f"{slug}.log", out / f"{slug}.jsonl"
    if report.exists():
        report.unlink()
    env = {**os.environ, **env, "AGRIQ_SAFETY_REPORT": str(report)}
    started = time.perf_counter()
    with open(log, "w", encoding="utf-8") as output:
        process = subprocess.Popen(command, cwd=root, env=env, stdout=output, stderr=subprocess.STDOUT, text=True)
        _, status, usage = os.wait4(process.pid, 0)
    code = os.waitstatus_to_exitcode(status)
    seconds = time.perf_counter() - started
    lines = log.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    figures = report.read_text(encoding="utf-8") if report.exists() else ""
    return title, code, seconds, usage.ru_utime + usage.ru_stime, lines[-1] if lines else "", figures, lines


def summarize(reports):
    """The figures per campaign (each report: the JSON lines of one job): counts summed, max_* the
    largest, min_* the smallest, counts{} added."""
    campaigns = {}
    for text in reports:
        for line in text.splitlines():
            figures = json.loads(line)
            total = campaigns.setdefault(figures.pop("campaign"), {})
            for name, value in figures.items():
                if value is None:
                    continue
                if isinstance(value, dict):
                    counts = total.setdefault(name, {})
                    for key, count in value.items():
                        counts[key] = counts.get(key, 0) + count
                elif name.startswith("max_"):
                    total[name] = max(total.get(name, -math.inf), value)
                elif name.startswith("min_"):
                    total[name] = min(total.get(name, math.inf), value)
                else:
                    total[name] = total.get(name, 0) + value
            total["processes/lines"] = total.get("processes/lines", 0) + 1
    return campaigns


def machine():
    def output(*command):
        try:
            return subprocess.run(command, cwd=ROOT, text=True, capture_output=True).stdout
        except OSError:
            return ""

    versions = output(sys.executable, "-c", "from importlib.metadata import version; print(', '.join("
                      "f'{name} {version(name)}' for name in ('drake', 'numpy', 'hypothesis', 'pytest')))").strip()
    dirty = output("git", "status", "--porcelain", "--untracked-files=all", "--", "agriq_drake", "tests", "benchmarks")
    return {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
            "commit": output("git", "rev-parse", "--short", "HEAD").strip(),
            "uncommitted": [line[3:] for line in dirty.splitlines() if line[3:].endswith(".py")],
            "cores": os.cpu_count(), "python": platform.python_version(), "versions": versions,
            "load before": os.getloadavg()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the CI sizes instead of the full ones")
    parser.add_argument("--jobs", type=int, default=None,
                        help="worker processes of the local cluster, jobs at a time (default: one per core)")
    parser.add_argument("--scheduler", default=None,
                        help="a running Dask scheduler (tcp://HOST:PORT) instead; its workers need this checkout")
    parser.add_argument("--shards", type=int, default=10, help="processes for the 100,000 hypothesis examples")
    args = parser.parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        parser.error(f"--jobs: expected at least 1, received {args.jobs}")
    from agriq_drake.campaign.engine import campaign_client, default_workers

    extra_env = {} if args.quick else dict(FULL_SIZES)
    OUT.mkdir(parents=True, exist_ok=True)
    record = machine()
    workers = args.jobs or default_workers()
    where = args.scheduler or f"a local cluster of {workers} workers"
    print(f"{record['date']}; commit {record['commit']}"
          + (f" + uncommitted changes in {', '.join(record['uncommitted'])}" if record["uncommitted"] else "")
          + f"\n{record['cores']} cores, Python {record['python']}, {record['versions']}; load average "
          f"{' '.join(f'{x:.2f}' for x in record['load before'])}; jobs on {where}\n", flush=True)
    done = []
    started = time.perf_counter()
    client, cluster = campaign_client(workers, args.scheduler, warm=False)
    try:
        from distributed import as_completed

        # Each job is one process: a worker runs one at a time (its single thread waits on it).
        futures = [client.submit(run_job, title, command, {**extra_env, **extra}, str(ROOT), str(OUT),
                                 key=f"safety-{k}-{os.getpid()}", pure=False)
                   for k, (title, command, extra) in enumerate(jobs(args.quick, args.shards))]
        for future in as_completed(futures):
            row = future.result()
            done.append(row)
            title, code, seconds, _, _, _, lines = row
            print(f"== {title}: {'PASS' if code == 0 else 'FAIL'} in {seconds:.1f} s\n" + "\n".join(lines[-12:]),
                  flush=True)
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
        return 130
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    wall = time.perf_counter() - started
    record.update({"load after": os.getloadavg(), "wall s": wall, "jobs": where,
                   "sizes": "CI" if args.quick else FULL_SIZES})

    print(f"\n{'job':40} {'result':7} {'wall s':>8} {'cpu s':>8}  last line")
    for title, code, seconds, cpu, last, *_ in done:
        print(f"{title:40} {'PASS' if code == 0 else 'FAIL':7} {seconds:8.1f} {cpu:8.1f}  {last}")
    cpu = sum(row[3] for row in done)
    print(f"{'all':40} {'PASS' if all(row[1] == 0 for row in done) else 'FAIL':7} {wall:8.1f} {cpu:8.1f}  "
          f"load average after {' '.join(f'{x:.2f}' for x in record['load after'])}")

    campaigns = summarize([row[5] for row in done])
    print("\nfigures measured (summed over trials and processes):")
    for name, figures in campaigns.items():
        print(f"- {name}:")
        for key, value in figures.items():
            if isinstance(value, dict):
                for item, count in sorted(value.items(), key=lambda kv: -kv[1]):
                    print(f"    {key}: {count:7d}  {item}")
            else:
                print(f"    {key}: {value:.6g}" if isinstance(value, float) else f"    {key}: {value}")
    printed = [line.lstrip(".") for row in done for line in row[6] if " RMS" in line]  # the link-fault figures
    if printed:
        print("printed by the tests:\n" + "\n".join(f"  {line}" for line in printed))
    record.update({"rows": [{"job": t, "exit code": c, "wall s": s, "cpu s": u, "last line": last}
                            for t, c, s, u, last, *_ in done], "campaigns": campaigns, "printed": printed})
    (OUT / "summary.json").write_text(json.dumps(record, indent=2, default=str) + "\n", encoding="utf-8")
    return 0 if all(row[1] == 0 for row in done) else 1


if __name__ == "__main__":
    sys.exit(main())
