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

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import pandas as pd

from benchctl.errors import BenchctlError
from benchctl.io.uiuc import parse_name, read_uiuc_file
from benchctl.samples import SteadyPoint
from models.propulsion import CoefficientTable, coefficients

INCH_M = 0.0254
STEADY_COLUMNS = ("airspeed_m_s", "rho_kg_m3", "rpm", "thrust_n", "torque_nm")
_FIELDS = tuple(f.name for f in fields(SteadyPoint))


@dataclass
class Source:
    """One input: its coefficients, its diameter (None: not in the data), notes, and the
    dimensional steady points where the data are dimensional (for the motor fit)."""

    name: str
    kind: str
    table: CoefficientTable
    diameter_m: float | None
    notes: list[str] = field(default_factory=list)
    points: pd.DataFrame | None = None


def _dimensional(name: str, kind: str, df: pd.DataFrame, diameter_m: float | None,
                 rho_default: float | None, notes: list[str]) -> Source:
    d = diameter_m
    if d is None and "prop_diameter_m" in df and df["prop_diameter_m"].notna().any():
        d = float(df["prop_diameter_m"].dropna().iloc[0])
    if d is None:
        raise BenchctlError(f"{name}: the data give no propeller diameter: use --diameter-m")
    if "rho_kg_m3" in df and df["rho_kg_m3"].notna().all():
        rho = df["rho_kg_m3"].to_numpy(float)
    elif rho_default is not None:
        rho = np.full(len(df), rho_default)
        notes.append(f"{name}: no air density in the data, rho = {rho_default} kg/m^3 (--rho)")
    else:
        raise BenchctlError(f"{name}: no rho_kg_m3 column: give the air density with --rho")
    def get(c: str) -> np.ndarray | None:
        return df[c].to_numpy(float) if c in df else None

    def column(c: str, default: float) -> np.ndarray:
        return df[c].to_numpy(float) if c in df else np.full(len(df), default)

    for c in ("rpm", "thrust_n"):
        if c not in df:
            raise BenchctlError(f"{name}: no {c!r} column")
    table = coefficients(column("airspeed_m_s", 0.0), rho, column("rpm", np.nan),
                         column("thrust_n", np.nan), column("torque_nm", np.nan), d,
                         get("voltage_v"), get("current_a"))
    return Source(name, kind, table, d, notes, df)


def _steady_csv(path: Path, diameter_m: float | None, rho: float | None) -> Source:
    df = pd.read_csv(path)
    for c in ("rpm", "thrust_n"):
        if c not in df:
            raise BenchctlError(f"{path}: steady-point CSV without a {c!r} column")
    bad = [c for c in df.columns if c in STEADY_COLUMNS and not pd.api.types.is_numeric_dtype(
        df[c])]
    if bad:
        raise BenchctlError(f"{path}: column {bad[0]!r} has non-numeric cells")
    return _dimensional(str(path), "steady-csv", df, diameter_m, rho, [])


def _run_store(spec: str, diameter_m: float | None, rho: float | None) -> Source:
    from benchctl.store.write import RunStore

    path, _, rid = spec.partition(":")
    if not Path(path).exists():
        raise BenchctlError(f"{path}: no such run store")
    with RunStore(path, create=False) as store:
        runs = store.runs()
        if not len(runs):
            raise BenchctlError(f"{path}: the store holds no run")
        try:
            run_id = int(rid) if rid else int(runs["id"].iloc[-1])
        except ValueError:
            raise BenchctlError(f"{spec}: run id must be a number, got {rid!r}") from None
        pts = store.steady_points(run_id)
        meta = store.metadata(run_id)
    if diameter_m is None:
        diameter_m = (meta.get("prop") or {}).get("diameter_m")
    return _dimensional(f"{path} run {run_id}", "run-store", points_frame(pts), diameter_m,
                        rho, [])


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
    return Source(f"UIUC {name.prop}", "uiuc", table, name.diameter_in * INCH_M, notes)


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
                out.append(_dimensional(str(p), imp.format, imp.points, diameter_m,
                                        rho, notes))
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
