"""What every test module shares: Hypothesis's settings, the order the suite runs in, and
the Debian tools some tests need.

- Hypothesis: no per-example deadline and no "too slow" health check, in every
  property test (the ``ci`` profile, loaded here). Both are wall-clock bounds, and
  an example's outcome must not depend on how busy the machine is.
- Order: the modules that hold a test marked ``slow`` run first, each module whole
  (``--dist loadscope`` in pyproject.toml keeps a module on one pytest-xdist worker,
  so its module-scoped fixtures are built once). The long modules start at once and
  the short ones fill in behind them, so the workers finish together.
- Debian tools: if the collected tests include a module that needs them and any of
  ``tests/helpers/debian.TOOLS`` is missing, one background process installs them once the
  tests are collected (``tests/helpers/debian.py``), so that no worker waits
  idle for apt while there are tests to run; a test that needs a tool waits for that
  install's lock, then finds the tool (or installs it itself and reports apt's error).
- State: ``XDG_STATE_HOME`` is a fresh folder per test, so a deploy that latches an e-stop
  (its latch file, agriq_drake/runtime/estop_latch.py) leaves nothing behind for the next
  test or in the user's home; subprocesses inherit it.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from helpers.debian import LOCKED, missing_tools
from hypothesis import HealthCheck, settings

settings.register_profile("ci", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci")


@pytest.fixture(autouse=True)
def _own_state_folder(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path_factory.mktemp("state")))

# The background install this process started (process, its stderr file).
_INSTALL = pytest.StashKey[tuple]()


def _start_install(config, items):
    """Start the background install if a collected module asks for Debian tools (it imports
    ``debian_tool``) and one of them is missing. Under pytest-xdist every worker collects and
    tries; the first takes the lock and the others return at once (BUSY)."""
    needed = any(getattr(getattr(item, "module", None), "debian_tool", None) is not None for item in items)
    if not needed or not missing_tools():
        return
    log = tempfile.TemporaryFile(mode="w+")
    process = subprocess.Popen([sys.executable, str(Path(__file__).parent / "helpers" / "debian.py")], stdout=subprocess.PIPE,
                               stderr=log, text=True)
    # The tests start once it holds the lock, or once it says another process does (a process
    # that failed to start says nothing: then each test installs what it needs itself).
    if process.stdout.readline().strip() == LOCKED:
        config.stash[_INSTALL] = (process, log)
    else:
        process.wait()
        log.close()


def pytest_sessionfinish(session):
    process, log = session.config.stash.get(_INSTALL, (None, None))
    if process is not None:
        process.wait()  # done already: the tests that needed the tools waited for it
        log.close()


def pytest_collection_modifyitems(config, items):
    slow_modules = {item.module.__name__ for item in items
                    if item.get_closest_marker("slow") is not None and getattr(item, "module", None) is not None}

    def module_name(item):
        return getattr(getattr(item, "module", None), "__name__", "")

    # A stable sort: within each half the collection order, and so each module's own order, stays.
    items.sort(key=lambda item: module_name(item) not in slow_modules)
    _start_install(config, items)
