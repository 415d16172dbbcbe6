"""Bench data of any supported source as one table of non-dimensional coefficients.

Sources, recognised by content (not by name):

- UIUC Propeller Data Site sweep files (``<family>_<D>x<P>_<run>_<RPM>.txt``): J, CT, CP as
  published (Brandt, Deters, Ananda, Dantsker & Selig, UIUC Propeller Database); the
  diameter comes from the name. Static and geometry files are skipped (noted).
- our steady-point CSV (``benchctl runs export ID --format csv``: ``airspeed_m_s``, ``rpm``,
  ``thrust_n``, ...), and a run store (``runs.db`` or ``runs.db:ID``; default: the last run),
  read as :class:`~benchctl.samples.SteadyPoint` records;
- RCbenchmark / Tyto thrust-stand exports (:mod:`benchctl.io.thrust_stand`).

Dimensional points become coefficients with :func:`models.propulsion.coefficients`.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchctl.errors import BenchctlError
from benchctl.io.uiuc import parse_name, read_uiuc_file
from benchctl.samples import SteadyPoint
from estimation.propulsion.plausibility import RowLedger, named
from models.propulsion import CoefficientTable, coefficients

INCH_M = 0.0254
STEADY_COLUMNS = ("airspeed_m_s", "rho_kg_m3", "rpm", "thrust_n", "torque_nm")
_FIELDS = tuple(f.name for f in fields(SteadyPoint))
DIAMETER_MIN_M = 0.025
"""A diameter below 1 in (25 mm) is unusual: a fifth of the smallest prop in the reference
data (UIUC vol 1 subset carried in benchctl/data/reference/uiuc-vol1: 5-14 in,
0.127-0.356 m; Tyto, $BENCHCTL_REFDATA/tyto-16x5.4: 16 in, 0.406 m)."""
DIAMETER_MAX_M = 1.5
"""A diameter above 1.5 m (59 in) is unusual for a bench prop: almost 4 times the largest in
the reference data (0.406 m); a diameter in inches given as m (10 for 0.254) lands above."""
RHO_MIN_KG_M3 = 0.7
"""ISA density at 5 km (0.736 kg/m^3), rounded down: a bench below it is unusual."""
RHO_MAX_KG_M3 = 1.5
"""Sea-level density at -40 degC (1.514 kg/m^3), rounded down."""
_USED = ("airspeed_m_s", "rho_kg_m3", "rpm", "thrust_n", "torque_nm", "voltage_v",
         "current_a")


@dataclass
class Source:
    """One input: its coefficients, its diameter (None: not in the data), notes, and the
    dimensional steady points where the data are dimensional (for the motor fit).

    ``ledger`` names each row (file and line) and why it is not fitted (default: every row
    kept, labelled ``<name> row k``); ``warnings`` are the unusual things seen in the input
    (they go into the model file)."""

    name: str
    kind: str
    table: CoefficientTable
    diameter_m: float | None
    notes: list[str] = field(default_factory=list)
    points: pd.DataFrame | None = None
    ledger: RowLedger | None = None
    warnings: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.ledger is None:
            self.ledger = RowLedger.of([f"{self.name} row {k + 1}"
                                        for k in range(self.table.j.size)])


def _diameter(name: str, df: pd.DataFrame, diameter_m: float | None,
              labels: list[str]) -> float:
    """The diameter given, else the ``prop_diameter_m`` column's one value (refused if a
    cell is not a finite number > 0, or the column holds more than one diameter)."""
    if diameter_m is None and "prop_diameter_m" in df and df["prop_diameter_m"].notna().any():
        col = pd.to_numeric(df["prop_diameter_m"], errors="coerce")
        bad = np.flatnonzero(df["prop_diameter_m"].notna().to_numpy()
                             & ~(np.isfinite(col.to_numpy(float)) & (col.to_numpy(float) > 0)))
        if bad.size:
            k = int(bad[0])
            raise BenchctlError(f"{labels[k]}: column 'prop_diameter_m': "
                                f"{df['prop_diameter_m'].iloc[k]} is not a diameter "
                                "(a finite number > 0, in m)")
        values = np.unique(col.dropna().to_numpy(float))
        if values.size > 1 and values.max() - values.min() > 1e-6 * values.max():
            raise BenchctlError(f"{name}: column 'prop_diameter_m' holds {values.size} "
                                f"diameters ({values.min():g}..{values.max():g} m): fit one "
                                "prop at a time")
        diameter_m = float(values[0])
    if diameter_m is None:
        raise BenchctlError(f"{name}: the data give no propeller diameter: use --diameter-m")
    return diameter_m


def _rho(name: str, df: pd.DataFrame, rho_default: float | None, labels: list[str],
         notes: list[str], warnings: list[str]) -> np.ndarray:
    """Per-row air density: the column where every row has one, else ``rho_default``."""
    if "rho_kg_m3" in df and df["rho_kg_m3"].notna().all():
        rho = df["rho_kg_m3"].to_numpy(float)
    elif rho_default is not None:
        rho = np.full(len(df), rho_default)
        notes.append(f"{name}: no air density in the data, rho = {rho_default} kg/m^3 (--rho)")
    else:
        raise BenchctlError(f"{name}: no rho_kg_m3 column: give the air density with --rho")
    bad = np.flatnonzero(~(np.isfinite(rho) & (rho > 0)))
    if bad.size:
        raise BenchctlError(f"{labels[int(bad[0])]}: rho_kg_m3 = {float(rho[bad[0]])}: an air "
                            "density is a finite number > 0 kg/m^3")
    odd = (rho < RHO_MIN_KG_M3) | (rho > RHO_MAX_KG_M3)
    if odd.any():
        warnings.append(f"{name}: rho_kg_m3 outside {RHO_MIN_KG_M3:g}..{RHO_MAX_KG_M3:g} "
                        f"(ISA 5 km .. sea level at -40 degC) in {int(odd.sum())} row(s): "
                        + named([labels[k] for k in np.flatnonzero(odd)]))
    return rho


def _row_reasons(df: pd.DataFrame, ledger: RowLedger) -> None:
    """Drop the rows whose dimensional values give no coefficient, each with its reason;
    refuse an infinite value (it cannot be a measurement)."""
    for c in _USED:
        if c in df:
            v = df[c].to_numpy(float)
            if np.isinf(v).any():
                k = int(np.flatnonzero(np.isinf(v))[0])
                raise BenchctlError(f"{ledger.labels[k]}: {c} = {float(v[k])} is not a measurement "
                                    "(infinite)")
    used = [c for c in STEADY_COLUMNS if c in df]
    ledger.drop("blank line", df[used].isna().all(axis=1).to_numpy())
    thrust, rpm = df["thrust_n"].to_numpy(float), df["rpm"].to_numpy(float)
    ledger.drop("thrust_n missing", np.isnan(thrust))
    ledger.drop("rpm missing", np.isnan(rpm))
    ledger.drop("rpm <= 0", rpm <= 0)
    if "airspeed_m_s" in df:
        ledger.drop("airspeed_m_s missing", df["airspeed_m_s"].isna().to_numpy())
    if "torque_nm" in df:
        ledger.drop("thrust_n and torque_nm both 0 (rotor not loaded)",
                    (thrust == 0) & (df["torque_nm"].to_numpy(float) == 0))


def _dimensional(name: str, kind: str, df: pd.DataFrame, diameter_m: float | None,
                 rho_default: float | None, notes: list[str], labels: list[str] | None = None,
                 before: dict[str, list[str]] | None = None) -> Source:
    """A source of dimensional points (``df``); ``labels`` name its rows, ``before`` the
    rows the reader dropped already."""
    labels = labels or [f"{name} row {k + 1}" for k in range(len(df))]
    for c in ("rpm", "thrust_n"):
        if c not in df:
            raise BenchctlError(f"{name}: no {c!r} column")
    d = _diameter(name, df, diameter_m, labels)
    warnings: list[str] = []
    if not DIAMETER_MIN_M <= d <= DIAMETER_MAX_M:
        warnings.append(f"{name}: prop diameter {d:g} m is outside {DIAMETER_MIN_M:g}.."
                        f"{DIAMETER_MAX_M:g} m (is it in m, not inches?)")
    rho = _rho(name, df, rho_default, labels, notes, warnings)
    ledger = RowLedger.of(labels, before)
    _row_reasons(df, ledger)

    def get(c: str) -> np.ndarray | None:
        return df[c].to_numpy(float) if c in df else None

    def column(c: str, default: float) -> np.ndarray:
        return df[c].to_numpy(float) if c in df else np.full(len(df), default)

    with np.errstate(over="ignore", invalid="ignore"):
        table = coefficients(column("airspeed_m_s", 0.0), rho, column("rpm", np.nan),
                             column("thrust_n", np.nan), column("torque_nm", np.nan), d,
                             get("voltage_v"), get("current_a"))
    return Source(name, kind, table, d, notes, df, ledger, warnings)


def _csv_rows(path: Path) -> tuple[str, list[str]]:
    """The CSV's text, and a warning if its last line has no line end; refused: a row with
    another count of values than the header (cut short or unparsable)."""
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise BenchctlError(f"{path}: not a UTF-8 CSV file ({exc.reason} at byte "
                            f"{exc.start})") from None
    except OSError as exc:
        raise BenchctlError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise BenchctlError(f"{path}: not a CSV file ({exc})") from None
    cut = bool(text) and not text.endswith(("\n", "\r"))
    width = len(rows[0]) if rows else 0
    for lineno, row in enumerate(rows[1:], start=2):
        if row and len(row) != width:
            last = cut and lineno == len(rows)
            raise BenchctlError(
                f"{path}: line {lineno}: {len(row)} values, the header has {width}"
                + (" (the last line, without a line end: the file is cut short)" if last
                   else ""))
    return text, [str(len(rows))] if cut and len(rows) > 1 else []


def _steady_csv(path: Path, diameter_m: float | None, rho: float | None) -> Source:
    text, cut = _csv_rows(path)
    df = pd.read_csv(io.StringIO(text), skip_blank_lines=False)
    for c in ("rpm", "thrust_n"):
        if c not in df:
            raise BenchctlError(f"{path}: steady-point CSV without a {c!r} column")
    bad = [c for c in df.columns if c in STEADY_COLUMNS and not pd.api.types.is_numeric_dtype(
        df[c])]
    if bad:
        raise BenchctlError(f"{path}: column {bad[0]!r} has non-numeric cells")
    labels = [f"{path.name} line {k + 2}" for k in range(len(df))]
    before: dict[str, list[str]] = {}
    if cut and len(df):  # its last value may be a number cut short: not used at all
        before["last line without a line end (the file may be cut short)"] = labels[-1:]
        df, labels = df.iloc[:-1], labels[:-1]
    src = _dimensional(str(path), "steady-csv", df, diameter_m, rho, [], labels, before)
    if cut:
        src.warnings.append(f"{path}: line {cut[0]}, the last, has no line end: the file "
                            "may be cut short; that line is not fitted")
    return src


def _run_store(spec: str, diameter_m: float | None, rho: float | None) -> Source:
    from benchctl.store.read import prop_diameter, run_id_of
    from benchctl.store.write import RunStore

    path = spec.partition(":")[0]
    if not Path(path).exists():
        raise BenchctlError(f"{path}: no such run store")
    with RunStore(path, create=False) as store:
        run_id = run_id_of(spec, [int(i) for i in store.runs()["id"]])
        pts = store.steady_points(run_id)
        meta = store.metadata(run_id)
        zero = _zero_check(store, run_id)
    if diameter_m is None:
        diameter_m = prop_diameter(meta)  # the prop may be a name (RunStore.start_run)
    name = f"{path} run {run_id}"
    labels = [f"{name} point {k + 1}" if p.step is None else f"{name} step {p.step}"
              for k, p in enumerate(pts)]
    src = _dimensional(name, "run-store", points_frame(pts), diameter_m, rho, [], labels)
    if zero is not None and zero.get("ok") is False:
        src.warnings.append(
            f"{name}: the post-sweep zero check failed: the load cell read "
            f"{_num(zero.get('thrust_n'))} N thrust and {_num(zero.get('torque_nm'))} N m "
            "torque from its tare with the rotor stopped (drift): every point may be offset")
    return src


def _num(x: object) -> str:
    return f"{x:.3g}" if isinstance(x, int | float) else "?"


def _zero_check(store: Any, run_id: int) -> dict[str, Any] | None:
    """The run's zero check (summary ``zero_check``, else its ``zero_check`` event)."""
    summary = store.run_info(run_id).get("summary") or {}
    zero = summary.get("zero_check") if isinstance(summary, dict) else None
    if isinstance(zero, dict):
        return zero
    ev = store.events(run_id)
    rows = ev[ev["kind"] == "zero_check"]
    detail = rows["detail"].iloc[-1] if len(rows) else None
    return detail if isinstance(detail, dict) else None


