"""Tests of ``agriq plan`` (base placement for a target pose in {O})."""

import json
import math

import numpy as np
import pytest
from helpers.commands import run_agriq

from agriq_drake import cli as mut
from agriq_drake.kinematics import jaco2
from agriq_drake.kinematics.whole_body import default_kinematics
from agriq_drake.poses import rotation_from_xyz_deg

KIN = default_kinematics()
# The gripper across the row (z_E = i_O, x_E down) is rpy (0, 90, 0); the paper's
# c_mod_min = 0.4 is not reached there at x = 0.5 m, hence 0.3.
SIDE = ["--position", "0.5", "0.3", "0.7", "--rpy", "0", "90", "0", "--c-mod-min", "0.3"]
FAST = ["--map-step", "0.06"]


def plan(capsys, *args):
    code = mut.main(["plan", *args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_a_feasible_plan_prints_every_field_and_writes_the_picture(capsys, tmp_path):
    picture = tmp_path / "plan.png"
    code, out, err = plan(capsys, *SIDE, *FAST, "--picture", str(picture))
    assert code == 0, err
    for field in ("feasible, mode exact", "reason: best c_mod at the target", "row travel s +", "pitch gamma",
                  "predicted c_mod at the target 0.3", "arm goal: branch", "swivel", "q [", "base after:",
                  f"picture: {picture}"):
        assert field in out
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_json_gives_a_plan_that_reaches_the_target(capsys, tmp_path):
    code, out, _ = plan(capsys, *SIDE, "--json", "--no-picture")
    assert code == 0
    report = json.loads(out)
    assert report["feasible"] and report["mode"] == "exact" and report["c_mod"] > 0.3 and report["picture"] is None
    x1, y1, phi1, delta, gamma = report["base_final"]
    q_P = np.array([x1, y1, math.radians(phi1), math.radians(delta), math.radians(gamma)])
    assert report["gamma_deg"] == pytest.approx(gamma) and y1 - report["base_initial"][1] == pytest.approx(
        report["s_m"], abs=1e-12)
    X = KIN.X_OR(q_P) @ jaco2.forward_kinematics(np.radians(report["q_deg"]))
    target = np.eye(4)
    target[:3, :3] = rotation_from_xyz_deg(0, 90, 0)
    target[:3, 3] = [0.5, 0.3, 0.7]
    np.testing.assert_allclose(X, target, atol=1e-9)


def test_the_barycenter_mode_reports_C(capsys):
    code, out, err = plan(capsys, *FAST, "--mode", "barycenter", "--json", "--no-picture")  # the default target
    report = json.loads(out)
    assert code == 0, err
    assert report["mode"] == "barycenter" and len(report["barycenter_m"]) == 3
    assert "barycenter moved onto the target" in report["reason"]


def test_an_unreachable_target_exits_1_with_the_reason_on_stderr():
    done = run_agriq("plan", "--position", "2", "0", "0.7", "--no-picture")
    assert done.returncode == 1
    assert ("agriq plan: no placement: no (s, gamma) within the travel and pitch ranges reaches the target"
            in done.stderr)
    assert "infeasible" in done.stdout


def test_an_infeasible_plan_still_draws_what_it_can(capsys, tmp_path):
    picture = tmp_path / "plan.png"
    code, out, err = plan(capsys, *SIDE, *FAST, "--mode", "barycenter", "--picture", str(picture))
    assert code == 1 and "agriq plan: no placement:" in err
    assert picture.exists() and f"picture: {picture}" in out


@pytest.mark.parametrize("args, message", [
    (["--base", "0", "0", "90", "0", "40"], "agriq plan: --base: gamma: expected within [-5.44, 33.00] deg, "
                                            "received 40"),
    (["--base", "0", "0", "90", "-45", "5"], "agriq plan: --base: delta: expected within [-40.00, 40.00] deg, "
                                             "received -45"),
    (["--c-mod-min", "1"], "agriq plan: --c-mod-min: expected a number in [0, 1), received 1"),
    (["--travel", "0.2", "1"], "agriq plan: --travel: expected MIN <= 0 <= MAX, m, received 0.2 1"),
    (["--map-step", "0"], "agriq plan: --map-step: expected a grid step in [0.005, 0.3] m, received 0"),
])
def test_a_bad_value_exits_2_naming_the_argument(capsys, args, message):
    code, out, err = plan(capsys, *args, "--no-picture")
    assert code == 2 and message in err and out == ""


@pytest.mark.parametrize("args, message", [
    (["--position", "nan", "0", "0"], "argument --position: expected a finite number, received 'nan'"),
    (["--base", "0", "0", "inf", "0", "5"], "argument --base: expected a finite number, received 'inf'"),
    (["--mode", "paper"], "argument --mode: invalid choice: 'paper'"),
    (["--rpy", "0", "90"], "argument --rpy: expected 3 arguments"),
])
def test_a_malformed_argument_exits_2_naming_it(capsys, args, message):
    with pytest.raises(SystemExit) as exit_:
        mut.main(["plan", *args])
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_a_plan_file_gives_the_target_and_the_base(capsys, tmp_path):
    file = tmp_path / "plan.yaml"
    file.write_text("# a side target\nposition: [0.5, 0.3, 0.7]\nrpy: [0, 90, 0]\nbase: [0, 0.1, 90, 0, 10]\n")
    code, out, _ = plan(capsys, "--file", str(file), "--c-mod-min", "0.3", "--json", "--no-picture")
    report = json.loads(out)
    assert code == 0
    assert report["target"] == {"position_m": [0.5, 0.3, 0.7], "rpy_deg": [0.0, 90.0, 0.0]}
    assert report["base_initial"] == pytest.approx([0.0, 0.1, 90.0, 0.0, 10.0])
    code, out, _ = plan(capsys, "--file", str(file), "--base", "0", "0", "90", "0", "5.73", "--c-mod-min", "0.3",
                        "--json", "--no-picture")
    assert code == 0 and json.loads(out)["base_initial"] == pytest.approx([0.0, 0.0, 90.0, 0.0, 5.73])  # flag wins


@pytest.mark.parametrize("text, message", [
    ("positon: [0.5, 0.3, 0.7]\n", "The fields ['positon'] were unknown to the schema (known keys: position, rpy, "
                                   "base"),
    ("position: [0.5, 0.3]\n", "position: expected 3 finite numbers, received [0.5, 0.3]"),
    ("base: [0, 0, 90, 0, 40]\n", "base: gamma: expected within [-5.44, 33.00] deg, received 40"),
    ("position: [0.5, 0.3, 0.7\n", "while parsing a flow sequence"),
    ("position: [a, 0.3, 0.95]\n", "position: expected 3 finite numbers, received ['a', 0.3, 0.95]"),
    ("rpy: 45\n", "rpy: expected 3 finite numbers, received 45"),
])
def test_a_bad_plan_file_exits_2_naming_the_file_and_the_key(capsys, tmp_path, text, message):
    file = tmp_path / "plan.yaml"
    file.write_text(text)
    code, _, err = plan(capsys, "--file", str(file), "--no-picture")
    assert code == 2 and f"agriq plan: --file {file}: " in err and message in err


def test_a_missing_plan_file_exits_2(capsys, tmp_path):
    code, _, err = plan(capsys, "--file", str(tmp_path / "none.yaml"), "--no-picture")
    assert code == 2 and "cannot read it: No such file or directory" in err
