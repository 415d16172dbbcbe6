"""Campaign throughput on Dask against the same flights run one by one (issue 22).

    python benchmarks/campaign_throughput.py [--flights 200] [--duration 600] [--dir DIR]
                                             [--rounds 4]

1. Generates the campaign (``hw_sim.campaign``: 3 aircraft, 120-400 m, one flight every 15 min
   of campaign time in a wind field with shear and veer), the flights simulated on the local
   Dask cluster; kept in ``--dir`` for a second run.
2. Starts one local cluster as ``campaign run`` does (one worker process per core, one
   thread each, :func:`benchctl.campaign.run.local_cluster`), and prints its start-up time.
3. In ``--rounds`` blocks of flights, interleaved so that a change of the machine's speed
   (this is a virtual machine: another guest on the host takes cycles, shown as the steal
   time) falls on both alike:
   - one by one: each flight's analysis (info, wind smoothed, aero; the campaign's own
     :func:`benchctl.campaign.analyse.analyse_flight`) in this process, one BLAS thread as
     in a worker: the single-core time ``S`` of the block;
   - the same block as a campaign (``run_campaign`` on that cluster): its wall time ``W``.
4. Efficiency ``S / (cores * W)`` per round and over all: the campaign's throughput over the
   cores' sum of single-core throughputs (goal 0.85); then a second campaign run of all the
   flights on the same folder (everything cached: the time of doing nothing), and each
   worker's resident memory over its flights.
5. The wind field against the generator's truth, per band of 100 m of height above ground:
   the RMSE of each phase's mean horizontal wind against the field at the phase's height;
   and each aircraft's pooled polar against the simulator's.
"""

from __future__ import annotations

import os

# the single-core reference runs as a Dask worker does: one BLAS / OpenMP thread (the workers'
# own setting, distributed's nanny pre-spawn-environ); set before numpy is imported
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchctl.campaign.analyse import analyse_flight  # noqa: E402
from benchctl.campaign.manifest import load_manifest  # noqa: E402
from benchctl.campaign.report import phase_truth, polar_table, truth_table  # noqa: E402
from benchctl.campaign.run import jobs_of, local_cluster, run_campaign  # noqa: E402
from hw_sim.campaign import campaign_flights, write_flight, write_manifest  # noqa: E402

GOAL = 0.85


def generate(root: Path, n: int, duration_s: float) -> Path:
    """The campaign in ``root`` (flights simulated on a local Dask cluster); its logs reused
    when its truth already lists ``n`` flights of ``duration_s`` (the generator is seeded),
    the manifest and truth written anew."""
    flights = campaign_flights(n, duration_s=duration_s)
    truth = root / "truth.json"
    if truth.is_file():
        t = json.loads(truth.read_text())
        if len(t["flights"]) == n and t["flights"][0]["duration_s"] == duration_s and all(
                (root / "logs" / f"{f.name}.csv").is_file() for f in flights):
            return write_manifest(root, flights)
    shutil.rmtree(root, ignore_errors=True)
    from dask.distributed import Client, LocalCluster

    (root / "logs").mkdir(parents=True)
    t0 = time.perf_counter()
    with LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.gather(client.map(write_flight, flights, folder=root / "logs"))
    print(f"generated {n} flights of {duration_s:g} s in {time.perf_counter() - t0:.0f} s")
    return write_manifest(root, flights)