def points_frame(points: list[SteadyPoint]) -> pd.DataFrame:
    """Steady points as a table, one column per :class:`~benchctl.samples.SteadyPoint`
    field (in field order); an optional field that no point has is not a column, one that
    some points lack is NaN there (the stored points table of the run, read typed)."""
    return pd.DataFrame([p.to_record() for p in points],
                        columns=list(_FIELDS) if not points else None)


def _uiuc(paths: list[Path]) -> Source:
    frames, notes = [], []
    names = {parse_name(p).prop for p in paths}
    if len(names) > 1:
        raise BenchctlError(f"UIUC files of more than one prop: {', '.join(sorted(names))}")
    name = parse_name(paths[0])
    for p in paths:
        kind = parse_name(p).kind
        if kind != "sweep":
            notes.append(f"{p.name}: {kind} file skipped (J-sweep files only)")
            continue
        frames.append(read_uiuc_file(p))
    if not frames:
        raise BenchctlError(f"{name.prop}: no UIUC J-sweep file among the inputs")
    df = pd.concat(frames, ignore_index=True)
    table = CoefficientTable.from_nondimensional(df["j"], df["ct"], df["cp"], df["rpm"])
    rows = df.groupby("source", sort=False).cumcount() + 1
    labels = [f"{f} row {k}" for f, k in zip(df["source"], rows, strict=True)]
    return Source(f"UIUC {name.prop}", "uiuc", table, name.diameter_in * INCH_M, notes,
                  ledger=RowLedger.of(labels))


