"""The propulsion model in flight: thrust and propulsive power from airspeed, density and
electrical power (and rpm where logged), with their uncertainty.

With rpm (n = rpm / 60)::

    J = V / (n D),    T = CT(J, rpm) rho n^2 D^4,    sigma_T = se_CT(J, rpm) rho n^2 D^4

Without rpm, the operating point follows from the electrical power through the fitted total
efficiency (propeller x motor x ESC, :attr:`PropulsionModel.eta_total_fit`): thrust power
T V = eta_total(J) P_el and T = CT(J) rho n^2 D^4 with n = V / (J D) give one equation in J,

.. math:: g(J) = CT(J)\\,\\rho V^3 D^2 / J^2 - \\eta_{total}(J)\\,P_{el} = 0,

solved by bisection on the model's J range (vectorised; ``g`` falls with J where CT falls and
eta_total rises, so the root is unique there), then ``T = eta_total(J) P_el / V``. Where the
fits have an rpm term, ``rpm = 60 V / (J D)`` and J are iterated to a fixed point. The
uncertainty is the delta method through the implicit function theorem: with the curve
parameters theta (CT's and eta_total's, fitted separately and taken as independent),
``dJ/dtheta = -g_theta / g_J`` and ``var T = sum_blocks (dT/dtheta)' C (dT/dtheta)``, plus
``(rmse_eta_total P_el / V)^2``: eta_total(J, rpm) is an empirical surface (the drive's
efficiency varies with rpm beyond the fit's linear term), so a flight point misses it about
as much as the bench points do (on the simulator without this term the thrust error was
2.4 sigma on average; with it the 2-sigma coverage is in tests/test_propulsion_flight.py).

With neither rpm nor current (a log with the throttle command and the battery voltage only),
:func:`thrust_from_throttle` solves the drive's torque balance from the fitted motor
constants (:func:`models.operating_point.operating_point`), the throttle mapped onto the
motor fit's ESC pulse range.

Samples whose J or rpm falls outside the ranges the bench data covered (or with no root in
them) are NaN and ``in_range`` False: flagged, never extrapolated silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models._roots import bisect_falling
from models.curvefit import CurveFit
from models.operating_point import operating_point
from models.propulsion import PropulsionModel
from models.types import Array

RPM_ITERATIONS = 6


@dataclass(frozen=True)
class FlightThrust:
    """Thrust in flight, per sample (arrays of the inputs' shape).

    Attributes
    ----------
    thrust_n, thrust_std_n : ndarray
        Thrust and its 1-sigma model uncertainty.
    power_w, power_std_w : ndarray
        Propulsive (thrust) power T V and its 1-sigma uncertainty.
    j, rpm : ndarray
        Advance ratio and rpm (given, or solved).
    in_range : ndarray of bool
        False where J is outside the model's range (the other arrays are NaN there).
    method : str
        ``"rpm"``, ``"eta_total"`` or ``"throttle"``.
    """

    thrust_n: Array
    thrust_std_n: Array
    power_w: Array
    power_std_w: Array
    j: Array
    rpm: Array
    in_range: NDArray[np.bool_]
    method: str


def _row_var(fit: CurveFit, x: Array) -> Array:
    """``x' C x`` for design rows ``x`` (..., p)."""
    return np.einsum("...i,ij,...j->...", x, np.asarray(fit.covariance), x)


def _eval(fit: CurveFit, j: Array, rpm: Array | None) -> Array:
    return np.asarray(fit.predict(j, None if fit.rpm_ref is None else rpm, extrapolate=True))


def _rpm_ok(model: PropulsionModel, rpm: Array) -> NDArray[np.bool_]:
    """Inside the rpm range of every fit with an rpm term."""
    ok = np.isfinite(rpm)
    for f in (model.ct_fit, model.eta_total_fit):
        if f is not None and f.rpm_range is not None:
            ok &= (rpm >= f.rpm_range[0]) & (rpm <= f.rpm_range[1])
    return ok


def _design(fit: CurveFit, j: Array, rpm: Array | None) -> Array:
    return fit._design(j, None if fit.rpm_ref is None else rpm, True)


def thrust_in_flight(
    model: PropulsionModel, airspeed_m_s: ArrayLike, rho_kg_m3: ArrayLike,
    electrical_power_w: ArrayLike | None = None, rpm: ArrayLike | None = None,
) -> FlightThrust:
    """Thrust and propulsive power with their uncertainty (equations in the module docstring).

    Parameters
    ----------
    model : PropulsionModel
        A fitted model (not a static one: flight needs J > 0).
    airspeed_m_s, rho_kg_m3 : array_like
        True airspeed and air density.
    electrical_power_w : array_like, optional
        Battery / ESC input power V I; needed without rpm.
    rpm : array_like, optional
        Logged motor speed; with it the thrust comes from CT alone.
    """
    if model.static:
        raise ValueError("a static-stand model (J = 0 only) cannot give thrust in flight")
    d = model.prop_diameter_m
    v = np.asarray(airspeed_m_s, dtype=np.float64)
    rho = np.asarray(rho_kg_m3, dtype=np.float64)
    lo, hi = model.j_range
    if rpm is not None:
        v, rho, r = np.broadcast_arrays(v, rho, np.asarray(rpm, dtype=np.float64))
        n = r / 60.0
        with np.errstate(divide="ignore", invalid="ignore"):
            j = np.where(n > 0, v / (n * d), np.nan)
        ok = np.isfinite(j) & (j >= lo) & (j <= hi) & (rho > 0) & _rpm_ok(model, r)
        jj = np.where(ok, j, lo)
        scale = rho * n**2 * d**4
        t = _eval(model.ct_fit, jj, r) * scale
        t_std = np.sqrt(_row_var(model.ct_fit, _design(model.ct_fit, jj, r))) * scale
        return _result(t, t_std, v, j, r, ok, "rpm")
    if electrical_power_w is None:
        raise ValueError("give the rpm or the electrical power")
    if model.eta_total_fit is None:
        raise ValueError("without rpm the model needs eta_total (fit it with voltage and "
                         "current in the bench data)")
    v, rho, p = np.broadcast_arrays(v, rho, np.asarray(electrical_power_w, dtype=np.float64))
    ct_f, et_f = model.ct_fit, model.eta_total_fit
    usable = (v > 0) & (rho > 0) & (p > 0) & np.isfinite(v + rho + p)
    k = np.where(usable, rho * v**3 * d**2, np.nan)

    def g(jv: Array, rv: Array) -> Array:
        return _eval(ct_f, jv, rv) * k / jv**2 - _eval(et_f, jv, rv) * p

    r = np.full(v.shape, ct_f.rpm_ref or et_f.rpm_ref or 0.0)
    j = np.full(v.shape, np.nan)
    for _ in range(RPM_ITERATIONS):
        a, b = np.full(v.shape, max(lo, 1e-3)), np.full(v.shape, hi)
        ga, gb = g(a, r), g(b, r)
        bracket = usable & (ga >= 0) & (gb <= 0)

        def g_at(jv: Array, rv: Array = r) -> Array:  # this pass's rpm, bound now
            return g(jv, rv)

        root = bisect_falling(g_at, a, b)
        j = np.where(bracket, root, np.nan)
        r = np.where(bracket, 60.0 * v / (np.where(bracket, j, 1.0) * d), r)
    ok = np.isfinite(j) & _rpm_ok(model, r)
    jj = np.where(ok, j, 0.5 * (lo + hi))
    eta = _eval(et_f, jj, r)
    t = eta * p / v
    # delta method: derivatives in J by central differences, in theta by the design rows
    h = 1e-6 * max(hi - lo, 1e-3)
    g_j = (g(jj + h, r) - g(jj - h, r)) / (2 * h)
    eta_j = (_eval(et_f, jj + h, r) - _eval(et_f, jj - h, r)) / (2 * h)
    x_ct, x_et = _design(ct_f, jj, r), _design(et_f, jj, r)
    dj_dct = -(k / jj**2)[..., None] * x_ct / g_j[..., None]
    dj_det = (p[..., None] * x_et) / g_j[..., None]
    dt_dct = (p / v * eta_j)[..., None] * dj_dct
    dt_det = (p / v)[..., None] * (x_et + eta_j[..., None] * dj_det)
    # + the scatter of the bench points about the eta_total surface (lack of fit)
    t_std = np.sqrt(_row_var(ct_f, dt_dct) + _row_var(et_f, dt_det)
                    + (et_f.rmse * p / v) ** 2)
    return _result(t, t_std, v, j, r, ok, "eta_total")


def thrust_from_throttle(
    model: PropulsionModel, airspeed_m_s: ArrayLike, rho_kg_m3: ArrayLike,
    throttle: ArrayLike, bus_voltage_v: ArrayLike,
) -> FlightThrust:
    """Thrust from the throttle command (0..1) and the battery (bus) voltage.

    The throttle is taken as the ESC duty command, mapped onto the motor fit's pulse range,
    ``pulse = p_min + throttle (p_max - p_min)``; the operating point is that of
    :func:`models.operating_point.operating_point` with the bus voltage as the source (no
    source resistance: the logged voltage is already the sagged one). ValueError when the
    model has no CP or no motor constants, or for a throttle outside [0, 1].
    """
    if model.motor_fit is None:
        raise ValueError("thrust from the throttle needs the motor constants in the model "
                         "(fit it on bench data with voltage, current, torque and throttle)")
    thr = np.asarray(throttle, dtype=np.float64)
    if not (np.all(np.isfinite(thr)) and np.all((thr >= 0) & (thr <= 1))):
        raise ValueError("throttle must be within [0, 1]")
    esc = model.motor_fit.esc
    pulse = esc.pulse_min_us + thr * (esc.pulse_max_us - esc.pulse_min_us)
    op = operating_point(model, pulse, airspeed_m_s, rho_kg_m3, bus_voltage_v)
    v = np.broadcast_to(np.asarray(airspeed_m_s, dtype=np.float64), op.thrust_n.shape)
    return _result(np.asarray(op.thrust_n), np.asarray(op.thrust_std_n), v, np.asarray(op.j),
                   np.asarray(op.rpm), np.asarray(op.in_range), "throttle")


def _result(t: Array, t_std: Array, v: Array, j: Array, r: Array, ok: NDArray[np.bool_],
            method: str) -> FlightThrust:
    nan = math.nan
    t, t_std = np.where(ok, t, nan), np.where(ok, t_std, nan)
    return FlightThrust(thrust_n=t, thrust_std_n=t_std, power_w=t * v, power_std_w=t_std * v,
                        j=np.where(ok, j, nan), rpm=np.where(ok, r, nan), in_range=ok,
                        method=method)
