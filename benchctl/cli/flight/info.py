"""``benchctl flight info LOG``: what a flight log holds, its phases, and a plot of them."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchctl.cli.flight.common import options_from, read_log
from benchctl.cli.userio import plot_path
from benchctl.errors import BenchctlError
from benchctl.plots.flight import plot_flight

INFO_HELP = "what a flight log holds: duration, sample rates, columns, sources, phases found"
GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("imu", ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")),
    ("attitude", ("roll", "pitch", "yaw")),
    ("gps", ("vn", "ve", "vd", "lat_deg", "lon_deg", "alt_m")),
    ("air data", ("airspeed_m_s", "aoa", "baro_alt_m", "static_pressure_pa", "air_temp_k")),
    ("power", ("voltage_v", "current_a", "rpm", "throttle")),
)


def add_info_parser(fs: argparse._SubParsersAction) -> None:
    """``benchctl flight info``."""
    i = fs.add_parser("info", help=INFO_HELP, description=INFO_HELP + ". Phases: airborne "
                      "(takeoff to landing), steady glides, level cruise, turns.")
    i.add_argument("log", metavar="LOG", help="flight log file")
    i.add_argument("--format", metavar="F", help="log format (default: recognised by content)")
    i.add_argument("--plot", metavar="PNG", help="plot altitude, airspeed and ground track "
                   "with the phases marked, e.g. flight.png")
    i.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="segmentation threshold (a SegmentOptions field, e.g. "
                   "bank_limit_rad=0.3); repeatable")
    i.add_argument("--json", action="store_true", help="print only JSON")
    i.set_defaults(func=run_info)


def column_rates(log: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Each canonical column present: its group, finite samples ``n``, nominal rate
    ``rate_hz`` = 1 / median interval between its samples, and ``mean_rate_hz`` =
    (n - 1) / (last - first sample time), lower where samples were lost."""
    t = np.asarray(log.index, dtype=np.float64)
    out: dict[str, dict[str, Any]] = {}
    for group, cols in GROUPS:
        for c in cols:
            if c not in log.columns:
                continue
            ok = np.isfinite(pd.to_numeric(log[c], errors="coerce").to_numpy(dtype=float))
            n = int(ok.sum())
            if n == 0:
                continue
            dt = np.diff(t[ok])
            rate = 1.0 / float(np.median(dt)) if dt.size else math.nan
            mean = dt.size / float(dt.sum()) if dt.size else math.nan
            out[c] = {"group": group, "n": n, "rate_hz": rate, "mean_rate_hz": mean}
    return out


def _clean(value: Any) -> Any:
    """JSON-ready copy: NaN -> None, numpy scalars and arrays -> Python, frames -> records."""
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if isinstance(value, pd.DataFrame):
        return _clean(value.to_dict(orient="records"))
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray | pd.Series):
        return [_clean(v) for v in list(value)]
    if value is None or isinstance(value, str | int | bool):
        return value
    return str(value)


def summary(path: str, log: pd.DataFrame, seg) -> dict[str, Any]:
    """The JSON of ``benchctl flight info --json``."""
    t = np.asarray(log.index, dtype=np.float64)
    canonical = {c for _, cols in GROUPS for c in cols}
    rates = column_rates(log)
    return _clean({
        "path": path,
        "format": log.attrs.get("format"),
        "rows": len(log),
        "t_start_s": float(t[0]) if t.size else None,
        "t_end_s": float(t[-1]) if t.size else None,
        "duration_s": float(t[-1] - t[0]) if t.size else None,
        "columns": rates,
        "absent": [c for _, cols in GROUPS for c in cols if c not in rates],
        "other_columns": [str(c) for c in log.columns if c not in canonical],
        "sources": log.attrs.get("sources"),
        "missing": log.attrs.get("missing"),
        "gaps": log.attrs.get("gaps"),
        "segmentation": seg.to_dict(),
    })


def _fmt(x: Any, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, spec)


