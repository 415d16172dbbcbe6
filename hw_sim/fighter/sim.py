"""Simulator of a fighter-class fly-by-wire aircraft flying RC and WUT manoeuvres.

By default (``FighterConfig(dynamics="rigid")``) a rigid body with pitch and roll dynamics
flown by fly-by-wire laws (:mod:`hw_sim.fighter.rigid`, :mod:`hw_sim.fighter.fbw`); this
module also holds the simpler point-mass model (``dynamics="point"``), described here.

Point mass: wind axes (velocity V, flight path gamma, heading chi, bank mu = phi, all relative
to the air), no sideslip; thrust T along the body x axis at alpha to the velocity::

    V'     = (T cos(alpha) - D) / m - g sin(gamma)
    gamma' = ((L + T sin(alpha)) cos(mu) - m g cos(gamma)) / (m V)
    chi'   = (L + T sin(alpha)) sin(mu) / (m V cos(gamma))
    h' = V sin(gamma) - W_d,  N' = V cos(gamma) cos(chi) + W_n,  E' = V cos(gamma) sin(chi) + W_e

with ``L = qbar S CL(alpha, M)``, ``D = qbar S CD(alpha, M)`` (:mod:`hw_sim.fighter.aero`),
``qbar = rho V^2 / 2`` and ISA at the altitude (:func:`models.atmosphere.isa`). The pilot
flies the schedule ``n(t) = (L + T sin alpha) / (m g)`` (:mod:`hw_sim.fighter.manoeuvres`),
alpha being solved from it; an ideal autothrottle holds the Mach number
(``T cos(alpha) = D + m g sin(gamma) + m k_v (M_ref a(h) - V)``). Integration: classical RK4 at
the log step. The body axes are the wind axes pitched by alpha (R_nb = R_z(chi) R_y(gamma)
R_x(mu) R_y(alpha)); body rates come from the attitude increments and the specific force is
``f_b = ([T, 0, 0] + [X, 0, Z]) / m`` with ``X = -D cos(alpha) + L sin(alpha)``,
``Z = -L cos(alpha) - D sin(alpha)``.

Wind (both models): a constant ``W = FighterConfig.wind_ned_m_s``; the air mass moves at W
over a flat Earth, so the equations of motion relative to the air are unchanged and the
ground velocity (the GPS's ``vn, ve, vd``) is ``v_air,ned + W``, the positions its integral;
airspeed, alpha, gamma, chi are air-relative. The specific force is unchanged, and
``d v_ned / dt = d v_air,ned / dt = R_nb f_b + [0, 0, g]``. The point mass's truth carries the
elevator that trims its pitching moment (``Cm = 0`` with the airframe's
:class:`~hw_sim.fighter.fbw.RigidAirframe` at its alpha and pitch rate; its lift has no
elevator term).

The rigid-body model flies the same schedules and writes the same log and truth columns (plus
the elevator and the commands).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from hw_sim.fighter.config import FighterConfig, FighterRun, wind_columns
from hw_sim.fighter.manoeuvres import G0, Schedule, push_over, roller_coaster, wind_up_turn
from hw_sim.fighter.sensors import measure
from models.atmosphere import isa


def schedule_for(cfg: FighterConfig) -> Schedule:
    """The manoeuvre schedule of ``cfg`` (WUT's n_max from the n and alpha limits)."""
    atm = isa(cfg.altitude_m)
    v = cfg.mach * float(atm.speed_of_sound_m_s)
    if cfg.manoeuvre == "rc":
        return roller_coaster(v)
    if cfg.manoeuvre == "po":
        return push_over(v)
    qs = 0.5 * float(atm.density_kg_m3) * v * v * cfg.wing_area_m2
    cl_max = float(cfg.aero.cl(cfg.alpha_limit_rad, cfg.mach))
    n_max = min(cfg.n_limit, 0.95 * cl_max * qs / (cfg.mass_kg * G0))
    return wind_up_turn(n_max)


class _Dynamics:
    def __init__(self, cfg: FighterConfig, sched: Schedule) -> None:
        self.cfg, self.sched = cfg, sched
        c = cfg.aero
        self.tab = (np.asarray(c.mach), np.asarray(c.cl0), np.asarray(c.cl_alpha),
                    np.asarray(c.cd0), np.asarray(c.k))

    def forces(self, t: float, y: np.ndarray) -> dict[str, float]:
        cfg = self.cfg
        v, gam, _chi, h = y[0], y[1], y[2], y[3]
        atm = isa(h)
        rho, a = float(atm.density_kg_m3), float(atm.speed_of_sound_m_s)
        mach = v / a
        ms, cl0, cla, cd0, kk = self.tab
        cl0, cla = np.interp(mach, ms, cl0), np.interp(mach, ms, cla)
        cd0, kk = np.interp(mach, ms, cd0), np.interp(mach, ms, kk)
        qs = 0.5 * rho * v * v * cfg.wing_area_m2
        n = self.sched.load_factor(t)
        w = cfg.mass_kg * G0
        alpha, thrust = 0.0, 0.0
        for _ in range(4):  # fixed point: thrust's normal component needs alpha
            cl = (n * w - thrust * math.sin(alpha)) / qs
            alpha = (cl - cl0) / cla
            cd = cd0 + kk * cl * cl + cfg.aero.e_alpha2 * alpha * alpha
            drag = qs * cd
            thrust = (drag + w * math.sin(gam) + cfg.mass_kg * 1.0 * (cfg.mach * a - v)) / \
                math.cos(alpha)
        mu = math.acos(min(1.0, math.cos(gam) / n)) if self.sched.level_turn and n > 1 else 0.0
        return {"alpha": alpha, "thrust": thrust, "lift": qs * cl, "drag": drag, "cl": cl,
                "cd": cd, "mu": mu, "rho": rho, "mach": mach, "qbar": qs / cfg.wing_area_m2,
                "n": n, "pressure": float(atm.pressure_pa), "temperature": float(atm.temperature_k)}

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        f = self.forces(t, y)
        m = self.cfg.mass_kg
        v, gam, chi = y[0], y[1], y[2]
        normal = f["lift"] + f["thrust"] * math.sin(f["alpha"])
        wn, we, wd = self.cfg.wind_ned_m_s
        return np.array([
            (f["thrust"] * math.cos(f["alpha"]) - f["drag"]) / m - G0 * math.sin(gam),
            (normal * math.cos(f["mu"]) - m * G0 * math.cos(gam)) / (m * v),
            normal * math.sin(f["mu"]) / (m * v * math.cos(gam)),
            v * math.sin(gam) - wd,
            v * math.cos(gam) * math.cos(chi) + wn,
            v * math.cos(gam) * math.sin(chi) + we,
        ])


def simulate(cfg: FighterConfig | None = None) -> FighterRun:
    """Fly ``cfg``'s manoeuvre; the truth and the sensor log (:mod:`hw_sim.fighter.sensors`)."""
    cfg = cfg or FighterConfig()
    if cfg.dynamics == "rigid":
        from hw_sim.fighter.rigid import simulate_rigid

        return simulate_rigid(cfg)
    sched = schedule_for(cfg)
    dyn = _Dynamics(cfg, sched)
    dt = 1.0 / cfg.rate_hz
    n_steps = int(round(sched.duration_s / dt)) + 1
    y = np.array([cfg.mach * float(isa(cfg.altitude_m).speed_of_sound_m_s), 0.0, 0.0,
                  cfg.altitude_m, 0.0, 0.0])
    ys = np.empty((n_steps, 6))
    rows = []
    for i in range(n_steps):
        t = i * dt
        ys[i] = y
        rows.append(dyn.forces(t, y))
        k1 = dyn.rhs(t, y)
        k2 = dyn.rhs(t + dt / 2, y + dt / 2 * k1)
        k3 = dyn.rhs(t + dt / 2, y + dt / 2 * k2)
        k4 = dyn.rhs(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    f = pd.DataFrame(rows)
    truth = _truth_frame(cfg, np.arange(n_steps) * dt, ys, f)
    log, thrust = measure(truth, cfg.sensors, cfg.seed)
    return FighterRun(config=cfg, log=log, thrust=thrust, truth=truth)


def _truth_frame(cfg: FighterConfig, t: np.ndarray, ys: np.ndarray, f: pd.DataFrame):
    v, gam, chi, h = ys[:, 0], ys[:, 1], ys[:, 2], ys[:, 3]
    alpha, mu = f["alpha"].to_numpy(), f["mu"].to_numpy()
    r_nb = Rotation.from_euler("ZYX", np.column_stack([chi, gam, mu])) * \
        Rotation.from_euler("Y", alpha[:, None])
    yaw, pitch, roll = r_nb.as_euler("ZYX").T
    # body rates: rotation vector of R_k^-1 R_{k+1} over dt, centred by averaging neighbours
    dt = t[1] - t[0]
    inc = (r_nb[:-1].inv() * r_nb[1:]).as_rotvec() / dt
    rates = np.vstack([inc[:1], 0.5 * (inc[:-1] + inc[1:]), inc[-1:]])
    m = cfg.mass_kg
    lift, drag, thrust = f["lift"].to_numpy(), f["drag"].to_numpy(), f["thrust"].to_numpy()
    x_aero = -drag * np.cos(alpha) + lift * np.sin(alpha)
    z_aero = -lift * np.cos(alpha) - drag * np.sin(alpha)
    vn, ve, vd = v * np.cos(gam) * np.cos(chi), v * np.cos(gam) * np.sin(chi), -v * np.sin(gam)
    wind = wind_columns(cfg, vn, ve, vd)
    af = cfg.airframe  # the elevator trimming the pitching moment (module doc)
    qhat = rates[:, 1] * af.chord_m / (2.0 * v)
    de = -(af.cm0 + af.cm_alpha * alpha + af.cm_q * qhat) / af.cm_de
    return pd.DataFrame({
        "time_s": t, "airspeed_m_s": v, "gamma": gam, "chi": chi, "mu": mu, "alt_m": h,
        "pos_n_m": ys[:, 4], "pos_e_m": ys[:, 5], "vn": wind["vn"], "ve": wind["ve"],
        "vd": wind["vd"],
        "alpha": alpha, "roll": roll, "pitch": pitch, "yaw": yaw,
        "gyro_x": rates[:, 0], "gyro_y": rates[:, 1], "gyro_z": rates[:, 2],
        "accel_x": (thrust + x_aero) / m, "accel_y": np.zeros_like(t), "accel_z": z_aero / m,
        "thrust_n": thrust, "lift_n": lift, "drag_n": drag, "cl": f["cl"], "cd": f["cd"],
        "cx": x_aero / (f["qbar"] * cfg.wing_area_m2), "cz": z_aero / (f["qbar"] *
                                                                        cfg.wing_area_m2),
        "mach": f["mach"], "qbar_pa": f["qbar"], "rho_kg_m3": f["rho"], "load_factor": f["n"],
        "static_pressure_pa": f["pressure"], "air_temp_k": f["temperature"],
        "elevator_rad": de, **{k: x for k, x in wind.items() if k not in ("vn", "ve", "vd")},
    })
