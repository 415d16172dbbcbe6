"""The signals the drag-polar estimators use, taken from a canonical flight log.

Needs the columns ``accel_x``, ``accel_z`` (m/s^2), ``aoa`` (rad), ``airspeed_m_s``,
``vn``, ``ve``, ``vd`` (m/s), ``gyro_x``, ``gyro_y``, ``gyro_z`` (rad/s), ``roll``,
``pitch``, ``yaw`` (rad), the thrust (N, from the engine model: a fighter's thrust is not
measured directly and not a canonical log column, so it is passed in, or a ``thrust_n`` column
of the frame is used) and either ``static_pressure_pa`` with ``air_temp_k`` (then
``rho = p / (R T)``) or ``baro_alt_m`` (then ISA density, :func:`models.atmosphere.isa`).
``elevator`` (rad) is used where the log has it (a candidate lift term).

The wind: by default the estimators that use the GPS velocity estimate a constant horizontal
wind; a wind series (``wind`` argument, N x 3 NED m/s on the log's times, e.g. from
``benchctl flight wind``) is taken as known instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from models.atmosphere import GAMMA_AIR, R_AIR, isa
from models.types import Array

REQUIRED = ("accel_x", "accel_z", "aoa", "airspeed_m_s", "vn", "ve", "vd", "gyro_x", "gyro_y",
            "gyro_z", "roll", "pitch", "yaw")
THRUST_SIGMA_FRAC = 0.02
"""Default 1-sigma of the engine model's thrust scale (a deck known to about +-3 %)."""


@dataclass(frozen=True)
class PolarData:
    """Uniformly sampled signals of one manoeuvre and the aircraft's mass, wing area, chord.

    ``wind_ned`` is None (estimate a constant horizontal wind) or a known (N, 3) series.
    ``thrust_sigma_frac``: the 1-sigma relative error of the thrust model, carried into every
    bound as a consider parameter (:mod:`estimation.dragpolar.bounds`). ``elevator`` is all
    NaN when the log has none; ``chord_m`` is NaN when not given (then no pitch-rate term).
    """

    dt: float
    ax: Array
    az: Array
    aoa: Array
    airspeed: Array
    v_ned: Array  # (N, 3)
    thrust: Array
    rho: Array
    mach: Array
    mass_kg: float
    wing_area_m2: float
    p: Array
    q: Array
    r: Array
    phi: Array
    theta: Array
    psi: Array
    elevator: Array
    chord_m: float = float("nan")
    wind_ned: Array | None = None
    thrust_sigma_frac: float = THRUST_SIGMA_FRAC

    @property
    def qs(self) -> Array:
        """``qbar S = rho V^2 S / 2`` in N (measured airspeed)."""
        return 0.5 * self.rho * self.airspeed**2 * self.wing_area_m2

    @property
    def has_elevator(self) -> bool:
        return bool(np.all(np.isfinite(self.elevator)))

    def __len__(self) -> int:
        return self.ax.size


def _thrust_on(log: pd.DataFrame, thrust: pd.Series, source: str) -> pd.DataFrame:
    ts = np.asarray(thrust.index, dtype=float)
    if ts.size < 2 or np.any(np.diff(ts) <= 0):
        raise ValueError(f"{source}: thrust time_s must be increasing with >= 2 rows")
    t_log = np.asarray(log.index, dtype=float)
    if t_log[0] < ts[0] - 1e-9 or t_log[-1] > ts[-1] + 1e-9:
        raise ValueError(f"{source}: the thrust record ({ts[0]:g}..{ts[-1]:g} s) does "
                         f"not cover the log ({t_log[0]:g}..{t_log[-1]:g} s)")
    return log.assign(thrust_n=np.interp(t_log, ts, thrust.to_numpy(dtype=float)))


def _density(col: dict, source: str) -> tuple[Array, Array]:
    if "static_pressure_pa" in col and "air_temp_k" in col:
        return (col["static_pressure_pa"] / (R_AIR * col["air_temp_k"]),
                np.sqrt(GAMMA_AIR * R_AIR * col["air_temp_k"]))
    if "baro_alt_m" in col:
        atm = isa(col["baro_alt_m"])
        return np.asarray(atm.density_kg_m3), np.asarray(atm.speed_of_sound_m_s)
    raise ValueError(f"{source}: needs static_pressure_pa and air_temp_k, or baro_alt_m, "
                     "for the air density")


