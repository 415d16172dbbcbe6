"""The campaign's report (``benchctl campaign report``): its flights, the wind by altitude
and time, the polar per aircraft, and, given the generator's truth, the wind field's error
per altitude band; one page (:mod:`benchctl.report`).

Per aircraft, the polar parameters of its flights are pooled by inverse-variance weighting,
``x = sum(x_i / s_i^2) / sum(1 / s_i^2)`` with standard error ``(sum 1 / s_i^2)^-1/2``, and
``chi2/dof = sum((x_i - x)^2 / s_i^2) / (n - 1)`` says whether the flights agree within their
bounds (near 1) or differ by more (the bounds too small, or the aircraft changed).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchctl import __version__
from benchctl.errors import BenchctlError
from benchctl.report.document import Column, Figure, Report, Section, Table, Text, Values, items
from benchctl.store.read import utc_iso

BAND_M = 100.0
FLIGHT_COLUMNS = (("flight", "", ""), ("aircraft", "", ""), ("status", "", ""),
                  ("duration_s", "s", ".0f"), ("altitude_m", "m", ".0f"),
                  ("wind_n_m_s", "m/s", "+.2f"), ("wind_n_std_m_s", "m/s", ".2f"),
                  ("wind_e_m_s", "m/s", "+.2f"), ("wind_e_std_m_s", "m/s", ".2f"),
                  ("airspeed_scale", "", ".3f"), ("heading_offset_deg", "deg", "+.1f"),
                  ("cd0", "", ".5f"), ("cd0_std", "", ".5f"), ("k", "", ".4f"),
                  ("k_std", "", ".4f"), ("best_ld", "", ".1f"), ("seconds", "s", ".1f"))


def read_campaign(folder: str | Path) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, Any]]:
    """The flights and phases tables and the summary of a campaign folder."""
    root = Path(folder)
    try:
        flights = pd.read_parquet(root / "flights.parquet")
        phases = pd.read_parquet(root / "phases.parquet")
        summary = json.loads((root / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise BenchctlError(f"{folder}: not a campaign folder (benchctl campaign run -o "
                            f"{folder}): {' '.join(str(exc).split())[:200]}") from None
    return flights, phases, summary


def pooled(x: np.ndarray, s: np.ndarray) -> tuple[float, float, float, int]:
    """Inverse-variance pooled value, its standard error, chi2/dof and n (module doc)."""
    ok = np.isfinite(x) & np.isfinite(s) & (s > 0)
    x, s = x[ok], s[ok]
    if not x.size:
        return math.nan, math.nan, math.nan, 0
    w = 1.0 / s**2
    m = float(np.sum(w * x) / np.sum(w))
    chi2 = float(np.sum(w * (x - m) ** 2) / (x.size - 1)) if x.size > 1 else math.nan
    return m, float(np.sum(w) ** -0.5), chi2, int(x.size)


POLAR_PARAMETERS = ("cd0", "k", "cl0", "cla_per_rad", "airspeed_scale")


def polar_table(flights: pd.DataFrame, truth: dict[str, Any] | None = None) -> Table:
    """Each aircraft's polar parameters (and the pitot's airspeed scale) pooled over its
    flights (:func:`pooled`); with the generator's truth (``truth["aircraft"]``), the true
    value, the error in percent and in pooled standard errors."""
    true = (truth or {}).get("aircraft") or {}
    rows = []
    if "cd0" in flights:
        for name, g in flights[flights["status"] == "ok"].groupby("aircraft"):
            for p in POLAR_PARAMETERS:
                if p in g and f"{p}_std" in g:
                    m, se, chi2, n = pooled(g[p].to_numpy(float),
                                            g[f"{p}_std"].to_numpy(float))
                    row: tuple[Any, ...] = (name, p, n, m, se, chi2, float(g[p].std()))
                    if true:
                        t = true.get(name, {}).get(p)
                        row += (t, None if t is None else 100 * (m - t) / t,
                                None if t is None or not se > 0 else (m - t) / se)
                    rows.append(row)
    cols: tuple[Column, ...] = (
        Column("aircraft"), Column("parameter"), Column("flights", fmt="d"),
        Column("pooled", fmt=".5f"), Column("pooled_se", fmt=".5f"),
        Column("chi2_per_dof", fmt=".2f"), Column("flight_spread_std", fmt=".5f"))
    if true:
        cols += (Column("truth", fmt=".5f"), Column("error_pct", "%", "+.2f"),
                 Column("error_per_se", fmt="+.1f"))
    return Table("polar_per_aircraft", "Polar per aircraft (pooled over its flights)", cols,
                 tuple(rows), note="pooled: inverse-variance weighted mean of the flights' "
                 "estimates; chi2/dof near 1: the flights agree within their bounds"
                 + ("; error: pooled - truth, in % of the truth and in pooled standard "
                    "errors (beyond about 3: a bias common to the flights)" if true else "")
                 + ".")


def phase_truth(phases: pd.DataFrame, truth: dict[str, Any]) -> pd.DataFrame:
    """The generator's wind at every phase (:mod:`hw_sim.campaign`'s ``truth.json``): its
    flight's wind at the start altitude plus the shear times the phase's height above that,
    ``w + s (h_phase - h_start)`` with ``h_phase`` the phase's mean altitude less the
    ground's (``home_alt_m``; the field is linear in height, so this is also the phase's
    mean truth). Columns: the phase's ``flight``, ``altitude_m`` (the logs' datum),
    ``height_m`` (above ground), ``campaign_t_s``, ``wind_n_m_s``, ``wind_e_m_s``, the
    phase's estimate as ``est_*``, and ``error_m_s``, the horizontal distance between the
    two (NaN where the phase has no wind)."""
    t = pd.DataFrame(truth["flights"]).rename(columns={"name": "flight"})
    for c in ("shear_n_per_s", "shear_e_per_s"):  # a truth written before the shear
        if c not in t:
            t[c] = 0.0
    m = phases.merge(t[["flight", "altitude_m", "wind_n_m_s", "wind_e_m_s", "shear_n_per_s",
                        "shear_e_per_s"]], on="flight", suffixes=("", "_start"))
    h = m["altitude_m"] - float(truth.get("home_alt_m", 0.0))
    dh = h - m["altitude_m_start"]
    wn = m["wind_n_m_s_start"] + m["shear_n_per_s"] * dh
    we = m["wind_e_m_s_start"] + m["shear_e_per_s"] * dh
    return pd.DataFrame({
        "flight": m["flight"], "altitude_m": m["altitude_m"], "height_m": h,
        "campaign_t_s": m.get("campaign_t_s"), "wind_n_m_s": wn, "wind_e_m_s": we,
        "est_wind_n_m_s": m["wind_n_m_s"], "est_wind_e_m_s": m["wind_e_m_s"],
        "est_wind_n_std_m_s": m["wind_n_std_m_s"], "est_wind_e_std_m_s": m["wind_e_std_m_s"],
        "error_m_s": np.hypot(m["wind_n_m_s"] - wn, m["wind_e_m_s"] - we)})


def truth_table(phases: pd.DataFrame, truth: dict[str, Any]) -> Table:
    """The horizontal wind error of each phase's mean against the generator's wind there
    (:func:`phase_truth`), its RMSE per band of ``BAND_M`` in height above ground."""
    p = phase_truth(phases, truth).dropna(subset=["error_m_s", "height_m"])
    err = p["error_m_s"]
    sig = np.hypot(p["est_wind_n_std_m_s"], p["est_wind_e_std_m_s"])
    rows = []
    for lo, e in err.groupby((p["height_m"] // BAND_M) * BAND_M):
        rows.append((f"{lo:.0f}-{lo + BAND_M:.0f}", len(e),
                     int(p.loc[e.index, "flight"].nunique()), float(np.sqrt(np.mean(e**2))),
                     float(e.max()), float(np.mean(sig[e.index]))))
    return Table("wind_truth", "Wind field against the generator's truth, per height band", (
        Column("band", "m"), Column("phases", fmt="d"), Column("flights", fmt="d"),
        Column("rmse", "m/s", ".3f"), Column("max", "m/s", ".3f"),
        Column("typical_1_sigma", "m/s", ".3f")), tuple(rows),
        note="error: |estimated mean wind - true wind| (horizontal) of each glide, cruise leg "
             "and turn, the truth at the phase's mean height above ground; 1 sigma: the "
             "phases' mean reported bound (hypot of the north and east ones).")


def _flights_table(flights: pd.DataFrame) -> Table:
    cols = [(c, u, f) for c, u, f in FLIGHT_COLUMNS if c in flights]
    return Table("flights", "Flights", tuple(Column(c, u, f) for c, u, f in cols),
                 tuple(tuple(r) for r in flights[[c for c, _, _ in cols]].itertuples(
                     index=False)))


def campaign_report(folder: str | Path, wind_png: bytes, polar_png: bytes,
                    truth: dict[str, Any] | None = None) -> Report:
    """The report of the campaign in ``folder`` (plots given as PNG bytes)."""
    flights, phases, summary = read_campaign(folder)
    failed = flights[flights["status"] != "ok"]
    blocks: list[Any] = [Values("campaign", "Campaign", items(
        ("name", summary.get("name")), ("flights", summary.get("flights")),
        ("failed", summary.get("failed")), ("analyses", ", ".join(summary.get("analyses", []))),
        ("last run: computed", summary.get("computed")),
        ("last run: from the cache", summary.get("cached")),
        ("last run: wall time", summary.get("seconds"), "s", ".1f"),
        ("last run: workers", summary.get("workers")), ("scheduler", summary.get("scheduler"))))]
    blocks += [Text(f"failed: {r.flight}: {r.reason}", "warning") for r in failed.itertuples()]
    sections = [Section("Campaign", tuple(blocks)), Section("Flights", (_flights_table(flights),)),
                Section("Wind by altitude and time", (Figure(
                    "wind_field", "Wind of every phase by altitude and campaign time", wind_png,
                    "Bars 1 sigma (the phase's mean reported bound)."),
                    *([truth_table(phases, truth)] if truth else []))),
                Section("Polar per aircraft", (polar_table(flights, truth), Figure(
                    "polars", "CD0 and k of each flight by aircraft", polar_png,
                    "Bars 1 sigma" + ("; dashed: the simulator's polar." if truth else ".")
                    )))]
    ok = flights[flights["status"] == "ok"]
    headline = items(("flights", len(flights)), ("failed", len(failed)),
                     ("phases", len(phases)),
                     ("mean wind", float(np.hypot(ok["wind_n_m_s"].mean(),
                                                  ok["wind_e_m_s"].mean()))
                      if "wind_n_m_s" in ok and len(ok) else None, "m/s", ".2f"))
    return Report(title=f"Campaign {summary.get('name')}", kind="campaign",
                  source=str(folder), created_utc=utc_iso(), software_version=__version__,
                  sections=tuple(sections), headline=headline)
