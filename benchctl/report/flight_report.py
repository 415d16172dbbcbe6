"""The report of a flight analysis: what the log holds and what was missing from it, the
phases found, and the lift line and drag polar with their bounds (``flight aero``) or the
wind along the track with its bounds (``flight wind``), with the figures of merit
(:func:`flight_report`). Its inputs are the JSON the commands already make (``flight info
--json``, ``AeroResult.to_dict()``, ``WindEstimate.summary()``), so the page and the
command's output say the same."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from benchctl import __version__
from benchctl.report.document import Column, Figure, Report, Section, Table, Text, Values, items
from benchctl.store.read import utc_iso

PHASE_COLUMNS = (("kind", "", ""), ("t_start_s", "s", ".1f"), ("t_end_s", "s", ".1f"),
                 ("duration_s", "s", ".1f"), ("mean_airspeed_m_s", "m/s", ".2f"),
                 ("airspeed_std_m_s", "m/s", ".2f"), ("mean_alpha_deg", "deg", ".2f"),
                 ("mean_bank_deg", "deg", ".1f"), ("mean_climb_rate_m_s", "m/s", ".2f"),
                 ("altitude_change_m", "m", ".1f"))
#: the wind-along-the-track table: one row per this many seconds of the airborne flight
TRACK_STEP_S = 10.0


@dataclass(frozen=True)
class Analysis:
    """One analysis of the flight: its section title, result JSON and figure."""

    title: str
    result: dict[str, Any]
    png: bytes | None = None


def _log_blocks(info: dict[str, Any]) -> list[Any]:
    cols = info.get("columns") or {}
    out: list[Any] = [Values("log", "Log", items(
        ("file", info.get("path")), ("format", info.get("format")), ("rows", info.get("rows")),
        ("start", info.get("t_start_s"), "s", ".2f"), ("end", info.get("t_end_s"), "s", ".2f"),
        ("duration", info.get("duration_s"), "s", ".1f"))),
        Table("columns", "Columns and their rates", (
            Column("column"), Column("group"), Column("n", fmt="d"),
            Column("rate_hz", "Hz", ".2f"), Column("mean_rate_hz", "Hz", ".2f")),
            tuple((c, d.get("group"), d.get("n"), d.get("rate_hz"), d.get("mean_rate_hz"))
                  for c, d in cols.items()),
            note="rate: 1 / median sample interval; mean rate lower where samples were lost.")]
    missing = info.get("missing") or {}
    why = dict(missing.items()) if isinstance(missing, dict) else {str(m): "" for m in missing}
    for c in info.get("absent") or []:
        why.setdefault(c, "no such column (or no finite sample) in the log")
    out.append(Table("missing", "What was missing from the log", (Column("item"),
                                                                  Column("why")),
                     tuple((k, str(v)) for k, v in why.items()),
                     note="The canonical columns (ARCHITECTURE.md) the log lacks, and what "
                          "its reader said of them." if why else
                          "Nothing the analyses use was missing."))
    gaps = info.get("gaps") or []
    if gaps:
        out.append(Text(f"{len(gaps)} gap(s) in the log: " + "; ".join(
            f"{g.get('kind', '')} {g.get('column') or 'time base'} "
            f"{g.get('start_s', math.nan):.2f}..{g.get('end_s', math.nan):.2f} s"
            if isinstance(g, dict) else str(g) for g in gaps[:8]), "warning"))
    return out


def _phase_table(phases: pd.DataFrame) -> Table:
    p = phases.copy()
    for rad, deg in (("mean_alpha_rad", "mean_alpha_deg"), ("mean_bank_rad", "mean_bank_deg")):
        if rad in p:
            p[deg] = np.degrees(p[rad].astype(float))
    cols = [(c, u, f) for c, u, f in PHASE_COLUMNS if c in p]
    return Table("phases", "Phases found", tuple(Column(c, u, f) for c, u, f in cols),
                 tuple(tuple(r) for r in p[[c for c, _, _ in cols]].itertuples(index=False)))


def _pm(d: dict[str, Any], name: str) -> tuple[Any, Any]:
    return d.get(name), d.get(name + "_std")


def aero_blocks(d: dict[str, Any], png: bytes | None) -> list[Any]:
    """The lift line, the combined drag polar, each method's polar, the figures of merit
    (best L/D, minimum sink) with their 1-sigma bounds, and the per-phase points."""
    (cl0, cl0s), (cla, clas), (cd0, cd0s), (k, ks) = (
        _pm(d, n) for n in ("cl0", "cla_per_rad", "cd0", "k"))
    out: list[Any] = [Values("polar", "Lift line and drag polar (1-sigma)", items(
        ("CL0", cl0, "", ".4f"), ("CL0 std", cl0s, "", ".4f"),
        ("CLalpha", cla, "1/rad", ".4f"), ("CLalpha std", clas, "1/rad", ".4f"),
        ("CD0", cd0, "", ".5f"), ("CD0 std", cd0s, "", ".5f"), ("k", k, "", ".4f"),
        ("k std", ks, "", ".4f"), ("glide method", d.get("glide_method")),
        ("airspeed", (d.get("sources") or {}).get("airspeed")),
        ("wind", (d.get("wind") or {}).get("source"))))]
    out.append(Table("methods", "Drag polar by method", (
        Column("method"), Column("cd0", fmt=".5f"), Column("cd0_std", fmt=".5f"),
        Column("k", fmt=".4f"), Column("k_std", fmt=".4f"), Column("n_points", fmt="d"),
        Column("chi2_per_dof", fmt=".2f"), Column("reason")), tuple(
            (n, m.get("cd0"), m.get("cd0_std"), m.get("k"), m.get("k_std"),
             m.get("n_points"), m.get("chi2_per_dof"), "" if m.get("available") else
             m.get("reason")) for n, m in (d.get("methods") or {}).items()),
        note="CD = CD0 + k CL^2 (estimation.aero); methods 1-3 from the glides, cruise from "
             "the propulsion model's thrust."))
    p = d.get("derived") or {}
    if p:
        out.append(Values("merit", "Figures of merit (1-sigma)", items(
            ("best L/D", p.get("best_ld"), "", ".2f"), ("best L/D std", p.get("best_ld_std"),
                                                       "", ".2f"),
            ("best L/D airspeed", p.get("best_ld_airspeed_m_s"), "m/s", ".1f"),
            ("min sink", p.get("min_sink_m_s"), "m/s", ".2f"),
            ("min sink std", p.get("min_sink_std_m_s"), "m/s", ".2f"),
            ("min sink airspeed", p.get("min_sink_airspeed_m_s"), "m/s", ".1f"),
            ("mass", p.get("mass_kg"), "kg", "g"), ("air density", p.get("rho_kg_m3"),
                                                    "kg/m^3", ".3f"))))
    if png is not None:
        out.append(Figure("polar_plot", "Lift line, drag polar, sink polar and L/D", png,
                          "Error bars 1 sigma; the curves are the fits."))
    rows = d.get("phases") or []
    if rows:
        keys = ("kind", "t_start_s", "duration_s", "airspeed_m_s", "cl", "cd_1", "cd_2",
                "cd_3", "cd_cruise", "note")
        fmts = ("", ".1f", ".1f", ".2f", ".3f", ".4f", ".4f", ".4f", ".4f", "")
        out.append(Table("aero_phases", "Points of the polar, per phase", tuple(
            Column(k_, "s" if k_.endswith("_s") else ("m/s" if k_.endswith("m_s") else ""), f)
            for k_, f in zip(keys, fmts, strict=True)),
            tuple(tuple(r.get(k_) for k_ in keys) for r in rows)))
    out += [Text(str(n)) for n in d.get("notes") or []]
    return out


def track_table(frame: pd.DataFrame, step_s: float = TRACK_STEP_S) -> Table:
    """The wind (N, E, D) with its 1-sigma bounds along the airborne flight, one row per
    ``step_s`` seconds (the sample nearest each time)."""
    f = frame[frame["airborne"].astype(bool)] if "airborne" in frame else frame
    if len(f):
        t = f["time_s"].to_numpy(float)
        at = np.arange(t[0], t[-1] + 1e-9, step_s)
        f = f.iloc[np.unique(np.searchsorted(t, at).clip(0, len(f) - 1))]
    cols = tuple(c for c in ("time_s", "wind_n", "wind_n_std", "wind_e", "wind_e_std", "wind_d",
                             "wind_d_std", "airspeed_scale") if c in f)
    return Table("wind_track", f"Wind along the track, every {step_s:g} s airborne", tuple(
        Column(c, "s" if c == "time_s" else ("" if c == "airspeed_scale" else "m/s"),
               ".1f" if c == "time_s" else ".3f") for c in cols),
        tuple(tuple(r) for r in f[list(cols)].itertuples(index=False)),
        note="wind towards north, east, down (m/s) with its 1-sigma bound (_std).")


def wind_blocks(s: dict[str, Any], frame: pd.DataFrame | None, png: bytes | None) -> list[Any]:
    """The mean wind, the airspeed scale and heading offset with their bounds, the
    updrafts, the turn reference check, the innovations and the wind along the track."""
    out: list[Any] = [Values("wind", "Wind (1-sigma)", items(
        ("estimate", "smoothed" if s.get("smoothed") else "filtered"),
        ("AoA vane used", bool(s.get("aoa"))),
        ("airborne", s.get("airborne_s"), "s", ".1f"),
        ("mean wind N", s.get("mean_wind_n_m_s"), "m/s", "+.2f"),
        ("mean wind E", s.get("mean_wind_e_m_s"), "m/s", "+.2f"),
        ("mean wind D", s.get("mean_wind_d_m_s"), "m/s", "+.2f"),
        ("mean wind speed", s.get("mean_wind_speed_m_s"), "m/s", ".2f"),
        ("wind from", s.get("wind_from_deg"), "deg", ".0f"),
        ("airspeed scale", s.get("airspeed_scale"), "", ".3f"),
        ("airspeed scale std", s.get("airspeed_scale_std"), "", ".3f"),
        ("heading offset", s.get("heading_offset_deg"), "deg", "+.2f"),
        ("heading offset std", s.get("heading_offset_std_deg"), "deg", ".2f"),
        ("wind-triangle RMS", s.get("consistency_rms_m_s"), "m/s", ".2f")))]
    out += [Text(f"warning: {w}", "warning") for w in s.get("warnings") or []]
    if png is not None:
        out.append(Figure("wind_plot", "Wind components and the wind along the ground track",
                          png, "Shaded: 1-sigma bounds; arrows: horizontal wind, coloured by "
                          "the vertical wind; dots: the GPS-circle turn reference (2 sigma)."))
    if frame is not None:
        out.append(track_table(frame))
    ups = s.get("updrafts") or []
    out.append(Table("updrafts", "Updrafts", (
        Column("t_start_s", "s", ".1f"), Column("t_end_s", "s", ".1f"),
        Column("mean_updraft_m_s", "m/s", ".2f"), Column("peak_updraft_m_s", "m/s", ".2f")),
        tuple((u.get("t_start_s"), u.get("t_end_s"), u.get("mean_updraft_m_s"),
               u.get("peak_updraft_m_s")) for u in ups)))
    ref = s.get("turn_reference") or {}
    if ref:
        out.append(Table("turns", "Turn reference (GPS velocity circles, no airspeed)", (
            Column("t_start_s", "s", ".1f"), Column("t_end_s", "s", ".1f"),
            Column("ref_n", "m/s", "+.2f"), Column("ref_e", "m/s", "+.2f"),
            Column("est_n", "m/s", "+.2f"), Column("est_e", "m/s", "+.2f"),
            Column("diff_m_s", "m/s", ".2f"), Column("mahalanobis2", fmt=".1f"),
            Column("passed")), tuple(
                tuple(t.get(k) for k in ("t_start_s", "t_end_s", "ref_n", "ref_e", "est_n",
                                         "est_e", "diff_m_s", "mahalanobis2", "passed"))
                for t in ref.get("turns") or []), note=str(ref.get("verdict") or "")))
    inn = {g: v for g, v in (s.get("innovations") or {}).items() if v}
    out.append(Table("innovations", "Innovations per sensor", (
        Column("sensor"), Column("mean_nis", fmt=".2f"), Column("dof", fmt="d"),
        Column("above_band", fmt=".3f"), Column("innovation_rms", fmt=".2f"),
        Column("ljung_box_p", fmt=".2g")), tuple(
            (g, v.get("mean_nis"), v.get("dof"), v.get("above_band"), v.get("innovation_rms"),
             v.get("ljung_box_p")) for g, v in inn.items()),
        note="mean NIS near dof and a small share above the 95 % band: the filter's "
             "uncertainty matches its errors."))
    return out


def flight_report(info: dict[str, Any], phases: pd.DataFrame, phase_notes: list[str],
                  flight_png: bytes | None, *, aero: Analysis | None = None,
                  wind: Analysis | None = None, wind_frame: pd.DataFrame | None = None
                  ) -> Report:
    """The report of a flight: ``info`` is ``benchctl flight info --json``'s dict, ``phases``
    the segmentation's frame; ``aero`` and ``wind`` the analyses made of it."""
    phase_blocks: list[Any] = [_phase_table(phases)] if len(phases) else \
        [Text("No phase found (no airborne segment).", "warning")]
    if flight_png is not None:
        phase_blocks.append(Figure("flight_plot", "Altitude, airspeed and ground track",
                                   flight_png, "Phases shaded by kind."))
    phase_blocks += [Text(str(n)) for n in phase_notes]
    sections = [Section("Flight log", tuple(_log_blocks(info))),
                Section("Phases", tuple(phase_blocks))]
    headline = items(("duration", info.get("duration_s"), "s", ".0f"),
                     ("phases", len(phases)))
    if aero is not None:
        sections.append(Section(aero.title, tuple(aero_blocks(aero.result, aero.png))))
        headline += items(("CD0", aero.result.get("cd0"), "", ".4f"),
                          ("k", aero.result.get("k"), "", ".3f"))
        if (aero.result.get("derived") or {}).get("best_ld") is not None:
            headline += items(("best L/D", aero.result["derived"]["best_ld"], "", ".1f"))
    if wind is not None:
        sections.append(Section(wind.title, tuple(wind_blocks(wind.result, wind_frame,
                                                              wind.png))))
        headline += items(("mean wind", wind.result.get("mean_wind_speed_m_s"), "m/s", ".2f"),
                          ("airspeed scale", wind.result.get("airspeed_scale"), "", ".3f"))
    what = " and ".join(a.title.lower() for a in (aero, wind) if a is not None)
    return Report(title=f"Flight {info.get('path')}" + (f": {what}" if what else ""),
                  kind="flight analysis", source=str(info.get("path")), created_utc=utc_iso(),
                  software_version=__version__, sections=tuple(sections), headline=headline)
