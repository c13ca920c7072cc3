"""A Debian tool a test needs, installed with apt-get when it is missing.

The tests run as root on a Debian machine (the project's CI); a machine without
the tool and without apt fails the test that needs it rather than skipping it.
Installs are one at a time across the suite's worker processes (a file lock: dpkg
takes one install at a time), and each apt-get call has a hang guard whose failure
names the package.
"""

import fcntl
import shutil
import subprocess
import tempfile
from pathlib import Path

_ENV = {"DEBIAN_FRONTEND": "noninteractive", "PATH": "/usr/sbin:/usr/bin:/sbin:/bin"}
# s per apt-get call: hang guards, far above a normal update (about 10 s) or install (under a minute).
_GUARD = 900
_LOCK = Path(tempfile.gettempdir()) / "agriq_drake-tests-apt.lock"


def _apt_get(package, *arguments):
    command = ["apt-get", *arguments]
    try:
        done = subprocess.run(command, timeout=_GUARD, capture_output=True, text=True, env=_ENV)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"could not install Debian package {package}: `{' '.join(command)}` had not "
                             f"finished after {_GUARD} s") from None
    except OSError as error:
        raise AssertionError(f"could not install Debian package {package}: {error}") from None
    assert done.returncode == 0, (f"could not install Debian package {package}: `{' '.join(command)}` exited "
                                  f"{done.returncode}: {done.stderr.strip()[-1000:]}")


def debian_tool(binary, package):
    """Path of ``binary``; ``apt-get install package`` first if it is not on PATH."""
    path = shutil.which(binary)
    if path is not None:
        return path
    with open(_LOCK, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another worker may be installing; then it may be ours
        path = shutil.which(binary)
        if path is None:
            _apt_get(package, "update", "-qq")
            _apt_get(package, "install", "-y", "-qq", package)
            path = shutil.which(binary)
    assert path, f"{binary} is not on PATH after installing Debian package {package}"
    return path
