"""Simulated ballistic-range shot of the capsule, with its measurements and their truth.

Truth model (flat earth, NED axes with the origin on the ground below the gun, altitude
``h = -d``; body axes x forward through the heat-shield apex)::

    r' = v,   v' = C_nb f_b + g,   q' = q (x) (0, omega_b) / 2
    f_b = (-q S CA(M), -q S CN_a aT cos(phi), -q S CN_a aT sin(phi)) / m       (capsule.py)

integrated with classical RK4 at ``substeps`` per IMU interval; the attitude motion is
kinematic (prescribed body rates: a roll rate and a coning oscillation), not a moment model.
The still-air atmosphere has a linear temperature lapse (the filter's isothermal hydrostatic
model is therefore slightly wrong, as it is in flight)::

    T(h) = T0 - L (h - h0),  p(h) = p0 (T/T0)^(g0/(L R)),  rho = p/(R T)

with ``p0 = 101.78 kPa, rho0 = 1.1807 kg/m^3`` at ``h0 = 243 m`` (so ``T0 = p0/(rho0 R)``).

Sensors (the paper's noise levels; sample rates and the port noise are our assumptions):
IMU delta-velocity / delta-angle output, i.e. the mean specific force and body rate over each
interval, with white noise 0.0686 m/s^2 and 0.025 deg/s; a tracking radar at a fixed station
(range 1 m, azimuth and elevation 0.1146 deg, range rate 1 m/s); five forebody ports
``p_i = p + Cp_i q`` (modified Newtonian, Lees 1955) with ``port_sigma_pa``.

The truth's Cp law may differ from the database the reconstruction reads
(:func:`hw_sim.ballistic.capsule.cp_table`, the nominal law), as a real vehicle's does::

    Cp_i,true = s_true Cp_max cos^2(eta_i) + c_i,true      (ShotConfig.cp_scale, cp_offset)

with ``s_true``, ``c_i,true`` constant over the shot; :func:`draw_cp_error` draws them from
a prior (a consistency test needs the truth to be a draw from the filter's prior).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hw_sim.ballistic.capsule import Capsule, aero_angles, newtonian_cp
from hw_sim.flight.frames import (
    quat_from_euler,
    quat_from_rotvec,
    quat_mul,
    quat_normalized,
    quat_to_dcm,
)
from models.atmosphere import G0, GAMMA_AIR, LAPSE_RATE_K_M, R_AIR
from models.types import Array

RADAR_COLUMNS = ("radar_range_m", "radar_range_rate_m_s", "radar_azimuth", "radar_elevation")


@dataclass(frozen=True)
class ShotConfig:
    """The shot: initial state (paper's values), atmosphere, sensors, rates and seed."""

    velocity_ned_m_s: tuple[float, float, float] = (-912.6, 25.5, -194.0)
    altitude_m: float = 243.0
    pressure_pa: float = 101780.0
    density_kg_m3: float = 1.1807
    lapse_rate_k_m: float = LAPSE_RATE_K_M
    duration_s: float = 3.0
    imu_rate_hz: float = 400.0
    radar_rate_hz: float = 20.0
    port_rate_hz: float = 50.0
    substeps: int = 4
    radar_ned_m: tuple[float, float, float] = (60.0, -40.0, -238.0)
    sigma_accel_m_s2: float = 0.0686
    sigma_gyro_rad_s: float = math.radians(0.025)
    sigma_range_m: float = 1.0
    sigma_angle_rad: float = math.radians(0.1146)
    sigma_range_rate_m_s: float = 1.0
    port_sigma_pa: float = 250.0
    roll_rate_rad_s: float = 0.6
    coning_amplitude_rad_s: float = 0.15
    coning_frequency_hz: float = 1.5
    initial_alpha_rad: float = math.radians(2.0)
    seed: int = 1
    capsule: Capsule = field(default_factory=Capsule)
    cp_scale: float = 1.0
    """``s_true``: the truth's Cp is ``s_true`` times the nominal law (module docstring)."""
    cp_offset: tuple[float, ...] = ()
    """``c_i,true`` per port, added to the truth's Cp (empty: zeros)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cp_scale) and self.cp_scale > 0):
            raise ValueError(f"ShotConfig.cp_scale must be > 0, got {self.cp_scale!r}")
        ports = len(self.capsule.port_cone_rad)
        if self.cp_offset and (len(self.cp_offset) != ports
                               or not all(math.isfinite(c) for c in self.cp_offset)):
            raise ValueError(f"ShotConfig.cp_offset must be {ports} finite numbers (one per "
                             f"port), got {self.cp_offset!r}")
        for name in ("duration_s", "imu_rate_hz", "radar_rate_hz", "port_rate_hz",
                     "density_kg_m3", "pressure_pa"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ShotConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("radar_rate_hz", "port_rate_hz"):
            ratio = self.imu_rate_hz / getattr(self, name)
            if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                raise ValueError(f"ShotConfig.{name} must divide imu_rate_hz "
                                 f"({self.imu_rate_hz}), got {getattr(self, name)}")

    @property
    def temperature_k(self) -> float:
        return self.pressure_pa / (self.density_kg_m3 * R_AIR)


def draw_cp_error(rng: np.random.Generator, sigma_scale: float, sigma_offset: float,
                  ports: int) -> dict[str, float | tuple[float, ...]]:
    """``{"cp_scale": s, "cp_offset": (c_1..c_ports)}`` for :class:`ShotConfig`, drawn as
    ``s ~ N(1, sigma_scale^2)``, ``c_i ~ N(0, sigma_offset^2)`` independent (module
    docstring); the reconstruction's prior on its Cp states should be the same."""
    scale = 1.0 + sigma_scale * float(rng.standard_normal())
    return {"cp_scale": scale,
            "cp_offset": tuple(float(c) for c in sigma_offset * rng.standard_normal(ports))}


def atmosphere(cfg: ShotConfig, altitude_m: Array) -> tuple[Array, Array, Array]:
    """Truth ``(p, rho, T)`` at ``altitude_m`` (module docstring)."""
    h = np.asarray(altitude_m, dtype=float)
    t0, lapse = cfg.temperature_k, cfg.lapse_rate_k_m
    t = t0 - lapse * (h - cfg.altitude_m)
    if lapse == 0.0:
        p = cfg.pressure_pa * np.exp(-G0 * (h - cfg.altitude_m) / (R_AIR * t0))
    else:
        p = cfg.pressure_pa * (t / t0) ** (G0 / (lapse * R_AIR))
    return p, p / (R_AIR * t), t


def _body_rate(cfg: ShotConfig, t: float) -> tuple[float, float, float]:
    w = 2.0 * math.pi * cfg.coning_frequency_hz
    a = cfg.coning_amplitude_rad_s
    return (cfg.roll_rate_rad_s, a * math.cos(w * t), a * math.sin(w * t))


def _derivs(cfg: ShotConfig, state: Array, q) -> tuple[Array, Array]:
    """(r', v') and the body specific force for position/velocity ``state`` and attitude q."""
    cap = cfg.capsule
    c = np.array(quat_to_dcm(q))
    v = state[3:]
    vb = c.T @ v
    speed, at, phi = aero_angles(vb)
    _, rho, temp = atmosphere(cfg, -state[2])
    mach = float(speed / math.sqrt(GAMMA_AIR * R_AIR * float(temp)))
    qbar_s = 0.5 * float(rho) * float(speed) ** 2 * cap.area_m2
    cn = cap.cn_alpha_per_rad * float(at)
    f_b = -qbar_s / cap.mass_kg * np.array([float(cap.ca(mach)), cn * math.cos(phi),
                                            cn * math.sin(phi)])
    accel = c @ f_b + np.array([0.0, 0.0, G0])
    return np.concatenate([v, accel]), f_b


@dataclass(frozen=True)
class Shot:
    """Simulated log (canonical-style columns, NaN where a sensor has no sample) and truth."""

    config: ShotConfig
    log: pd.DataFrame
    truth: pd.DataFrame


def _initial_attitude(cfg: ShotConfig):
    """Body x along the velocity, tilted up by ``initial_alpha_rad`` (3-2-1, no roll)."""
    v = np.asarray(cfg.velocity_ned_m_s, dtype=float)
    yaw = math.atan2(v[1], v[0])
    pitch = math.atan2(-v[2], math.hypot(v[0], v[1])) + cfg.initial_alpha_rad
    return quat_from_euler(yaw, pitch, 0.0)


def simulate_shot(cfg: ShotConfig | None = None) -> Shot:
    """Fly the shot and sample the sensors (module docstring). Deterministic for a seed."""
    cfg = cfg or ShotConfig()
    rng = np.random.default_rng(cfg.seed)
    dt = 1.0 / cfg.imu_rate_hz
    n = int(round(cfg.duration_s * cfg.imu_rate_hz)) + 1
    h = dt / cfg.substeps
    state = np.array([0.0, 0.0, -cfg.altitude_m, *cfg.velocity_ned_m_s])
    q = _initial_attitude(cfg)
    rows, f_mean, w_mean = [], np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(n):
        t = k * dt
        rows.append((t, state.copy(), q))
        if k == n - 1:
            break
        fsum, wsum = np.zeros(3), np.zeros(3)
        for j in range(cfg.substeps):
            tj = t + j * h
            w0, wm, w1 = (np.array(_body_rate(cfg, s)) for s in (tj, tj + h / 2, tj + h))
            qm = quat_normalized(quat_mul(q, quat_from_rotvec(*(0.25 * h * (w0 + wm)))))
            q1 = quat_normalized(quat_mul(q, quat_from_rotvec(*(h * wm))))
            k1, f1 = _derivs(cfg, state, q)
            k2, f2 = _derivs(cfg, state + 0.5 * h * k1, qm)
            k3, f3 = _derivs(cfg, state + 0.5 * h * k2, qm)
            k4, f4 = _derivs(cfg, state + h * k3, q1)
            state = state + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            fsum += (f1 + 2 * f2 + 2 * f3 + f4) / 6.0
            wsum += (w0 + 4 * wm + w1) / 6.0
            q = q1
        f_mean[k], w_mean[k] = fsum / cfg.substeps, wsum / cfg.substeps
    return _sample(cfg, rows, f_mean, w_mean, rng)


def _sample(cfg: ShotConfig, rows, f_mean: Array, w_mean: Array,
            rng: np.random.Generator) -> Shot:
    n = len(rows)
    t = np.array([r[0] for r in rows])
    pos = np.array([r[1][:3] for r in rows])
    vel = np.array([r[1][3:] for r in rows])
    quat = np.array([r[2] for r in rows])
    dcm = np.array([quat_to_dcm(tuple(qq)) for qq in quat])
    vb = np.einsum("kji,kj->ki", dcm, vel)
    speed, at, phi = aero_angles(vb)
    p, rho, temp = atmosphere(cfg, -pos[:, 2])
    mach = speed / np.sqrt(GAMMA_AIR * R_AIR * temp)
    qbar = 0.5 * rho * speed**2
    truth = pd.DataFrame({
        "time_s": t, "north_m": pos[:, 0], "east_m": pos[:, 1], "down_m": pos[:, 2],
        "alt_m": -pos[:, 2], "vn": vel[:, 0], "ve": vel[:, 1], "vd": vel[:, 2],
        "qw": quat[:, 0], "qx": quat[:, 1], "qy": quat[:, 2], "qz": quat[:, 3],
        "pressure_pa": p, "density_kg_m3": rho, "temperature_k": temp, "mach": mach,
        "alpha_total": at, "dynamic_pressure_pa": qbar,
    }).set_index("time_s")
    log = pd.DataFrame(index=pd.Index(t, name="time_s"))
    # IMU sample k is the mean over [t_k, t_k+1]; the last row has none.
    f_mean[-1] = w_mean[-1] = np.nan
    for i, ax in enumerate("xyz"):
        log[f"accel_{ax}"] = f_mean[:, i] + rng.normal(0.0, cfg.sigma_accel_m_s2, n)
        log[f"gyro_{ax}"] = w_mean[:, i] + rng.normal(0.0, cfg.sigma_gyro_rad_s, n)
    every = int(round(cfg.imu_rate_hz / cfg.radar_rate_hz))
    rel = pos - np.asarray(cfg.radar_ned_m)
    rng_m = np.linalg.norm(rel, axis=1)
    radar = np.column_stack([
        rng_m + rng.normal(0.0, cfg.sigma_range_m, n),
        np.einsum("ki,ki->k", rel, vel) / rng_m + rng.normal(0.0, cfg.sigma_range_rate_m_s, n),
        np.arctan2(rel[:, 1], rel[:, 0]) + rng.normal(0.0, cfg.sigma_angle_rad, n),
        np.arctan2(-rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
        + rng.normal(0.0, cfg.sigma_angle_rad, n),
    ])
    radar[np.arange(n) % every != 0] = np.nan
    for name, col in zip(RADAR_COLUMNS, radar.T, strict=True):
        log[name] = col
    every = int(round(cfg.imu_rate_hz / cfg.port_rate_hz))
    cap = cfg.capsule
    offset = cfg.cp_offset or (0.0,) * len(cap.port_cone_rad)
    for i, (th, lam) in enumerate(zip(cap.port_cone_rad, cap.port_clock_rad, strict=True)):
        cp = cfg.cp_scale * newtonian_cp(at, phi, mach, th, lam) + offset[i]
        truth[f"port{i + 1}_pa"] = p + cp * qbar
        z = p + cp * qbar + rng.normal(0.0, cfg.port_sigma_pa, n)
        z[np.arange(n) % every != 0] = np.nan
        log[f"port{i + 1}_pa"] = z
    return Shot(config=cfg, log=log, truth=truth)
