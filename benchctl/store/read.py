"""Table layout of the run store, helpers shared with its writer, and the readers.

The layout is derived from :mod:`benchctl.samples`: one table ``samples_<kind>`` per sample
class, one column per dataclass field (``float`` -> REAL, ``int`` and ``bool`` -> INTEGER,
``str`` -> TEXT) plus ``run_id``, so every field of every sample is kept. :class:`RunStore`
(:mod:`benchctl.store.write`) writes these tables; the functions here only read.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sqlite3
import time
import typing
from dataclasses import dataclass
from datetime import UTC, datetime
from operator import attrgetter
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchctl import samples as _samples
from benchctl.errors import BenchctlError
from benchctl.store.damage import file_errors

SCHEMA_APPLICATION = "benchctl.runstore"
SCHEMA_VERSION = 1

_SQL_TYPES = {float: "REAL", int: "INTEGER", bool: "INTEGER", str: "TEXT"}

#: The ARCHITECTURE "Bench steady points" columns, in their documented order.
POINT_COLUMNS: tuple[str, ...] = (
    "airspeed_m_s", "rho_kg_m3", "pwm_us", "rpm", "thrust_n", "torque_nm", "voltage_v",
    "current_a", "n_samples", "prop_diameter_m",
)
#: The averaged quantities that also get a ``*_std`` column.
POINT_STD_COLUMNS: tuple[str, ...] = tuple(
    f"{c}_std" for c in POINT_COLUMNS if c not in ("n_samples", "prop_diameter_m")
)
POINT_BOOK_COLUMNS: tuple[str, ...] = ("step", "t_start", "t_end", "settle_s")
#: Every typed column of the points table (``extra`` JSON holds any other key).
POINT_ALL_COLUMNS: tuple[str, ...] = POINT_COLUMNS + POINT_STD_COLUMNS + POINT_BOOK_COLUMNS
_POINT_INT = frozenset({"n_samples", "step"})

EVENTS_INSERT_SQL = "INSERT INTO events (run_id, t, kind, step, detail) VALUES (?, ?, ?, ?, ?)"
POINTS_INSERT_SQL = (f"INSERT INTO points (run_id, {', '.join(POINT_ALL_COLUMNS)}, extra) "
                     f"VALUES (?, {', '.join('?' * len(POINT_ALL_COLUMNS))}, ?)")

#: Columns of :meth:`RunStore.runs`.
RUN_LIST_COLUMNS: tuple[str, ...] = (
    "id", "started_utc", "ended_utc", "status", "plan", "prop", "n_points", "n_samples",
)


@dataclass(frozen=True)
class SampleTable:
    """How one sample class maps onto its table."""

    cls: type
    kind: str
    table: str
    fields: tuple[str, ...]
    sql_types: tuple[str, ...]
    bools: tuple[str, ...]
    getter: Any  # operator.attrgetter over ``fields``: sample -> tuple of values

    @property
    def insert_sql(self) -> str:
        cols = ", ".join(("run_id",) + self.fields)
        marks = ", ".join("?" * (len(self.fields) + 1))
        return f"INSERT INTO {self.table} ({cols}) VALUES ({marks})"


def _sample_table(cls: type) -> SampleTable:
    hints = typing.get_type_hints(cls)
    names = tuple(f.name for f in dataclasses.fields(cls))
    types = []
    for n in names:
        sql = _SQL_TYPES.get(hints[n])
        if sql is None:
            raise TypeError(f"{cls.__name__}.{n}: no SQL type for {hints[n]!r}")
        types.append(sql)
    bools = tuple(n for n in names if hints[n] is bool)
    kind = cls.kind  # type: ignore[attr-defined]
    return SampleTable(cls, kind, f"samples_{kind}", names, tuple(types), bools,
                       attrgetter(*names))


#: sample class -> table, for every class of the :data:`benchctl.samples.Sample` union.
SAMPLE_TABLES: dict[type, SampleTable] = {
    c: _sample_table(c) for c in typing.get_args(_samples.Sample)
}
#: kind ('lc', 'pwr', ...) -> table.
TABLES_BY_KIND: dict[str, SampleTable] = {t.kind: t for t in SAMPLE_TABLES.values()}
SAMPLE_KINDS: tuple[str, ...] = tuple(TABLES_BY_KIND)


def schema_sql() -> list[str]:
    """The CREATE statements of a fresh store (all ``IF NOT EXISTS``)."""
    point_cols = ", ".join(
        f"{c} {'INTEGER' if c in _POINT_INT else 'REAL'}" for c in POINT_ALL_COLUMNS
    )
    stmts = [
        "CREATE TABLE IF NOT EXISTS schema_version (application TEXT NOT NULL, "
        "version INTEGER NOT NULL, created_utc TEXT NOT NULL)",
        "CREATE TABLE IF NOT EXISTS runs (id INTEGER PRIMARY KEY AUTOINCREMENT, "
        "status TEXT NOT NULL, started_utc TEXT NOT NULL, ended_utc TEXT, "
        "started_mono REAL, plan TEXT, prop TEXT, prop_diameter_m REAL, "
        "host TEXT, pid INTEGER, boot_id TEXT, software_version TEXT, "
        "metadata TEXT NOT NULL, summary TEXT, n_samples INTEGER NOT NULL DEFAULT 0, "
        "n_points INTEGER NOT NULL DEFAULT 0, n_events INTEGER NOT NULL DEFAULT 0, "
        "heartbeat_utc TEXT, heartbeat_unix REAL, heartbeat_mono REAL)",
        "CREATE TABLE IF NOT EXISTS events (id INTEGER PRIMARY KEY, run_id INTEGER NOT NULL, "
        "t REAL NOT NULL, kind TEXT NOT NULL, step INTEGER, detail TEXT)",
        "CREATE INDEX IF NOT EXISTS events_run_t ON events (run_id, t)",
        f"CREATE TABLE IF NOT EXISTS points (id INTEGER PRIMARY KEY, run_id INTEGER NOT NULL, "
        f"{point_cols}, extra TEXT)",
        "CREATE INDEX IF NOT EXISTS points_run ON points (run_id)",
    ]
    for t in SAMPLE_TABLES.values():
        cols = ", ".join(f"{n} {s}" for n, s in zip(t.fields, t.sql_types, strict=True))
        stmts.append(f"CREATE TABLE IF NOT EXISTS {t.table} (run_id INTEGER NOT NULL, {cols})")
        stmts.append(f"CREATE INDEX IF NOT EXISTS {t.table}_run_t ON {t.table} (run_id, t)")
    return stmts


def missing_columns(conn: sqlite3.Connection) -> list[str]:
    """ALTER statements for columns that a newer :mod:`benchctl.samples` added to a class."""
    alters = []
    wanted = [(t.table, dict(zip(t.fields, t.sql_types, strict=True)))
              for t in SAMPLE_TABLES.values()]
    wanted.append(("points", {c: "INTEGER" if c in _POINT_INT else "REAL"
                              for c in POINT_ALL_COLUMNS}))
    for table, cols in wanted:
        have = {r[1] for r in conn.execute(f"PRAGMA table_info({table})")}
        if not have:
            continue  # created by schema_sql()
        alters += [f"ALTER TABLE {table} ADD COLUMN {c} {s}"
                   for c, s in cols.items() if c not in have]
    return alters


def json_default(obj: object) -> object:
    """``json.dumps`` fallback: numpy scalars/arrays, paths, dataclasses, datetimes."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    if hasattr(obj, "isoformat"):
        return obj.isoformat()
    if isinstance(obj, set | frozenset):
        return sorted(obj, key=str)
    return str(obj)  # Path, enums, anything else: its text