def load_sources(inputs: list[str], diameter_m: float | None = None,
                 rho: float | None = None) -> list[Source]:
    """Every input as a :class:`Source`; UIUC files of one prop are merged into one."""
    uiuc: list[Path] = []
    out: list[Source] = []
    for spec in inputs:
        p = Path(spec.split(":", 1)[0] if ".db:" in spec else spec)
        if p.suffix == ".db":
            out.append(_run_store(spec, diameter_m, rho))
            continue
        if not p.exists():
            raise BenchctlError(f"{p}: no such file")
        if p.suffix == ".txt":
            uiuc.append(p)
        elif p.suffix == ".csv":
            with p.open(encoding="utf-8-sig", errors="replace") as fh:
                header = fh.readline()
            if "thrust_n" in header and "rpm" in header:
                out.append(_steady_csv(p, diameter_m, rho))
            else:
                from benchctl.io.thrust_stand import read_thrust_stand_csv

                imp = read_thrust_stand_csv(p)
                notes = list(imp.notes)
                if imp.missing:
                    notes.append(f"{p.name}: no {', '.join(imp.missing)}: CP and eta_prop "
                                 "are missing")
                out.append(_dimensional(
                    str(p), imp.format, imp.points, diameter_m, rho, notes,
                    [f"{p.name} line {n}" for n in imp.lines],
                    {r: [f"{p.name} line {n}" for n in lines] for r, lines in imp.dropped}))
        else:
            raise BenchctlError(f"{p}: unknown format (UIUC .txt, steady-point or thrust-stand "
                                ".csv, run store .db[:ID])")
    if uiuc:
        out.insert(0, _uiuc(uiuc))
    return out


def merged(sources: list[Source]) -> CoefficientTable:
    """One table of every source's points."""
    cols = ("j", "ct", "cp", "cq", "eta_prop", "eta_motor_esc", "eta_total", "rpm")
    return CoefficientTable(*(np.concatenate([getattr(s.table, c) for s in sources])
                              for c in cols))
