"""The turbulence floor of a calibration learned on circles, measured from the log.

On a circle flown again and again in the same air, the gusts' first harmonic along the circle
(their mean along the track and across it) gives the ground velocities of a pitot-gain error
``ds`` and a heading error ``dpsi`` in a constant wind, so no estimator that sees only the GPS,
the pitot and the heading can separate them (``hw_sim/flight/turn_alias.py``, measured in
``benchmarks/wind_turn_alias.py``: on simulated circling flights the filter's scale error
follows that part with correlation 0.95). For one circle of radius ``R`` in a gust field of
correlation ``C(r) = sigma^2 exp(-r / L)`` (the Dryden form of MIL-F-8785C, sec. 3.7.2) with
``R << L``::

    Var(ds V) = Var(dpsi V) = (4 / (3 pi)) g R,         g = sigma^2 / L      (1)

Both the gain's and the offset's parts are then ``sigma_h = sqrt(4 g R / (3 pi))`` of wind,
and, since the along-track and the across-track unit vectors are orthonormal, their wind
error is ``sigma_h^2 I`` in the horizontal whatever the heading.

``g`` is measured from the wind triangle at the GPS fixes: ``w_k = v_gps,k - R_b2n,k v_b,k``
with the body air velocity ``v_b = s p (cos a cos b, sin b, sin a cos b)`` (the estimate's
scale ``s``, the pitot ``p``, its alpha ``a`` and beta ``b``, the heading corrected by its
offset). Its increment along the track between fixes ``r`` metres of air path apart has the
structure function of the gusts plus twice the white noise of the GPS and the pitot::

    E[((w_j - w_i) . t)^2] = c0 + 2 g r        (r << L; t the unit air velocity)      (2)

fitted by least squares to the mean squares at lags of 1..``MAX_LAG`` fixes with ``r`` under
``MAX_PATH_M`` (the air path ``r`` from the integrated air velocity). (2) is the exponential
correlation's ``2 sigma^2 (1 - exp(-r / L))`` to first order (a Kolmogorov field, ``r^(2/3)``,
is steeper at small ``r``: (2) then gives its slope over 0-25 m).

The radius is the median of ``V / |dpsi/dt|`` over the rows that turn faster than
``TURN_RATE_RAD_S``; with fewer than ``MIN_TURNING`` of the airborne rows turning the
calibration is not learned on circles and the floor is not applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation.wind.model import U_ROT, rotate_heading
from estimation.wind.options import WindOptions

MAX_LAG = 8
MAX_PATH_M = 25.0
TURN_RATE_RAD_S = 0.1
MIN_TURNING = 0.2
MIN_PAIRS = 50


@dataclass(frozen=True)
class TurbulenceFloor:
    """The measured gust rate and the floor it sets (module docstring).

    Attributes
    ----------
    gust_rate_m_s2 : float
        ``g = sigma^2 / L`` of (2), m^2/s^2 per m of air path (clipped at 0; NaN when too few
        fix pairs).
    white_m2_s2 : float
        ``c0`` of (2): twice the white noise of the triangle's along-track component.
    gust_rate_d_m_s2, white_d_m2_s2 : float
        The same fit to the down component's increments (the vertical gusts' rate).
    radius_m : float
        Median turn radius (inf when the flight does not circle).
    turning : float
        Fraction of the airborne rows that turn.
    speed_m_s : float
        Median airspeed ``V``.
    wind_std_m_s : float
        ``sigma_h`` of (1); 0 when the floor does not apply.
    """

    gust_rate_m_s2: float
    white_m2_s2: float
    gust_rate_d_m_s2: float
    white_d_m2_s2: float
    radius_m: float
    turning: float
    speed_m_s: float
    wind_std_m_s: float

    @property
    def relative(self) -> float:
        """``sigma_h / V``: the floor of the scale's relative sigma and of the heading
        offset's (rad)."""
        return self.wind_std_m_s / self.speed_m_s if self.speed_m_s > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN and inf become None)."""
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None
        return {"gust_rate_m_s2": num(self.gust_rate_m_s2), "white_m2_s2": num(self.white_m2_s2),
                "gust_rate_d_m_s2": num(self.gust_rate_d_m_s2),
                "white_d_m2_s2": num(self.white_d_m2_s2),
                "radius_m": num(self.radius_m), "turning": num(self.turning),
                "speed_m_s": num(self.speed_m_s), "wind_std_m_s": num(self.wind_std_m_s),
                "scale_floor": num(self.relative),
                "heading_floor_deg": num(math.degrees(self.relative))}


def air_velocity_ned(u: NDArray[np.float64], speed: NDArray[np.float64],
                     alpha: NDArray[np.float64], beta: NDArray[np.float64],
                     heading_offset: NDArray[np.float64]) -> NDArray[np.float64]:
    """``Rz(-dpsi) R_b2n (V cos a cos b, V sin b, V sin a cos b)`` per row (N, 3), with
    ``R_b2n`` from the filter's input array ``u`` (:data:`estimation.wind.model.INPUTS`)."""
    vb = speed[:, None] * np.column_stack([np.cos(alpha) * np.cos(beta), np.sin(beta),
                                           np.sin(alpha) * np.cos(beta)])
    rot = u[:, U_ROT:U_ROT + 9].reshape(-1, 3, 3)
    air = np.einsum("kij,kj->ki", rot, vb)
    air[:, 0], air[:, 1] = rotate_heading(air[:, 0], air[:, 1], heading_offset)
    return air


