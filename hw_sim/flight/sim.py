"""Flight simulator: a point mass with attitude flying a plan, with its truth and sensor log.

Model (NED earth axes, FRD body axes, 3-2-1 Euler angles; :mod:`hw_sim.flight.frames`)::

    v_air    = v - w(p, t)                      air-relative velocity (wind: hw_sim.flight.wind)
    (u,v,w)b = R_nb^T v_air  ->  V, alpha, beta
    F_aero   = aero_forces(rho, V, alpha, beta) (polar + side force: hw_sim.flight.aircraft)
    T        = powertrain balance(duty, u_b, rho)  (hw_sim.flight.powertrain)
    f_b      = (F_aero + [T, 0, 0]) / m         specific force (what the accelerometer reads)
    a        = R_nb f_b + [0, 0, g0]
    omega_b  = E(phi, theta) [phi_dot, theta_dot, psi_dot]   body rates from the autopilot's
                                                             Euler-rate commands

integrated with a fixed step dt (10 ms, one log row per step) by the strapdown relations
the IMU obeys exactly::

    v_{k+1} = v_k + dt a_k,    p_{k+1} = p_k + dt (v_k + v_{k+1}) / 2,
    R_{k+1} = R_k exp([omega_k dt]x)          (rotation-vector increment in body axes)

So the logged IMU (``gyro_k`` = the body rate held over [t_k, t_k + dt), ``accel_k`` = f_b at
t_k), minus its biases and noise, reproduces the attitude and the velocity exactly when
integrated this way; any other consistent strapdown integration agrees to O(dt).
The attitude is thus a state driven by the autopilot (a coordinated-flight model with no
moment equations): gusts change alpha and beta, which the pitch and yaw loops then restore
within ~0.3-0.5 s, as an aircraft's short-period and weathercock modes would.

Atmosphere: ISA (+ ``delta_t_isa_k``) at the altitude above mean sea level
(:func:`models.atmosphere.isa`), gravity g0 = 9.80665 m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from hw_sim.flight.aircraft import G0, Airframe, aero_forces
from hw_sim.flight.control import Autopilot, AutopilotGains, FlightState, Orbit
from hw_sim.flight.frames import (
    Quat,
    body_rates,
    dcm_to_euler,
    quat_from_euler,
    quat_from_rotvec,
    quat_mul,
    quat_normalized,
    quat_to_dcm,
)
from hw_sim.flight.plan import DEFAULT_PLAN, Phase, Plan, PlanError
from hw_sim.flight.powertrain import Powertrain, balance
from hw_sim.flight.sensors import ImuBiases, SensorConfig, draw_biases, measure
from hw_sim.flight.turbulence import FrozenTurbulence, frozen_turbulence
from hw_sim.flight.wind import Thermal, WindField
from models.atmosphere import isa

TRUTH_COLUMNS = (
    "phase_index", "pos_n_m", "pos_e_m", "pos_d_m", "alt_m", "vn", "ve", "vd",
    "an_m_s2", "ae_m_s2", "ad_m_s2", "roll", "pitch", "yaw", "quat_w", "quat_x", "quat_y",
    "quat_z", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "airspeed_m_s",
    "alpha", "beta", "wind_n", "wind_e", "wind_d", "cl", "cd", "cy", "lift_n", "drag_n",
    "side_n", "aero_x_n", "aero_y_n", "aero_z_n", "thrust_n", "rho_kg_m3", "pressure_pa",
    "temperature_k", "throttle", "duty", "rpm", "prop_torque_nm", "advance_ratio",
    "bus_voltage_v", "bus_current_a", "motor_current_a", "charge_used_ah",
)


@dataclass(frozen=True)
class SimConfig:
    """The simulated aircraft, its sensors and autopilot, the field, and the time step."""

    airframe: Airframe = field(default_factory=Airframe)
    powertrain: Powertrain = field(default_factory=Powertrain)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    autopilot: AutopilotGains = field(default_factory=AutopilotGains)
    dt_s: float = 0.01
    home_lat_deg: float = 47.0
    home_lon_deg: float = 8.0
    home_alt_m: float = 450.0
    delta_t_isa_k: float = 0.0

    def __post_init__(self) -> None:
        if not 0.001 <= self.dt_s <= 0.02:
            raise ValueError(f"dt_s must be within [0.001, 0.02] s, got {self.dt_s!r}")


@dataclass(frozen=True)
class FlightRun:
    """A simulated flight: the canonical ``log``, its ``truth``, and what made them."""

    log: pd.DataFrame
    truth: pd.DataFrame
    plan: Plan
    config: SimConfig
    seed: int
    biases: ImuBiases
    thermals: tuple[Thermal, ...] = ()


def level_drag_n(af: Airframe, airspeed: float, rho: float) -> float:
    """Drag in level unaccelerated flight: ``D = qbar S CD(W / (qbar S))``."""
    qs = 0.5 * rho * airspeed**2 * af.wing_area_m2
    return qs * float(af.polar.cd(af.weight_n / qs))


def trim_throttle(af: Airframe, pt: Powertrain, airspeed: float, rho: float) -> float:
    """Duty at which thrust equals level-flight drag (Brent's method on the balance)."""
    drag = level_drag_n(af, airspeed, rho)

    def excess(d: float) -> float:
        return balance(pt, d, airspeed, rho).thrust_n - drag

    lo = max(pt.fold_below_duty, 0.06)
    if excess(1.0) <= 0.0:
        return 1.0
    if excess(lo) >= 0.0:
        return lo
    return float(brentq(excess, lo, 1.0, xtol=1e-6))


def _check_feasible(plan: Plan, af: Airframe, rho: float) -> None:
    v_min = af.min_airspeed_m_s(rho)
    if plan.start_airspeed_m_s < v_min:
        raise PlanError(f"start_airspeed_m_s: {plan.start_airspeed_m_s:g} m/s is below this "
                        f"aircraft's minimum {v_min:.1f} m/s")
    for i, p in enumerate(plan.phases, start=1):
        if p.airspeed_m_s is None:
            continue
        v_min = af.min_airspeed_m_s(rho, math.radians(p.bank_deg))
        if p.airspeed_m_s < v_min:
            raise PlanError(f"phase[{i}].airspeed_m_s: {p.airspeed_m_s:g} m/s is below this "
                            f"aircraft's minimum {v_min:.1f} m/s (bank {p.bank_deg:g} deg)")


def _thermal_for(p: Phase, t: float, pn: float, pe: float, heading: float) -> Thermal:
    """A thermal centred on the circle that ``p`` flies from (pn, pe) at ``heading``."""
    assert p.thermal is not None and p.airspeed_m_s is not None
    bank = math.radians(p.bank_deg)
    radius = p.airspeed_m_s**2 / (G0 * math.tan(abs(bank)))
    side = math.copysign(1.0, bank)
    return Thermal(pn - side * radius * math.sin(heading), pe + side * radius * math.cos(heading),
                   t, p.thermal.updraft_m_s, p.thermal.radius_m, p.thermal.rise_s)


def simulate(plan: Plan = DEFAULT_PLAN, config: SimConfig | None = None,
             seed: int = 0) -> FlightRun:
    """Fly ``plan`` and return its canonical log and truth (deterministic for a seed).

    Parameters
    ----------
    plan : Plan
        The flight plan (default :data:`hw_sim.flight.plan.DEFAULT_PLAN`).
    config : SimConfig, optional
        Aircraft, powertrain, sensors, autopilot, field and step (default ``SimConfig()``).
    seed : int
        Seed (>= 0) of the turbulence, the IMU biases and the sensor noise (three independent
        streams spawned from one :class:`numpy.random.SeedSequence`).

    Returns
    -------
    FlightRun
        ``log`` (canonical FlightLog, one row per step) and ``truth`` (same index).

    Raises
    ------
    PlanError
        If a phase asks for an airspeed below the stall-limited minimum, or the aircraft
        reaches the ground.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    cfg = config or SimConfig()
    af, dt = cfg.airframe, cfg.dt_s
    rng_turb, rng_bias, rng_sens = (np.random.default_rng(s)
                                    for s in np.random.SeedSequence(seed).spawn(3))
    steps = [max(int(round(p.duration_s / dt)), 1) for p in plan.phases]
    n = int(sum(steps))
    phase_of = np.repeat(np.arange(len(steps)), steps)
    starts = set(np.cumsum([0, *steps[:-1]]).tolist())

    h0 = plan.start_altitude_agl_m
    atm0 = isa(cfg.home_alt_m + h0, cfg.delta_t_isa_k)
    _check_feasible(plan, af, float(atm0.density_kg_m3))
    wind = WindField(plan.wind.north_m_s, plan.wind.east_m_s, plan.wind.down_m_s,
                     shear_n_per_s=plan.wind.shear_n_per_s,
                     shear_e_per_s=plan.wind.shear_e_per_s, ref_height_m=h0)
    # frozen in the air mass, which moves with the constant wind
    turb = frozen_turbulence(h0, plan.wind.turbulence_w20_m_s, wind.north_m_s, wind.east_m_s,
                             rng_turb)

    state0 = _initial_state(plan, cfg, wind, turb, float(atm0.density_kg_m3))
    air = _Atmosphere(cfg.home_alt_m, cfg.delta_t_isa_k)
    rows, wind = _fly(plan, cfg, wind, turb, air, state0, phase_of, starts)

    rec = np.array(rows, dtype=float)
    # pressure and temperature are output only: interpolated for all rows at once
    alt = rec[:, TRUTH_COLUMNS.index("alt_m")]
    rec[:, TRUTH_COLUMNS.index("pressure_pa")], rec[:, TRUTH_COLUMNS.index("temperature_k")] = \
        air.pressure_temperature(alt)
    truth = pd.DataFrame(rec, columns=list(TRUTH_COLUMNS),
                         index=pd.Index(np.arange(n) * dt, name="time_s"))
    truth["phase_index"] = truth["phase_index"].astype(int)
    truth.insert(0, "phase", [plan.phases[i].label for i in phase_of])
    biases = draw_biases(cfg.sensors, rng_bias)
    for i, ax in enumerate("xyz"):
        truth[f"gyro_bias_{ax}"] = biases.gyro[i]
    for i, ax in enumerate("xyz"):
        truth[f"accel_bias_{ax}"] = biases.accel[i]
    home = (cfg.home_lat_deg, cfg.home_lon_deg, cfg.home_alt_m)
    log = measure(truth, cfg.sensors, biases, dt, home, rng_sens)
    return FlightRun(log=log, truth=truth, plan=plan, config=cfg, seed=seed, biases=biases,
                     thermals=wind.thermals)


# quaternion body -> NED, ground velocity NED (m/s), position NED (m), ESC duty
_State = tuple[Quat, float, float, float, float, float, float, float]


def _initial_state(plan: Plan, cfg: SimConfig, wind: WindField, turb: FrozenTurbulence,
                   rho0: float) -> _State:
    """Wings level, level flight at the start airspeed and heading, in the wind and gust at
    the start: (quat, vn, ve, vd, pn, pe, pd, duty); trimmed throttle if the first phase is
    powered."""
    af, pt = cfg.airframe, cfg.powertrain
    h0 = plan.start_altitude_agl_m
    v0 = plan.start_airspeed_m_s
    alpha0 = float(af.polar.alpha_for_cl(af.weight_n / (0.5 * rho0 * v0**2 * af.wing_area_m2)))
    psi0 = math.radians(plan.start_heading_deg)
    quat = quat_from_euler(psi0, alpha0, 0.0)
    w0 = wind.at(0.0, 0.0, 0.0, h0)
    g0n, g0e, _ = turb.at(0.0, 0.0, -h0)
    vn, ve = v0 * math.cos(psi0) + w0[0] + g0n, v0 * math.sin(psi0) + w0[1] + g0e
    first = plan.phases[0]
    powered = first.kind != "glide" and not (first.kind == "circle" and not first.throttle)
    duty = trim_throttle(af, pt, v0, rho0) if powered else 0.0
    return quat, vn, ve, 0.0, 0.0, 0.0, -h0, duty


def _fly(plan: Plan, cfg: SimConfig, wind: WindField, turb: FrozenTurbulence, air: _Atmosphere,
         state0: _State, phase_of: np.ndarray,
         starts: set[int]) -> tuple[list[tuple[float, ...]], WindField]:
    """The time steps: aerodynamics, powertrain, autopilot and the strapdown integration;
    one truth row per step, and the wind field with the thermals entered on the way."""
    af, pt, dt, mass = cfg.airframe, cfg.powertrain, cfg.dt_s, cfg.airframe.mass_kg
    quat, vn, ve, vd, pn, pe, pd_, duty = state0
    used_ah = 0.0
    omega_prev: float | None = None
    ap = Autopilot(cfg.autopilot, af)
    rows: list[tuple[float, ...]] = []
    for k in range(len(phase_of)):
        t = k * dt
        i_ph = int(phase_of[k])
        phase = plan.phases[i_ph]
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = dcm = quat_to_dcm(quat)
        yaw, pitch, roll = dcm_to_euler(dcm)
        wn, we, wd = wind.at(pn, pe, t, -pd_)
        gn, ge, gd = turb.at(pn - wind.north_m_s * t, pe - wind.east_m_s * t,
                             pd_ - wind.down_m_s * t)
        wn, we, wd = wn + gn, we + ge, wd + gd
        an_, ae_, ad_ = vn - wn, ve - we, vd - wd  # air-relative velocity, NED
        ub = r00 * an_ + r10 * ae_ + r20 * ad_
        vb = r01 * an_ + r11 * ae_ + r21 * ad_
        wb = r02 * an_ + r12 * ae_ + r22 * ad_
        speed = math.sqrt(ub * ub + vb * vb + wb * wb)
        alpha, beta = math.atan2(wb, ub), math.asin(vb / speed)
        height = -pd_
        if height < 0.0:
            raise PlanError(f"phase[{i_ph + 1}] ({phase.label}): the aircraft reaches the "
                            f"ground at t = {t:.1f} s")
        rho = air.density(cfg.home_alt_m + height)
        aero = aero_forces(af, rho, speed, alpha, beta)
        prop = balance(pt, duty, ub, rho, used_ah, omega_prev)
        fx, fy, fz = (aero.fx_n + prop.thrust_n) / mass, aero.fy_n / mass, aero.fz_n / mass
        accn = r00 * fx + r01 * fy + r02 * fz
        acce = r10 * fx + r11 * fy + r12 * fz
        accd = r20 * fx + r21 * fy + r22 * fz + G0
        state = FlightState(
            t_s=t, pos_n_m=pn, pos_e_m=pe, vel_n_m_s=vn, vel_e_m_s=ve,
            airspeed_m_s=speed, alpha=alpha, beta=beta, roll=roll, pitch=pitch, yaw=yaw,
            height_m=height, climb_rate_m_s=-vd,
            air_path_rad=math.asin(max(-1.0, min(1.0, -ad_ / speed))),
            air_turn_rate_rad_s=(an_ * acce - ae_ * accn) / max(an_ * an_ + ae_ * ae_, 1e-6),
            rho_kg_m3=rho, thrust_n=prop.thrust_n, drag_n=aero.drag_n)
        if k in starts:
            trim = 0.0
            if phase.kind == "cruise" and phase.airspeed_m_s is not None:
                trim = trim_throttle(af, pt, phase.airspeed_m_s, rho)
            orbit = None
            if phase.thermal is not None:
                th = _thermal_for(phase, t, pn, pe, math.atan2(ae_, an_))
                wind = wind.with_thermal(th)
                orbit = Orbit(th.center_n_m, th.center_e_m, t, wind.north_m_s, wind.east_m_s)
            ap.enter(phase, state, trim, orbit)
        cmd = ap.step(state, dt)
        p, q, r = body_rates(roll, pitch, cmd.roll_rate, cmd.pitch_rate, cmd.yaw_rate)
        rows.append((i_ph, pn, pe, pd_, cfg.home_alt_m + height, vn, ve, vd, accn, acce, accd,
                     roll, pitch, yaw, *quat, p, q, r, fx, fy, fz, speed, alpha, beta,
                     wn, we, wd, aero.cl, aero.cd, aero.cy, aero.lift_n, aero.drag_n,
                     aero.side_n, aero.fx_n, aero.fy_n, aero.fz_n, prop.thrust_n, rho, math.nan,
                     math.nan, cmd.throttle, duty, prop.rpm, prop.prop_torque_nm,
                     prop.advance_ratio, prop.bus_voltage_v, prop.bus_current_a,
                     prop.motor_current_a, used_ah))
        # strapdown step (exactly what the IMU integrates to)
        vn1, ve1, vd1 = vn + dt * accn, ve + dt * acce, vd + dt * accd
        pn, pe, pd_ = pn + 0.5 * dt * (vn + vn1), pe + 0.5 * dt * (ve + ve1), \
            pd_ + 0.5 * dt * (vd + vd1)
        vn, ve, vd = vn1, ve1, vd1
        quat = quat_normalized(quat_mul(quat, quat_from_rotvec(p * dt, q * dt, r * dt)))
        duty = float(pt.esc.slew(duty, cmd.throttle, dt))
        used_ah += prop.bus_current_a * dt / 3600.0
        omega_prev = None if prop.folded else prop.omega_rad_s
    return rows, wind


class _Atmosphere:
    """ISA + dT by linear interpolation of a 1 m table built with :func:`models.atmosphere.isa`
    (relative error < 1e-8 for density; outside the table it calls ``isa`` directly)."""

    def __init__(self, base_m: float, delta_t_k: float) -> None:
        self.h = np.arange(max(base_m - 100.0, -600.0), min(base_m + 4000.0, 19000.0), 1.0)
        self.h_lo, self.h_hi = float(self.h[0]), float(self.h[-1])
        self.dt = delta_t_k
        st = isa(self.h, delta_t_k)
        self.rho = np.asarray(st.density_kg_m3)
        self.p = np.asarray(st.pressure_pa)
        self.t = np.asarray(st.temperature_k)

    def density(self, alt_m: float) -> float:
        """Density at ``alt_m`` above mean sea level (the step loop's one call)."""
        if not self.h_lo <= alt_m <= self.h_hi:
            return float(isa(alt_m, self.dt).density_kg_m3)
        return float(np.interp(alt_m, self.h, self.rho))

    def pressure_temperature(self, alt_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pressure, temperature) at the altitudes ``alt_m`` (an array) above mean sea level:
        the same numbers as interpolating, or calling ``isa`` at, each one alone."""
        p, t = np.interp(alt_m, self.h, self.p), np.interp(alt_m, self.h, self.t)
        for i in np.flatnonzero(~((self.h_lo <= alt_m) & (alt_m <= self.h_hi))):
            st = isa(float(alt_m[i]), self.dt)
            p[i], t[i] = float(st.pressure_pa), float(st.temperature_k)
        return p, t
