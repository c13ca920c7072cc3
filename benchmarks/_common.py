"""What every benchmark suite shares: the machine and code record, the load monitor, the tables, main().

A suite (benchmarks/ik.py, whole_body.py, planning.py, sim.py) is a ``Suite``: a name, a
title, the sources whose hash identifies the code it measures, and
``run(quick, seed)``, which prints its steps and its table (each figure, its target,
pass/fail and the ratios against the baselines measured in the same run) and returns
its record for the JSON file: ``sizes``, ``targets``, ``checks``, ``figures``, the
load of other processes, and ``summary``, its key rows (one per target) for the
summary table of ``benchmarks/run.py``.

``main()`` runs one or more suites under one header (machine, code state, command),
prints the summary table when it ran more than one, and with ``--json PATH`` writes
one file holding each suite's record under ``suites``.

``KernelStampedListener`` hears a udpm bus with each datagram's kernel receive time.
"""

import argparse
import dataclasses
import datetime
import hashlib
import importlib.metadata
import json
import math
import os
import platform
import signal
import struct
import subprocess
import sys
import time
import typing

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Uncommitted changes here can change what a run measures; the two result files are
# written from the figures and do not.
WATCHED = ("agriq_drake", "models", "benchmarks")
NOT_WATCHED = ("benchmarks/RESULTS.md", "benchmarks/results.json")


@dataclasses.dataclass(frozen=True)
class Suite:
    name: str  # the --suite value and the key of its record in the JSON file
    title: str
    sources: tuple  # files and folders (of .py files), relative to the repository, hashed as the code measured
    run: typing.Callable  # run(quick: bool, seed: int) -> dict, the suite's record


# ----------------------------------------------------------------------------------
# Machine and code.

def machine_info():
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": affinity,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "drake": importlib.metadata.version("drake"),
        "platform": platform.platform(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"),
    }


def _package_dir():
    """The agriq_drake that Python imports (the code measured; the repository's own when installed editable)."""
    import agriq_drake

    return os.path.dirname(os.path.abspath(agriq_drake.__file__))


def _source_files(paths):
    """(name, absolute path) of each .py file of ``paths`` (files or folders, repository-relative), sorted.

    Paths under agriq_drake/ are taken from the imported package.
    """
    package = _package_dir()
    found = {}
    for path in paths:
        head, _, rest = path.partition("/")
        full = os.path.join(package, rest) if head == "agriq_drake" else os.path.join(ROOT, path)
        if os.path.isdir(full):
            for folder, subfolders, names in os.walk(full):
                subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
                for name in names:
                    if name.endswith(".py"):
                        file = os.path.join(folder, name)
                        found[os.path.join(path, os.path.relpath(file, full))] = file
        else:
            found[path] = full
    return sorted(found.items())


def sources_sha256(paths):
    """sha256 prefix (12 hex digits) of the names and contents of the .py files of ``paths``."""
    digest = hashlib.sha256()
    for name, file in _source_files(paths):
        with open(file, "rb") as fp:
            digest.update(name.encode() + b"\0" + fp.read())
    return digest.hexdigest()[:12]


