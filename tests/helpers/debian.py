"""The Debian tools the tests need, installed with apt-get when they are missing.

The tests run as root on a Debian machine (the project's CI); a machine without
a tool and without apt fails the test that needs it rather than skipping it.

Installs are one at a time across the suite's processes (a file lock: dpkg takes
one install at a time), and each apt-get call has a hang guard whose failure names
the packages. ``tests/conftest.py`` starts :func:`install_missing` for every tool of
:data:`TOOLS` in a background process once the tests are collected, holding the lock, so
the downloads overlap the first tests; a test that asks for a tool meanwhile waits
for the lock and then finds it installed (or, if that install failed, tries itself
and fails with apt's own message).

``python tests/helpers/debian.py`` runs that background install.
"""

import fcntl
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

# binary -> Debian package, for every tool a test asks for.
TOOLS = {"dot": "graphviz", "chromium": "chromium", "unshare": "util-linux", "ip": "iproute2"}

_ENV = {"DEBIAN_FRONTEND": "noninteractive", "PATH": "/usr/sbin:/usr/bin:/sbin:/bin"}
# s per apt-get call: hang guards, far above a normal update (about 10 s) or install (under a minute).
_GUARD = 900
_LOCK = Path(tempfile.gettempdir()) / "agriq_drake-tests-apt.lock"
# What the background install prints once it holds the lock, or when another process does.
LOCKED, BUSY = "locked", "busy"
# The packages it is installing, one a line, while it holds the lock.
_INSTALLING = _LOCK.with_suffix(".installing")


def _apt_get(packages, *arguments):
    command = ["apt-get", *arguments]
    try:
        done = subprocess.run(command, timeout=_GUARD, capture_output=True, text=True, env=_ENV)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"could not install Debian package(s) {packages}: `{' '.join(command)}` had not "
                             f"finished after {_GUARD} s") from None
    except OSError as error:
        raise AssertionError(f"could not install Debian package(s) {packages}: {error}") from None
    assert done.returncode == 0, (f"could not install Debian package(s) {packages}: `{' '.join(command)}` exited "
                                  f"{done.returncode}: {done.stderr.strip()[-1000:]}")


def _install(packages):
    _apt_get(" ".join(packages), "update", "-qq")
    _apt_get(" ".join(packages), "install", "-y", "-qq", *packages)


def _installing():
    try:
        return set(_INSTALLING.read_text().split())
    except FileNotFoundError:
        return set()


def missing_tools():
    """The packages of :data:`TOOLS` whose binary is not on PATH."""
    return sorted({package for binary, package in TOOLS.items() if shutil.which(binary) is None})


def debian_tool(binary, package):
    """Path of ``binary``; ``apt-get install package`` first if it is not on PATH.

    While the background install has ``package`` under way it waits for it, even when the
    binary is there already: dpkg puts a package's files in place before it configures them
    (Graphviz's ``dot`` fails until its plugins are registered)."""
    path = shutil.which(binary)
    if path is not None and package not in _installing():
        return path
    with open(_LOCK, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        path = shutil.which(binary)
        if path is None:
            _install([package])
            path = shutil.which(binary)
    assert path, f"{binary} is not on PATH after installing Debian package {package}"
    return path


def install_missing():
    """Install every missing package of :data:`TOOLS` in one apt-get call, holding the lock
    (printing :data:`LOCKED` once it holds it), or print :data:`BUSY` and return if another
    process holds it. A failure is left to the tests to report."""
    with open(_LOCK, "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            print(BUSY, flush=True)
            return
        packages = missing_tools()
        _INSTALLING.write_text("\n".join(packages) + "\n")
        print(LOCKED, flush=True)
        try:
            if packages and shutil.which("apt-get") is not None:
                _install(packages)
        finally:
            _INSTALLING.unlink()


if __name__ == "__main__":
    try:
        install_missing()
    except AssertionError as error:
        sys.exit(str(error))