def jsonable(obj: Any) -> Any:
    """Strict-JSON values through dicts, lists and tuples: NaN/inf/NA -> null, numpy ->
    Python, anything else through :func:`json_default`."""
    if obj is None or obj is pd.NA:
        return None
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str | bytes):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, int | float | str | bool):
        return obj
    return json_default(obj)


def dumps(obj: object) -> str:
    return json.dumps(obj, default=json_default)


def loads(text: str | None) -> Any:
    return None if text is None else json.loads(text)


def finite_or_none(obj: Any) -> Any:
    """``obj`` with NaN/inf floats replaced by None, recursively (strict JSON output)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_none(v) for v in obj]
    return obj


def insert_rows(c: sqlite3.Connection, rows: dict[str, list[tuple[Any, ...]]],
                events: list[tuple[Any, ...]], points: list[tuple[Any, ...]]) -> None:
    """Insert queued rows in the current transaction: ``executemany`` per table."""
    for table, batch in rows.items():
        sql = TABLES_BY_KIND[table.removeprefix("samples_")].insert_sql
        c.execute("SAVEPOINT batch")
        try:
            c.executemany(sql, batch)
        except (sqlite3.ProgrammingError, sqlite3.InterfaceError):
            # a value sqlite3 cannot bind (e.g. a Decimal): undo the rows inserted before
            # it and store the batch as plain values (column affinity makes "7" an int)
            c.execute("ROLLBACK TO batch")
            c.executemany(sql, [tuple(plain(v) for v in r) for r in batch])
        c.execute("RELEASE batch")
    if events:
        c.executemany(EVENTS_INSERT_SQL, events)
    if points:
        c.executemany(POINTS_INSERT_SQL, points)


# --- reading ----------------------------------------------------------------------------


def run_row(conn: sqlite3.Connection, path: str, run_id: int) -> sqlite3.Row:
    row = conn.execute("SELECT * FROM runs WHERE id = ?", (int(run_id),)).fetchone()
    if row is None:
        raise BenchctlError(f"{path}: no run {run_id}")
    return row


def run_id_of(spec: str, ids: list[int]) -> int:
    """The run that ``spec`` (``PATH[:ID]``) names among the store's run ``ids``: ``ID``, or
    the last run without one; a store with no run, an ID that is not a number or not a run
    of the store is a one-line :class:`BenchctlError` naming ``spec``."""
    _, _, rid = spec.partition(":")
    if not ids:
        raise BenchctlError(f"{spec}: the store holds no run")
    try:
        run_id = int(rid) if rid else int(ids[-1])
    except ValueError:
        raise BenchctlError(f"{spec}: run id must be a number, got {rid!r}") from None
    if run_id not in ids:
        raise BenchctlError(f"{spec}: no run {run_id} (runs: {', '.join(map(str, ids))})")
    return run_id


def read_runs(conn: sqlite3.Connection) -> pd.DataFrame:
    rows = conn.execute(f"SELECT {', '.join(RUN_LIST_COLUMNS)} FROM runs ORDER BY id").fetchall()
    df = pd.DataFrame([tuple(r) for r in rows], columns=list(RUN_LIST_COLUMNS))
    return df.astype({"id": "int64", "n_points": "int64", "n_samples": "int64"})


def read_events(conn: sqlite3.Connection, run_id: int) -> pd.DataFrame:
    rows = conn.execute(
        "SELECT t, kind, step, detail FROM events WHERE run_id = ? ORDER BY t, id",
        (int(run_id),),
    ).fetchall()
    df = pd.DataFrame([(r[0], r[1], r[2], loads(r[3])) for r in rows],
                      columns=["t", "kind", "step", "detail"])
    return df.astype({"t": "float64", "kind": "object", "step": "Int64"})


def read_points(conn: sqlite3.Connection, run_id: int) -> pd.DataFrame:
    """Points in insertion order: typed columns, then the ``extra`` keys as columns."""
    cols = ", ".join(POINT_ALL_COLUMNS)
    rows = conn.execute(
        f"SELECT {cols}, extra FROM points WHERE run_id = ? ORDER BY id", (int(run_id),)
    ).fetchall()
    typed = pd.DataFrame([tuple(r)[:-1] for r in rows], columns=list(POINT_ALL_COLUMNS))
    typed = typed.astype({c: ("Int64" if c in _POINT_INT else "float64")
                          for c in POINT_ALL_COLUMNS})
    extras = [loads(r[-1]) or {} for r in rows]
    keys: dict[str, None] = {}
    for e in extras:
        keys.update(dict.fromkeys(e))
    for k in keys:
        typed[k] = pd.Series([e.get(k) for e in extras], dtype="object")
        try:  # numbers come back as numbers; anything else stays object
            typed[k] = pd.to_numeric(typed[k])
        except (TypeError, ValueError):
            pass
    return typed


def read_steady_points(conn: sqlite3.Connection, run_id: int) -> list[_samples.SteadyPoint]:
    """Points in insertion order as :class:`~benchctl.samples.SteadyPoint`.

    Each row's typed columns and ``extra`` keys make one record for
    :meth:`SteadyPoint.from_record <benchctl.samples.SteadyPoint.from_record>`: NULL is a
    missing value (NaN for a measured quantity, None for an optional field); extra keys that
    are not fields (a writer's own annotations) are left out. A point written with
    :meth:`RunStore.add_point` comes back equal to itself (NaN where it had NaN).
    """
    cur = conn.cursor()
    cur.row_factory = None
    cur.execute(f"SELECT {', '.join(POINT_ALL_COLUMNS)}, extra FROM points WHERE run_id = ? "
                "ORDER BY id", (int(run_id),))
    out = []
    for row in cur.fetchall():
        record: dict[str, Any] = loads(row[-1]) or {}
        record.update(zip(POINT_ALL_COLUMNS, row[:-1], strict=True))
        out.append(_samples.SteadyPoint.from_record(record))
    return out


def read_samples(conn: sqlite3.Connection, path: str, run_id: int, kind: str) -> pd.DataFrame:
    table = TABLES_BY_KIND.get(kind)
    if table is None:
        raise BenchctlError(f"{path}: unknown sample kind {kind!r} "
                            f"(one of {', '.join(SAMPLE_KINDS)})")
    cur = conn.cursor()
    cur.row_factory = None  # plain tuples: fast, and what pandas expects
    with file_errors(path):
        cur.execute(
            f"SELECT {', '.join(table.fields)} FROM {table.table} WHERE run_id = ? "
            "ORDER BY t, rowid", (int(run_id),),
        )
        rows = cur.fetchall()
    df = pd.DataFrame(rows, columns=list(table.fields))
    dtypes = {"REAL": "float64", "INTEGER": "int64", "TEXT": "object"}
    for name, sql in zip(table.fields, table.sql_types, strict=True):
        if name in table.bools:
            df[name] = df[name].astype("bool")
        elif sql == "INTEGER" and df[name].isna().any():
            df[name] = df[name].astype("Int64")
        else:
            df[name] = df[name].astype(dtypes[sql])
    return df


# --- helpers shared with the writer -----------------------------------------------------


def utc_iso(unix: float | None = None) -> str:
    """ISO 8601 UTC time (ms) of ``unix`` seconds, or of now."""
    dt = datetime.now(UTC) if unix is None else datetime.fromtimestamp(unix, UTC)
    return dt.isoformat(timespec="milliseconds")


def boot_id() -> str | None:
    """This host's boot id (Linux), to tell a reboot from a live writer."""
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return None


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this host and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, belongs to someone else
    except OSError:
        return False
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no procfs: trust kill(0)
    return stat.rsplit(")", 1)[-1].split()[0] != "Z"


def plain(v: object) -> object:
    """A value sqlite3 can bind: numpy scalars become Python scalars, unknowns text."""
    if v is None or isinstance(v, int | float | str | bytes):
        return v
    item = getattr(v, "item", None)
    if callable(item):
        try:
            return plain(item())
        except (TypeError, ValueError):
            pass
    return str(v)


def name_of(value: object, *keys: str) -> str | None:
    """A metadata entry's name: the string itself, or the first of ``keys`` of a dict."""
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, dict):
        for k in keys:
            if value.get(k) is not None:
                return str(value[k])
        return None
    return str(value)


