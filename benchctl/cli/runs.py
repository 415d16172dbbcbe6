"""``benchctl runs``: list, show and export the runs of a run store (``runs.db``)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from benchctl.errors import BenchctlError
from benchctl.store import read as rd
from benchctl.store.damage import file_errors, quick_check
from benchctl.store.write import RunStore

HELP = "list, show and export recorded runs (steady points, raw sample streams)"
FORMATS = ("csv", "parquet")


def _db_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", default="runs.db", metavar="PATH",
                   help="run store file (default: runs.db in the current directory)")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("runs", help=HELP, description=HELP + ".")
    p.set_defaults(func=run)
    rs = p.add_subparsers(dest="runs_command", required=True, metavar="ACTION",
                          parser_class=type(p))
    ls = rs.add_parser("list", help="one line per run", description="One line per run.")
    _db_option(ls)
    ls.add_argument("--json", action="store_true", help="print only JSON (a list of runs)")

    sh = rs.add_parser("show", help="a run's metadata, events and steady points",
                       description="A run's metadata, events (time from run start) and "
                       "steady points.")
    sh.add_argument("id", type=int, help="run id (see `benchctl runs list`)")
    _db_option(sh)
    sh.add_argument("--json", action="store_true", help="print only JSON")

    ex = rs.add_parser(
        "export", help="write the steady points (or, with --raw, every stream) to files",
        description="Write the steady points to run-ID-points.csv|parquet, or with --raw "
        "every sample stream (run-ID-KIND.*) and the events (run-ID-events.*) into a "
        "directory. Prints the paths written.")
    ex.add_argument("id", type=int, help="run id (see `benchctl runs list`)")
    _db_option(ex)
    ex.add_argument("--format", default="csv", metavar="{csv,parquet}",
                    help="file format (default: csv)")
    ex.add_argument("--raw", action="store_true",
                    help="every raw sample stream, one file per stream, and the events")
    ex.add_argument("-o", "--output", metavar="PATH",
                    help="points: the file (or a directory for the default name); "
                    "--raw: the directory (default: the current directory)")


def run(args: argparse.Namespace) -> int:
    """``benchctl runs ACTION``: list, show or export."""
    actions = {"list": run_list, "show": run_show, "export": run_export}
    with file_errors(args.db):  # the file damaged, a disk error, locked: one line
        return actions[args.runs_command](args)


def _open(args: argparse.Namespace) -> RunStore:
    if Path(args.db).is_dir():
        raise BenchctlError(f"--db {args.db}: is a directory; give the run store file")
    return RunStore(args.db, create=False)


def _records(df: pd.DataFrame) -> list[dict[str, Any]]:
    return [rd.jsonable(r) for r in df.astype(object).to_dict("records")]


def _fmt(v: Any) -> str:
    if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, dict | list):
        return json.dumps(rd.jsonable(v))
    return str(v)


def _table(headers: list[str], rows: list[list[Any]]) -> str:
    cells = [headers] + [[_fmt(v) for v in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
                     for r in cells)


def run_list(args: argparse.Namespace) -> int:
    with _open(args) as store:
        df = store.runs()
    if args.json:
        print(json.dumps(_records(df)))
        return 0
    if df.empty:
        print(f"no runs in {args.db}")
        return 0
    print(_table(["id", "status", "started_utc", "ended_utc", "plan", "prop", "points",
                  "samples"],
                 [[r.id, r.status, r.started_utc, r.ended_utc, r.plan, r.prop, r.n_points,
                   r.n_samples] for r in df.itertuples(index=False)]))
    return 0


def _show_data(store: RunStore, run_id: int) -> dict[str, Any]:
    info = store.run_info(run_id)
    events = store.events(run_id)
    t0 = info["t0"] if info["t0"] is not None else (
        float(events["t"].iloc[0]) if len(events) else 0.0)
    events.insert(0, "t_s", events["t"] - t0)
    return {"run": info, "metadata": store.metadata(run_id), "events": events,
            "points": store.points(run_id)}


def run_show(args: argparse.Namespace) -> int:
    with _open(args) as store:
        data = _show_data(store, args.id)
    info, events, points = data["run"], data["events"], data["points"]
    if args.json:
        out = {"run": info, "metadata": data["metadata"], "events": _records(events),
               "points": _records(points)}
        print(json.dumps(rd.jsonable(out)))
        return 0
    print(f"run {info['id']}: {info['status']}  started {info['started_utc']}  "
          f"ended {_fmt(info['ended_utc'])}  {info['n_samples']} samples, "
          f"{info['n_points']} points, {info['n_events']} events")
    print("metadata:")
    for k, v in data["metadata"].items():
        print(f"  {k}: {_fmt(v)}")
    if info["summary"] is not None:
        print(f"summary: {_fmt(info['summary'])}")
    print(f"events ({len(events)}), t_s from run start:")
    if len(events):
        print(_table(["t_s", "kind", "step", "detail"],
                     [[f"{r.t_s:.3f}", r.kind, r.step, r.detail]
                      for r in events.itertuples(index=False)]))
    cols = ["step", *rd.POINT_COLUMNS]
    print(f"points ({len(points)}; every column: benchctl runs export {info['id']}):")
    if len(points):
        print(_table(cols, points[cols].astype(object).values.tolist()))
    return 0


def _for_file(df: pd.DataFrame, fmt: str) -> pd.DataFrame:
    """Object columns holding dicts/lists become JSON text (parquet needs one type)."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == object and out[c].map(lambda v: isinstance(v, dict | list)).any():
            out[c] = out[c].map(lambda v: None if v is None else json.dumps(rd.jsonable(v)))
        if fmt == "parquet" and out[c].dtype == object:
            mixed = out[c].dropna().map(type).nunique() > 1
            if mixed:
                out[c] = out[c].map(lambda v: None if v is None else str(v))
    return out


def _write(df: pd.DataFrame, path: Path, fmt: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "csv":
            _for_file(df, fmt).to_csv(path, index=False)
        else:
            _for_file(df, fmt).to_parquet(path, index=False, engine="pyarrow")
    except OSError as exc:
        raise BenchctlError(f"cannot write {path}: {exc.strerror or exc}") from exc


def run_export(args: argparse.Namespace) -> int:
    fmt = str(args.format).lower()
    if fmt not in FORMATS:
        raise BenchctlError(f"--format {args.format!r}: one of {', '.join(FORMATS)}")
    written: list[Path] = []
    with _open(args) as store:
        run_id = int(args.id)
        store.status(run_id)  # an unknown id fails here, before any file is written
        if args.raw:
            outdir = Path(args.output) if args.output else Path(".")
            if outdir.exists() and not outdir.is_dir():
                raise BenchctlError(f"-o {outdir}: with --raw, -o is a directory")
            problems = quick_check(args.db)
            if problems:  # every stream is read: a damaged page would stop it half-written
                raise BenchctlError(f"{args.db}: the run store is damaged "
                                    f"({'; '.join(problems)[:200]}); nothing exported")
            for kind in rd.SAMPLE_KINDS:
                df = store.samples(run_id, kind)
                if len(df):
                    path = outdir / f"run-{run_id}-{kind}.{fmt}"
                    _write(df, path, fmt)
                    written.append(path)
            events = store.events(run_id)
            path = outdir / f"run-{run_id}-events.{fmt}"
            _write(events, path, fmt)
            written.append(path)
        else:
            name = f"run-{run_id}-points.{fmt}"
            path = Path(args.output) if args.output else Path(name)
            if path.is_dir():
                path = path / name
            _write(store.points(run_id), path, fmt)
            written.append(path)
    for p in written:
        print(p)
    return 0
