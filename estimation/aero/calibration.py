"""Pitot calibration: the airspeed scale factor from the GPS velocity minus the wind.

A pitot reads ``V_pitot = V / s`` (installation and position error; the field study and
ARCHITECTURE's wind issue both carry such a factor, and the lift coefficient goes as
``1 / V^2``, so 4 % of airspeed error is 8 % of CL). Over a straight steady phase p the
air-relative ground speed ``|v_gps - w|`` is the true airspeed, so

    r_p = mean(|v_gps - w|) / mean(V_pitot),     s = mean_p(r_p),
    sigma_s = max(std_p(r_p) / sqrt(n), sqrt(sum_p se_p^2) / n, se_all)

``se_p`` is the HAC standard error of ``r_p`` (:mod:`estimation.aero.stats`); the scatter
between phases carries what the wind does not explain (gusts along the path, a wrong wind
vector); and ``se_all`` is the HAC error of the mean ratio over all the phases' samples in
time order with a ``lag_s`` window (30 s), because gusts along the path are correlated over
``L_u / V``, 15-25 s for a small UAV at 50-300 m (the MIL-F-8785C Dryden scale lengths,
:mod:`hw_sim.flight.wind`), longer than a phase: neighbouring phases share their error.
Glides and cruise legs are used (not turns, where a thermal's updraft adds to ``|v_gps -
w|``). This needs the right wind: with the still-air
default on a windy day the factor is off by about ``w^2 / (2 V^2)`` when the phases are flown
on opposite headings, and by up to ``w / V`` when not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from estimation.aero.airdata import Wind, gps_air_velocity
from estimation.aero.stats import mean_se


@dataclass(frozen=True)
class AirspeedScale:
    """True airspeed = ``value * airspeed_m_s``; ``std`` its 1-sigma; ``source`` the method;
    ``n_phases`` the phases it came from (0 when given)."""

    value: float | None
    std: float
    source: str
    n_phases: int = 0

    def to_dict(self) -> dict[str, object]:
        return {"value": self.value, "std": self.std, "source": self.source,
                "n_phases": self.n_phases}


SCALE_LAG_S = 30.0


def estimate_scale(grid: pd.DataFrame, wind: Wind, slices: Sequence[slice], lags: int,
                   min_samples: int, rate_hz: float = 10.0) -> AirspeedScale:
    """The scale factor from the phases ``slices`` of the time base (module docstring)."""
    pitot = grid["airspeed_m_s"].to_numpy()
    if not np.isfinite(pitot).any():
        return AirspeedScale(None, 0.0, "no pitot airspeed_m_s: true airspeed from "
                             "|v_gps - wind|")
    vn, ve, vd = gps_air_velocity(grid, wind)
    v_air = np.sqrt(vn**2 + ve**2 + vd**2)
    if not np.isfinite(v_air).any():
        return AirspeedScale(1.0, 0.0, "not calibrated (no vn, ve, vd or no wind there): "
                             "airspeed_m_s taken as true airspeed")
    ratios, ses, series = [], [], []
    for sl in slices:
        a, b = v_air[sl], pitot[sl]
        ok = np.isfinite(a) & np.isfinite(b) & (b > 1.0)
        if ok.sum() < min_samples:
            continue
        mb = float(b[ok].mean())
        ratio, se = mean_se(a[ok] / mb, lags)
        ratios.append(ratio)
        ses.append(se)
        series.append(a[ok] / mb)
    if not ratios:
        return AirspeedScale(1.0, 0.0, "not calibrated (no straight steady phase with GPS "
                             "and pitot): airspeed_m_s taken as true airspeed")
    r = np.asarray(ratios)
    n = r.size
    within = math.sqrt(float(np.nansum(np.square(ses)))) / n
    between = float(r.std(ddof=1)) / math.sqrt(n) if n >= 2 else 0.0
    every = np.concatenate(series)
    overall = mean_se(every, int(round(SCALE_LAG_S * rate_hz)))[1] if every.size > 10 else 0.0
    how = "still air assumed" if not wind.given else f"wind {wind.source}"
    return AirspeedScale(float(r.mean()), float(np.nanmax([within, between, overall])),
                         f"|v_gps - wind| / airspeed_m_s over {n} straight steady phases "
                         f"({how})", n)
