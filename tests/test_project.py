"""The README's two commands and CI stay the same commands."""

import re
from pathlib import Path

ROOT = Path(__file__).parents[1]


def readme_command(heading):
    text = (ROOT / "README.md").read_text()
    section = text.split(f"## {heading}", 1)[1]
    return re.search(r"```sh\n(.+?)\n```", section, re.S).group(1).strip()


def test_ci_runs_the_readme_test_and_main_job_commands_verbatim():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert readme_command("Run the tests") in ci
    assert readme_command("Run the main job") in ci
    # the tests last, so that pytest's summary closes the output
    assert ci.index(readme_command("Run the main job")) < ci.index(readme_command("Run the tests"))
    assert "set -euo pipefail" in ci


def test_drake_is_pinned():
    assert re.search(r'"drake==\d+\.\d+\.\d+"', (ROOT / "pyproject.toml").read_text())