def prop_diameter(meta: dict[str, Any]) -> float | None:
    """``prop_diameter_m``, or ``prop["diameter_m"]`` / ``prop["prop_diameter_m"]``."""
    d = meta.get("prop_diameter_m")
    prop = meta.get("prop")
    if d is None and isinstance(prop, dict):
        d = prop.get("diameter_m", prop.get("prop_diameter_m"))
    try:
        return None if d is None else float(d)
    except (TypeError, ValueError):
        return None


def check_schema(conn: sqlite3.Connection, path: str) -> bool:
    """Switch to WAL and check that the file is a benchctl store.

    Returns
    -------
    bool
        True where the schema must be created or extended (a new or empty file, or
        sample classes with fields that the file does not have yet).

    Raises
    ------
    BenchctlError
        Not an SQLite file, another application's database, or a newer schema.
    """
    try:
        mode = conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]
        tables = {r[0] for r in conn.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.DatabaseError as exc:
        raise BenchctlError(f"{path}: not a benchctl run store ({exc})") from exc
    if "schema_version" not in tables:
        if tables - {"sqlite_sequence"}:
            raise BenchctlError(f"{path}: not a benchctl run store "
                                "(an SQLite database without the benchctl schema)")
        return True
    row = conn.execute("SELECT application, version FROM schema_version").fetchone()
    if row is None or row[0] != SCHEMA_APPLICATION:
        raise BenchctlError(f"{path}: not a benchctl run store "
                            "(schema_version names another application)")
    if int(row[1]) > SCHEMA_VERSION:
        raise BenchctlError(f"{path}: run store schema version {row[1]} is newer than this "
                            f"benchctl's ({SCHEMA_VERSION}); upgrade benchctl")
    if str(mode).lower() != "wal":
        raise BenchctlError(f"{path}: cannot switch the run store to WAL (journal {mode})")
    return bool(missing_columns(conn))


def dead_runs(conn: sqlite3.Connection, host: str, boot: str | None,
              timeout_s: float) -> list[sqlite3.Row]:
    """Runs with status ``running`` whose writer is gone.

    Gone: on this host, the pid is not alive or the host rebooted since; anywhere, the
    heartbeat (last commit) is older than ``timeout_s`` (host monotonic time where the run
    was written on this host and boot, else UTC).
    """
    rows = conn.execute(
        "SELECT id, host, pid, boot_id, heartbeat_unix, heartbeat_mono, heartbeat_utc "
        "FROM runs WHERE status = 'running'").fetchall()
    now_unix, now_mono = time.time(), time.monotonic()
    dead = []
    for r in rows:
        same_host = r["host"] == host
        same_boot = same_host and boot is not None and r["boot_id"] == boot
        if same_boot and r["heartbeat_mono"] is not None:
            age = now_mono - r["heartbeat_mono"]
        else:
            age = now_unix - (r["heartbeat_unix"] or 0.0)
        rebooted = same_host and boot is not None and r["boot_id"] != boot
        gone = same_host and r["pid"] is not None and not pid_alive(int(r["pid"]))
        if rebooted or gone or age > timeout_s:
            dead.append(r)
    return dead


def run_info(r: sqlite3.Row) -> dict[str, Any]:
    """The public part of a ``runs`` row, with ``t0`` and the parsed ``summary``."""
    keys = ("id", "status", "started_utc", "ended_utc", "plan", "prop", "prop_diameter_m",
            "host", "pid", "software_version", "n_samples", "n_points", "n_events",
            "heartbeat_utc")
    info: dict[str, Any] = {k: r[k] for k in keys}
    info["t0"] = r["started_mono"]
    info["summary"] = loads(r["summary"])
    return info
