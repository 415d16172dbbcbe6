"""The run store: every run's metadata, samples, events and steady points in one SQLite file.

- :mod:`~benchctl.store.write`: :class:`RunStore`, the queued writer (a writer thread commits
  every ``flush_interval_s``; a killed process loses at most that interval);
- :mod:`~benchctl.store.read`: the table layout (derived from :mod:`benchctl.samples`) and the
  readers, plus the JSON helpers every writer of JSON in benchctl uses;
- :mod:`~benchctl.store.damage`: a store SQLite cannot read, as one line (and its check).
"""

from benchctl.store.write import FINAL_STATUSES, RunStore

__all__ = ["FINAL_STATUSES", "RunStore"]
