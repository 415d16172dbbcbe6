"""Running a campaign on Dask: each flight not in the cache is one task
(:func:`benchctl.campaign.analyse.analyse_flight`) on a ``dask.distributed`` cluster, a local
one (one worker process per core, one thread each) by default or an existing scheduler; its
result is cached as it arrives, and the tables are written from the cache at the end.

Outputs in the campaign folder: ``flights.parquet`` (one row per flight, failed ones with
their reason), ``phases.parquet`` (one row per glide, cruise leg and turn), ``flights/`` (each
flight's result as JSON), ``summary.json`` (counts, time, the cluster), ``cache/``.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from benchctl.campaign.analyse import Job, analyse_flight
from benchctl.campaign.cache import Cache, job_key
from benchctl.campaign.manifest import Manifest
from benchctl.errors import BenchctlError


@dataclass(frozen=True)
class CampaignResult:
    """What a run did: flights computed now, taken from the cache, failed (of either), the
    wall time and the cluster's workers."""

    computed: int
    cached: int
    failed: int
    seconds: float
    workers: int
    folder: Path
    max_worker_memory_mib: float = 0.0


def jobs_of(manifest: Manifest) -> list[Job]:
    """One job per flight, named by its log's file name (made unique with its index)."""
    names: dict[str, int] = {}
    out = []
    for f in manifest.flights:
        base = f.log.stem
        k = names.get(base, 0)
        names[base] = k + 1
        plane = manifest.aircraft.get(f.aircraft) if f.aircraft else None
        out.append(Job(base if k == 0 else f"{base}-{k}", str(f.log), manifest.analyses,
                       f.aircraft, None if plane is None else str(plane.aircraft),
                       None if plane is None or plane.propulsion is None
                       else str(plane.propulsion), f.start_s, manifest.smooth,
                       dict(manifest.wind_options)))
    return out


#: Dask settings of the local cluster's workers:
#:
#: - no statistical profiler (it sampled the analysis thread every 10 ms and made each flight
#:   about 17 % slower, 5.48 -> 4.56 s on 12 ten-minute flights);
#: - the nanny's environment without distributed's default ``MALLOC_TRIM_THRESHOLD_=65536``:
#:   setting any glibc malloc threshold turns off glibc's dynamic mmap threshold (mallopt(3)),
#:   so every array over 128 KiB (a 10-minute log's column is 470 KiB) is mapped and unmapped
#:   afresh, page faults and zeroing included. In two plain processes, that variable alone
#:   made a flight 24 % slower (3.49 -> 4.31 s, 16 flights). The worker's memory stays
#:   bounded without it: glibc reuses the freed blocks for the next flight (the RSS after
#:   each flight is in the flights table, ``worker_rss_mib``).
#: - one BLAS / OpenMP thread per worker process (distributed's own default, kept).
LOCAL_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ": {
        "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1},
}


def _client(scheduler: str | None, workers: int | None) -> Any:
    from dask.distributed import Client

    if scheduler:
        try:
            return Client(scheduler, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise BenchctlError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    return Client(local_cluster(workers))


def local_cluster(workers: int | None = None) -> Any:
    """The local cluster ``campaign run`` starts: ``workers`` processes (default one per
    core) of one thread each, spawned with :data:`LOCAL_CONFIG`."""
    import dask
    from dask.distributed import LocalCluster

    n = workers or os.cpu_count() or 1
    with dask.config.set(LOCAL_CONFIG):  # the workers are spawned with this config
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                            dashboard_address=None, memory_limit="auto")


def _worker_memory_mib(client: Any) -> float:
    """The largest worker process memory (RSS) the scheduler knows of, MiB."""
    workers = client.scheduler_info()["workers"].values()
    return max((w.get("metrics", {}).get("memory", 0) for w in workers), default=0) / 2**20


def _warm(analyses: tuple[str, ...]) -> None:
    """Import the analyses on a worker, so each worker loads the numba kernels (cached on
    disk: compiled once) before its first flight."""
    import estimation.phases

    if "wind" in analyses:
        import estimation.wind
    if "aero" in analyses:
        import estimation.aero  # noqa: F401


def run_campaign(manifest: Manifest, folder: str | Path, *, scheduler: str | None = None,
                 workers: int | None = None,
                 progress: Callable[[int, int, int, int], None] | None = None
                 ) -> CampaignResult:
    """Analyse every flight of ``manifest`` not already in ``folder``'s cache, then write the
    tables; ``progress(done, failed, total, cached)`` after each flight."""
    t0 = time.perf_counter()
    out = Path(folder)
    cache = Cache(out / "cache")
    jobs = jobs_of(manifest)
    keys = [job_key(j) for j in jobs]
    results = {k: r for k in keys if (r := cache.get(k)) is not None}  # each file read once
    todo = [(j, k) for j, k in zip(jobs, keys, strict=True) if k not in results]
    cached = len(jobs) - len(todo)
    failed = sum(1 for r in results.values() if r["status"] == "failed")
    done = cached
    n_workers, mem = 0, 0.0
    if progress:
        progress(done, failed, len(jobs), cached)
    if todo:
        from dask.distributed import as_completed

        with _client(scheduler, workers) as client:
            n_workers = len(client.scheduler_info()["workers"])
            client.run(_warm, manifest.analyses)
            futures = {client.submit(analyse_flight, j, key=f"flight-{k}", pure=False): k
                       for j, k in todo}
            for fut in as_completed(futures):
                result = fut.result()
                cache.put(futures[fut], result)
                results[futures[fut]] = result
                done += 1
                failed += result["status"] == "failed"
                fut.release()
                mem = max(mem, _worker_memory_mib(client))
                if progress:
                    progress(done, failed, len(jobs), cached)
    write_tables(out, jobs, keys, results)
    res = CampaignResult(len(todo), cached, failed, time.perf_counter() - t0, n_workers, out,
                         mem)
    (out / "summary.json").write_text(json.dumps({
        "name": manifest.name, "flights": len(jobs), "computed": res.computed,
        "cached": res.cached, "failed": res.failed, "seconds": res.seconds,
        "workers": res.workers, "max_worker_memory_mib": mem,
        "analyses": list(manifest.analyses),
        "scheduler": scheduler or "local"}, indent=1), encoding="utf-8")
    return res


def write_tables(out: Path, jobs: list[Job], keys: list[str],
                 results: dict[str, dict[str, Any]]) -> None:
    """``flights.parquet``, ``phases.parquet`` and ``flights/<name>.json`` from the results
    (cached or computed now), by cache key."""
    (out / "flights").mkdir(parents=True, exist_ok=True)
    flights, phases = [], []
    for job, key in zip(jobs, keys, strict=True):
        r = results[key]
        flights.append({**r["flight"], "status": r["status"], "reason": r["reason"],
                        "seconds": r["seconds"], "cache_key": key})
        phases += r["phases"]
        (out / "flights" / f"{job.flight}.json").write_text(json.dumps(r, indent=1),
                                                           encoding="utf-8")
    pd.DataFrame(flights).to_parquet(out / "flights.parquet", index=False)
    pd.DataFrame(phases, columns=None if phases else ["flight"]).to_parquet(
        out / "phases.parquet", index=False)
