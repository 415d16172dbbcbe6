"""Campaign throughput on Dask against the same flights run one by one (issue 22).

    python benchmarks/campaign_throughput.py [--flights 200] [--duration 600] [--dir DIR]

1. Generates the campaign (``hw_sim.campaign``: 3 aircraft, 120-400 m, one flight every 15 min
   of campaign time in a wind field with shear and veer), the flights simulated on the local
   Dask cluster; kept in ``--dir`` for a second run.
2. One by one: every flight's analysis (info, wind smoothed, aero; the campaign's own
   :func:`benchctl.campaign.analyse.analyse_flight`) in this process, one after the other,
   with one BLAS thread as in a worker: the single-core time ``S`` (the sum).
3. The campaign: ``run_campaign`` on a fresh folder, a local cluster of one worker process per
   core: wall time ``W``; each worker's memory sampled after every flight (the scheduler's
   view of the worker process's RSS).
4. Efficiency ``S / (cores * W)``: the campaign's throughput over the cores' sum of
   single-core throughputs (goal 0.85); then a second campaign run on the same folder
   (everything cached: the time of doing nothing).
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
from benchctl.campaign.run import jobs_of, run_campaign  # noqa: E402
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=200)
    ap.add_argument("--duration", type=float, default=600.0, help="seconds per flight")
    ap.add_argument("--dir", default="/tmp/benchctl-campaign", help="campaign folder")
    ap.add_argument("--serial", type=int, help="run only this many flights one by one and "
                    "scale S by flights / serial (default: all)")
    args = ap.parse_args()
    root = Path(args.dir)
    manifest = load_manifest(generate(root, args.flights, args.duration))
    jobs = jobs_of(manifest)
    k = min(args.serial or len(jobs), len(jobs))
    t0 = time.perf_counter()
    for j in jobs[:k]:
        r = analyse_flight(j)
        assert r["status"] == "ok", r["reason"]
    serial = (time.perf_counter() - t0) * len(jobs) / k
    print(f"one by one: {k} flights in {serial * k / len(jobs):.1f} s "
          f"({serial / len(jobs):.2f} s per flight; S = {serial:.1f} s for {len(jobs)})")
    out = root / "out"
    shutil.rmtree(out, ignore_errors=True)
    res = run_campaign(manifest, out)
    cores = res.workers
    eff = serial / (cores * res.seconds)
    print(f"campaign: {len(jobs)} flights on {cores} workers in {res.seconds:.1f} s "
          f"({len(jobs) / res.seconds * 60:.1f} flights/min); one by one "
          f"{len(jobs) / serial * 60:.1f} flights/min per core")
    print(f"efficiency S / (cores W) = {eff:.3f} (goal {GOAL})")
    again = run_campaign(manifest, out)
    print(f"second run: {again.computed} computed, {again.cached} cached, {again.seconds:.1f} s")
    print(f"worker memory (the scheduler's view, after each flight): max "
          f"{res.max_worker_memory_mib:.0f} MiB")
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
    p = phase_truth(phases, truth).dropna(subset=["est_wind_n_m_s"])
    e = np.hypot(p["est_wind_n_m_s"] - p["wind_n_m_s"], p["est_wind_e_m_s"] - p["wind_e_m_s"])
    print(f"all {len(p)} phases: RMSE {np.sqrt(np.mean(e**2)):.3f} m/s")
    print("polar per aircraft against the simulator's (pooled over its flights):")
    for row in polar_table(flights, truth).rows:
        print(f"  {row[0]} {row[1]:>14}: {row[3]:.5f} +- {row[4]:.5f} (truth {row[7]:.5f}: "
              f"{row[8]:+.2f} %, {row[9]:+.1f} SE; chi2/dof {row[5]:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
