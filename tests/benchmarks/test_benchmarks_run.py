"""benchmarks/run.py runs every suite (smoke size), prints each table and the summary, writes one JSON file.

Two runs of benchmarks/run.py --quick: every suite (about 45 s) and the whole_body
suite alone (about 7 s, most of it imports). The figures are timing, so only their
presence and form are asserted here; benchmarks/ judges them against its targets. The second starts first, in the
background (fixture ``one_suite_alone``), and runs while the first does: on two
cores it costs no time.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers.commands import HANG_GUARD, run_command

pytest.importorskip("pydrake")

_ROOT = Path(__file__).resolve().parents[2]
_SCRIPT = _ROOT / "benchmarks" / "run.py"


@pytest.fixture(scope="module")
def one_suite_alone(tmp_path_factory):
    """benchmarks/run.py --quick --suite whole_body, started: (process, start time, stdout file, stderr file)."""
    folder = tmp_path_factory.mktemp("one_suite_alone")
    stdout, stderr = folder / "stdout", folder / "stderr"
    with open(stdout, "w") as out, open(stderr, "w") as err:
        process = subprocess.Popen([sys.executable, str(_SCRIPT), "--quick", "--suite", "whole_body"], cwd=_ROOT,
                                   stdout=out, stderr=err, text=True)
    started = time.monotonic()
    yield process, started, stdout, stderr
    if process.poll() is None:
        process.kill()
        process.wait()


@pytest.mark.slow
@pytest.mark.usefixtures("one_suite_alone")  # started first, it runs meanwhile
def test_quick_run_of_every_suite_prints_each_table_and_writes_one_json(tmp_path):
    path = tmp_path / "results.json"
    done = run_command([sys.executable, str(_SCRIPT), "--quick", "--json", str(path)], cwd=_ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    out = done.stdout
    assert out.count("machine:") == 1 and out.count("code:    commit") == 1
    headings = [out.index(f"=== {title}") for title in ("IK benchmark", "Whole-body kinematics benchmark",
                                                         "Planning benchmark", "Simulation benchmark", "LCM benchmark",
                                                         "Summary")]
    assert headings == sorted(headings)
    for figure in ("baseline B: Drake IK + SNOPT", "plant / analytic, jacobian(q)", "plan_placement exact",
                   "controller per 10 ms tick", "emulator's real-time margin, dynamic station"):
        assert figure in out, figure
    summary = out[headings[-1]:]
    assert "targets met: " in summary and "smoke sizes" in summary
    record = json.loads(path.read_text())
    assert record["quick"] is True and list(record["suites"]) == ["ik", "whole_body", "planning", "sim", "lcm"]
    for suite in record["suites"].values():
        assert {"sizes", "targets", "checks", "figures", "summary", "sources_sha256_12"} <= set(suite)
        assert all(row["result"] in ("PASS", "FAIL", "n/a") and row["figure"] in summary for row in suite["summary"])
    check_sim_suite(out, record["suites"]["sim"]["figures"])
    check_lcm_suite(out, record["suites"]["lcm"]["figures"])


def test_one_suite_alone(one_suite_alone):
    process, started, stdout, stderr = one_suite_alone
    try:
        process.wait(timeout=max(0.01, started + HANG_GUARD - time.monotonic()))
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        pytest.fail(f"benchmarks/run.py --quick --suite whole_body had not finished {HANG_GUARD} s after its "
                    f"start; its stderr:\n{stderr.read_text()[-2000:]}")
    assert process.returncode == 0, stderr.read_text()[-2000:]
    out = stdout.read_text()
    assert "Whole-body kinematics benchmark, QUICK" in out
    assert "IK benchmark" not in out and "Planning benchmark" not in out
    assert "Summary" not in out


def check_sim_suite(out, figures):
    """The sim suite's figures (one quick run of every suite is shared: the suite takes 15 s alone)."""
    assert "=== Simulation benchmark" in out and "smoke run only" in out
    for figure in ("agriq sim, scenario Kinematic: wall time", "--no_replay", "real-time factor, kinematic station",
                   "real-time factor, dynamic station", "dynamic station alone", "controller per 10 ms tick",
                   "supervisor (PickSupervisor)", "planning events (solves), apart"):
        assert figure in out, figure
    assert figures["cli"]["returncode"] == 0 and figures["cli"]["reached"] == 1
    assert figures["cli"]["replay_bytes"] and figures["cli_no_replay"]["replay_bytes"] is None
    assert figures["kinematic"]["finished"] and figures["kinematic"]["real_time_factor"] > 0
    ticks = figures["ticks"]
    assert ticks["ticks"] > 100 and 0 < ticks["p50_ms"] <= ticks["p99_ms"] <= ticks["max_ms"]
    # Both planning systems solved at least once: planning events, counted apart from the ticks.
    assert all(p["events"] >= 1 for p in ticks["planning_by_system"].values())
    assert ticks["planning_max_ms"] > 0


