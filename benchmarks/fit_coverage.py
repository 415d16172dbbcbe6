"""2-sigma coverage of the propulsion and motor fits over repeated simulator seeds.

Each seed: the steady points of a 6 airspeed x 8 throttle grid from
:func:`hw_sim.steady_points.steady_points` (the simulator's physics, the DAQ board's noise
averaged over a 0.5 s dwell), fitted with :func:`estimation.propulsion.fit_propulsion` (rpm
term) and :func:`estimation.propulsion.fit_motor`. Printed: the fraction of seeds whose estimate
lies within 2 reported standard errors of the simulator's value, and the mean and spread of
z = (estimate - truth) / se (1 and 0 for honest error bars).

    python benchmarks/fit_coverage.py [--seeds 200]
"""

from __future__ import annotations

import argparse

import numpy as np

from estimation.propulsion import fit_motor, fit_propulsion
from hw_sim.steady_points import steady_points
from models.motor import DEFAULT_MOTOR
from models.propeller import APCE_10X7
from models.propeller import APCE_10X7_DIAMETER_M as D
from models.propulsion import PropulsionModel, coefficients

AIRSPEEDS = [0.0, 3.0, 6.0, 9.0, 12.0, 15.0]
PULSES = [1250, 1350, 1450, 1550, 1650, 1750, 1850, 1950]


def _fit(seed: int) -> PropulsionModel:
    p, _ = steady_points(AIRSPEEDS, PULSES, seed=seed)
    tab = coefficients(p.airspeed_m_s, p.rho_kg_m3, p.rpm, p.thrust_n, p.torque_nm, D,
                       p.voltage_v, p.current_a)
    motor = fit_motor(p.voltage_v, p.current_a, p.rpm, p.torque_nm, p.pwm_us)
    return fit_propulsion(tab, D, tab.rpm, motor_fit=motor)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200)
    args = ap.parse_args()
    z: dict[str, list[float]] = {k: [] for k in ("CT(J) mid range", "CP(J) mid range", "Kv",
                                                 "R", "I0")}
    m0 = DEFAULT_MOTOR
    for seed in range(args.seeds):
        m = _fit(seed)
        j = 0.5 * sum(m.j_range)
        z["CT(J) mid range"].append(float((m.ct(j) - APCE_10X7.ct_of(j)) / m.ct_fit.predict_se(j)))
        z["CP(J) mid range"].append(float((m.cp(j) - APCE_10X7.cp_of(j)) / m.cp_fit.predict_se(j)))
        f = m.motor_fit
        z["Kv"].append((f.kv_rpm_per_v - m0.kv_rpm_per_v) / f.kv_stderr_rpm_per_v)
        z["R"].append((f.r_ohm - m0.r_ohm) / f.r_stderr_ohm)
        z["I0"].append((f.i0_a - m0.i0_a) / f.i0_stderr_a)
    print(f"| quantity | 2-sigma coverage ({args.seeds} seeds) | mean z | sd z |")
    print("|---|---|---|---|")
    for k, v in z.items():
        a = np.array(v)
        print(f"| {k} | {np.mean(np.abs(a) < 2):.3f} | {a.mean():+.2f} | {a.std():.2f} |")


if __name__ == "__main__":
    main()
