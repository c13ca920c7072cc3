"""``agriq campaign`` (agriq_drake/campaign): randomized rows on a Dask cluster, recorded run by run.

A campaign of four one-bunch rows runs once for the module on a two-worker
``LocalCluster``, with run 2 made to raise and the worker that runs run 1 killed the
first time: the campaign records run 2's error, runs run 1 again on a worker that lives,
and writes every record, the table, the summary and the pictures. Started again it runs
nothing finished; with one worker it gives the same records; interrupted, it keeps what it
finished. The cluster's processes talk over TCP on loopback, so every campaign here runs
inside a network namespace of its own (``unshare -n``, lo up).
"""

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers.commands import agriq_command, run_command
from hypothesis import given, settings
from hypothesis import strategies as st

from agriq_drake import cli
from agriq_drake.campaign.config import CampaignError, load_campaign
from agriq_drake.campaign.draws import draw_run, true_parameters
from agriq_drake.campaign.engine import CampaignFolder
from agriq_drake.campaign.pictures import PICTURES
from agriq_drake.campaign.run import FAIL_ENV, KILL_ENV, TIMING_KEYS
from agriq_drake.campaign.statistics import TABLE_COLUMNS, summarize, wilson_interval

PNG = b"\x89PNG\r\n\x1a\n"


def campaign_command(*args):
    """``agriq campaign ARGS`` in a network namespace of its own (a command line)."""
    return agriq_command("campaign", *args)


