"""benchmarks/run.py runs every suite (smoke size), prints each table and the summary, writes one JSON file."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pydrake")

_ROOT = Path(__file__).resolve().parents[1]
_SCRIPT = _ROOT / "benchmarks" / "run.py"


def test_quick_run_of_every_suite_prints_each_table_and_writes_one_json(tmp_path):
    path = tmp_path / "results.json"
    done = subprocess.run([sys.executable, str(_SCRIPT), "--quick", "--json", str(path)], cwd=_ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    out = done.stdout
    assert out.count("machine:") == 1 and out.count("code:    commit") == 1
    headings = [out.index(f"=== {title}") for title in ("IK benchmark", "Whole-body kinematics benchmark",
                                                         "Planning benchmark", "Summary")]
    assert headings == sorted(headings)
    for figure in ("baseline B: Drake IK + SNOPT", "plant / analytic, jacobian(q)", "plan_placement exact"):
        assert figure in out, figure
    summary = out[headings[-1]:]
    assert "targets met: " in summary and "smoke sizes" in summary
    record = json.loads(path.read_text())
    assert record["quick"] is True and list(record["suites"]) == ["ik", "whole_body", "planning"]
    for suite in record["suites"].values():
        assert {"sizes", "targets", "checks", "figures", "summary", "sources_sha256_12"} <= set(suite)
        assert all(row["result"] in ("PASS", "FAIL", "n/a") and row["figure"] in summary for row in suite["summary"])


def test_one_suite_alone():
    done = subprocess.run([sys.executable, str(_SCRIPT), "--quick", "--suite", "whole_body"], cwd=_ROOT,
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Whole-body kinematics benchmark, QUICK" in done.stdout
    assert "IK benchmark" not in done.stdout and "Planning benchmark" not in done.stdout
    assert "Summary" not in done.stdout
