"""``benchctl fit INPUT...``: the propulsion model (CT, CP, eta against J) from bench data."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import TextIO

import numpy as np

from benchctl.errors import BenchctlError
from benchctl.io.fit_inputs import Source, load_sources, merged
from estimation.propulsion import fit_motor, fit_propulsion, load_model, save_model
from estimation.propulsion.plausibility import RowLedger, outliers, screen
from models.motor_fit import EscAssumption, MotorFit
from models.propulsion import STATIC_J, PropulsionModel

CT_MIN = 0.01
"""Lowest CT fitted (the fit's default: near and beyond zero thrust CP and eta are
ill-conditioned and the flight use never needs them)."""
HELP = "fit CT(J), CP(J), eta(J) to bench data and write the propulsion model file"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help=HELP, description=HELP + ". Inputs: UIUC .txt sweep files, "
                       "steady-point CSV (benchctl runs export), a run store (runs.db[:ID]), "
                       "RCbenchmark / Tyto CSV exports.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="data files (see above)")
    p.add_argument("--diameter-m", type=float, help="prop diameter, m (if the data lack it)")
    p.add_argument("--rho", type=float, help="air density, kg/m^3, for data without it")
    p.add_argument("-o", "--output", default="model.json", help="model file (model.json)")
    p.add_argument("--plot", help="plot of CT, CP, eta vs J with the data, e.g. eta.png")
    p.add_argument("--report", metavar="HTML", help="also write the fit's one-file HTML "
                   "report (inputs, curves with their bands, coefficients, motor, warnings)")
    p.add_argument("--compare", metavar="MODEL", help="overlay INPUTs on this model file "
                   "instead of fitting")
    p.add_argument("--no-rpm-term", action="store_true", help="fit curves of J alone")
    p.add_argument("--esc-pulse-range", type=float, nargs=2, metavar=("MIN_US", "MAX_US"),
                   default=(1000.0, 2000.0), help="ESC throttle end points for the motor fit "
                   "(duty = (pulse - MIN) / (MAX - MIN)); default 1000 2000")
    p.add_argument("--esc-efficiency", type=float, default=0.97,
                   help="ESC conversion efficiency assumed by the motor fit (0.97)")
    p.add_argument("--esc-quiescent-a", type=float, default=0.05,
                   help="ESC logic current assumed by the motor fit, A (0.05)")
    p.add_argument("--json", action="store_true", help="print only the model file's content")
    p.set_defaults(func=run)


MOTOR_COLUMNS = ("voltage_v", "current_a", "rpm", "torque_nm", "pwm_us")


def motor_of(sources: list[Source], esc: EscAssumption, log: TextIO) -> MotorFit | None:
    """Kv, R, I0 from the one source with V, I, rpm, torque and pulse; None (with a note)
    where the data cannot give them."""
    with_el = [s for s in sources if s.points is not None
               and all(c in s.points and s.points[c].notna().sum() >= 4 for c in MOTOR_COLUMNS)]
    if len(with_el) != 1:
        why = ("no input has voltage, current, rpm, torque and throttle pulse" if not with_el
               else f"{len(with_el)} inputs have them (one motor at a time)")
        print(f"note: motor constants not fitted: {why}", file=log)
        return None
    src = with_el[0]
    points = src.points
    assert points is not None  # with_el holds only sources with points
    v, i, rpm, q, pulse = (points[c].to_numpy(float) for c in MOTOR_COLUMNS)
    try:
        m = fit_motor(v, i, rpm, q, pulse, esc=esc)
    except ValueError as exc:
        print(f"note: {src.name}: motor constants not fitted: {exc}", file=log)
        return None
    for w in m.warnings:
        print(f"warning: {src.name}: motor fit: {w}", file=log)
    if not m.physical:
        print(f"note: {src.name}: motor constants left out of the model (try "
              "--esc-pulse-range with the ESC's calibrated end points)", file=log)
        return None
    return m


def fit_sources(sources: list[Source], diameter_m: float | None, rpm_term: bool,
                log: TextIO, esc: EscAssumption | None = None) -> PropulsionModel:
    """Fit the model to the merged points of ``sources``; BenchctlError with the reason.

    The rows not fitted are counted and named per reason (a ``rows dropped`` note and the
    model file's ``provenance.rows_dropped``); what is unusual in the data
    (:mod:`estimation.propulsion.plausibility`, the sources' own warnings, a failed zero
    check) is a ``warning:`` line each and the model file's ``provenance.warnings``; a value
    that cannot be right refuses the fit."""
    diameters = {round(s.diameter_m, 4) for s in sources if s.diameter_m is not None}
    if len(diameters) > 1:
        raise BenchctlError(f"inputs of different diameters {sorted(diameters)} m: fit one "
                            "prop at a time")
    table = merged(sources)
    ledger = RowLedger.concat([s.ledger for s in sources if s.ledger is not None])
    try:
        warnings = [w for s in sources for w in s.warnings] + screen(table, ledger, CT_MIN)
    except ValueError as exc:
        raise BenchctlError(str(exc)) from None
    if (n := int(ledger.keep.sum())) < 2:
        why = "; ".join(x for x in (ledger.summary(), *warnings[:1]) if x)
        raise BenchctlError(f"need at least 2 steady points to fit, got {n}"
                            + (f" ({why})" if why else ""))
    if np.all(np.isnan(table.cp[ledger.keep])):
        print("note: no torque in the data: CP and eta_prop are missing (thrust-only model)",
              file=log)
    if np.nanmax(table.j[ledger.keep]) <= STATIC_J:
        print("note: every point is static (J = 0): the model gives CT0 and CP0 against rpm "
              "and refuses J > 0", file=log)
        rpm_term = True
    provenance = {"sources": [{"name": s.name, "kind": s.kind, "points": int(s.table.j.size)}
                              for s in sources]}
    motor = motor_of(sources, esc or EscAssumption(), log)
    d = diameters.pop() if diameters else diameter_m
    if d is None:
        raise BenchctlError("the data give no propeller diameter: use --diameter-m")
    try:
        model = fit_propulsion(table, d, table.rpm if rpm_term else None, provenance,
                               ct_min=CT_MIN, motor_fit=motor, keep=ledger.keep)
    except ValueError as exc:
        raise BenchctlError(f"fit: {exc}") from None
    warnings += outliers(model, table, ledger)
    if (line := ledger.summary()) is not None:
        print(f"note: {line}", file=log)
    for w in warnings:
        print(f"warning: {w}", file=log)
    return replace(model, provenance={**(model.provenance or {}),
                                      "rows_dropped": ledger.to_dict(), "warnings": warnings})


def compare(model: PropulsionModel, sources: list[Source]) -> list[dict]:
    """Each source's RMSE against the model's CT and CP over the model's J range (and rpm
    range where the fits have an rpm term), at each point's own rpm."""
    out = []
    for s in sources:
        t = s.table
        lo, hi = model.j_range
        ok = np.isfinite(t.j) & np.isfinite(t.ct) & (t.j >= lo) & (t.j <= hi)
        if model.ct_fit.rpm_range is not None:
            r0, r1 = model.ct_fit.rpm_range
            ok &= np.isfinite(t.rpm) & (t.rpm >= r0) & (t.rpm <= r1)
        row: dict = {"source": s.name, "n": int(ok.sum()), "ct_rmse": float("nan"),
                     "cp_rmse": float("nan")}
        if ok.any():
            rpm = t.rpm[ok] if model.ct_fit.rpm_ref is not None else None
            row["ct_rmse"] = float(np.sqrt(np.mean((model.ct(t.j[ok], rpm) - t.ct[ok]) ** 2)))
            okp = ok & np.isfinite(t.cp)
            if model.cp_fit is not None and okp.any():
                rp = t.rpm[okp] if model.cp_fit.rpm_ref is not None else None
                row["cp_rmse"] = float(np.sqrt(np.mean((model.cp(t.j[okp], rp)
                                                        - t.cp[okp]) ** 2)))
        out.append(row)
    return out