def structure_fit(t: NDArray[np.float64], wind_raw: NDArray[np.float64],
                  air: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """``(g, c0, g_d, c0_d)``: (2) fitted to the along-track increments of the raw triangle
    ``wind_raw`` (M, 3), and the same form to its down component's, at the fix times ``t``
    (M,) with the air velocity ``air`` (M, 3); NaN where fewer than :data:`MIN_PAIRS`
    pairs at two lags or more."""
    nan4 = (math.nan,) * 4
    if t.size < MAX_LAG + 2:
        return nan4
    dt = np.diff(t)
    path = np.vstack([np.zeros((1, 3)), np.cumsum(0.5 * (air[1:] + air[:-1]) * dt[:, None],
                                                  axis=0)])
    step = float(np.median(dt))
    r_mean, d_along, d_down = [], [], []
    for k in range(1, MAX_LAG + 1):
        r = np.linalg.norm(path[k:, :2] - path[:-k, :2], axis=1)
        ah = 0.5 * (air[k:, :2] + air[:-k, :2])
        norm = np.linalg.norm(ah, axis=1)
        ok = (t[k:] - t[:-k] < (k + 0.5) * step) & (r < MAX_PATH_M) & (norm > 0)
        if ok.sum() < MIN_PAIRS:
            continue
        dw = wind_raw[k:][ok] - wind_raw[:-k][ok]
        along = np.einsum("ki,ki->k", dw[:, :2], ah[ok] / norm[ok, None])
        r_mean.append(float(np.mean(r[ok])))
        d_along.append(float(np.mean(along * along)))
        d_down.append(float(np.mean(dw[:, 2] * dw[:, 2])))
    if len(r_mean) < 2:
        return nan4
    a = np.column_stack([np.ones(len(r_mean)), 2.0 * np.asarray(r_mean)])
    (c0, g), *_ = np.linalg.lstsq(a, np.asarray(d_along), rcond=None)
    (c0d, gd), *_ = np.linalg.lstsq(a, np.asarray(d_down), rcond=None)
    return max(float(g), 0.0), float(c0), max(float(gd), 0.0), float(c0d)


def turn_radius(t: NDArray[np.float64], yaw: NDArray[np.float64],
                speed: NDArray[np.float64], airborne: NDArray[np.bool_]) -> tuple[float, float]:
    """``(median radius, turning fraction)`` over the airborne rows (module docstring)."""
    if t.size < 3 or not airborne.any():
        return math.inf, 0.0
    rate = np.abs(np.gradient(np.unwrap(yaw), t))
    turning = airborne & (rate > TURN_RATE_RAD_S) & np.isfinite(speed)
    frac = float(turning.sum() / airborne.sum())
    if frac < MIN_TURNING:
        return math.inf, frac
    return float(np.median(speed[turning] / rate[turning])), frac


def measure(t: NDArray[np.float64], u: NDArray[np.float64], yaw: NDArray[np.float64],
            gps_velocity: NDArray[np.float64], pitot: NDArray[np.float64],
            scale: NDArray[np.float64], alpha: NDArray[np.float64], beta: NDArray[np.float64],
            heading_offset: NDArray[np.float64], airborne: NDArray[np.bool_]
            ) -> TurbulenceFloor:
    """The floor of a log from the estimate's arrays (all per log row; module docstring)."""
    speed = scale * pitot
    fixes = airborne & np.isfinite(gps_velocity).all(axis=1) & np.isfinite(speed) & \
        np.isfinite(alpha) & np.isfinite(beta) & np.isfinite(heading_offset)
    rows = np.flatnonzero(fixes)
    air = air_velocity_ned(u[rows], speed[rows], alpha[rows], beta[rows],
                           heading_offset[rows])
    g, c0, gd, c0d = structure_fit(t[rows], gps_velocity[rows] - air, air)
    radius, turning = turn_radius(t, yaw, speed, airborne & np.isfinite(speed))
    v = float(np.median(speed[rows])) if rows.size else math.nan
    sigma = math.sqrt(4.0 * g * radius / (3.0 * math.pi)) \
        if math.isfinite(g) and math.isfinite(radius) else 0.0
    return TurbulenceFloor(gust_rate_m_s2=g, white_m2_s2=c0, gust_rate_d_m_s2=gd,
                           white_d_m2_s2=c0d, radius_m=radius, turning=turning, speed_m_s=v,
                           wind_std_m_s=sigma)


def measured_noise(options: WindOptions, floor: TurbulenceFloor) -> WindOptions:
    """``options`` with the wind walks and the horizontal white noises taken from the log's
    structure functions (``noise_from_log``; module docstring):

    - walks: a frozen field flown through at ``V`` has, at small lags, the increments of a
      random walk of ``q^2 = 2 g V`` (``D(tau) = 2 g V tau``), so ``wind_walk_h = sqrt(2 g V)``
      and ``wind_walk_d = sqrt(2 g_d V)``, each at least ``wind_walk_min_m_s_sqrt_s``;
    - white noise: ``c0 = 2 (sigma_gps,h^2 + sigma_pitot^2)`` (the along-track component of
      both is white), so both stated sigmas are scaled by one factor ``sqrt(c0 / (2
      (sigma_gps,h^2 + sigma_pitot^2)))``, kept within [0.1, 10]: their ratio stays the
      data sheets'.

    Unchanged where a rate or ``c0`` could not be measured. The rates are the first pass's
    (filtered); ``summary()["turbulence_floor"]`` reports the second pass's, which can differ
    (on the default simulated flight 0.0007 against 0.0001 m/s^2)."""
    o, v = options, floor.speed_m_s
    changes: dict[str, Any] = {}
    lo = float(o.wind_walk_min_m_s_sqrt_s)
    for name, g in (("wind_walk_h_m_s_sqrt_s", floor.gust_rate_m_s2),
                    ("wind_walk_d_m_s_sqrt_s", floor.gust_rate_d_m_s2)):
        if math.isfinite(g) and math.isfinite(v) and v > 0:
            changes[name] = max(math.sqrt(2.0 * g * v), lo)
    stated = 2.0 * (o.gps_vel_std_h_m_s ** 2 + o.airspeed_std_m_s ** 2)
    c0 = floor.white_m2_s2
    if math.isfinite(c0) and c0 > 0:
        f = min(max(math.sqrt(c0 / stated), 0.1), 10.0)
        changes["gps_vel_std_h_m_s"] = o.gps_vel_std_h_m_s * f
        changes["airspeed_std_m_s"] = o.airspeed_std_m_s * f
    return replace(o, **changes)
