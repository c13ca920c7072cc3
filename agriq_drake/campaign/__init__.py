"""Campaigns: many randomized rows of the task, run on Dask, summarized (``agriq campaign``).

- :mod:`~agriq_drake.campaign.config`: what a campaign draws (``diagrams/campaigns.yaml``);
- :mod:`~agriq_drake.campaign.draws`: one run's row, perception noise and robot, from its seed;
- :mod:`~agriq_drake.campaign.run`: one run, inside a worker, into one record;
- :mod:`~agriq_drake.campaign.engine`: the runs on a Dask cluster, into the campaign's folder;
- :mod:`~agriq_drake.campaign.statistics`, :mod:`~agriq_drake.campaign.pictures`: the figures.
"""
