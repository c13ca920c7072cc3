"""The benchmarks of one question (against an earlier commit, one tree run several ways, one
process measured) refuse bad arguments with one line and exit 2, before any worktree is made,
any worker started or any run done."""

import pathlib
import subprocess
import sys

import pytest

_ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("script, arguments, message", [
    ("core.py", ["--rounds", "0"], "--rounds: expected a whole number >= 1, received 0"),
    ("core.py", ["--baseline", "no-such-commit"],
     "--baseline: expected a commit of this repository, received 'no-such-commit'"),
    ("core_agreement.py", ["--scale", "0"], "--scale: expected a whole number >= 1, received 0"),
    ("core_agreement.py", ["--baseline", "no-such-commit"],
     "--baseline: expected a commit of this repository, received 'no-such-commit'"),
    ("against.py", ["--rounds", "-1"], "--rounds: expected a whole number >= 1, received -1"),
    ("deploy_idle.py", ["--seconds", "1"], "--seconds: expected a number > 3, received 1.0"),
    ("deploy_idle.py", ["--idle_ms", "nan"], "--idle_ms: expected a number > 0, received nan"),
    ("tick_cost.py", ["--seconds", "1"], "--seconds: expected more than 3 s, received 1.0"),
    ("tick_pieces.py", ["--seconds", "2"], "--seconds: expected a number >= 5, received 2.0"),
    ("tick_pieces.py", ["--seconds", "nan"], "--seconds: expected a number >= 5, received nan"),
    ("campaign_memory.py", ["--runs", "2"], "--runs: expected at least 4, received 2"),
    ("campaign_memory.py", ["--campaign_name", "Nope"], "campaign_name: expected one of ['Default', 'Dynamic', "
                                                       "'Field', 'Smoke'] in "
                                                       f"{_ROOT / 'diagrams' / 'campaigns.yaml'}, received 'Nope'"),
])
def test_a_bad_argument_is_one_line_and_exit_2(script, arguments, message):
    before = _worktrees()
    result = subprocess.run([sys.executable, str(_ROOT / "benchmarks" / script), *arguments], cwd=_ROOT,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].endswith(message)
    assert "Traceback" not in result.stderr
    assert _worktrees() == before  # refused before any baseline was checked out


def _worktrees():
    return subprocess.run(["git", "-C", str(_ROOT), "worktree", "list", "--porcelain"], capture_output=True,
                          text=True).stdout