def code_state(paths, watch=WATCHED):
    """Commit, local changes under ``watch`` and the hash of the sources ``paths`` (see sources_sha256).

    Others may be editing the code while a benchmark runs: the record says what was measured.
    """
    def git(*a):
        try:
            return subprocess.run(["git", "-C", ROOT, *a], capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""
    spec = ["--", *watch, *(f":(exclude){p}" for p in NOT_WATCHED)]
    changed = git("status", "--porcelain", *spec)
    diff = git("diff", "HEAD", *spec)
    return {"commit": git("rev-parse", "--short", "HEAD"),
            "commit_subject": git("log", "-1", "--format=%s"),
            "watched": list(watch),
            "uncommitted": changed.splitlines() if changed else [],
            "diff_lines": len(diff.splitlines()) if diff else 0,
            "diff_sha256_12": hashlib.sha256(diff.encode()).hexdigest()[:12] if diff else None,
            "package": _package_dir(),
            "sources": [name for name, _ in _source_files(paths)],
            "sources_sha256_12": sources_sha256(paths)}


class OtherLoad:
    """CPU used by other processes while this one runs, in cores (from /proc/stat).

    The machine has 2 cores; anything else running (a test suite, say) competes
    with the measurements, so each step reports how busy the rest of the machine was.
    Accurate to a few hundredths of a core (clock ticks of 10 ms); small negative
    values are that rounding. This process's own children (the forked workers of a
    large slice map) count as this process once they have ended and been waited for,
    so a step that spans them is right; a reading taken while they run is not.
    """

    def __init__(self):
        self.start = self.sample()
        self.mark = self.start

    @staticmethod
    def sample():
        try:
            with open("/proc/stat") as fp:
                fields = [int(x) for x in fp.readline().split()[1:]]
            busy = (sum(fields[:8]) - fields[3] - fields[4]) / os.sysconf("SC_CLK_TCK")  # all but idle, iowait
        except (OSError, ValueError, IndexError):
            busy = math.nan
        t = os.times()
        return time.perf_counter(), busy, t.user + t.system + t.children_user + t.children_system

    @staticmethod
    def between(a, b):
        wall = b[0] - a[0]
        return (b[1] - a[1] - (b[2] - a[2])) / wall if wall > 0 else math.nan

    def step(self):
        now = self.sample()
        load, self.mark = self.between(self.mark, now), now
        return load

    def total(self):
        return self.between(self.start, self.sample())


class Steps:
    """Prints each step of a suite with the time since the suite started, and after it how many
    cores other processes used during it; ``log`` keeps the same for the JSON record."""

    def __init__(self):
        self.start = time.perf_counter()
        self.load = OtherLoad()
        self.log = []

    def __call__(self, label):
        if self.log:
            self.log[-1]["other_cores"] = self.load.step()
            print(f"           (other processes used {self.log[-1]['other_cores']:.2f} cores meanwhile)")
        else:
            self.load.step()
        print(f"  [{time.perf_counter() - self.start:6.1f} s] {label}", flush=True)
        self.log.append({"step": label})

    def done(self):
        """Ends the last step; returns (seconds since the start, mean cores of other processes)."""
        self("done")
        self.log.pop()
        return time.perf_counter() - self.start, self.load.total()

    def max_other(self):
        return max((x["other_cores"] for x in self.log), default=math.nan)


def interrupt(process, timeout=20.0):
    """Stop a child ``subprocess.Popen`` as Ctrl-C does (SIGINT), killed if it is not gone after
    ``timeout`` s; its exit code."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        return process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


# ----------------------------------------------------------------------------------
# The udpm bus heard with the kernel's receive stamps (benchmarks/lcm.py, field_trial.py).

# Linux's SO_TIMESTAMPNS (= SCM_TIMESTAMPNS; asm-generic/socket.h, 64-bit time_t): the kernel's
# receive time of each datagram, a struct timespec of CLOCK_REALTIME, in the ancillary data.
SO_TIMESTAMPNS = 35
LCM_SHORT_MAGIC = 0x4C433032  # "LC02": an LCM message in one datagram (lcm/udpm_util.h)


def _clock_offset_ns(samples=20):
    """CLOCK_REALTIME minus CLOCK_MONOTONIC (time.perf_counter), ns: of ``samples`` readings of the
    first between two of the second, the one bracketed most tightly (good to a few microseconds)."""
    best = None
    for _ in range(samples):
        before = time.perf_counter_ns()
        real = time.time_ns()
        after = time.perf_counter_ns()
        if best is None or after - before < best[0]:
            best = (after - before, real - (before + after) // 2)
    return best[1]


class KernelStampedListener:
    """A listener of the udpm bus ``url`` from a plain multicast socket, each datagram stamped
    with the kernel's receive time (SO_TIMESTAMPNS), not with when this process got round to reading
    it, so that its own scheduling is in none of the latencies. The stamps are moved to
    time.perf_counter's clock (CLOCK_MONOTONIC, every process's clock here) by the offset of the two
    clocks measured at the start. ``arrivals[channel]`` lists (arrival s, utime); ``delays`` the wall
    time from each kernel stamp to this process's read (the listener's own lag). Falls back to
    user-space stamps where the option is refused (``kernel_stamps`` False)."""

    def __init__(self, url, channels):
        import socket
        from urllib.parse import urlsplit

        where = urlsplit(url)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._socket.bind(("", where.port))
        self._socket.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                                struct.pack("4s4s", socket.inet_aton(where.hostname), socket.inet_aton("0.0.0.0")))
        try:
            self._socket.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
            self.kernel_stamps = True
        except OSError:
            self.kernel_stamps = False
        self._offset_ns = _clock_offset_ns()
        self.arrivals = {channel: [] for channel in channels}
        self.delays = []

    def pump(self, until, timeout):
        """Read datagrams until ``until()`` is true or ``timeout`` s pass; returns ``until()``."""
        import select
        import socket

        end = time.perf_counter() + timeout
        while not until() and time.perf_counter() < end:
            if not select.select([self._socket], [], [], 0.01)[0]:
                continue
            data, ancillary, _, _ = self._socket.recvmsg(65536, 64)
            read = time.perf_counter_ns()
            stamp = read
            for level, kind, payload in ancillary:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(payload) >= 16:
                    seconds, nanoseconds = struct.unpack("qq", payload[:16])
                    stamp = seconds * 10 ** 9 + nanoseconds - self._offset_ns
            if len(data) < 9 or struct.unpack_from(">I", data, 0)[0] != LCM_SHORT_MAGIC:
                continue  # a fragment of a large message: none of the channels measured
            name_end = data.find(b"\0", 8)
            channel = data[8:name_end].decode(errors="replace") if name_end > 0 else ""
            payload = data[name_end + 1:]
            if channel in self.arrivals and len(payload) >= 16:  # fingerprint, then int64 utime
                self.arrivals[channel].append((stamp / 1e9, struct.unpack_from(">q", payload, 8)[0]))
                self.delays.append((read - stamp) / 1e9)
        return until()

    def close(self):
        self._socket.close()


# ----------------------------------------------------------------------------------
# Tables.

def verdict(ok):
    return "PASS" if ok else "FAIL"


TABLE_HEADERS = ("#", "figure", "value", "target", "result", "ratios / notes")


def format_table(rows, headers=TABLE_HEADERS):
    """Rows of strings under ``headers``, left-aligned columns; the last column is not padded."""
    widths = [max(len(str(r[k])) for r in list(rows) + [headers]) for k in range(len(headers) - 1)]
    lines = ["  ".join(str(h).ljust(w) for h, w in zip(headers, widths)) + "  " + headers[-1]]
    lines.append("-" * (sum(widths) + 2 * len(widths) + len(headers[-1])))
    for r in rows:
        lines.append("  ".join(str(c).ljust(w) for c, w in zip(r, widths)) + "  " + str(r[-1]))
    return "\n".join(lines)


def summary_row(figure, value, target, result, ratios):
    """One row of the summary table: the figure, its value, its target, PASS/FAIL (or n/a), the key ratios."""
    return {"figure": figure, "value": value, "target": target, "result": result, "ratios": ratios}


def format_summary(records):
    rows = [(name, r["figure"], r["value"], r["target"], r["result"], r["ratios"])
            for name, record in records.items() for r in record["summary"]]
    return format_table(rows, ("suite", "figure", "value", "target", "result", "key ratios"))


# ----------------------------------------------------------------------------------
# main().

def print_header(title, *, quick, seed, started, machine, code, command, suites):
    print(f"{title}, {'QUICK (smoke) run' if quick else 'full run'}, seed {seed}, {started:%Y-%m-%d %H:%M:%S} UTC")
    print(f"machine: {machine['cpu']}, {machine['cores']} cores ({machine['cores_usable']} usable), "
          f"Python {machine['python']}, numpy {machine['numpy']}, drake {machine['drake']}")
    print(f"         {machine['platform']}; OPENBLAS_CORETYPE={machine['OPENBLAS_CORETYPE'] or '(unset)'}, "
          f"OPENBLAS_L2_SIZE={machine['OPENBLAS_L2_SIZE'] or '(unset)'}")
    changes = code["uncommitted"]
    print(f"code:    commit {code['commit']} ({code['commit_subject']}); uncommitted changes in "
          f"{', '.join(w + '/' for w in code['watched'])}: {len(changes)} file(s)"
          + (f" {', '.join(c.split()[-1] for c in changes)} (diff {code['diff_lines']} lines, sha256 "
             f"{code['diff_sha256_12']})" if changes else ""))
    for suite in suites:
        shown = ", ".join(p.removeprefix("agriq_drake/") + ("/" if os.path.isdir(os.path.join(ROOT, p)) else "")
                          for p in suite.sources)
        print(f"         {suite.name} sources sha256 {sources_sha256(suite.sources)} ({shown})")
    print(f"command: {command}")
    sys.stdout.flush()


def main(description, suites, argv=None, *, script, choose=False):
    """Parse --quick/--seed/--json (and --suite with ``choose``), run the suites in order, report."""
    parser = argparse.ArgumentParser(description=description)
    if choose:
        parser.add_argument("--suite", choices=[s.name for s in suites], action="append",
                            help="run only this suite (may be given more than once; default: all, in the order "
                                 + ", ".join(s.name for s in suites) + ")")
    parser.add_argument("--quick", action="store_true", help="short smoke run (sizes below the targets' minimums)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON to PATH")
    args = parser.parse_args(argv)
    if choose and args.suite:
        suites = [s for s in suites if s.name in args.suite]
    start = time.perf_counter()
    started = datetime.datetime.now(datetime.timezone.utc)
    machine = machine_info()
    code = code_state(sorted({p for s in suites for p in s.sources}))
    command = f"python {script}" + "".join(f" {a}" for a in (sys.argv[1:] if argv is None else argv))
    title = suites[0].title if len(suites) == 1 else "Benchmarks (" + ", ".join(s.name for s in suites) + ")"
    print_header(title, quick=args.quick, seed=args.seed, started=started, machine=machine, code=code,
                 command=command, suites=suites)
    load = OtherLoad()
    records = {}
    for suite in suites:
        if len(suites) > 1:
            print(f"\n=== {suite.title} ({suite.name}) ===", flush=True)
        record = suite.run(args.quick, args.seed)
        record["sources"] = list(suite.sources)
        record["sources_sha256_12"] = sources_sha256(suite.sources)
        records[suite.name] = record
    total = time.perf_counter() - start
    if len(suites) > 1:
        print("\n=== Summary: each target, from this run ===")
        print(format_summary(records))
        met = [r["result"] == "PASS" for record in records.values() for r in record["summary"]
               if r["result"] in ("PASS", "FAIL")]
        print(f"targets met: {sum(met)}/{len(met)}"
              + ("; QUICK run: smoke sizes, not measurements" if args.quick else ""))
        print(f"total run time {total:.1f} s; other processes used {load.total():.2f} of {machine['cores']} "
              f"cores on average meanwhile")
    if args.json:
        out = {"date_utc": started.isoformat(timespec="seconds"), "command": command, "seed": args.seed,
               "quick": args.quick, "machine": machine, "code": code, "total_seconds": total,
               "suites": records}
        with open(args.json, "w") as fp:
            json.dump(out, fp, indent=2)
        print(f"wrote {args.json}")
    return 0