def _steal_s() -> float:
    """CPU time the hypervisor gave to others, all cores, since boot (Linux /proc/stat's
    ``steal``; 0 where there is none)."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def _serial(jobs: list) -> float:
    t0 = time.perf_counter()
    for j in jobs:
        r = analyse_flight(j)
        assert r["status"] == "ok", r["reason"]
    return time.perf_counter() - t0


def _rounds(manifest, out: Path, rounds: int, address: str, cores: int) -> tuple[float, float]:
    """Each round: its block of flights one by one here, then the same block as a campaign on
    the cluster (into ``out``, whose cache keeps every block); the sums S and W."""
    jobs, flights = jobs_of(manifest), manifest.flights
    edges = np.linspace(0, len(jobs), rounds + 1).round().astype(int)
    s_sum = w_sum = 0.0
    print("round  flights  one by one S (s)  campaign W (s)  S/(cores W)  steal in S, W (%)")
    for i, (a, b) in enumerate(itertools.pairwise(edges)):
        st0 = _steal_s()
        s = _serial(jobs[a:b])
        st1 = _steal_s()
        res = run_campaign(dataclasses.replace(manifest, flights=flights[a:b]), out,
                           scheduler=address)
        st2 = _steal_s()
        assert res.computed == b - a and res.failed == 0, res
        s_sum, w_sum = s_sum + s, w_sum + res.seconds
        print(f"{i + 1:5d} {b - a:8d} {s:17.1f} {res.seconds:15.1f} "
              f"{s / (cores * res.seconds):12.3f} {100 * (st1 - st0) / (cores * s):8.1f} "
              f"{100 * (st2 - st1) / (cores * res.seconds):5.1f}")
    return s_sum, w_sum


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=200)
    ap.add_argument("--duration", type=float, default=600.0, help="seconds per flight")
    ap.add_argument("--dir", default="/tmp/benchctl-campaign", help="campaign folder")
    ap.add_argument("--rounds", type=int, default=4, help="blocks of flights, each run one by "
                    "one and then as a campaign, so that a change in the machine's speed "
                    "(another guest on the host) falls on both alike")
    args = ap.parse_args()
    root = Path(args.dir)
    manifest = load_manifest(generate(root, args.flights, args.duration))
    jobs = jobs_of(manifest)
    out = root / "out"
    shutil.rmtree(out, ignore_errors=True)
    cores = os.cpu_count() or 1
    t0 = time.perf_counter()
    with local_cluster(cores) as cluster:
        print(f"local cluster of {cores} workers (campaign run's own) started in "
              f"{time.perf_counter() - t0:.1f} s (once per campaign; not in W)")
        serial, wall = _rounds(manifest, out, args.rounds, cluster.scheduler_address, cores)
        eff = serial / (cores * wall)
        print(f"all: {len(jobs)} flights one by one in S = {serial:.1f} s "
              f"({serial / len(jobs):.2f} s per flight), as a campaign in W = {wall:.1f} s "
              f"({len(jobs) / wall * 60:.1f} flights/min against {len(jobs) / serial * 60:.1f} "
              f"per core one by one)")
        print(f"efficiency S / (cores W) = {eff:.3f} (goal {GOAL})")
        again = run_campaign(manifest, out, scheduler=cluster.scheduler_address)
    print(f"second run of all {len(jobs)}: {again.computed} computed, {again.cached} cached, "
          f"{again.seconds:.1f} s (hashing the logs, writing the tables)")
    flights = pd.read_parquet(out / "flights.parquet")
    print("each worker's resident memory (its own, after its flights in the order they "
          "finished): after the 5th, after the last, peak (MiB)")
    for pid, w in flights.groupby("worker_pid", sort=True):
        w = w.sort_values("finished_unix_s")
        rss = w["worker_rss_mib"].to_numpy(float)
        print(f"  worker {int(pid)}: {len(w)} flights, {rss[min(4, len(rss) - 1)]:.0f} -> "
              f"{rss[-1]:.0f} MiB, peak {w['worker_peak_rss_mib'].max():.0f} MiB")
    truth = json.loads((root / "truth.json").read_text())
    phases = pd.read_parquet(out / "phases.parquet")
    print("wind field against the truth, per band of height above ground (m): phases, "
          "flights, RMSE, max, typical 1 sigma (m/s)")
    for row in truth_table(phases, truth).rows:
        print(f"  {row[0]:>8} {row[1]:5d} {row[2]:4d} {row[3]:7.3f} {row[4]:7.3f} "
              f"{row[5]:7.3f}")
    e = phase_truth(phases, truth)["error_m_s"].dropna()
    print(f"all {len(e)} phases: RMSE {np.sqrt(np.mean(e**2)):.3f} m/s")
    print("polar per aircraft against the simulator's (pooled over its flights):")
    for row in polar_table(flights, truth).rows:
        print(f"  {row[0]} {row[1]:>14}: {row[3]:.5f} +- {row[4]:.5f} (truth {row[7]:.5f}: "
              f"{row[8]:+.2f} %, {row[9]:+.1f} SE; chi2/dof {row[5]:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
