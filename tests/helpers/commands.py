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


def in_network_namespace(command):
    """``command`` (a list) run inside a network namespace of its own, lo up: for a command whose
    processes talk to each other over loopback (a Dask cluster's), so that no test opens a port
    on the machine's own network."""
    from helpers.debian import debian_tool

    unshare, ip = debian_tool("unshare", "util-linux"), debian_tool("ip", "iproute2")
    # unshare execs the shell and the shell execs the command: a signal sent to the process reaches it
    return [unshare, "-n", "sh", "-c", f'{ip} link set lo up && exec "$@"', "sh", *command]


# The agriq subcommands that start processes talking over loopback (agriq campaign's cluster).
LOOPBACK_COMMANDS = ("campaign",)


def agriq_command(*args):
    """``python -m agriq_drake.cli ARGS`` of this interpreter, in a network namespace of its own for
    LOOPBACK_COMMANDS."""
    command = [sys.executable, "-m", "agriq_drake.cli", *args]
    return in_network_namespace(command) if args and args[0] in LOOPBACK_COMMANDS else command


def run_agriq(*args, **options):
    """:func:`agriq_command` ARGS, as :func:`run_command`."""
    return run_command(agriq_command(*args), **options)