# (1) of the lcm suite runs in a network namespace it makes: root, unshare and ip only.
_NETNS = os.geteuid() == 0 and shutil.which("unshare") is not None and shutil.which("ip") is not None


def check_lcm_suite(out, figures):
    """The lcm suite's figures, from the shared quick run."""
    assert "=== LCM benchmark" in out
    for figure in ("pipeline depth", "emulator's real-time margin, kinematic station",
                   "emulator's real-time margin, dynamic station", "station alone", "replayer alone"):
        assert figure in out, figure
    # In deploy's loop a status reaches the command published right after its take-in, stamped with the
    # take-in's own tick (depth 0; the base through the odometry's fed-through pitch).
    assert figures["depth"]["arm"] == 0
    assert "a thread that never sleeps: gaps over 5 ms per second" in out
    assert figures["gaps"]["seconds"] == pytest.approx(0.5) and figures["gaps"]["over_1ms_per_s"] >= 0
    for station in ("kinematic", "dynamic"):
        e, s = figures[f"emulator_{station}"], figures[f"station_{station}"]
        assert e["simulated_s"] == pytest.approx(0.5) and e["real_time_factor"] > 0 and s["real_time_factor"] > 0
    assert figures["recording"]["messages"] > 0
    realtime = figures["realtime"]
    if not _NETNS:
        assert "skipped" in realtime and "only the in-process memq parts" in out
        return
    assert "error" not in realtime, realtime.get("error")
    for figure in ("raw latency, arm: status -> next command", "causal latency, arm", "baseline: echo process",
                   "deploy's work per tick", "command period, base"):
        assert figure in out, figure
    # A smoke run: every figure is there and well-formed. How many commands the real-time
    # second holds, and how fast they came, is the machine's (the full run judges the targets).
    for device in ("arm", "base"):
        r = realtime[device]
        assert r["commands"] > 0 and r["echo"]["n"] > 0
        assert 0 <= r["raw"]["p50"] <= r["raw"]["p99"] <= r["raw"]["max"] and 0 < r["echo"]["p50"]
        assert r["interval"]["p50"] > 0
    # causal: a command answers a status that came before it
    assert realtime["arm"]["causal"]["n"] > 0 and realtime["arm"]["causal"]["min"] > 0
    assert realtime["ticks"]["ticks"] > 0 and realtime["ticks"]["cpu"]["p50"] > 0
    assert realtime["ticks"]["path_cpu"]["p50"] > 0
    assert "deploy's status -> command path" in out
    # Arrivals are the kernel's receive stamps; the listener's own lag after them is reported apart.
    assert realtime["listener"]["kernel_stamps"] is True and realtime["listener"]["delay"]["n"] > 0
    # (ms; the two clocks' offset is known to a few microseconds, so a lag can come out a hair below 0)
    assert realtime["listener"]["delay"]["min"] >= -0.1 and "listener: kernel receive stamp" in out
    # deploy stops on its own once it has published the smoke run's ticks, as on Ctrl-C (130)
    assert realtime["returncodes"]["echo"] == 0 and realtime["returncodes"]["deploy"] == 130