def run_campaign_command(*args, env=None):
    return run_command(campaign_command(*args), env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """The Smoke campaign (4 runs) through ``agriq campaign`` on 2 workers: (folder, its run, marker)."""
    folder = tmp_path_factory.mktemp("campaign") / "smoke"
    marker = tmp_path_factory.mktemp("kill") / "killed"
    done = run_campaign_command("--campaign_name", "Smoke", "--output", str(folder), "--workers", "2",
                                env={FAIL_ENV: "2", KILL_ENV: f"1:{marker}"})  # inherited by the cluster's workers
    return folder, done, marker


def _without_timing(record):
    return {key: value for key, value in record.items() if key not in TIMING_KEYS}


@pytest.mark.slow
def test_a_campaign_writes_a_record_per_run_the_table_the_summary_and_the_pictures(campaign):
    folder, done, _ = campaign
    records = CampaignFolder(folder).finished()
    assert sorted(records) == [0, 1, 2, 3], done.stderr
    assert done.returncode == 1, done.stderr  # run 2 did not finish, and said so
    assert "1 runs did not finish (recorded with their errors): runs [2]" in done.stderr
    for index in (0, 1, 3):
        record = records[index]
        assert record["status"] == "ok", record["error"]
        (target,) = record["targets"]
        assert target["outcome"] == "placed" and target["sample_in_container"] is True, target
        assert target["true_position_error_m"] < 0.01  # the mismatch (5 mm module distance) shows, a little
    with open(folder / "targets.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert [row["run"] for row in rows] == ["0", "1", "2", "3"] and list(rows[0]) == list(TABLE_COLUMNS)
    assert [row["sampled"] for row in rows] == ["True", "True", "False", "True"]
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["sampled"] == 3 and summary["bunches"] == 4 and summary["run_status"] == {"ok": 3, "error": 1}
    low, high = summary["sampled_rate_95"]
    assert low < 0.75 < high
    for name in PICTURES:
        assert (folder / name).read_bytes().startswith(PNG), name


@pytest.mark.slow
def test_a_run_that_raises_is_recorded_with_its_error_and_the_others_complete(campaign):
    folder, _, _ = campaign
    record = CampaignFolder(folder).finished()[2]
    assert record["status"] == "error" and record["targets"] == []
    assert record["error"].startswith(f"RuntimeError: run 2 made to fail ({FAIL_ENV})"), record["error"]
    assert record["draw"]["index"] == 2 and len(record["draw"]["bunches"]) == 1  # what it drew, kept


@pytest.mark.slow
def test_the_run_of_a_killed_worker_is_run_again_on_another(campaign):
    folder, _, marker = campaign
    assert marker.exists()  # the worker running run 1 died once
    assert CampaignFolder(folder).finished()[1]["status"] == "ok"


@pytest.mark.slow
def test_a_campaign_started_again_runs_nothing_finished_and_an_extended_one_only_what_is_new(campaign):
    folder, _, _ = campaign
    files = {path.name: path.stat().st_mtime_ns for path in (folder / "runs").iterdir()}
    again = run_campaign_command("--campaign_name", "Smoke", "--output", str(folder), "--workers", "1")
    assert again.returncode == 1, again.stderr  # run 2's error is a finished run: kept, not run again
    assert {path.name: path.stat().st_mtime_ns for path in (folder / "runs").iterdir()} == files
    assert "campaign: 4/4 runs done" in again.stderr
    extended = run_campaign_command("--campaign_name", "Smoke", "--campaign_text", "{runs: 5}", "--output",
                                    str(folder), "--workers", "1")  # the same campaign, one run more
    records = CampaignFolder(folder).finished()
    assert sorted(records) == [0, 1, 2, 3, 4] and records[4]["status"] == "ok", extended.stderr
    assert {name: (folder / "runs" / name).stat().st_mtime_ns for name in files} == files


@pytest.mark.slow
def test_one_worker_gives_the_same_records_as_two(campaign, tmp_path):
    folder, _, _ = campaign
    two = CampaignFolder(folder).finished()
    done = run_campaign_command("--campaign_name", "Smoke", "--campaign_text", "{runs: 2}", "--output",
                                str(tmp_path / "one"), "--workers", "1")
    assert done.returncode == 0, done.stderr
    one = CampaignFolder(tmp_path / "one").finished()
    for index in (0, 1):  # run 1 was run again after its worker died, in the two workers' campaign
        assert _without_timing(one[index]) == _without_timing(two[index]), index


def test_a_folder_of_another_campaign_is_refused_and_nothing_in_it_moves(tmp_path, capsys):
    (tmp_path / "campaign.yaml").write_text("runs: 4\nseed: 99\n")
    code = cli.main(["campaign", "--campaign_name", "Smoke", "--output", str(tmp_path)])
    assert code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith("agriq campaign: --output: expected an empty folder or one of this campaign, received")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campaign.yaml"]
    assert (tmp_path / "campaign.yaml").read_text() == "runs: 4\nseed: 99\n"


def test_a_record_cut_short_is_not_a_finished_run(tmp_path):
    folder = CampaignFolder(tmp_path)
    folder.runs.mkdir(parents=True)
    folder.record_path(0).write_text('{"version": 1, "run": 0, "sta')
    assert folder.finished() == {}


@pytest.mark.parametrize("text, field", [
    ("{row: {height: [1.0, 0.5]}}", "campaign.row.height: expected [low, high]"),
    ("{runs: 0}", "campaign.runs: expected an integer >= 1, received 0"),
    ("{mismatch: {module_distance: -0.1}}", "campaign.mismatch.module_distance: expected a finite standard"),
    ("{row: {bunches: [12, 12], along: [0.0, 1.0]}}", "campaign.row: expected room for 12 bunches"),
    ("{row: {heigth: [0.5, 0.9]}}", "heigth"),
])
def test_a_bad_campaign_is_one_line_naming_the_field_and_exit_2(text, field, capsys):
    with pytest.raises(CampaignError) as raised:
        load_campaign(campaign_name="Smoke", campaign_text=text)
    assert field in str(raised.value) and "\n" not in str(raised.value)
    assert cli.main(["campaign", "--campaign_name", "Smoke", "--campaign_text", text]) == 2
    assert field in capsys.readouterr().err


@pytest.mark.parametrize("text, said", [
    ("{scenario_text: '{station: !Hardware {}}'}", "campaign.scenario_text: expected a simulated station"),
    ("{scenario_text: '{station: !Dynamic {}}'}", "campaign.mismatch: expected no mismatch with the dynamic station"),
    ("{scenario_name: Nowhere}", "scenario_name: expected one of"),
])
def test_a_scenario_its_runs_cannot_start_from_is_refused_before_any_run(text, said, tmp_path, capsys):
    code = cli.main(["campaign", "--campaign_name", "Smoke", "--campaign_text", text, "--output", str(tmp_path / "c")])
    assert code == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and said in error[0], error
    assert not (tmp_path / "c").exists()  # nothing written, no cluster started


def test_the_wilson_interval_matches_its_published_values():
    # Newcombe (1998), Table I: 8/10 -> 0.490-0.943 (method 3, the score interval without correction).
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)


@settings(max_examples=60)
@given(seed=st.integers(0, 2**20), index=st.integers(0, 10_000))
def test_a_draw_is_its_seed_s_and_index_s_alone_and_keeps_its_ranges(seed, index):
    config = load_campaign(campaign_name="Field")
    config.seed = seed
    draw = draw_run(config, index)
    assert draw == draw_run(config, index)
    row = config.row
    assert row.bunches[0] <= len(draw.bunches) <= row.bunches[1]
    along = [b.position[1] for b in draw.bunches]
    assert along == sorted(along) and np.all(np.diff(along) >= row.min_spacing - 1e-12)
    for bunch in draw.bunches:
        x, y, z = bunch.position
        assert row.distance[0] <= x <= row.distance[1] and row.along[0] <= y <= row.along[1]
        assert row.height[0] <= z <= row.height[1]
        assert row.approach_yaw_deg[0] <= bunch.approach_yaw_deg <= row.approach_yaw_deg[1]
    assert config.perception_noise[0] <= draw.perception_noise <= config.perception_noise[1]
    assert set(draw.mismatch) == {"module_distance", "hinge_position", "mount_offset", "wheel_radius"}


def test_the_simulated_robot_carries_the_mismatch_and_the_nominal_one_is_untouched():
    from agriq_drake.kinematics.whole_body import AgriQKinematics
    from agriq_drake.params import load_robot_parameters

    nominal = load_robot_parameters()
    config = load_campaign(campaign_name="Field")
    draw = draw_run(config, 3)
    true = true_parameters(nominal, draw)
    assert true.base.module_distance == pytest.approx(nominal.base.module_distance + draw.mismatch["module_distance"])
    assert load_robot_parameters().base.module_distance == nominal.base.module_distance
    q = np.radians([0.0, 0.0, 90.0, 10.0, 5.0, 0.0, 180.0, 0.0, 90.0, 0.0, 180.0, 0.0])
    moved = AgriQKinematics(true).X_OE(q)[:3, 3] - AgriQKinematics(nominal).X_OE(q)[:3, 3]
    assert 1e-4 < np.linalg.norm(moved) < 0.1  # the end effector is elsewhere, by about the mismatch


def test_a_summary_counts_the_reasons_without_their_figures():
    records = {0: {"status": "ok", "draw": {"bunches": [{"name": "b", "position": [0.5, 0.0, 0.7],
                                                          "approach_yaw_deg": 0.0}], "perception_noise": 0.0},
                   "targets": [{"target": "b", "outcome": "not", "hand": "", "true_position_error_m": None,
                                "true_orientation_error_deg": None, "c_mod": 0.1, "s_m": 0.0, "gamma_deg": 0.0,
                                "bunch_time_s": 1.0, "reason": "infeasible: c_mod 0.100 < 0.25",
                                "phase_times_s": {}}]}}
    records[1] = json.loads(json.dumps(records[0]))
    records[1]["targets"][0]["reason"] = "infeasible: c_mod 0.120 < 0.25"
    summary = summarize(records)
    assert summary["not_sampled"] == {"not: infeasible: c_mod … < …": 2}
    assert summary["sampled"] == 0 and summary["sampled_rate_95"][0] == 0.0
    assert summary["c_mod"] == {"count": 0}  # a refused bunch has no placement, so no c_mod at one


@pytest.mark.slow
@pytest.mark.parametrize("stop", ["SIGINT", "SIGTERM"])
def test_an_interrupted_campaign_keeps_what_it_finished_and_the_same_command_runs_only_the_rest(stop, tmp_path):
    import signal

    folder = tmp_path / "campaign"
    arguments = ("--campaign_name", "Smoke", "--campaign_text", "{runs: 2}", "--workers", "1", "--output", str(folder))
    # unshare execs the shell, which execs agriq: the signal reaches agriq itself
    process = subprocess.Popen(campaign_command(*arguments), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in process.stderr:  # the progress line of the first finished run (stderr is not a terminal)
            if line.startswith("campaign: 1/2 runs done"):
                break
        process.send_signal(getattr(signal, stop))
        _, error = process.communicate(timeout=300)
    finally:
        process.kill()
    assert process.returncode == 130, error
    assert "Traceback" not in error and "agriq campaign: interrupted; the " in error, error
    kept = {path.name: path.stat().st_mtime_ns for path in (folder / "runs").glob("run_*.json")}
    assert len(kept) == 1, kept  # one worker: the second run was under way, and is not kept
    done = run_campaign_command(*arguments)
    assert done.returncode == 0, done.stderr
    records = CampaignFolder(folder).finished()
    assert sorted(records) == [0, 1] and all(r["status"] == "ok" for r in records.values())
    assert {name: (folder / "runs" / name).stat().st_mtime_ns for name in kept} == kept


def test_a_campaign_cut_short_on_a_longer_one_s_folder_counts_only_its_own_runs(tmp_path):
    from pydrake.common.yaml import yaml_dump_typed

    from agriq_drake.campaign.engine import run_campaign
    from agriq_drake.campaign.run import RECORD_VERSION

    longer = load_campaign(campaign_name="Smoke")
    folder = CampaignFolder(tmp_path)
    folder.claim(yaml_dump_typed(longer))
    for index in range(longer.runs):  # the longer campaign's four runs, finished
        folder.write({"version": RECORD_VERSION, "run": index, "status": "ok", "targets": []})
    records = run_campaign(load_campaign(campaign_name="Smoke", campaign_text="{runs: 2}"), tmp_path,
                           progress=False)  # runs 0 and 1 are there: nothing runs, no cluster starts
    assert sorted(records) == [0, 1]
    assert sorted(folder.finished()) == [0, 1, 2, 3]  # nothing of the longer campaign is lost


# A one-worker campaign client; the worker is killed and restarted by its nanny; each worker's
# kinematics threads, before and after, as one JSON line.
RESTARTED_WORKER = """
import json, os, signal, time
from agriq_drake.campaign.engine import campaign_client

def threads():
    from agriq_drake.kinematics import _core
    return [os.getpid(), _core._threads]

if __name__ == "__main__":
    client, cluster = campaign_client(1)
    before = list(client.run(threads).values())
    os.kill(before[0][0], signal.SIGKILL)
    while True:  # until the nanny's new process has registered (set up by the plugin by then)
        try:
            after = list(client.run(threads).values())
        except OSError:  # the killed worker, still listed
            after = []
        if after and after[0][0] != before[0][0]:
            break
        time.sleep(0.1)
    print(json.dumps([before, after]))
    client.close()
    cluster.close()
"""


@pytest.mark.slow
def test_a_worker_restarted_by_its_nanny_is_set_up_as_the_first_one_was(tmp_path):
    """The campaign's WorkerPlugin sets up every worker that joins, a restarted one too: its
    kinematics run on one thread (one per core would oversubscribe the cores)."""
    from helpers.commands import in_network_namespace

    script = tmp_path / "restarted_worker.py"
    script.write_text(RESTARTED_WORKER)
    done = run_command(in_network_namespace([sys.executable, str(script)]))
    assert done.returncode == 0, done.stderr[-2000:]
    (before,), (after,) = json.loads(done.stdout.strip().splitlines()[-1])
    assert before[0] != after[0]  # another process
    assert before[1] == after[1] == 1
