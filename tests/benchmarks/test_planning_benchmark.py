"""benchmarks/planning.py runs (smoke size) and prints its table."""

import sys
from pathlib import Path

from helpers.commands import run_command

_ROOT = Path(__file__).resolve().parents[2]
_SCRIPT = _ROOT / "benchmarks" / "planning.py"


def test_quick_run_exits_0_and_prints_the_table():
    done = run_command([sys.executable, str(_SCRIPT), "--quick"], cwd=_ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    out = done.stdout
    assert "figure" in out and "target" in out and "ratios / notes" in out
    for figure in ("slice_map", "with_c=False", "with_c=True", "baseline: authors' optimize",
                   "baseline extrapolated", "plan_placement barycenter", "plan_placement exact"):
        assert figure in out, figure
    assert "code:    commit" in out and "machine:" in out
    assert "targets: " in out and "smoke run only" in out
