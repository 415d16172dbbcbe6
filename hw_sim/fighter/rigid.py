"""Rigid-body dynamics of the fighter (``FighterConfig(dynamics="rigid")``).

Body axes at the CG, flat Earth, in an air mass moving at the constant wind ``W``
(``FighterConfig.wind_ned_m_s``; the equations below are relative to the air, the positions
integrate the ground velocity ``R_nb [u, 0, w] + W``). Longitudinal rigid body (u, w, q,
theta) with the lateral motion of a coordinated turn: the sideslip is held at zero (an ideal
rudder/yaw coordination), which fixes the yaw rate from the side-force equation
``0 = v' = p w - r u + g cos(theta) sin(phi)`` (no aerodynamic or thrust side force)::

    r  = (p w + g cos(theta) sin(phi)) / u
    u' = r v - q w + (X + T) / m - g sin(theta)          (v = 0)
    w' = q u - p v + Z / m + g cos(theta) cos(phi)
    q' = (M + (Izz - Ixx) p r) / Iyy                     (Ixz neglected)
    p' = (p_cmd - p) / tau_p                             (roll-attitude loop, fbw.py)
    phi' = p + tan(theta) (q sin(phi) + r cos(phi)),  theta' = q cos(phi) - r sin(phi),
    psi' = (q sin(phi) + r cos(phi)) / cos(theta),    [N, E, D]' = R_nb [u, 0, w] + W
    de' = sat((sat(de_cmd, de_max) - de) / tau_a, de_rate_max)   (elevator actuator)

(the flat-Earth body-axes force, moment and Euler-angle equations, e.g. Stevens, Lewis &
Johnson, *Aircraft Control and Simulation*, 3rd ed., 2016, ch. 1), with ``V = |(u, w)|``,
``alpha = atan2(w, u)``, ``X = -D cos(alpha) + L sin(alpha)``, ``Z = -L cos(alpha) - D sin(alpha)``,
``M = qbar S c Cm`` and the coefficients of :mod:`hw_sim.fighter.fbw`; the thrust acts along
body x through the CG. The accelerometer (at the CG) reads the specific force
``f_b = ((X + T) / m, 0, Z / m)``, the gyros ``(p, q, r)``, and then ``d v_ned / dt = R_nb f_b
+ [0, 0, g]`` holds by construction. The run starts trimmed (level, wings level, n = 1,
q = 0: alpha, de, T solved from the lift, drag and moment balance). Integration: classical
RK4 at ``n_sub`` sub-steps of the log step (sub-step <= 4 ms).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from hw_sim.fighter.config import FighterConfig, FighterRun, wind_columns
from hw_sim.fighter.fbw import G0, bank_command, feedforward_elevator
from hw_sim.fighter.manoeuvres import Schedule, push_over, roller_coaster, wind_up_turn
from hw_sim.fighter.sensors import measure
from models.atmosphere import GAMMA_AIR, LAPSE_RATE_K_M, P0_PA, R_AIR, T0_K, isa

MAX_SUBSTEP_S = 0.004
_EXP = G0 / (LAPSE_RATE_K_M * R_AIR)
STATE = ("u", "w", "q", "phi", "theta", "psi", "pos_n", "pos_e", "h", "p", "de", "i_n", "i_v")


def _air(h: float) -> tuple[float, float, float, float]:
    """ISA troposphere (as :func:`models.atmosphere.isa`): T, p, rho, a."""
    if h > 11000.0:
        atm = isa(h)
        t, p = float(atm.temperature_k), float(atm.pressure_pa)
    else:
        t = T0_K - LAPSE_RATE_K_M * h
        p = P0_PA * (t / T0_K) ** _EXP
    return t, p, p / (R_AIR * t), math.sqrt(GAMMA_AIR * R_AIR * t)


class RigidModel:
    """The equations of the module doc for one configuration and schedule."""

    def __init__(self, cfg: FighterConfig, sched: Schedule) -> None:
        self.cfg, self.sched = cfg, sched
        self.af, self.g = cfg.airframe, cfg.fbw
        c = cfg.aero
        self._tab = [np.asarray(x, dtype=float) for x in (c.mach, c.cl0, c.cl_alpha, c.cd0, c.k)]
        self.level_turn = sched.level_turn
        self.wind = tuple(float(x) for x in cfg.wind_ned_m_s)

    def coeffs(self, mach: float) -> tuple[float, float, float, float]:
        m, *t = self._tab
        return tuple(float(np.interp(mach, m, x)) for x in t)  # type: ignore[return-value]

    def outputs(self, t: float, y: np.ndarray) -> dict[str, Any]:
        """Forces, controls and the state derivative at ``(t, y)``: named floats and the
        derivative array ``"dy"``."""
        cfg, af, g = self.cfg, self.af, self.g
        u, w, q, phi, theta, psi, _pn, _pe, h, p, de, i_n, i_v = y
        m = cfg.mass_kg
        v = math.hypot(u, w)
        alpha = math.atan2(w, u)
        temp, pres, rho, a = _air(h)
        mach = v / a
        cl0, cla, cd0, kk = self.coeffs(mach)
        qbar = 0.5 * rho * v * v
        qs = qbar * cfg.wing_area_m2
        qh = q * af.chord_m / (2.0 * v)
        cl = cl0 + cla * alpha + af.cl_q * qh + af.cl_de * de
        cd = cd0 + kk * cl * cl + cfg.aero.e_alpha2 * alpha * alpha
        cm = af.cm0 + af.cm_alpha * alpha + af.cm_q * qh + af.cm_de * de
        lift, drag = qs * cl, qs * cd
        ca, sa = math.cos(alpha), math.sin(alpha)
        cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cps, sps = math.cos(psi), math.sin(psi)
        # NED velocity R_nb [u, 0, w]
        vn = cth * cps * u + (cph * sth * cps + sph * sps) * w
        ve = cth * sps * u + (cph * sth * sps - sph * cps) * w
        vd = -sth * u + cph * cth * w
        gamma = math.asin(max(-1.0, min(1.0, -vd / v)))
        # autothrottle
        ev = cfg.mach * a - v
        thrust = (drag + m * G0 * math.sin(gamma) + m * (g.kv * ev + i_v)) / ca
        x_aero = -drag * ca + lift * sa
        z_aero = -lift * ca - drag * sa
        fx, fz = (x_aero + thrust) / m, z_aero / m
        n_w = (lift + thrust * sa) / (m * G0)
        r = (p * w + G0 * cth * sph) / u
        # pitch law
        n_cmd = self.sched.load_factor(t)
        s = g.q_ref_pa / qbar
        q_ref = G0 * (n_cmd - math.cos(gamma) * cph) / v
        e_n = n_cmd - n_w
        n_dot = (n_cmd - self.sched.load_factor(t - 1e-3)) / 1e-3  # stick rate (causal)
        n_ff = n_cmd + g.tau_lead_s * n_dot
        de_ff = feedforward_elevator(af, n_ff, G0 * (n_ff - math.cos(gamma) * cph) / v, qs, v,
                                     m * G0, cl0, cla)
        de_cmd = de_ff + i_n - s * g.kp_n * e_n + s * g.kq * (q - q_ref)
        lim = af.de_limit_rad
        saturated = abs(de_cmd) >= lim
        de_c = max(-lim, min(lim, de_cmd))
        de_dot = max(-af.de_rate_limit_rad_s,
                     min(af.de_rate_limit_rad_s, (de_c - de) / af.actuator_tau_s))
        di_n = 0.0 if saturated and de_cmd * e_n < 0 else -s * g.ki_n * e_n
        # roll-attitude law
        phi_cmd = bank_command(n_w, gamma, v, g.k_gam) if self.level_turn else 0.0
        p_cmd = max(-g.p_max_rad_s, min(g.p_max_rad_s, g.k_phi * (phi_cmd - phi)))
        tan_th = sth / cth
        qr = q * sph + r * cph
        dy = np.array([
            -q * w + fx - G0 * sth,
            q * u + fz + G0 * cth * cph,
            (qs * af.chord_m * cm + (af.izz_kg_m2 - af.ixx_kg_m2) * p * r) / af.iyy_kg_m2,
            p + tan_th * qr,
            q * cph - r * sph,
            qr / cth,
            vn + self.wind[0], ve + self.wind[1], -vd - self.wind[2],
            (p_cmd - p) / g.tau_p_s,
            de_dot, di_n, g.ki_v * ev,
        ])
        return {"dy": dy, "alpha": alpha, "v": v, "mach": mach, "qbar": qbar, "rho": rho,
                "pressure": pres, "temperature": temp, "cl": cl, "cd": cd, "cm": cm,
                "lift": lift, "drag": drag, "thrust": thrust, "x_aero": x_aero,
                "z_aero": z_aero, "fx": fx, "fz": fz, "n_w": n_w, "n_cmd": n_cmd, "r": r,
                "vn": vn, "ve": ve, "vd": vd, "gamma": gamma, "de_cmd": de_c,
                "phi_cmd": phi_cmd}

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.outputs(t, y)["dy"]

    def trim(self) -> np.ndarray:
        """Level, wings-level trim at the nominal Mach and altitude: the initial state."""
        cfg, af = self.cfg, self.af
        _, _, rho, a = _air(cfg.altitude_m)
        v = cfg.mach * a
        qs = 0.5 * rho * v * v * cfg.wing_area_m2
        cl0, cla, cd0, kk = self.coeffs(cfg.mach)
        w_n = cfg.mass_kg * G0

        def de_of(al: float) -> float:  # Cm = 0 at q = 0
            return -(af.cm0 + af.cm_alpha * al) / af.cm_de

        def res(al: float) -> float:  # L + T sin(alpha) = W with T cos(alpha) = D
            cl = cl0 + cla * al + af.cl_de * de_of(al)
            cd = cd0 + kk * cl * cl + cfg.aero.e_alpha2 * al * al
            return qs * cl + qs * cd * math.tan(al) - w_n

        al = brentq(res, -0.1, 0.6, xtol=1e-15, rtol=1e-15)
        de = de_of(al)
        y0 = np.array([v * math.cos(al), v * math.sin(al), 0.0, 0.0, al, 0.0, 0.0, 0.0,
                       cfg.altitude_m, 0.0, de, 0.0, 0.0])
        # the FBW integrator carries the feedforward's model error at trim
        y0[11] = de - self.outputs(0.0, y0)["de_cmd"]
        return y0


def n_max_rigid(cfg: FighterConfig) -> float:
    """WUT peak: ``min(n_limit, 0.95 n(alpha_limit))`` with ``n(alpha)`` the steady pull's
    load factor at alpha (lift with the trim elevator and the steady pitch rate)."""
    af = cfg.airframe
    _, _, rho, a = _air(cfg.altitude_m)
    v = cfg.mach * a
    qs = 0.5 * rho * v * v * cfg.wing_area_m2
    c = cfg.aero.coefficients(cfg.mach)
    w_n = cfg.mass_kg * G0
    al = cfg.alpha_limit_rad
    n = 1.0
    for _ in range(50):
        qh = G0 * (n - 1.0 / n) / v * af.chord_m / (2.0 * v)
        de = -(af.cm0 + af.cm_alpha * al + af.cm_q * qh) / af.cm_de
        n = qs * (float(c["cl0"]) + float(c["cl_alpha"]) * al + af.cl_q * qh
                  + af.cl_de * de) / w_n
    return min(cfg.n_limit, 0.95 * n)


def schedule_rigid(cfg: FighterConfig) -> Schedule:
    """RC and PO as for the point mass; WUT up to :func:`n_max_rigid`."""
    v = cfg.mach * _air(cfg.altitude_m)[3]
    if cfg.manoeuvre == "rc":
        return roller_coaster(v)
    if cfg.manoeuvre == "po":
        return push_over(v)
    return wind_up_turn(n_max_rigid(cfg))


def simulate_rigid(cfg: FighterConfig) -> FighterRun:
    """Fly ``cfg`` with the rigid-body model; returns a :class:`~hw_sim.fighter.sim.FighterRun`."""
    sched = schedule_rigid(cfg)
    model = RigidModel(cfg, sched)
    dt = 1.0 / cfg.rate_hz
    n_sub = max(1, math.ceil(dt / MAX_SUBSTEP_S - 1e-9))
    h = dt / n_sub
    n_steps = int(round(sched.duration_s / dt)) + 1
    y = model.trim()
    ys = np.empty((n_steps, y.size))
    rows = []
    for i in range(n_steps):
        t0 = i * dt
        ys[i] = y
        out = model.outputs(t0, y)
        out.pop("dy")
        rows.append(out)
        for j in range(n_sub):
            t = t0 + j * h
            k1 = model.rhs(t, y)
            k2 = model.rhs(t + h / 2, y + h / 2 * k1)
            k3 = model.rhs(t + h / 2, y + h / 2 * k2)
            k4 = model.rhs(t + h, y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    truth = _truth_frame(cfg, np.arange(n_steps) * dt, ys, pd.DataFrame(rows))
    log, thrust = measure(truth, cfg.sensors, cfg.seed)
    return FighterRun(config=cfg, log=log, thrust=thrust, truth=truth)


def _truth_frame(cfg: FighterConfig, t: np.ndarray, ys: np.ndarray,
                 f: pd.DataFrame) -> pd.DataFrame:
    st = {k: ys[:, i] for i, k in enumerate(STATE)}
    alpha = f["alpha"].to_numpy()
    r_nb = Rotation.from_euler("ZYX", np.column_stack([st["psi"], st["theta"], st["phi"]]))
    r_nw = r_nb * Rotation.from_euler("Y", -alpha[:, None])
    chi, gamma, mu = r_nw.as_euler("ZYX").T
    yaw = np.angle(np.exp(1j * st["psi"]))
    qs = f["qbar"].to_numpy() * cfg.wing_area_m2
    wind = wind_columns(cfg, f["vn"].to_numpy(), f["ve"].to_numpy(), f["vd"].to_numpy())
    return pd.DataFrame({
        "time_s": t, "airspeed_m_s": f["v"], "gamma": gamma, "chi": chi, "mu": mu,
        "alt_m": st["h"], "pos_n_m": st["pos_n"], "pos_e_m": st["pos_e"],
        "vn": wind.pop("vn"), "ve": wind.pop("ve"), "vd": wind.pop("vd"), "alpha": alpha,
        "roll": st["phi"], "pitch": st["theta"], "yaw": yaw,
        "gyro_x": st["p"], "gyro_y": st["q"], "gyro_z": f["r"],
        "accel_x": f["fx"], "accel_y": np.zeros_like(t), "accel_z": f["fz"],
        "thrust_n": f["thrust"], "lift_n": f["lift"], "drag_n": f["drag"], "cl": f["cl"],
        "cd": f["cd"], "cx": f["x_aero"] / qs, "cz": f["z_aero"] / qs, "mach": f["mach"],
        "qbar_pa": f["qbar"], "rho_kg_m3": f["rho"], "load_factor": f["n_w"],
        "static_pressure_pa": f["pressure"], "air_temp_k": f["temperature"],
        "load_factor_cmd": f["n_cmd"], "elevator_rad": st["de"],
        "elevator_cmd_rad": f["de_cmd"], "cm": f["cm"], "roll_cmd": f["phi_cmd"],
        "u_m_s": st["u"], "w_m_s": st["w"], **wind,
    })
