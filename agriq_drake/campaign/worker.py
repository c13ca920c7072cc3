"""What every campaign worker process does first, on every worker that joins the cluster.

:class:`CampaignWorker` is a Dask ``WorkerPlugin`` (``Client.register_plugin``): Dask runs
its ``setup`` on each worker of the cluster and on each one that joins later, a worker
restarted by its nanny after a crash or a kill included. There it imports what a run needs,
before the first run's clock starts, and runs the kinematics on one thread: a worker is one
of one per core, and the kinematics' default of one thread per core would oversubscribe them.

A campaign worker grows with every run it does: pydrake 1.51.1 never frees a Python
``LeafSystem`` that declares a port or an event, so each run's Diagram stays in memory
(docs/campaigns.md gives the measured growth and what to do about it).
"""

import importlib

from distributed.diagnostics.plugin import WorkerPlugin

__all__ = ["CampaignWorker", "PLUGIN_NAME"]

PLUGIN_NAME = "agriq-campaign-worker"
# What a run imports (pydrake's systems, the stations, the controller), imported at set-up.
WARM_MODULES = ("agriq_drake.builders", "agriq_drake.campaign.run", "agriq_drake.runtime.simulate")


class CampaignWorker(WorkerPlugin):
    """Set-up of a campaign worker: the imports of a run, and one kinematics thread."""

    def setup(self, worker):
        from agriq_drake.kinematics import _core

        for module in WARM_MODULES:
            importlib.import_module(module)
        _core.set_threads(1)
