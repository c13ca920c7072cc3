"""Commands the tests run as a user would, under a hang guard that says what it waited for."""

import subprocess
import sys

import pytest

# s: far above any command's normal time (the longest, benchmarks/run.py --quick, takes about
# a minute on 2 idle cores): reached only by a command that hangs.
HANG_GUARD = 900.0


def run_command(command, *, guard=HANG_GUARD, **options):
    """``subprocess.run(command, capture_output=True, text=True, **options)``, failing the test with
    the command's last stderr if it has not finished within ``guard`` s."""
    try:
        return subprocess.run(command, capture_output=True, text=True, timeout=guard, **options)
    except subprocess.TimeoutExpired as error:
        said = error.stderr.decode(errors="replace") if isinstance(error.stderr, bytes) else error.stderr or ""
        pytest.fail(f"`{' '.join(map(str, command))}` had not finished after {guard} s; its stderr ends:\n"
                    f"{said[-2000:]}")


def run_agriq(*args, **options):
    """``python -m agriq_drake.cli ARGS`` of this interpreter, as :func:`run_command`."""
    return run_command([sys.executable, "-m", "agriq_drake.cli", *args], **options)
