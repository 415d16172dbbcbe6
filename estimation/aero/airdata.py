"""Air data on the time base: the wind, the air density and the true airspeed.

* wind: a constant NED vector, or a time series (``wind_n``, ``wind_e``, optional ``wind_d``,
  e.g. the output of the wind estimator) interpolated linearly to the time base (NaN outside
  its span); none given: still air.
* density ``rho = p / (R_d T)`` from ``static_pressure_pa`` and ``air_temp_k``
  (:func:`models.atmosphere.air_density`, dry air); without them the ISA
  (:func:`models.atmosphere.isa`) at the pressure altitude ``baro_alt_m`` (with the measured
  temperature where logged), else at the GPS altitude ``alt_m``; without any of these, the
  density the user gives (``rho_kg_m3``).
* true airspeed ``V = s * airspeed_m_s`` (``s``: :mod:`estimation.aero.calibration`); without
  a pitot, ``V = |v_gps - w|``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from models.atmosphere import air_density, isa
from models.types import Array

WIND_COLUMNS = ("wind_n", "wind_e", "wind_d")


@dataclass(frozen=True, eq=False)
class Wind:
    """The wind on the time base (m/s, NED) and where it came from."""

    n: Array
    e: Array
    d: Array
    source: str
    given: bool
    airspeed_scale: float | None = None
    airspeed_scale_std: float = 0.0

    @property
    def speed_m_s(self) -> float:
        """Mean horizontal wind speed over the time base (NaN if none)."""
        h = np.hypot(self.n, self.e)
        return float(np.nanmean(h)) if np.isfinite(h).any() else float("nan")


def wind_on_grid(time_s: Array, wind: tuple[float, ...] | pd.DataFrame | None) -> Wind:
    """The wind at ``time_s``.

    Raises
    ------
    ValueError
        A wind frame without ``wind_n`` / ``wind_e`` or without a numeric time index /
        ``time_s`` column (one line).
    """
    n = time_s.size
    if wind is None:
        z = np.zeros(n)
        return Wind(z, z.copy(), z.copy(), "none given: still air assumed", False)
    if not isinstance(wind, pd.DataFrame):
        comps = (*wind, 0.0) if len(wind) == 2 else tuple(wind)
        wn, we, wd = (np.full(n, float(c)) for c in comps)
        return Wind(wn, we, wd, f"constant (north {comps[0]:g}, east {comps[1]:g}, down "
                    f"{comps[2]:g} m/s)", True)
    frame = wind.set_index("time_s") if "time_s" in wind.columns else wind
    missing = [c for c in WIND_COLUMNS[:2] if c not in frame.columns]
    if missing:
        raise ValueError(f"wind series: no column {missing[0]} (needs wind_n, wind_e, "
                         f"optionally wind_d; has {', '.join(map(str, frame.columns))})")
    try:
        t = np.asarray(frame.index, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("wind series: the index (or time_s column) must be seconds") from None
    order = np.argsort(t)
    t = t[order]
    out = []
    for c in WIND_COLUMNS:
        if c not in frame.columns:
            out.append(np.zeros(n))
            continue
        v = pd.to_numeric(frame[c], errors="coerce").to_numpy(dtype=np.float64)[order]
        ok = np.isfinite(v) & np.isfinite(t)
        if ok.sum() < 2:
            raise ValueError(f"wind series: column {c} has fewer than 2 finite values")
        out.append(np.interp(time_s, t[ok], v[ok], left=np.nan, right=np.nan))
    scale, scale_std = None, 0.0
    if "airspeed_scale" in frame.columns:
        s = pd.to_numeric(frame["airspeed_scale"], errors="coerce").to_numpy(dtype=np.float64)
        s = s[np.isfinite(s)]
        scale = float(np.median(s)) if s.size else None
    if scale is not None and "airspeed_scale_std" in frame.columns:  # the filter's 1-sigma
        sd = pd.to_numeric(frame["airspeed_scale_std"], errors="coerce").to_numpy(np.float64)
        sd = sd[np.isfinite(sd)]
        scale_std = float(np.median(sd)) if sd.size else 0.0
    return Wind(out[0], out[1], out[2], f"time series ({len(frame)} samples, "
                f"{t[0]:.1f} .. {t[-1]:.1f} s)", True, scale, scale_std)


def density(grid: pd.DataFrame, fallback_kg_m3: float | None = None) -> tuple[Array, str]:
    """Air density on the time base and its source (see the module docstring);
    ``fallback_kg_m3`` where the log has no air data at all (else NaN: no lift coefficient
    without a density)."""
    p, temp = grid["static_pressure_pa"].to_numpy(), grid["air_temp_k"].to_numpy()
    ok = np.isfinite(p) & np.isfinite(temp) & (p > 0) & (temp > 0)
    rho = np.full(len(grid), np.nan)
    if ok.any():
        rho[ok] = air_density(p[ok], temp[ok])
        return rho, "static_pressure_pa, air_temp_k (ideal gas, dry air)"
    for col in ("baro_alt_m", "alt_m"):
        h = grid[col].to_numpy()
        fin = np.isfinite(h)
        if not fin.any():
            continue
        st = isa(h[fin])
        if col == "baro_alt_m" and (np.isfinite(temp) & (temp > 0)).any():
            t_meas = np.where(np.isfinite(temp[fin]), temp[fin], np.asarray(st.temperature_k))
            rho[fin] = air_density(np.asarray(st.pressure_pa), t_meas)
            return rho, "ISA pressure at baro_alt_m, measured air_temp_k"
        rho[fin] = np.asarray(st.density_kg_m3)
        return rho, f"ISA at {col} (no static pressure and temperature logged)"
    if fallback_kg_m3 is not None:
        return np.full(len(grid), float(fallback_kg_m3)), \
            f"given: {fallback_kg_m3:g} kg/m^3 (no air data in the log)"
    return rho, "unknown: no static_pressure_pa/air_temp_k, baro_alt_m or alt_m in the log " \
        "(give rho_kg_m3)"


def gps_air_velocity(grid: pd.DataFrame, wind: Wind) -> tuple[Array, Array, Array]:
    """Air-relative velocity ``v_gps - w`` (NED components, m/s)."""
    return (grid["vn"].to_numpy() - wind.n, grid["ve"].to_numpy() - wind.e,
            grid["vd"].to_numpy() - wind.d)


def true_airspeed(grid: pd.DataFrame, wind: Wind, scale: float | None) -> tuple[Array, str]:
    """True airspeed on the time base and its source."""
    pitot = grid["airspeed_m_s"].to_numpy()
    if np.isfinite(pitot).any() and scale is not None:
        return scale * pitot, f"{scale:.4f} * airspeed_m_s"
    vn, ve, vd = gps_air_velocity(grid, wind)
    return np.sqrt(vn**2 + ve**2 + vd**2), "|v_gps - wind| (no pitot airspeed_m_s)"
