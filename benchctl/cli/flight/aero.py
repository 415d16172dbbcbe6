"""``benchctl flight aero LOG --aircraft aircraft.toml``: lift line and drag polar of a flight.

A thin layer over :func:`estimation.aero.identify`: reads the log, the aircraft TOML, the
propulsion model and the wind, writes the JSON (``-o``), optionally the plot, and prints a
summary (or, with ``--json``, only the JSON).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchctl.errors import BenchctlError

HELP = "lift line and drag polar from the glides and cruise legs of a flight log"


def add_parser(fs: argparse._SubParsersAction) -> None:
    """Register ``aero`` under ``benchctl flight``."""
    a = fs.add_parser("aero", help=HELP, description=HELP + ": CL0, CLalpha, CD0, k with "
                      "standard errors by three glide methods and the cruise thrust, best L/D "
                      "and minimum sink, the per-phase table.")
    a.add_argument("log", metavar="LOG", help="flight log file")
    a.add_argument("--aircraft", required=True, metavar="TOML",
                   help="aircraft data: mass_kg, wing_area_m2, span_m, [prop_diameter_m, "
                   "aoa_offset_rad]")
    a.add_argument("--propulsion", metavar="JSON",
                   help="propulsion model (benchctl fit) for the cruise method")
    a.add_argument("--wind-n", type=float, metavar="W", help="wind towards north, m/s")
    a.add_argument("--wind-e", type=float, metavar="W", help="wind towards east, m/s")
    a.add_argument("--wind-d", type=float, metavar="W", default=0.0,
                   help="wind downwards, m/s (default 0)")
    a.add_argument("--wind", metavar="CSV", help="wind time series instead of a constant: "
                   "time_s, wind_n, wind_e[, wind_d, airspeed_scale] (benchctl flight wind)")
    a.add_argument("--airspeed-scale", type=float, metavar="S",
                   help="true airspeed = S * airspeed_m_s (default: from the GPS and the wind)")
    a.add_argument("--rho", type=float, metavar="KG_M3",
                   help="air density for the derived figures, and for the flight where the log "
                   "has no static pressure/temperature or altitude")
    a.add_argument("--glide-method", choices=("auto", "1", "2", "3"), default="auto",
                   help="glide points of the combined polar (default auto: 1 with an AoA "
                   "vane, else 3)")
    a.add_argument("--no-energy-correction", action="store_true",
                   help="steady-glide forms without the along-path acceleration term")
    a.add_argument("--format", metavar="F", help="log format (default: recognised by content)")
    a.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="segmentation threshold (a SegmentOptions field); repeatable")
    a.add_argument("-o", "--output", required=True, metavar="JSON",
                   help="write the result here, e.g. polar.json")
    a.add_argument("--plot", metavar="PNG", help="plot lift line, drag polar, sink polar")
    a.add_argument("--report", metavar="HTML", help="also write a one-file HTML report: the "
                   "log and what it lacks, the phases, the polar with its bounds, the figures "
                   "of merit")
    a.add_argument("--json", action="store_true", help="print only JSON")
    a.set_defaults(func=run_aero)


def _wind(args: argparse.Namespace) -> tuple[float, ...] | pd.DataFrame | None:
    given = (args.wind_n is not None, args.wind_e is not None)
    if args.wind and any(given):
        raise BenchctlError("--wind CSV and --wind-n/--wind-e: give one or the other")
    if args.wind:
        try:
            frame = pd.read_csv(args.wind)
        except FileNotFoundError:
            raise BenchctlError(f"{args.wind}: no such wind file") from None
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            raise BenchctlError(f"{args.wind}: not a CSV wind series "
                                f"({' '.join(str(exc).split())})") from None
        if "time_s" not in frame.columns:
            raise BenchctlError(f"{args.wind}: no time_s column (has: "
                                f"{', '.join(map(str, frame.columns))})")
        return frame
    if any(given) and not all(given):
        raise BenchctlError("--wind-n and --wind-e go together (give both, 0 for none)")
    if not any(given):
        if args.wind_d:
            raise BenchctlError("--wind-d goes with --wind-n and --wind-e")
        return None
    values = (args.wind_n, args.wind_e, args.wind_d)
    if not all(math.isfinite(v) for v in values):
        raise BenchctlError("--wind-n/--wind-e/--wind-d: must be finite numbers")
    return values


def _fmt(x: Any, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, spec)


def _print_text(d: dict[str, Any]) -> None:
    def pm(name: str, spec: str) -> str:
        return f"{_fmt(d[name], spec)} +- {_fmt(d[name + '_std'], spec)}"

    print(f"lift      CL0 {pm('cl0', '.4f')}   CLalpha {pm('cla_per_rad', '.4f')} /rad "
          f"({_fmt(d['cla_per_deg'], '.5f')} /deg)")
    print(f"drag      CD0 {pm('cd0', '.5f')}   k {pm('k', '.4f')}   (combined: method "
          f"{d['glide_method']} glides + cruise)")
    print(f"  {'method':<9} {'CD0':>18} {'k':>16} {'points':>6} {'chi2/dof':>8}")
    for name, m in d["methods"].items():
        if m["available"]:
            print(f"  {name:<9} {_fmt(m['cd0'], '8.5f')} +- {_fmt(m['cd0_std'], '7.5f')} "
                  f"{_fmt(m['k'], '7.4f')} +- {_fmt(m['k_std'], '6.4f')} {m['n_points']:>6} "
                  f"{_fmt(m['chi2_per_dof'], '8.2f')}")
        else:
            print(f"  {name:<9} not available: {m['reason']}")
    p = d["derived"]
    if p:
        print(f"derived   best L/D {p['best_ld']:.2f} +- {p['best_ld_std']:.2f} at "
              f"{p['best_ld_airspeed_m_s']:.1f} m/s; min sink {p['min_sink_m_s']:.2f} +- "
              f"{p['min_sink_std_m_s']:.2f} m/s at {p['min_sink_airspeed_m_s']:.1f} m/s "
              f"({p['mass_kg']:g} kg, rho {p['rho_kg_m3']:.3f} kg/m^3)")
    print(f"airspeed  {d['sources']['airspeed']}; wind: {d['wind']['source']}")
    print("phases")
    print(f"  {'kind':<7} {'start_s':>7} {'dur_s':>5} {'V_m_s':>6} {'alpha_deg':>9} "
          f"{'CL':>6} {'CD_1':>7} {'CD_2':>7} {'CD_3':>7} {'CD_cr':>7}  note")
    for r in d["phases"]:
        alpha = r["alpha_rad"]
        print(f"  {r['kind']:<7} {_fmt(r['t_start_s'], '7.1f')} {_fmt(r['duration_s'], '5.1f')} "
              f"{_fmt(r['airspeed_m_s'], '6.2f')} "
              f"{_fmt(None if alpha is None else math.degrees(alpha), '9.2f')} "
              f"{_fmt(r['cl'], '6.3f')} {_fmt(r['cd_1'], '7.4f')} {_fmt(r['cd_2'], '7.4f')} "
              f"{_fmt(r['cd_3'], '7.4f')} {_fmt(r['cd_cruise'], '7.4f')}  {r['note'] or ''}")
    for note in d["notes"]:
        print(f"note: {note}")


def _aircraft_warnings(aircraft: Any, table: Any) -> list[str]:
    """The aircraft file's own warnings (mass, wing loading) and those of the airspeeds it
    was flown at (:meth:`~estimation.aero.aircraft.AircraftData.airspeed_warnings`)."""
    if len(table) and "airspeed_m_s" in table and "rho_kg_m3" in table:
        rho = float(np.nanmedian(table["rho_kg_m3"].to_numpy(dtype=float)))
        return [*aircraft.warnings, *aircraft.airspeed_warnings(table["airspeed_m_s"], rho)]
    return list(aircraft.warnings)


def run_aero(args: argparse.Namespace) -> int:
    from benchctl.cli.flight.common import options_from, read_log
    from benchctl.cli.userio import output_path, plot_path, read_with, report_path, writing
    from estimation.aero import AircraftError, identify, load_aircraft
    from estimation.propulsion import load_model

    seg_options = options_from(args.set)
    out = output_path(args.output)
    plot_file = plot_path(args.plot) if args.plot else None
    report = report_path(args.report) if args.report else None
    wind = _wind(args)
    try:
        aircraft = load_aircraft(args.aircraft)
    except AircraftError as exc:
        raise BenchctlError(str(exc)) from None
    if not any(s.strip().startswith("aoa_offset_rad") for s in args.set):
        seg_options = replace(seg_options, aoa_offset_rad=aircraft.aoa_offset_rad)
    model = None
    if args.propulsion:
        model = read_with(args.propulsion, "propulsion model file", load_model)
    log = read_log(args.log, args.format)
    try:
        res = identify(log, aircraft, model, wind=wind, airspeed_scale=args.airspeed_scale,
                       rho_kg_m3=args.rho,
                       glide_method=args.glide_method, segment_options=seg_options,
                       energy_correction=not args.no_energy_correction)
    except ValueError as exc:
        raise BenchctlError(f"{args.log}: {' '.join(str(exc).split())}") from None
    if not res.lift.available and not any(f.available for f in res.methods.values()):
        why = [n for n in res.notes if "not identified" in n or "no steady" in n
               or "cannot detect" in n or "air density" in n]
        raise BenchctlError(f"{args.log}: nothing identified: {'; '.join(why) or 'no phase'}")
    d = res.to_dict()  # the JSON is exactly the API's to_dict()
    for w in _aircraft_warnings(aircraft, res.table):
        print(f"warning: {args.aircraft}: {w}", file=sys.stderr)
    plot = None
    if plot_file is not None:
        from benchctl.plots.aero import plot_polar

        plot = plot_polar(res, plot_file, title=Path(args.log).name)
    with writing(out, "result JSON"):
        out.write_text(json.dumps(d, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    if report is not None:
        _aero_report(report, args, log, seg_options, res, d, plot)
    if args.json:
        print(json.dumps(d, allow_nan=False))
        return 0
    _print_text(d)
    print(f"written: {out}" + (f", plot {plot}" if plot else "")
          + (f", report {report}" if report else ""))
    return 0


def _aero_report(report: Path, args: argparse.Namespace, log: pd.DataFrame, seg_options: Any,
                 res: Any, d: dict[str, Any], plot: Path | None) -> None:
    """The flight's HTML report with the polar (the ``--plot`` image, else drawn)."""
    from benchctl.cli.flight.info import write_flight_report
    from benchctl.plots.aero import plot_polar
    from benchctl.report.figures import png_of
    from benchctl.report.flight_report import Analysis

    png = plot.read_bytes() if plot is not None else \
        png_of(lambda p: plot_polar(res, p, title=Path(args.log).name))
    write_flight_report(report, args.log, log, seg_options,
                        aero=Analysis("Lift and drag polar", d, png))
