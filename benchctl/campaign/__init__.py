"""Campaigns: many flight logs analysed in parallel on Dask, resumable (issue 22).

Modules: :mod:`~benchctl.campaign.manifest` (the campaign as data), :mod:`~benchctl.campaign.
analyse` (one flight, on a worker), :mod:`~benchctl.campaign.cache` (results by content
hash), :mod:`~benchctl.campaign.run` (the Dask run and the tables).
"""
