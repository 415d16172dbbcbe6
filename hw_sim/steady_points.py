"""Steady bench points straight from the simulator's physics, faster than real time.

A sweep on :class:`hw_sim.bench.SimBench` runs in real time over the real transports (the
end-to-end path). For statistics over many seeds (does a fit's reported uncertainty cover
the truth about 95 % of the time?) this module gives the same steady points in milliseconds:
for each set point the equilibrium of the same models (:func:`models.equilibrium.
rotor_equilibrium`: ``Q_motor(omega) = Q_prop(omega)`` in ``[1, 1.05 Kv V_oc]`` rad/s, the
highest stable root; until issue 15 Brent's method on that bracket, which gives the same
speed wherever the balance has one root, i.e. everywhere but at duty <= 0.05 in an airflow of
13 m/s or more on the default bench, where the propeller windmills and Brent returned the
stopped rotor or the motor's low root), then the averages the DAQ
board would report over a dwell of ``dwell_s``: each measured quantity is the truth plus the
mean of ``n`` independent samples of the board's noise (:class:`hw_sim.daq_board.DaqConfig`),
i.e. ``x_meas = x + N(0, sigma / sqrt(n))``:

- thrust and torque: the cells' noise (``LoadCellModel.noise``) at ``rate_hz``; the cells
  are taken as perfectly calibrated (on the real-time bench the known-mass calibration
  leaves ~0.05 %, which this path leaves out);
- bus voltage and current at ``rate_hz``;
- rpm: one period per revolution, each with ``tach_jitter_s`` of timing jitter on each
  mark, so ``sigma_rpm / rpm = sqrt(2) jitter / period / sqrt(revolutions)``;
- airspeed: dynamic pressure at 100 Hz with ``dp_noise_pa``, ``V = sqrt(2 q / rho)``;
- density: ideal gas from the board's static pressure and the temperature (with its noise).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from hw_sim.bench import BenchConfig, SimConfig
from models.atmosphere import air_density
from models.equilibrium import RotorEquilibrium, rotor_equilibrium

AIR_RATE_HZ = 100.0


def equilibria(bench: BenchConfig, airspeeds_m_s: list[float], pulses_us: list[float],
               rho_kg_m3: float) -> RotorEquilibrium:
    """The steady state of every (airspeed, pulse) of the grid, airspeed-major (arrays)."""
    v, pulse = (a.ravel() for a in np.meshgrid(np.asarray(airspeeds_m_s, dtype=np.float64),
                                               np.asarray(pulses_us, dtype=np.float64),
                                               indexing="ij"))
    duty = np.asarray(bench.esc.duty_of_pulse(pulse), dtype=np.float64)
    hi = bench.motor.kv_rad_s_per_v * bench.supply.open_circuit_v * 1.05
    return rotor_equilibrium(duty, v, rho_kg_m3, bench.motor, bench.esc, bench.supply,
                             bench.propeller, bracket=(1.0, hi))


def steady_points(
    airspeeds_m_s: list[float], pulses_us: list[float], config: SimConfig | None = None,
    dwell_s: float = 0.5, seed: int = 0,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Measured steady points of a grid (airspeed x pulse) and their truth.

    Returns
    -------
    points : DataFrame
        The bench steady-point columns of ARCHITECTURE.md (``airspeed_m_s``, ``rho_kg_m3``,
        ``pwm_us``, ``rpm``, ``thrust_n``, ``torque_nm``, ``voltage_v``, ``current_a``,
        ``n_samples``, ``prop_diameter_m``).
    truth : DataFrame
        The same columns without noise (and ``duty``), one row per point.
    """
    cfg = config or SimConfig()
    b, daq = cfg.bench, cfg.daq
    rng = np.random.default_rng(seed)
    rho = float(air_density(b.static_pressure_pa, b.ambient_temperature_k))
    n = max(1, round(dwell_s * daq.rate_hz))
    n_air = max(1, round(dwell_s * AIR_RATE_HZ))
    truth, meas = [], []
    d_m = b.propeller.diameter_m
    eq = equilibria(b, airspeeds_m_s, pulses_us, rho)
    el = eq.electrical
    omega, thrust = np.asarray(eq.omega_rad_s), np.asarray(eq.thrust_n)
    q_m, v_bus, i_bus = (np.asarray(x) for x in (el.motor_torque_nm, el.bus_voltage_v,
                                                 el.bus_current_a))
    i = -1
    for v in airspeeds_m_s:
        for pulse in pulses_us:
            i += 1
            n_s = float(omega[i]) / (2.0 * math.pi)
            t = {
                "airspeed_m_s": v, "rho_kg_m3": rho, "pwm_us": float(pulse),
                "rpm": 60.0 * n_s, "thrust_n": float(thrust[i]),
                "torque_nm": float(q_m[i]), "voltage_v": float(v_bus[i]),
                "current_a": float(i_bus[i]), "n_samples": n,
                "prop_diameter_m": d_m, "duty": float(b.esc.duty_of_pulse(pulse)),
            }
            truth.append(t)
            m = dict(t)
            del m["duty"]
            m["thrust_n"] += rng.normal(0.0, daq.thrust_cell.noise / math.sqrt(n))
            m["torque_nm"] += rng.normal(0.0, daq.torque_cell.noise / math.sqrt(n))
            m["voltage_v"] += rng.normal(0.0, daq.voltage_noise_v / math.sqrt(n))
            m["current_a"] += rng.normal(0.0, daq.current_noise_a / math.sqrt(n))
            revs = max(1.0, n_s * dwell_s)
            if n_s > 0:
                rel = math.sqrt(2.0) * daq.tach_jitter_s * n_s / math.sqrt(revs)
                m["rpm"] *= 1.0 + rng.normal(0.0, rel)
            temp = b.ambient_temperature_k + rng.normal(
                0.0, daq.temperature_noise_k / math.sqrt(n_air))
            m["rho_kg_m3"] = float(air_density(b.static_pressure_pa, temp))
            q = 0.5 * rho * v**2 + rng.normal(0.0, daq.dp_noise_pa / math.sqrt(n_air))
            m["airspeed_m_s"] = math.sqrt(2.0 * max(q, 0.0) / m["rho_kg_m3"])
            meas.append(m)
    return pd.DataFrame(meas), pd.DataFrame(truth)
