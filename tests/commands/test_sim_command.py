"""Tests of ``agriq sim`` on the kinematic station: the table, the report, the diagram's
picture and the Meshcat replay, all from one run (fixture ``kinematic_run``).

Debian's ``graphviz`` (for the diagram's picture) and ``chromium`` (for the replay's
screenshot) are installed by the tests when they are missing (apt-get, as root); a
machine without them and without apt fails these tests rather than skipping them.
"""

import json
import os
import selectors
import signal
import subprocess
import time

import pytest

from helpers.commands import run_agriq
from helpers.debian import debian_tool

# s: a hang guard, far above the work (a screenshot takes 2-5 s).
CHROMIUM_GUARD = 300.0
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def run(*args):
    return run_agriq("sim", *args)


@pytest.fixture(scope="module")
def kinematic_run(tmp_path_factory):
    """(completed ``agriq sim``, its output folder): the Kinematic scenario on grape_2 (feasible)
    and grape_5 (infeasible), with the replay, Graphviz installed first."""
    debian_tool("dot", "graphviz")
    folder = tmp_path_factory.mktemp("sim")
    done = run("--scenario_name", "Kinematic",
               "--scenario_text", f"{{task: {{targets: [grape_2, grape_5]}}, output_folder: '{folder}'}}")
    assert done.returncode == 0, done.stderr
    return done, folder


def test_sim_runs_the_task_prints_a_table_and_writes_the_report(kinematic_run):
    done, tmp_path = kinematic_run
    lines = done.stdout.splitlines()
    assert lines[0].split()[:2] == ["target", "outcome"]
    assert lines[1].startswith("grape_2  placed") and lines[2].startswith("grape_5  not")
    assert "infeasible:" in lines[2]
    report = json.loads((tmp_path / "report.json").read_text())
    assert [t["target"] for t in report["targets"]] == ["grape_2", "grape_5"] and report["finished"]
    assert report["targets"][0]["position_error_m"] < 0.01
    assert report["targets"][0]["true_position_error_m"] < 0.01
    assert report["targets"][0]["true_orientation_error_deg"] < 2.0
    assert report["targets"][1]["true_position_error_m"] is None
    assert (tmp_path / "diagram.dot").read_text().startswith("digraph")
    assert "grape_2: move_base" in done.stderr  # progress


def test_sim_refuses_bad_scenarios_clearly():
    done = run("--scenario_text", "{statoin: !Kinematic {}}")
    assert done.returncode == 2 and "['statoin'] were unknown" in done.stderr
    done = run("--scenario_name", "Kinematic", "--scenario_text", "{task: {targets: [grape_9]}}")
    assert done.returncode == 2 and "scenario.task.targets: expected names among" in done.stderr
    done = run("--scenario_text", "{station: !Hardware {}}")
    assert done.returncode == 2
    assert ("scenario.station: expected a simulated station (!Dynamic or !Kinematic), received !Hardware (the "
            "robot runs with agriq deploy)") in done.stderr
    # Text that is not YAML, and a text where a number is expected: one line each, no traceback.
    for text, said in (("{task: {targets: [grape_0", "scenario_text: expected a YAML mapping of scenario fields"),
                       ("{controller: {control_period: fast}}", "scenario_text.controller.control_period: expected a number")):
        done = run("--scenario_text", text)
        assert done.returncode == 2 and said in done.stderr and "Traceback" not in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr


@pytest.mark.slow
def test_the_diagram_picture_is_drawn_by_graphviz(kinematic_run):
    import matplotlib.image

    done, tmp_path = kinematic_run
    assert "Graphviz's dot is not installed" not in done.stderr
    image = matplotlib.image.imread(tmp_path / "diagram.png")
    assert image.shape[0] > 200 and image.shape[1] > 200 and image[..., :3].std() > 0.05
    dot = (tmp_path / "diagram.dot").read_text()
    for system in ("controller", "station", "supervisor", "swivel_ik", "odometry"):
        assert system in dot


def screenshot(page, shot, profile):
    """Chromium's screenshot of ``page`` into ``shot``; its stderr.

    Chromium runs in a network namespace of its own (``unshare -n``: only a loopback that
    is down), so whatever the page or the browser would fetch fails at once instead of
    waiting for a network that does not answer. Chromium takes the screenshot at the page's
    load event, by when Meshcat's static page has built its scene (its scripts run while the
    page is parsed); no ``--virtual-time-budget``: with one, Chromium 156 waited 18 to 199 s
    for its own background services before the picture, against 5 s without. The screenshot
    is done when Chromium says it wrote the file; then it is stopped, whatever it would still
    wait for on its way out."""
    command = [debian_tool("unshare", "util-linux"), "-n", debian_tool("chromium", "chromium"), *CHROMIUM_FLAGS,
               f"--user-data-dir={profile}", "--window-size=1200,800", f"--screenshot={shot}", page]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    said, written = b"", f"written to file {shot}".encode()
    deadline = time.monotonic() + CHROMIUM_GUARD
    with selectors.DefaultSelector() as selector:
        selector.register(process.stderr, selectors.EVENT_READ)
        while written not in said and time.monotonic() < deadline:
            if selector.select(timeout=deadline - time.monotonic()):
                chunk = os.read(process.stderr.fileno(), 65536)
                if not chunk:
                    break  # Chromium exited
                said += chunk
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:  # Chromium and its children are gone already
        pass
    process.wait()
    process.stderr.close()
    text = said.decode(errors="replace")
    assert written in said, (f"Chromium wrote no screenshot (waited up to {CHROMIUM_GUARD} s; exit "
                             f"{process.returncode}); it said:\n{text[-3000:]}")
    return text


@pytest.mark.slow
def test_the_replay_shows_the_robot_in_headless_chromium(kinematic_run, tmp_path):
    import matplotlib.image

    _, folder = kinematic_run
    replay = folder / "replay.html"
    assert replay.stat().st_size > 100_000 and replay.read_text()[:200].lower().count("<html")
    shot = tmp_path / "replay.png"
    screenshot(replay.as_uri(), shot, tmp_path / "profile")
    image = matplotlib.image.imread(shot)[..., :3]
    assert image.std() > 0.05  # not a blank page
    # The modules' colour (0.85, 0.55, 0.15) of models/agriq.sdf: the robot is in view.
    module = (image[..., 0] > 0.75) & (image[..., 1] > 0.45) & (image[..., 1] < 0.8) & (image[..., 2] < 0.35)
    assert module.sum() > 500


def test_a_failing_or_missing_dot_leaves_no_picture_and_says_why(tmp_path, monkeypatch):
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from agriq_drake.sim_command import write_diagram_picture

    builder = DiagramBuilder()
    builder.AddSystem(ConstantVectorSource([1.0]))
    diagram = builder.Build()
    tools = tmp_path / "bin"
    tools.mkdir()
    monkeypatch.setenv("PATH", str(tools))
    assert write_diagram_picture(diagram, tmp_path) == (
        None, "Graphviz's dot is not installed (Debian: apt-get install graphviz)")
    assert (tmp_path / "diagram.dot").read_text().startswith("digraph")
    # A dot that fails (for one, half installed: its plugins not configured yet) is reported in one line.
    fake = tools / "dot"
    fake.write_text("#!/bin/sh\necho 'Format: \"png\" not recognized. Use one of:' >&2\nexit 1\n")
    fake.chmod(0o755)
    assert write_diagram_picture(diagram, tmp_path) == (
        None, f"Graphviz's dot ({fake}) failed with exit 1: Format: \"png\" not recognized. Use one of:")
    assert not (tmp_path / "diagram.png").exists()
