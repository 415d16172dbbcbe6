"""One flight of a campaign, analysed where a Dask worker runs it: read the log, segment it,
estimate the wind, identify the polar; return only the rows (one for the flight, one per
phase), never the frames, so that a worker's memory is bounded by one flight at a time.

A failure of any kind is the flight's result, with its one-line reason: it never stops the
campaign. The analyses are the library's own (:func:`estimation.logs.read`,
:func:`estimation.phases.segment`, :func:`estimation.wind.estimate`,
:func:`estimation.aero.identify`), with the options of ``benchctl flight wind``/``aero``.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

#: the phase kinds given a row (the airborne segment is the flight's row)
PHASE_KINDS = ("glide", "cruise", "turn")


@dataclass(frozen=True)
class Job:
    """What a worker needs for one flight (picklable: paths as strings)."""

    flight: str
    log: str
    analyses: tuple[str, ...]
    aircraft: str | None = None
    aircraft_file: str | None = None
    propulsion_file: str | None = None
    start_s: float | None = None
    smooth: bool = True
    wind_options: dict[str, Any] = field(default_factory=dict)


def _f(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _mean(a: np.ndarray) -> float | None:
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else None


def _altitude(log: pd.DataFrame) -> np.ndarray:
    for c in ("alt_m", "baro_alt_m"):
        if c in log:
            return log[c].to_numpy(float)
    return np.full(len(log), np.nan)


def _wind_rows(log: pd.DataFrame, job: Job, row: dict[str, Any],
               rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Add the wind to the flight's row and to each phase's; return the wind series (for
    aero) as ``benchctl flight wind`` writes it."""
    from estimation.wind import estimate

    res = estimate(log, smooth=job.smooth, **job.wind_options)
    s = res.summary()
    frame = res.to_frame()
    air = frame["airborne"].to_numpy(bool)
    row.update(
        wind_n_m_s=_f(s["mean_wind_n_m_s"]), wind_e_m_s=_f(s["mean_wind_e_m_s"]),
        wind_d_m_s=_f(s["mean_wind_d_m_s"]),
        wind_n_std_m_s=_mean(frame["wind_n_std"].to_numpy(float)[air]),
        wind_e_std_m_s=_mean(frame["wind_e_std"].to_numpy(float)[air]),
        airspeed_scale=_f(s["airspeed_scale"]), airspeed_scale_std=_f(s["airspeed_scale_std"]),
        heading_offset_deg=_f(s["heading_offset_deg"]),
        heading_offset_std_deg=_f(s["heading_offset_std_deg"]),
        wind_consistency_rms_m_s=_f(s["consistency_rms_m_s"]),
        wind_warnings="; ".join(map(str, s.get("warnings") or [])))
    t = frame["time_s"].to_numpy(float)
    for r in rows:
        m = (t >= r["t_start_s"]) & (t <= r["t_end_s"])
        for c in ("wind_n", "wind_e", "wind_d"):
            r[f"{c}_m_s"] = _mean(frame[c].to_numpy(float)[m])
            r[f"{c}_std_m_s"] = _mean(frame[f"{c}_std"].to_numpy(float)[m])
    return frame


def _aero(log: pd.DataFrame, job: Job, wind: pd.DataFrame | None, row: dict[str, Any]) -> None:
    from estimation.aero import identify

    assert job.aircraft_file is not None  # the caller checks
    res = identify(log, job.aircraft_file, job.propulsion_file, wind=wind)
    d = res.to_dict()
    derived = d.get("derived") or {}
    row.update({k: _f(d.get(k)) for k in ("cl0", "cl0_std", "cla_per_rad", "cla_per_rad_std",
                                          "cd0", "cd0_std", "k", "k_std")})
    row.update(best_ld=_f(derived.get("best_ld")), best_ld_std=_f(derived.get("best_ld_std")),
               min_sink_m_s=_f(derived.get("min_sink_m_s")),
               aero_notes="; ".join(map(str, d.get("notes") or []))[:2000])


def _phase_rows(job: Job, phases: pd.DataFrame, alt: np.ndarray, t: np.ndarray
                ) -> list[dict[str, Any]]:
    rows = []
    for p in phases[phases["kind"].isin(PHASE_KINDS)].itertuples(index=False):
        m = (t >= p.t_start_s) & (t <= p.t_end_s)
        rows.append({"flight": job.flight, "aircraft": job.aircraft, "kind": p.kind,
                     "t_start_s": float(p.t_start_s), "t_end_s": float(p.t_end_s),
                     "campaign_t_s": None if job.start_s is None
                     else job.start_s + 0.5 * (p.t_start_s + p.t_end_s),
                     "altitude_m": _mean(alt[m]), "airspeed_m_s": _f(p.mean_airspeed_m_s)})
    return rows


def _worker_state() -> dict[str, float]:
    """Where and when a flight finished, and the memory of the process that ran it (MiB):
    ``worker_pid``, ``finished_unix_s``, ``worker_rss_mib`` (the resident set now) and
    ``worker_peak_rss_mib`` (its peak since the process started; psutil's ``peak_wset`` on
    Windows, ``ru_maxrss`` elsewhere)."""
    import psutil

    info = psutil.Process().memory_info()
    peak = getattr(info, "peak_wset", None)
    if peak is None:
        import resource
        import sys

        scale = 1 if sys.platform == "darwin" else 1024  # bytes on macOS, KiB on Linux
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale
    return {"worker_pid": os.getpid(), "finished_unix_s": time.time(),
            "worker_rss_mib": info.rss / 2**20, "worker_peak_rss_mib": peak / 2**20}


def analyse_flight(job: Job) -> dict[str, Any]:
    """The flight's result: ``status`` ("ok" or "failed"), ``flight`` (its row), ``phases``
    (a row per glide, cruise leg and turn), ``reason`` (a failure's one line), ``seconds``.

    The flight's row ends with the process's memory after it (:func:`_worker_state`): over a
    campaign, a worker's ``worker_peak_rss_mib`` stops growing after its first flights when
    nothing of a flight outlives its row."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"flight": job.flight, "aircraft": job.aircraft, "log": job.log,
                           "start_s": job.start_s}
    try:
        from estimation.logs import read
        from estimation.phases import segment

        log = read(job.log)
        t = np.asarray(log.index, dtype=float)
        alt = _altitude(log)
        phases = segment(log).to_frame()
        airborne = phases[phases["kind"] == "airborne"]
        row.update(rows=len(log), duration_s=float(t[-1] - t[0]) if t.size else None,
                   airborne_s=float(airborne["duration_s"].sum()), altitude_m=_mean(alt),
                   **{f"n_{k}": int((phases["kind"] == k).sum()) for k in PHASE_KINDS})
        rows = _phase_rows(job, phases, alt, t)
        wind = _wind_rows(log, job, row, rows) if "wind" in job.analyses else None
        if "aero" in job.analyses and job.aircraft_file is not None:
            _aero(log, job, wind, row)
        del log, wind  # nothing of the frames outlives the rows
        row.update(_worker_state())
    except Exception as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        return {"status": "failed", "flight": row, "phases": [],
                "reason": f"{job.log}: {type(exc).__name__}: {reason}"[:500],
                "seconds": time.perf_counter() - t0}
    return {"status": "ok", "flight": row, "phases": rows, "reason": None,
            "seconds": time.perf_counter() - t0}
