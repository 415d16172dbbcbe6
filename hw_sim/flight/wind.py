"""Wind for the flight simulator: constant vector (optionally sheared linearly with height) +
thermal updrafts + Dryden turbulence.

``w_ned(p, t) = w_const + shear (h - h_ref) + sum_i w_thermal_i(p, t) + R_z(psi) g(t)``

Thermal (positive up, so it enters NED as ``-w`` in the down component): a Gaussian radial
profile, the usual smooth simplification of Allen's bell-shaped updraft [Allen06]_, whose
centre drifts with the horizontal constant wind and which fades in over ``rise_s``::

    w(r, t) = w_core s(t) exp(-(r / R)^2),  r = |p_h - c0 - w_const,h (t - t0)|,
    s = smoothstep((t - t0) / rise_s) = 3 x^2 - 2 x^3 (x clipped to [0, 1])

Turbulence: the Dryden forming filters of MIL-F-8785C [MIL8785C]_ sec. 3.7 (the same in
MIL-HDBK-1797 [MIL1797]_ Appendix A with half the lateral scale lengths), low-altitude
model (10 ft < h < 1000 ft, h in ft)::

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    H_u(s) ~ 1 / (1 + (L_u/V) s)
    H_v(s) ~ (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2,   H_w the same with L_w

W20 is the wind speed at 20 ft: 15 kt light, 30 kt moderate, 45 kt severe. The filters are
discretised impulse-invariantly (:func:`scipy.signal.cont2discrete`) and driven by white
noise, and each output is scaled so that its stationary variance is exactly sigma^2 (computed
from the discrete impulse response), which fixes the amplitude independently of the white-noise
normalisation. The gusts are generated "frozen" along the flight (Taylor's hypothesis) at the
plan's nominal airspeed and height, with a warm-up of five filter time constants so that they
start stationary; u is along the air-relative heading, v to the right, w down. This is what
a straight flight feels; the flight simulator itself uses the frozen field of
:mod:`hw_sim.flight.turbulence` (same intensities and scale lengths), which a turning aircraft
samples correctly.

References
----------
.. [Allen06] M. J. Allen, "Updraft Model for Development of Autonomous Soaring Uninhabited Air
   Vehicles", AIAA 2006-1510 (NASA Dryden), 2006.
.. [MIL8785C] MIL-F-8785C, *Military Specification: Flying Qualities of Piloted Airplanes*,
   US DoD, 1980, sec. 3.7.2.
.. [MIL1797] MIL-HDBK-1797, *Flying Qualities of Piloted Aircraft*, US DoD, 1997.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import signal

FT = 0.3048
KT = 0.514444
W20_BY_NAME_M_S = {"none": 0.0, "light": 15.0 * KT, "moderate": 30.0 * KT,
                   "severe": 45.0 * KT}


@dataclass(frozen=True)
class Thermal:
    """A Gaussian updraft placed at ``(center_n_m, center_e_m)`` at time ``t_start_s``."""

    center_n_m: float
    center_e_m: float
    t_start_s: float
    updraft_m_s: float
    radius_m: float
    rise_s: float = 5.0

    def __post_init__(self) -> None:
        if not self.radius_m > 0 or not self.rise_s >= 0:
            raise ValueError("thermal radius_m must be > 0 and rise_s >= 0")

    def updraft(self, north_m: float, east_m: float, t_s: float, drift_n: float,
                drift_e: float) -> float:
        """Updraft (m/s, positive up) at a point; the centre drifts at (drift_n, drift_e)."""
        age = t_s - self.t_start_s
        if age <= 0.0:
            return 0.0
        x = 1.0 if self.rise_s == 0 else min(age / self.rise_s, 1.0)
        ramp = x * x * (3.0 - 2.0 * x)
        dn = north_m - self.center_n_m - drift_n * age
        de = east_m - self.center_e_m - drift_e * age
        return self.updraft_m_s * ramp * math.exp(-(dn * dn + de * de) / self.radius_m**2)


@dataclass(frozen=True)
class WindField:
    """NED wind at the reference height, a linear shear of the horizontal wind with height,
    plus thermals (the turbulence is added by the simulator)::

        w_h(h) = (north, east) + (shear_n, shear_e) (h - ref_height)

    (shear in (m/s)/m; the thermals drift with the wind at the reference height)."""

    north_m_s: float = 0.0
    east_m_s: float = 0.0
    down_m_s: float = 0.0
    thermals: tuple[Thermal, ...] = ()
    shear_n_per_s: float = 0.0
    shear_e_per_s: float = 0.0
    ref_height_m: float = 0.0

    def with_thermal(self, thermal: Thermal) -> WindField:
        return dataclasses.replace(self, thermals=(*self.thermals, thermal))

    def at(self, north_m: float, east_m: float, t_s: float,
           height_m: float | None = None) -> tuple[float, float, float]:
        """Mean wind (sheared + thermals) in NED at a height above ground (m; None: the
        reference height), m/s."""
        up = 0.0
        for th in self.thermals:
            up += th.updraft(north_m, east_m, t_s, self.north_m_s, self.east_m_s)
        dh = 0.0 if height_m is None else height_m - self.ref_height_m
        return (self.north_m_s + self.shear_n_per_s * dh, self.east_m_s + self.shear_e_per_s * dh,
                self.down_m_s - up)


@dataclass(frozen=True)
class DrydenScales:
    """Scale lengths (m) and intensities (m/s) of the low-altitude Dryden model."""

    length_u_m: float
    length_v_m: float
    length_w_m: float
    sigma_u_m_s: float
    sigma_v_m_s: float
    sigma_w_m_s: float


def dryden_scales(altitude_agl_m: float, w20_m_s: float) -> DrydenScales:
    """MIL-F-8785C low-altitude scale lengths and intensities (h clipped to 10..1000 ft)."""
    h_ft = min(max(altitude_agl_m / FT, 10.0), 1000.0)
    base = 0.177 + 0.000823 * h_ft
    l_uv = h_ft / base**1.2 * FT
    sigma_w = 0.1 * w20_m_s
    sigma_uv = sigma_w / base**0.4
    return DrydenScales(l_uv, l_uv, h_ft * FT, sigma_uv, sigma_uv, sigma_w)


def _filtered(white: NDArray[np.float64], num: list[float], den: list[float], dt_s: float,
              sigma: float) -> NDArray[np.float64]:
    b, a, _ = signal.cont2discrete((num, den), dt_s, method="impulse")
    b = np.atleast_1d(np.squeeze(b))
    a = np.atleast_1d(np.squeeze(a))
    impulse = np.zeros(white.size)
    impulse[0] = 1.0
    gain = math.sqrt(float(np.sum(signal.lfilter(b, a, impulse) ** 2)))
    return signal.lfilter(b, a, white) * (sigma / gain)


def dryden_gusts(n_samples: int, dt_s: float, airspeed_m_s: float, altitude_agl_m: float,
                 w20_m_s: float, rng: np.random.Generator) -> NDArray[np.float64]:
    """Dryden gust velocities (u, v, w) in m/s, shape (n_samples, 3); zeros if W20 = 0."""
    if w20_m_s <= 0.0 or n_samples == 0:
        return np.zeros((max(n_samples, 0), 3))
    sc = dryden_scales(altitude_agl_m, w20_m_s)
    v = airspeed_m_s
    t_u, t_v, t_w = sc.length_u_m / v, sc.length_v_m / v, sc.length_w_m / v
    warm = int(math.ceil(5.0 * max(t_u, t_v, t_w) / dt_s))
    total = n_samples + warm
    noise = rng.standard_normal((3, total))
    r3 = math.sqrt(3.0)
    u = _filtered(noise[0], [1.0], [t_u, 1.0], dt_s, sc.sigma_u_m_s)
    lat = _filtered(noise[1], [r3 * t_v, 1.0], [t_v * t_v, 2.0 * t_v, 1.0], dt_s,
                    sc.sigma_v_m_s)
    w = _filtered(noise[2], [r3 * t_w, 1.0], [t_w * t_w, 2.0 * t_w, 1.0], dt_s,
                  sc.sigma_w_m_s)
    return np.column_stack([u, lat, w])[warm:]
