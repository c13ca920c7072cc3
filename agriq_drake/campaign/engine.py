"""A campaign's runs on Dask (``dask.distributed``), written into its folder as they finish.

:func:`run_campaign` submits each run not yet in the folder as one task
(:func:`agriq_drake.campaign.run.run_one`) to a ``distributed.Client``: a ``LocalCluster``
of one single-threaded worker process per core by default, or the running cluster at a
scheduler's address (``tcp://HOST:PORT``). What Dask gives, and what is on top of it:

- a worker that dies (killed, out of memory, its machine gone) loses no run: the scheduler
  runs its tasks again on another worker (Dask's ``allowed-failures``); a run that kills
  every worker it meets is recorded as failed with Dask's ``KilledWorker``; a lost scheduler
  ends the campaign, the runs it did not finish unrecorded;
- a run that raises, or outlasts ``run_timeout``, is recorded as such by the run itself,
  and the campaign goes on;
- each finished run is written at once (``runs/run_NNNNNN.json``, written to a temporary
  name and renamed, so a file there is whole), so an interrupted campaign loses nothing
  finished, and a campaign started again on its folder runs only what is missing (a run
  recorded as failed is finished too: delete its file to run it again);
- every worker, one that joins or is restarted later too, is set up by the campaign's
  ``WorkerPlugin`` (:mod:`agriq_drake.campaign.worker`) before its first run;
- a run's record depends on the campaign's seed and the run's index only (the draw is
  seeded with both, the planner runs inline), so the records are the same whatever the
  number of workers, their order or the machines.
"""

import json
import logging
import math
import os
import sys
import time
from pathlib import Path

__all__ = ["run_campaign", "campaign_client", "default_workers", "CampaignFolder", "FolderError", "Progress"]

CONFIG_FILE = "campaign.yaml"
RUNS_FOLDER = "runs"


class FolderError(ValueError):
    """A campaign folder that holds another campaign (its configuration differs)."""


class CampaignFolder:
    """A campaign's folder: its configuration (``campaign.yaml``), one JSON record per
    finished run (``runs/``), and what is made from them (the table, the summary, the pictures)."""

    def __init__(self, path):
        self.path = Path(path)
        self.runs = self.path / RUNS_FOLDER

    def claim(self, config_text):
        """Make the folder this campaign's (or check that it is): FolderError if it holds another's.
        A campaign that differs only in its number of runs is the same one, extended or cut short
        (run k draws the same whatever the number of runs); the folder's ``campaign.yaml`` then
        says the new number."""
        config = self.path / CONFIG_FILE
        if config.is_file():
            if _without_runs(config.read_text()) != _without_runs(config_text):
                raise FolderError(f"--output: expected an empty folder or one of this campaign, received {self.path}, "
                                  f"whose {CONFIG_FILE} is another campaign's (a new folder, or the same settings)")
        elif self.path.exists() and any(self.path.iterdir()):
            raise FolderError(f"--output: expected an empty folder or one of this campaign, received {self.path}, "
                              f"which holds other files and no {CONFIG_FILE}")
        self.runs.mkdir(parents=True, exist_ok=True)
        if not config.is_file() or config.read_text() != config_text:
            _write_atomically(config, config_text)

    def record_path(self, index):
        return self.runs / f"run_{index:06d}.json"

    def finished(self):
        """{index: record} of every run written (a file that does not parse is not finished)."""
        from agriq_drake.campaign.run import RECORD_VERSION

        records = {}
        for path in sorted(self.runs.glob("run_*.json")) if self.runs.is_dir() else []:
            try:
                record = json.loads(path.read_text())
            except (OSError, ValueError):
                continue
            if isinstance(record, dict) and record.get("version") == RECORD_VERSION and "run" in record:
                records[int(record["run"])] = record
        return records

    def write(self, record):
        _write_atomically(self.record_path(int(record["run"])), json.dumps(record, indent=1))


def _without_runs(config_text):
    """A campaign's settings but its number of runs (plain data)."""
    from pydrake.common.yaml import yaml_load

    settings = dict(yaml_load(data=config_text) or {})
    settings.pop("runs", None)
    return settings


def _write_atomically(path, text):
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