def summary_lines(model: PropulsionModel) -> list[str]:
    """What the model holds, one line per part."""
    lines = []
    for name, f in (("CT", model.ct_fit), ("CP", model.cp_fit), ("eta_total", model.eta_total_fit)):
        if f is None:
            continue
        what = "J" if not model.static else "rpm (static)"
        lines.append(f"{name}({what}): {f.form} degree {f.degree}, RMSE {f.rmse:.5f}, "
                     f"R^2 {f.r2:.5f}, n {f.n}, J {f.j_range[0]:.3f}..{f.j_range[1]:.3f}")
        if model.static:
            rpm0 = f.rpm_ref or 0.0
            lines[-1] += f"; at {rpm0:.0f} rpm {f.coefficients[0]:.4f} +- {f.stderr[0]:.4f}"
    m = model.motor_fit
    if m is not None:
        lines.append(f"motor: Kv {m.kv_rpm_per_v:.1f} +- {m.kv_stderr_rpm_per_v:.2g} rpm/V, "
                     f"R {m.r_ohm * 1e3:.2f} +- {m.r_stderr_ohm * 1e3:.2g} mOhm, "
                     f"I0 {m.i0_a:.3f} +- {m.i0_stderr_a:.2g} A (n {m.n}; Kt Kv - 1 = "
                     f"{m.kt_kv_minus_1:+.4f})")
    if model.missing:
        lines.append(f"missing: {', '.join(model.missing)}")
    return lines


