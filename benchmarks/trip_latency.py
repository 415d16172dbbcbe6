"""Trip to idle: how long from the moment a limit trips to the board acting on idle.

A current limit (hold 0) is set below what a throttle step draws; each sweep trips, and the
latency is measured on the simulator's clock: the time the simulated DAQ board received the
idle command minus the trip time (the aligned time of the sample that tripped). The
requirement is 50 ms at most.

    python benchmarks/trip_latency.py [--trips 20]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchctl.plan import Limit, Limits
from hw_sim.bench import SimBench, SimConfig
from tests.sweep_bench import close_bench, open_bench, small_plan


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trips", type=int, default=20)
    args = ap.parse_args()
    lat = []
    plan = small_plan(pulses_us=(1500,), limits=Limits((Limit("current_a", None, 5.0, 0.0),)))
    with tempfile.TemporaryDirectory() as d, SimBench(SimConfig(seed=9)) as sim:
        bench = open_bench(sim, str(Path(d) / "runs.db"))
        try:
            for _ in range(args.trips):
                sim.daq.idle_commanded_t = None
                res = bench.sweep(plan)
                assert res.status == "tripped" and res.trip.quantity == "current_a", res.trip
                lat.append(bench.idle_latency_s(res))
                time.sleep(2.0)  # let the rotor stop
        finally:
            close_bench(bench)
    ms = np.array(lat) * 1e3
    print(f"trip -> idle at the board, {len(ms)} trips: median {np.median(ms):.1f} ms, "
          f"p90 {np.percentile(ms, 90):.1f} ms, max {ms.max():.1f} ms (requirement: 50 ms)")
    return 0 if ms.max() <= 50 else 1


if __name__ == "__main__":
    raise SystemExit(main())
