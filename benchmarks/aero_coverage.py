"""2-sigma coverage of the aerodynamic identification over simulated flights.

Each seed: a flight of :mod:`hw_sim.flight` (eight glides at 9.5-19 m/s and four cruise legs
at throttle 0.55-0.8, on alternating headings; 420 s) with that seed's turbulence and sensor
noise, and a propulsion model of the same drive fitted to that seed's bench steady points
(:func:`hw_sim.steady_points.steady_points`, the flight powertrain's propeller, motor, ESC and
battery on the bench); then :func:`estimation.aero.identify`. Printed per parameter and
method: the fraction of seeds whose estimate lies within 2 reported standard errors of the
simulator's polar (:data:`models.aero.FIELD_STUDY_POLAR`), the mean and spread of
``z = (estimate - truth) / std`` (about 0 and 1 for honest error bars), and the mean
relative error.

Conditions: ``calm`` (still air), ``wind`` (3 m/s constant wind, given to the
identification), ``turbulence`` (3 m/s wind and light MIL-F-8785C turbulence, W20 = 15 kt,
with the simulator's wind time series given to method 3 as a stand-in for the wind
estimator), ``turbulence-constant`` (the same flights with only the constant wind given).

    python benchmarks/aero_coverage.py [--seeds 20] [--condition calm]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from estimation.aero import identify
from estimation.propulsion import fit_propulsion
from hw_sim.bench import SimConfig as BenchSimConfig
from hw_sim.flight import Phase, Plan, SimConfig, WindSpec, aircraft_data, simulate
from hw_sim.flight.wind import W20_BY_NAME_M_S
from hw_sim.physics import BenchConfig
from hw_sim.steady_points import steady_points
from models.propulsion import PropulsionModel, coefficients
from models.supply import Supply

GLIDE_SPEEDS = (9.5, 10.5, 11.5, 12.5, 14.0, 15.5, 17.0, 19.0)
CRUISE_THROTTLES = (0.55, 0.62, 0.7, 0.8)
BENCH_AIRSPEEDS = [0.0, 4.0, 8.0, 12.0, 16.0, 20.0, 24.0]
BENCH_PULSES = [1300, 1400, 1500, 1600, 1700, 1800, 1900]
WIND_N, WIND_E = 1.8, 2.4  # 3 m/s
CONDITIONS = ("calm", "wind", "turbulence", "turbulence-constant")


def plan(condition: str) -> Plan:
    """Glides and cruise legs of 35 s on alternating headings, from 900 m."""
    phases = [Phase("glide", 35.0, f"glide {v:g}", airspeed_m_s=v,
                    heading_deg=0.0 if i % 2 else 180.0) for i, v in enumerate(GLIDE_SPEEDS)]
    phases += [Phase("cruise", 35.0, f"cruise {t:g}", throttle=t,
                     heading_deg=0.0 if i % 2 else 180.0)
               for i, t in enumerate(CRUISE_THROTTLES)]
    wind = WindSpec() if condition == "calm" else WindSpec(
        north_m_s=WIND_N, east_m_s=WIND_E,
        turbulence_w20_m_s=W20_BY_NAME_M_S["light"] if condition.startswith("turb") else 0.0)
    return Plan(phases=tuple(phases), wind=wind, start_altitude_agl_m=900.0,
                start_airspeed_m_s=11.0, name=f"aero coverage, {condition}")


def propulsion_model(config: SimConfig, seed: int) -> PropulsionModel:
    """A bench model of the flight drive (its propeller, motor and ESC on a supply at the
    battery's nearly full voltage), from noisy steady points."""
    pt = config.powertrain
    bench = BenchSimConfig(bench=BenchConfig(
        propeller=pt.propeller, motor=pt.motor, esc=pt.esc,
        supply=Supply(pt.battery.open_circuit_v(0.1 * pt.battery.capacity_ah),
                      pt.battery.internal_resistance_ohm)))
    p, _ = steady_points(BENCH_AIRSPEEDS, BENCH_PULSES, config=bench, seed=seed)
    d = pt.propeller.diameter_m
    tab = coefficients(p.airspeed_m_s, p.rho_kg_m3, p.rpm, p.thrust_n, p.torque_nm, d,
                       p.voltage_v, p.current_a)
    return fit_propulsion(tab, d, tab.rpm)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--condition", choices=CONDITIONS, default="calm")
    args = ap.parse_args()
    cfg = SimConfig()
    truth = cfg.airframe.polar
    true = {"cl0": truth.cl0, "cla_per_rad": truth.cla_per_rad, "cd0": truth.cd0, "k": truth.k}
    fl = plan(args.condition)
    z: dict[str, list[float]] = {}
    rel: dict[str, list[float]] = {}
    t0 = time.perf_counter()
    for seed in range(args.seeds):
        run = simulate(fl, cfg, seed=seed)
        if args.condition == "calm":
            wind = None
        elif args.condition == "turbulence":
            wind = run.truth[["wind_n", "wind_e", "wind_d"]]
        else:
            wind = (WIND_N, WIND_E)
        res = identify(run.log, aircraft_data(cfg), propulsion_model(cfg, 1000 + seed),
                       wind=wind).to_dict()
        fits = {"lift": res["lift"], **res["methods"]}
        for name, f in fits.items():
            for p in (("cl0", "cla_per_rad") if name == "lift" else ("cd0", "k")):
                if not f["available"]:
                    continue
                key = f"{name} {p}"
                z.setdefault(key, []).append((f[p] - true[p]) / f[f"{p}_std"])
                rel.setdefault(key, []).append(f[p] / true[p] - 1.0)
    elapsed = time.perf_counter() - t0
    print(f"condition {args.condition}, {args.seeds} seeds, {elapsed:.0f} s "
          f"({elapsed / args.seeds:.1f} s per flight and identification)")
    print("| fit parameter | 2-sigma coverage | mean z | sd z | mean error | max abs error |")
    print("|---|---|---|---|---|---|")
    for key, v in z.items():
        a, r = np.array(v), np.array(rel[key])
        print(f"| {key} | {np.mean(np.abs(a) < 2):.2f} ({len(a)}) | {a.mean():+.2f} | "
              f"{a.std():.2f} | {100 * r.mean():+.2f} % | {100 * np.abs(r).max():.2f} % |")


if __name__ == "__main__":
    main()