def from_log(log: pd.DataFrame, mass_kg: float, wing_area_m2: float,
             thrust: pd.Series | None = None, source: str = "log", *,
             chord_m: float | None = None, wind: pd.DataFrame | None = None,
             thrust_sigma_frac: float = THRUST_SIGMA_FRAC) -> PolarData:
    """Extract :class:`PolarData` from a FlightLog (index ``time_s``).

    ``thrust`` (N, indexed by ``time_s``) is linearly interpolated onto the log's times; if
    it is None the log must have a ``thrust_n`` column. ``wind``: a frame indexed by
    ``time_s`` with ``wind_n_m_s``, ``wind_e_m_s`` (and optionally ``wind_d_m_s``),
    interpolated onto the log (None: a constant wind is estimated).

    Raises
    ------
    ValueError
        Naming ``source`` and the missing column, or a non-uniform / too short time base, a
        wind series that does not cover the log, or a bad mass, area, chord or thrust sigma.
    """
    if not mass_kg > 0 or not wing_area_m2 > 0:
        raise ValueError(f"{source}: mass_kg and wing_area_m2 must be > 0")
    if chord_m is not None and not chord_m > 0:
        raise ValueError(f"{source}: chord_m must be > 0, got {chord_m!r}")
    if not 0.0 <= thrust_sigma_frac < 0.5:
        raise ValueError(f"{source}: thrust_sigma_frac must be in [0, 0.5), got "
                         f"{thrust_sigma_frac!r}")
    if thrust is not None:
        log = _thrust_on(log, thrust, source)
    missing = [c for c in (*REQUIRED, "thrust_n") if c not in log.columns]
    if missing:
        raise ValueError(f"{source}: missing column(s) {', '.join(missing)} "
                         "(needed by the drag-polar estimators; thrust_n can be given "
                         "separately)")
    frame = log.dropna(subset=[*REQUIRED, "thrust_n"])
    t = np.asarray(frame.index, dtype=float)
    if t.size < 200:
        raise ValueError(f"{source}: only {t.size} complete rows; need >= 200")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not dt > 0 or np.max(np.abs(steps - dt)) > 0.01 * dt:
        raise ValueError(f"{source}: time_s is not uniformly sampled (needed for the "
                         "five-point differentiation)")
    col = {c: frame[c].to_numpy(dtype=float) for c in frame.columns}
    rho, a = _density(col, source)
    elev = col.get("elevator", np.full(t.size, np.nan))
    return PolarData(
        dt=dt, ax=col["accel_x"], az=col["accel_z"], aoa=col["aoa"],
        airspeed=col["airspeed_m_s"], v_ned=np.column_stack([col["vn"], col["ve"], col["vd"]]),
        thrust=col["thrust_n"], rho=rho, mach=col["airspeed_m_s"] / a,
        mass_kg=float(mass_kg), wing_area_m2=float(wing_area_m2),
        p=col["gyro_x"], q=col["gyro_y"], r=col["gyro_z"], phi=col["roll"],
        theta=col["pitch"], psi=col["yaw"], elevator=elev,
        chord_m=float("nan") if chord_m is None else float(chord_m),
        wind_ned=None if wind is None else _wind_on(wind, t, source),
        thrust_sigma_frac=float(thrust_sigma_frac))


def _wind_on(wind: pd.DataFrame, t: Array, source: str) -> Array:
    for c in ("wind_n_m_s", "wind_e_m_s"):
        if c not in wind.columns:
            raise ValueError(f"{source}: the wind series has no {c} column")
    tw = np.asarray(wind.index, dtype=float)
    if tw.size < 2 or np.any(np.diff(tw) <= 0) or tw[0] > t[0] + 1e-6 or tw[-1] < t[-1] - 1e-6:
        raise ValueError(f"{source}: the wind series must be increasing in time_s and cover "
                         f"the log ({t[0]:g}..{t[-1]:g} s)")
    cols = [wind[c].to_numpy(dtype=float) if c in wind.columns else np.zeros(tw.size)
            for c in ("wind_n_m_s", "wind_e_m_s", "wind_d_m_s")]
    if not all(np.all(np.isfinite(c)) for c in cols):
        raise ValueError(f"{source}: the wind series has non-finite values")
    return np.column_stack([np.interp(t, tw, c) for c in cols])
