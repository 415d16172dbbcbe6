"""The campaign's result cache: one JSON file per flight result, named by the log's content
hash and the analysis options, so a re-run only does what changed and a killed campaign
loses only the flights in progress (each result is written whole, then renamed into place).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

from benchctl import __version__
from benchctl.campaign.analyse import Job

CHUNK = 1 << 20


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(CHUNK):
            h.update(chunk)
    return h.hexdigest()


def job_key(job: Job) -> str:
    """``<log hash>-<options hash>``: the log's content, and everything else the result
    depends on: the analyses, their options, the aircraft and propulsion files' contents, the
    flight's name and start time, and the software version."""
    opts = asdict(job)
    opts.pop("log")
    for k in ("aircraft_file", "propulsion_file"):
        if opts[k] is not None:
            opts[k] = file_sha256(opts[k])
    opts["version"] = __version__
    text = json.dumps(opts, sort_keys=True, default=str)
    return f"{file_sha256(job.log)[:20]}-{hashlib.sha256(text.encode()).hexdigest()[:12]}"


class Cache:
    """The results under ``folder`` (``<key>.json``)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def get(self, key: str) -> dict[str, Any] | None:
        """The cached result, or None (also for a file that a crash left unreadable)."""
        try:
            return json.loads((self.folder / f"{key}.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def put(self, key: str, result: dict[str, Any]) -> None:
        """Store ``result`` atomically (written to a temporary name, then renamed)."""
        dest = self.folder / f"{key}.json"
        tmp = dest.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(result, allow_nan=False, default=str), encoding="utf-8")
        os.replace(tmp, dest)
