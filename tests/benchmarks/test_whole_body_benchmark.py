"""benchmarks/whole_body.py runs (smoke size) and finds the plant and the analytic model agree."""

import importlib.util
import re
import sys
from pathlib import Path

import pytest

pytest.importorskip("pydrake")

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "whole_body.py"


def test_quick_run_prints_every_figure_and_agreement(capsys, monkeypatch):
    # benchmarks/ is not a package on sys.path: load the file itself (it imports _common.py beside it).
    monkeypatch.syspath_prepend(str(_PATH.parent))
    spec = importlib.util.spec_from_file_location("whole_body_benchmark", _PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--quick"]) == 0
    out = capsys.readouterr().out
    for name in ("G(q_P)", "X_OE(q)", "jacobian(q)", "SetPositions + CalcRelativeTransform",
                 "SetPositions + CalcJacobianSpatialVelocity"):
        assert name in out
    assert re.search(r"target .*: per call (PASS|FAIL), batched \(1000\) (PASS|FAIL)", out)
    errors = [float(x) for x in re.findall(r"max \|\w+ - plant\| = ([0-9.e+-]+)", out)]
    assert len(errors) == 2 and max(errors) < 1e-9
    sys.modules.pop("_common", None)
