"""Tests of the ``agriq`` command line."""

import json

import numpy as np
import pytest

from helpers.commands import run_agriq

from agriq_drake import cli as mut
from agriq_drake.kinematics import jaco2
from agriq_drake.poses import rotation_from_xyz_deg


def run(*args):
    return run_agriq(*args)


def test_ik_on_the_example_pose_prints_every_branch_and_the_best(capsys):
    assert mut.main(["ik"]) == 0
    out = capsys.readouterr().out
    assert "status: reachable" in out
    assert sum(line.strip().startswith(tuple("01234567")) for line in out.splitlines()) == 8
    assert "best: branch" in out


def test_ik_json_reports_a_solution_that_reaches_the_target(capsys):
    assert mut.main(["ik", "--position", "0.4", "0.1", "0.5", "--rpy", "180", "0", "0", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["reachable"] and len(report["branches"]) == 8
    X = jaco2.forward_kinematics(np.radians(report["best"]["q_deg"]))
    np.testing.assert_allclose(X[:3, 3], [0.4, 0.1, 0.5], atol=1e-9)
    np.testing.assert_allclose(X[:3, :3], rotation_from_xyz_deg(180, 0, 0), atol=1e-9)
    assert report["best"]["c_mod"] >= max(b["c_mod"] for b in report["branches"]) - 1e-12


def test_ik_at_a_given_swivel_lists_that_swivel(capsys):
    assert mut.main(["ik", "--swivel", "45", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["swivel_deg"] == pytest.approx(45.0)


def test_unreachable_target_exits_non_zero_with_the_reason():
    done = run("ik", "--position", "2", "0", "0")
    assert done.returncode == 1
    assert "too far" in done.stderr


@pytest.mark.parametrize("args, message", [
    (["ik", "--position", "nan", "0", "0"], "argument --position: expected a finite number, received 'nan'"),
    (["ik", "--rpy", "1", "x", "0"], "argument --rpy: expected a number, received 'x'"),
    (["ik", "--variant", "pape"], "argument --variant: invalid choice: 'pape'"),
    (["ik", "--alpha", "-2"], "--alpha: expected a number > 0, received -2.0"),
])
def test_bad_arguments_exit_2_with_a_clear_message(args, message):
    done = run(*args)
    assert done.returncode == 2
    assert message in done.stderr


def test_console_script_is_declared():
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())
    assert project["project"]["scripts"]["agriq"] == "agriq_drake.cli:main"
