"""The signals of one phase, trimmed, and its air-relative flight-path angle per sample.

Two sources of the air-relative flight-path angle gamma (positive climbing):

* the vane and the attitude (method 1): with zero sideslip, the air-path climb angle of a
  body at pitch theta, bank phi and angle of attack alpha is
  ``sin(gamma) = cos(alpha) sin(theta) - sin(alpha) cos(phi) cos(theta)`` (the wind-axis
  flight-path relation with beta = 0, e.g. B. L. Stevens, F. L. Lewis and E. N. Johnson,
  *Aircraft Control and Simulation*, 3rd ed., Wiley 2016, ch. 2), which is ``gamma = theta -
  alpha`` wings level;
* the GPS velocity minus the wind (method 3): ``sin(gamma) = -(v_gps,d - w_d) / V``.

Both are independent of the horizontal wind; the vane's also of vertical gusts, the GPS's only
where the wind's down component (a time series) is known.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from estimation.aero.airdata import Wind
from estimation.phases import Phase
from models.types import Array


@dataclass(frozen=True, eq=False)
class PhaseSignals:
    """Time-base samples of one phase (after trimming its ends); NaN where unknown.

    ``v`` is the true airspeed, ``alpha`` is ``aoa - aoa_offset_rad``, ``wd`` the wind's
    down component; the rest are the canonical columns of the time base.
    """

    t: Array
    v: Array
    rho: Array
    alpha: Array
    pitch: Array
    roll: Array
    yaw: Array
    vn: Array
    ve: Array
    vd: Array
    wd: Array
    baro_alt_m: Array
    alt_m: Array
    air_temp_k: Array
    power_w: Array
    rpm: Array
    voltage_v: Array
    throttle: Array

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def q(self) -> Array:
        """Dynamic pressure ``rho V^2 / 2``, Pa."""
        return 0.5 * self.rho * self.v**2

    def finite(self, *names: str) -> int:
        """Samples where every signal of ``names`` is finite."""
        ok = np.ones(self.n, dtype=bool)
        for name in names:
            ok &= np.isfinite(getattr(self, name))
        return int(ok.sum())

    @property
    def bank(self) -> Array:
        """Bank angle, 0 where roll is not logged (wings level assumed)."""
        return np.where(np.isfinite(self.roll), self.roll, 0.0) if \
            np.isfinite(self.roll).any() else np.zeros(self.n)

    def sin_gamma_vane(self) -> Array:
        """Air-path climb angle from pitch, bank and alpha (module docstring), per sample."""
        a, th, ph = self.alpha, self.pitch, self.bank
        return np.cos(a) * np.sin(th) - np.sin(a) * np.cos(ph) * np.cos(th)

    def path_direction(self) -> Array | None:
        """Unit air-relative velocity direction per sample (n x 3, NED): the body's
        ``(cos alpha, 0, sin alpha)`` turned by the attitude (3-2-1 yaw, pitch, roll;
        :class:`scipy.spatial.transform.Rotation`), else ``(v_gps - w) / |v_gps - w|``
        where the wind is a time series; None if neither exists."""
        if np.isfinite(self.alpha + self.pitch + self.yaw).any():
            ok = np.isfinite(self.alpha + self.pitch + self.yaw)
            out = np.full((self.n, 3), np.nan)
            euler = np.column_stack([self.yaw, self.pitch, self.bank])[ok]
            body = np.column_stack([np.cos(self.alpha), np.zeros(self.n),
                                    np.sin(self.alpha)])[ok]
            out[ok] = Rotation.from_euler("ZYX", euler).apply(body)
            return out
        va = np.column_stack([self.vn, self.ve, self.vd - self.wd])
        norm = np.linalg.norm(va, axis=1)
        return va / norm[:, None] if np.isfinite(norm).any() else None

    def sin_gamma_gps(self) -> Array:
        """Air-path climb angle ``-(v_d - w_d) / V`` from the GPS, per sample."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.clip(-(self.vd - self.wd) / self.v, -1.0, 1.0)


def phase_slice(phase: Phase, time_s: Array, trim_s: float) -> slice:
    """The time-base rows whose centre lies in ``[t_start + trim, t_end - trim)`` (the whole
    phase when it is shorter than twice ``trim_s``)."""
    lo, hi = phase.t_start_s + trim_s, phase.t_end_s - trim_s
    if hi <= lo:
        lo, hi = phase.t_start_s, phase.t_end_s
    return slice(int(np.searchsorted(time_s, lo, side="left")),
                 int(np.searchsorted(time_s, hi, side="left")))


def phase_signals(rows: slice, grid: pd.DataFrame, v: Array, rho: Array, wind: Wind,
                  aoa_offset_rad: float) -> PhaseSignals:
    """The time-base samples ``rows`` of a phase (:func:`phase_slice`)."""

    def col(name: str) -> Array:
        return grid[name].to_numpy(dtype=np.float64)[rows]

    volt, amp = col("voltage_v"), col("current_a")
    return PhaseSignals(
        t=grid.index.to_numpy(dtype=np.float64)[rows], v=v[rows], rho=rho[rows],
        alpha=col("aoa") - aoa_offset_rad, pitch=col("pitch"), roll=col("roll"), yaw=col("yaw"),
        vn=col("vn"), ve=col("ve"), vd=col("vd"), wd=wind.d[rows],
        baro_alt_m=col("baro_alt_m"), alt_m=col("alt_m"), air_temp_k=col("air_temp_k"),
        power_w=volt * amp, rpm=col("rpm"), voltage_v=volt, throttle=col("throttle"))
