"""Settling: fixed settle time against the automatic steady-state detector, on the simulator.

For each mode the same grid (tunnel 0 and 8 m/s x 6 pulses) is swept twice on the simulated
bench over the real transports. Reported per mode: seconds per steady point (wall time of the
sweep / points) and the mean settle time; the point-to-point scatter, i.e. the RMS of the
difference between the two repetitions of each point (thrust in N, rpm in %); and the error
against the simulator's truth averaged over each point's dwell window.

    python benchmarks/settling.py [--fixed-s 3.0] [--seed 3]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchctl.plan import SettleSpec
from hw_sim.bench import SimBench, SimConfig
from tests.sweep_bench import close_bench, open_bench, small_plan


def run_mode(settle: SettleSpec, seed: int, reps: int = 2) -> dict[str, float]:
    plan = small_plan(airspeeds_m_s=(0.0, 8.0), pulses_us=(1200, 1320, 1440, 1560, 1680, 1800),
                      settle=settle, dwell_s=1.0, slew_us_per_s=500.0)
    with tempfile.TemporaryDirectory() as d, SimBench(SimConfig(seed=seed)) as sim:
        bench = open_bench(sim, str(Path(d) / "runs.db"))
        try:
            results, walls = [], []
            for _ in range(reps):
                t0 = time.monotonic()
                res = bench.sweep(plan)
                walls.append(time.monotonic() - t0)
                assert res.status == "completed", res.trip
                results.append(res)
            truth = sim.truth()
        finally:
            close_bench(bench)
    a, b = ([p["thrust_n"] for p in r.points] for r in results[:2])
    ra, rb = ([p["rpm"] for p in r.points] for r in results[:2])
    err = []
    for r in results:
        for p in r.points:
            tr = truth.loc[p["t_start"]:p["t_end"], "thrust_n"].mean()
            err.append(p["thrust_n"] - tr)
    n = sum(len(r.points) for r in results)
    return {
        "s_per_point": sum(walls) / n,
        "settle_s": float(np.mean([s for r in results for s in r.settle_s])),
        "scatter_thrust_n": float(np.sqrt(np.mean((np.array(a) - np.array(b)) ** 2))),
        "scatter_rpm_pct": float(100 * np.sqrt(np.mean(((np.array(ra) - np.array(rb))
                                                        / np.array(rb)) ** 2))),
        "truth_rms_thrust_n": float(np.sqrt(np.mean(np.square(err)))),
        "not_steady": sum(not p["steady"] for r in results for p in r.points),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fixed-s", type=float, default=3.0, help="fixed settle time (3 s)")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    base = small_plan().settle
    modes = {
        f"fixed {args.fixed_s:g} s": replace(base, mode="fixed", fixed_s=args.fixed_s),
        "auto (>= 0.3 s, window 0.5 s)": SettleSpec(mode="auto", fixed_s=0.3, max_s=5.0,
                                                    window_s=0.5, rpm_tol=0.003,
                                                    thrust_tol_n=0.03),
    }
    rows = {name: run_mode(spec, args.seed) for name, spec in modes.items()}
    print(f"{'settling':32s} {'s/point':>8s} {'settle s':>9s} {'scatter T N':>12s} "
          f"{'scatter rpm %':>14s} {'vs truth T N':>13s} {'not steady':>11s}")
    for name, r in rows.items():
        print(f"{name:32s} {r['s_per_point']:8.2f} {r['settle_s']:9.2f} "
              f"{r['scatter_thrust_n']:12.4f} {r['scatter_rpm_pct']:14.3f} "
              f"{r['truth_rms_thrust_n']:13.4f} {r['not_steady']:11d}")
    fixed, auto = rows.values()
    print(f"auto / fixed: time per point x{auto['s_per_point'] / fixed['s_per_point']:.2f}, "
          f"thrust scatter x{auto['scatter_thrust_n'] / max(fixed['scatter_thrust_n'], 1e-9):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
