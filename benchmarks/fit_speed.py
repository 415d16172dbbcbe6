"""Fitting 10,000 steady points with uncertainties: time of benchctl's propulsion fit.

Synthetic points from the simulator's APC 10x7 polynomials at 3000-9000 rpm with 0.5 %
noise go through ``models.propulsion.coefficients`` and
``estimation.propulsion.fit_propulsion`` (CT, CP and eta_total with the rpm term, BIC degree
choice, statsmodels standard errors). Reference:
``numpy.polyfit`` of CT and CP on J alone (no uncertainties), timed side by side.

    python benchmarks/fit_speed.py [--points 10000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from estimation.propulsion import fit_propulsion
from models.propeller import APCE_10X7
from models.propulsion import coefficients


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    n_pts, d, rho = args.points, 0.254, 1.2
    j = rng.uniform(0.1, 0.7, n_pts)
    rpm = rng.uniform(3000, 9000, n_pts)
    n = rpm / 60
    noise = 1 + 0.005 * rng.standard_normal((2, n_pts))
    thrust = APCE_10X7.ct_of(j) * rho * n**2 * d**4 * noise[0]
    torque = APCE_10X7.cp_of(j) * rho * n**2 * d**5 / (2 * np.pi) * noise[1]
    volt = np.full(n_pts, 16.0)
    power = torque * 2 * np.pi * n / 0.8
    times, ref = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        table = coefficients(j * n * d, rho, rpm, thrust, torque, d, volt, power / volt)
        model = fit_propulsion(table, d, table.rpm)
        times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        np.polyfit(table.j, table.ct, 3)
        np.polyfit(table.j, table.cp, 3)
        ref.append(time.perf_counter() - t0)
    best, best_ref = min(times), min(ref)
    print(f"{n_pts} points: coefficients + CT, CP, eta_total fits with rpm term and standard "
          f"errors: {best * 1e3:.0f} ms (best of {args.repeat}); numpy.polyfit CT, CP without "
          f"uncertainties: {best_ref * 1e3:.1f} ms; ratio {best / best_ref:.0f}x")
    print(f"CT RMSE {model.ct_fit.rmse:.5f} (noise 0.5 %), degree {model.ct_fit.degree}")
    return 0 if best < 1.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
