"""How well the pitot gain and the heading offset can be known at all on a circling flight
in frozen turbulence: the oracle's part against the filter's error and its reported sigma.

On a circle flown again and again in the same air, the gusts' first harmonic along the circle
is indistinguishable from a pitot-gain and a heading error (:mod:`hw_sim.flight.turn_alias`).
For each flight: the oracle's ``(ds, dpsi)``, the least-squares fit of the simulator's true
wind after 30 s to ``W0 + ds a + dpsi (k x a)`` (:func:`~hw_sim.flight.turn_alias.
calibration_alias`), and the one-circle spread ``sqrt(Var ds)`` for the flight's radius and
the MIL-F-8785C Dryden intensity and scale length at its mean height
(:func:`~hw_sim.flight.turn_alias.one_circle_alias_std`); over the seeds, the oracle's RMS.

Then the filter's defaults (:func:`estimation.wind.estimate`, the flights and sensors of
``benchmarks/wind_accuracy.py``): the RMS of its final airspeed-scale error over the seeds,
the mean sigma it reports, their ratio, and the correlation of its error with the oracle's;
and the wind error the oracle's part implies, ``V sqrt(ds^2 + dpsi^2)`` (RMS over the seeds),
beside the filter's median horizontal wind error (smoothed, median over the seeds).

Usage: ``python benchmarks/wind_turn_alias.py [--seeds 9] [--w20 0 7.7 15.4] [--jobs 2]``
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from wind_accuracy import CONVERGED_S, LEVELS, SENSOR_SETS, plan

from estimation import wind
from hw_sim.flight import SimConfig, simulate
from hw_sim.flight.turn_alias import calibration_alias, one_circle_alias_std
from hw_sim.flight.wind import dryden_scales


def one(args: tuple[float, int]) -> dict[str, float]:
    """One flight: the oracle's ``ds, dpsi``, the filter's scale error and sigma, the circle."""
    w20, seed = args
    cfg = SENSOR_SETS["none"]
    sim = SimConfig(sensors=cfg)
    run = simulate(plan(w20), sim, seed=seed)
    t = np.arange(len(run.truth)) * sim.dt_s
    m = t > CONVERGED_S
    wind_ne = run.truth[["wind_n", "wind_e"]].to_numpy()[m]
    ds, dpsi = calibration_alias(wind_ne, run.truth[["vn", "ve"]].to_numpy()[m] - wind_ne)
    est = wind.estimate(run.log, smooth=True, aoa=True, gps_latency_s=cfg.gps_latency_s,
                        aoa_offset_rad=cfg.aoa_offset_rad)
    speed = float(np.median(run.truth["airspeed_m_s"].to_numpy()[m]))
    rate = np.abs(np.gradient(np.unwrap(run.truth["yaw"].to_numpy()), sim.dt_s))
    radius = speed / float(np.median(rate[m]))
    alt = float(np.mean(run.truth["alt_m"].to_numpy()[m]))
    sc = dryden_scales(alt, w20)
    floor1 = one_circle_alias_std(sc.sigma_u_m_s, sc.length_u_m, radius, speed)
    e = est.wind[m, :2] - run.truth[["wind_n", "wind_e"]].to_numpy()[m]
    return {"floor_m_s": speed * math.hypot(ds, dpsi),
            "med_m_s": float(np.median(np.hypot(e[:, 0], e[:, 1]))),
            "ds": ds, "dpsi_deg": math.degrees(dpsi),
            "err": float(est.airspeed_scale[-1] * cfg.pitot_scale - 1.0),
            "sigma": float(est.airspeed_scale_std[-1] * cfg.pitot_scale),
            "floor1": floor1, "radius": radius}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=9, help="flights per level (default 9)")
    p.add_argument("--w20", type=float, nargs="+", default=list(LEVELS),
                   help="Dryden W20 levels in m/s (default 0 7.7 15.4)")
    p.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    a = p.parse_args(argv)
    print(f"{a.seeds} seeds per level; scale figures in % of the airspeed")
    print("| turbulence | one-circle floor | oracle ds: RMS (max) | oracle dpsi RMS | filter "
          "scale error RMS | filter's sigma | error / sigma | corr(filter, oracle) | oracle wind "
          "error | filter's median wind error |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with ProcessPoolExecutor(a.jobs) as pool:
        for w20 in a.w20:
            res = list(pool.map(one, [(w20, s) for s in range(1, a.seeds + 1)]))
            ds = np.array([r["ds"] for r in res])
            dpsi = np.array([r["dpsi_deg"] for r in res])
            err = np.array([r["err"] for r in res])
            sig = np.array([r["sigma"] for r in res])
            rms = float(np.sqrt(np.mean(err ** 2)))
            floor = float(np.sqrt(np.mean([r["floor_m_s"] ** 2 for r in res])))
            med = float(np.median([r["med_m_s"] for r in res]))
            corr = float(np.corrcoef(err, ds)[0, 1]) if ds.std() > 0 else math.nan
            radius = np.mean([r["radius"] for r in res])
            print(f"| {LEVELS.get(w20, '')} (W20 {w20:g} m/s, R {radius:.0f} m) "
                  f"| {100 * np.mean([r['floor1'] for r in res]):.2f} "
                  f"| {100 * np.sqrt(np.mean(ds ** 2)):.2f} ({100 * np.abs(ds).max():.2f}) "
                  f"| {np.sqrt(np.mean(dpsi ** 2)):.2f} deg | {100 * rms:.2f} "
                  f"| {100 * sig.mean():.2f} | {rms / sig.mean():.1f} | {corr:.2f} "
                  f"| {floor:.2f} m/s | {med:.2f} m/s |", flush=True)


if __name__ == "__main__":
    main()
