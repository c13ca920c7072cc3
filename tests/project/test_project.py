"""The README's two commands and CI stay the same commands, and its examples print what it shows."""

import re
import shlex
from pathlib import Path

from helpers.commands import run_agriq

ROOT = Path(__file__).parents[2]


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


def readme_examples():
    """Each ```sh block of the README that is followed at once by a ```text block: (command, shown output)."""
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```sh\n([^`]+?)\n```\s*```text\n([^`]*)```", text)


def test_every_example_output_of_the_readme_is_what_its_command_prints(tmp_path):
    examples = readme_examples()
    assert examples, "the README shows no example output (a ```sh block followed by a ```text block)"
    for command, shown in examples:
        words = shlex.split(command)
        assert words[0] == ".venv/bin/agriq", f"an example runs the installed agriq: {command}"
        done = run_agriq(*words[1:], cwd=tmp_path)  # run where it writes nothing of ours (out/plan.png)
        assert done.returncode == 0, done.stderr
        assert done.stdout == shown, f"README example `{command}` prints today:\n{done.stdout}"