def _print_text(info: dict[str, Any], seg) -> None:
    print(f"log       {info['path']} ({info['format'] or 'unknown format'}), "
          f"{info['rows']} rows")
    print(f"time      {_fmt(info['t_start_s'], '.2f')} .. {_fmt(info['t_end_s'], '.2f')} s "
          f"({_fmt(info['duration_s'], '.1f')} s)")
    print("columns   (rate: 1 / median sample interval; the mean rate where 2 % lower)")
    by_group: dict[tuple[str, str, str], list[str]] = {}
    for c, d in info["columns"].items():
        rate, mean = d["rate_hz"], d["mean_rate_hz"]
        lost = rate is not None and mean is not None and mean < 0.98 * rate
        by_group.setdefault((d["group"], _fmt(rate, "6.1f"),
                             f" (mean {mean:.2f})" if lost else ""), []).append(c)
    for (group, rate, mean), cols in by_group.items():
        print(f"  {group:<9} {rate} Hz{mean}  {' '.join(cols)}")
    if info["other_columns"]:
        print(f"  other     {' '.join(info['other_columns'])}")
    for title, items, sep in (("sources", info["sources"], " <- "),
                              ("missing", info["missing"], ": ")):
        if items:
            print(title)
            pairs = items.items() if isinstance(items, dict) else ((str(i), "") for i in items)
            for k, v in pairs:
                print(f"  {k}{sep if v else ''}{v}")
    gaps = info["gaps"] or []
    if gaps:
        print(f"gaps      {len(gaps)}" + (" (the first 8)" if len(gaps) > 8 else ""))
        for g in gaps[:8]:
            if isinstance(g, dict):
                print(f"  {g.get('kind', '')} {g.get('column') or 'time base'} "
                      f"{_fmt(g.get('start_s'), '.2f')} .. {_fmt(g.get('end_s'), '.2f')} s"
                      + (f": {g['detail']}" if g.get("detail") else ""))
            else:
                print(f"  {g}")
    frame = seg.to_frame()
    if frame.empty:
        print("phases    none found (no airborne segment)")
    else:
        print("phases")
        print(f"  {'kind':<8} {'start_s':>8} {'end_s':>8} {'dur_s':>6} {'V_m_s':>6} "
              f"{'Vstd':>5} {'alpha_deg':>9} {'bank_deg':>8} {'climb_m_s':>9} {'dh_m':>6} "
              f"{'circles':>7}")
        for r in frame.itertuples():
            print(f"  {r.kind:<8} {r.t_start_s:8.1f} {r.t_end_s:8.1f} {r.duration_s:6.1f} "
                  f"{_fmt(r.mean_airspeed_m_s, '6.1f')} {_fmt(r.airspeed_std_m_s, '5.2f')} "
                  f"{_fmt(math.degrees(r.mean_alpha_rad), '9.1f')} "
                  f"{_fmt(math.degrees(r.mean_bank_rad), '8.1f')} "
                  f"{_fmt(r.mean_climb_rate_m_s, '9.2f')} {_fmt(r.altitude_change_m, '6.1f')} "
                  f"{_fmt(r.heading_change_rad / (2 * math.pi), '7.2f')}")
        counts = frame["kind"].value_counts()
        print("  found: " + ", ".join(f"{counts.get(k, 0)} {k}"
                                      for k in ("airborne", "glide", "cruise", "turn")))
    for note in seg.notes:
        print(f"note: {note}")


def run_info(args: argparse.Namespace) -> int:
    from estimation.phases import segment

    options = options_from(args.set)
    plot = plot_path(args.plot) if args.plot else None
    log = read_log(args.log, args.format)
    try:
        seg = segment(log, options)
    except ValueError as exc:
        raise BenchctlError(f"{args.log}: {exc}") from None
    info = summary(args.log, log, seg)
    if plot is not None:
        info["plot"] = str(plot_flight(seg, plot, title=Path(args.log).name))
    if args.json:
        print(json.dumps(info, allow_nan=False))
        return 0
    _print_text(info, seg)
    if args.plot:
        print(f"plot: {info['plot']}")
    return 0


def write_flight_report(report: Path, log_path: str, log: pd.DataFrame, seg_options: Any,
                        **analyses: Any) -> Path:
    """Write the flight's HTML report (:func:`benchctl.report.flight_report.flight_report`)
    to ``report``: what the log holds and lacks, its phases and their plot, and the
    ``analyses`` (``aero=``, ``wind=``, ``wind_frame=``)."""
    from benchctl.report.document import write_report
    from benchctl.report.figures import png_of
    from benchctl.report.flight_report import flight_report
    from estimation.phases import segment

    try:
        seg = segment(log, seg_options)
    except ValueError as exc:
        raise BenchctlError(f"{log_path}: {exc}") from None
    png = png_of(lambda p: plot_flight(seg, p, title=Path(log_path).name))
    doc = flight_report(summary(log_path, log, seg), seg.to_frame(), list(seg.notes), png,
                        **analyses)
    return write_report(doc, report)