def plot_model(model: PropulsionModel, sources: list[Source], path: str):
    """:func:`benchctl.plots.bench.plot_model`, with matplotlib imported only when plotting."""
    from benchctl.plots.bench import plot_model as plot

    return plot(model, sources, path)


def write_fit_report(model: PropulsionModel, sources: list[Source], path: str) -> str:
    """The fit's HTML report (:func:`benchctl.report.model_section.model_report`)."""
    from benchctl.report.document import write_report
    from benchctl.report.figures import png_of
    from benchctl.report.model_section import model_report

    png = png_of(lambda p: plot_model(model, sources, str(p)))
    title = f"Propulsion model of {', '.join(Path(s.name).name for s in sources)[:80]}"
    return str(write_report(model_report(model, png, title), path))


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse a bad ``--diameter-m`` or ``--report`` before any work is done."""
    if args.diameter_m is not None and not args.diameter_m > 0:
        raise BenchctlError(f"--diameter-m must be > 0, got {args.diameter_m}")
    if args.report:
        from benchctl.cli.userio import report_path

        if args.compare:
            raise BenchctlError("--report goes with a fit, not with --compare")
        report_path(args.report)


def run(args: argparse.Namespace) -> int:
    _check_outputs(args)
    sources = load_sources(args.inputs, args.diameter_m, args.rho)
    log = sys.stderr if args.json else sys.stdout
    for s in sources:
        for note in s.notes:
            print(f"note: {note}", file=log)
    if args.compare:
        try:
            model = load_model(args.compare)
        except ValueError as exc:  # names the file (estimation.propulsion.load_model)
            raise BenchctlError(" ".join(str(exc).split())) from None
        report = compare(model, sources)
        if args.json:
            print(json.dumps(report))
        else:
            for r in report:
                print(f"{r['source']}: {r['n']} points in the model's range; RMSE against "
                      f"the model: CT {r['ct_rmse']:.5f}, CP {r['cp_rmse']:.5f}")
        if args.plot:
            print(f"plot: {plot_model(model, sources, args.plot)}", file=log)
        return 0
    try:
        lo_us, hi_us = args.esc_pulse_range
        esc = EscAssumption(lo_us, hi_us, args.esc_efficiency, args.esc_quiescent_a)
    except ValueError as exc:
        raise BenchctlError(f"--esc-*: {exc}") from None
    model = fit_sources(sources, args.diameter_m, not args.no_rpm_term, log, esc)
    save_model(model, args.output)
    if args.json:
        print(json.dumps(model.to_dict()))
    else:
        for line in summary_lines(model):
            print(line)
        print(f"model: {args.output}")
    if args.plot:
        print(f"plot: {plot_model(model, sources, args.plot)}", file=log)
    if args.report:
        print(f"report: {write_fit_report(model, sources, args.report)}", file=log)
    return 0