class Progress:
    """The progress line: runs done, failing and remaining, and the time left at the pace so far.
    On a terminal it is rewritten in place; otherwise a line is printed at most every ``every`` s
    and at the end."""

    def __init__(self, total, done, *, stream=None, every=10.0):
        self._stream = stream if stream is not None else sys.stderr
        self._tty = hasattr(self._stream, "isatty") and self._stream.isatty()
        self._total, self._already, self._done, self._failing = total, done, done, 0
        self._started, self._last, self._every = time.monotonic(), -math.inf, every

    def update(self, record):
        self._done += 1
        self._failing += record.get("status") != "ok"
        self.show()

    def show(self, final=False):
        now = time.monotonic()
        if not (self._tty or final or now - self._last >= self._every):
            return
        self._last = now
        new = self._done - self._already
        left = self._total - self._done
        if new > 0 and left > 0:
            eta = (now - self._started) / new * left
            eta = f", about {_duration(eta)} left"
        else:
            eta = ""
        line = f"campaign: {self._done}/{self._total} runs done, {self._failing} failing, {left} remaining{eta}"
        if self._tty:
            self._stream.write("\r" + line.ljust(100) + ("\n" if final else ""))
        else:
            self._stream.write(line + "\n")
        self._stream.flush()


def _duration(seconds):
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


def default_workers():
    """One worker per core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def run_campaign(config, folder, *, workers=None, scheduler=None, progress=None, only=None):
    """Run every run of ``config`` (a CampaignConfig) not yet finished in ``folder``; the
    records of its runs (indices below ``config.runs``: a folder may hold more, of the same
    campaign run longer), by index.

    ``workers``: the LocalCluster's worker processes (one per core by default); ``scheduler``:
    the address of a running Dask scheduler instead (``workers`` is then the cluster's).
    ``progress``: a stream for the progress line (None: stderr; False: none). ``only``: the
    indices to run (all by default), for a partial campaign.
    """
    from pydrake.common.yaml import yaml_dump_typed

    from agriq_drake.campaign.run import run_one

    text = yaml_dump_typed(config)
    campaign = CampaignFolder(folder)
    campaign.claim(text)
    records = {index: record for index, record in campaign.finished().items() if index < config.runs}
    wanted = range(config.runs) if only is None else only
    todo = [index for index in wanted if index not in records]
    shown = Progress(len(wanted), len(wanted) - len(todo), stream=progress or None) if progress is not False else None
    if not todo:  # nothing to run: no cluster either
        if shown is not None:
            shown.show(final=True)
        return records
    client, cluster = campaign_client(workers, scheduler)
    try:
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        # pure=False: a run is never taken from another campaign's cache; the key names it.
        futures = {client.submit(run_one, text, index, key=f"agriq-run-{config.seed}-{index}-{os.getpid()}",
                                 pure=False): index for index in todo}
        for future in as_completed(futures):
            index = futures[future]
            try:
                record = future.result()
            except KilledWorker as error:  # every worker it ran on died: the run's own doing, recorded
                record = _lost(text, index, error)
            # Anything else (the scheduler gone, the connection lost) ends the campaign here, with
            # nothing recorded for the runs it did not finish: started again, it runs them.
            campaign.write(record)
            records[index] = record
            future.release()  # written: its worker need not hold it any longer
            if shown is not None:
                shown.update(record)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        if shown is not None:
            shown.show(final=True)
    return records


def _lost(text, index, error):
    """The record of a run whose task never returned (Dask's error: every worker it ran on died)."""
    from pydrake.common.yaml import yaml_load_typed

    from agriq_drake.campaign.config import CampaignConfig
    from agriq_drake.campaign.draws import draw_run
    from agriq_drake.campaign.run import RECORD_VERSION

    draw = draw_run(yaml_load_typed(schema=CampaignConfig, data=text), index)
    return {"version": RECORD_VERSION, "run": index, "draw": draw.as_dict(), "status": "error",
            "error": f"{type(error).__name__}: {error} (the task never returned)", "simulated_time_s": None,
            "finished": False, "targets": [], "worker": "", "wall_time_s": None}


def campaign_client(workers=None, scheduler=None, *, warm=True):
    """(a distributed.Client, the LocalCluster it made or None): on the running cluster at
    ``scheduler``, else on a LocalCluster of ``workers`` single-threaded worker processes (one
    per core by default). ``warm``: every worker, one that joins or is restarted later too, is
    set up by :class:`~agriq_drake.campaign.worker.CampaignWorker` (the imports of a run, one
    kinematics thread) before its first run."""
    from distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        # One single-threaded worker process per core: each run is Python and Drake, which hold the
        # GIL; the scheduler's HTTP server on a free port (its default, 8787, may be taken by another
        # cluster; bokeh, for a dashboard there, is not a dependency); quiet logs.
        cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
    if warm:
        from agriq_drake.campaign.worker import PLUGIN_NAME, CampaignWorker

        client.register_plugin(CampaignWorker(), name=PLUGIN_NAME)
    return client, cluster
