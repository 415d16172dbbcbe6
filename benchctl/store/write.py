"""The run store: one SQLite file (WAL) with every run's metadata, samples, events, points.

Writes are cheap for the caller: :meth:`RunStore.add_samples`, :meth:`~RunStore.add_event`
and :meth:`~RunStore.add_point` (a :class:`~benchctl.samples.SteadyPoint`) only queue rows.
A writer thread commits the queue every ``flush_interval_s`` (one transaction,
``executemany`` per table) and, in the same transaction, refreshes the heartbeat of each of
its running runs. A process killed with SIGKILL therefore loses at most the last interval's
rows; the next :class:`RunStore` opened on the file sees the dead pid (or the stale
heartbeat) and marks the run ``interrupted``.

Durability: ``journal_mode=WAL`` with ``synchronous=NORMAL`` keeps every committed
transaction across a process crash; after a power cut the file is still consistent but the
last commits may be missing.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import socket
import sqlite3
import threading
import time
import weakref
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchctl import __version__
from benchctl.errors import BenchctlError
from benchctl.samples import Sample, SteadyPoint
from benchctl.store import read as rd
from benchctl.store.damage import file_errors

FINAL_STATUSES = frozenset({"completed", "tripped", "aborted", "failed"})
#: A running run whose writer has not committed for this long is taken as dead.
HEARTBEAT_TIMEOUT_S = 5.0
#: The writer commits at least this often, whatever ``flush_interval_s`` asks for.
MAX_FLUSH_INTERVAL_S = 1.0
#: How long a write waits for another process's write lock before it fails.
BUSY_TIMEOUT_S = 10.0

_OPEN_STORES: weakref.WeakSet[RunStore] = weakref.WeakSet()

# sqlite3 would bind numpy scalars that are not int/float subclasses (numpy.int64,
# numpy.float32, numpy.bool_) through the buffer protocol, as 8-byte BLOBs: make them numbers.
for _t in (np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64,
           np.float16, np.float32, np.float64, np.bool_):
    sqlite3.register_adapter(_t, lambda v: v.item())  # type: ignore[attr-defined]


@atexit.register
def _close_open_stores() -> None:  # pragma: no cover - runs at interpreter exit
    for store in list(_OPEN_STORES):
        with contextlib.suppress(Exception):
            store.close()


class RunStore:
    """The bench's run store in one SQLite file.

    Parameters
    ----------
    path
        The store file (e.g. ``runs.db``); created with its schema if it does not exist
        (or is an empty SQLite file).
    flush_interval_s
        How often the writer thread commits queued rows (capped at 1 s).
    create
        If False, a missing file is an error instead of a new store.

    Raises
    ------
    BenchctlError
        The file cannot be opened, is not a benchctl store, or was written by a newer
        schema; the message names the file.

    Notes
    -----
    Opening marks every run left ``running`` by a dead writer as ``interrupted``: the pid is
    not alive on this host (or the host rebooted since), or the writer's heartbeat is older
    than 5 s. A writer that is in fact alive sets its run back to ``running`` at its next
    commit. One instance may be used from several threads.
    """

    def __init__(self, path: str | Path, flush_interval_s: float = 0.25, *,
                 create: bool = True) -> None:
        self.path = Path(path)
        if not create and not self.path.is_file():
            raise BenchctlError(f"{self.path}: no such run store (see --db)")
        if flush_interval_s <= 0:
            raise ValueError(f"flush_interval_s must be > 0, not {flush_interval_s}")
        self.flush_interval_s = min(float(flush_interval_s), MAX_FLUSH_INTERVAL_S)
        self._host = socket.gethostname()
        self._boot = rd.boot_id()
        self._wlock = threading.RLock()   # the write connection and its transactions
        self._rlock = threading.Lock()    # the read connection
        self._qlock = threading.Lock()    # the queues below
        self._rows: dict[str, list[tuple[Any, ...]]] = {}
        self._events: list[tuple[Any, ...]] = []
        self._points: list[tuple[Any, ...]] = []
        self._counts: dict[int, list[int]] = {}   # run -> [samples, points, events] queued
        self._active: set[int] = set()
        self._prop_d: dict[int, float | None] = {}
        self._error: BaseException | None = None
        self._failing_since: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._wconn = self._connect()
        rconn = None
        try:
            with file_errors(self.path):  # a damaged page: one line, not a traceback
                self._init_schema()
                self._rconn = rconn = self._connect()
                self.interrupted_on_open = self.mark_interrupted()
        except BaseException:
            self._wconn.close()
            if rconn is not None:
                rconn.close()
            raise
        _OPEN_STORES.add(self)

    # --- opening ----------------------------------------------------------------------

    def _connect(self) -> sqlite3.Connection:
        try:
            conn = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None,
                                   check_same_thread=False)
        except sqlite3.Error as exc:
            raise BenchctlError(f"{self.path}: cannot open run store: {exc}") from exc
        conn.row_factory = sqlite3.Row
        try:
            conn.execute("PRAGMA synchronous=NORMAL")
        except sqlite3.DatabaseError as exc:
            conn.close()
            raise BenchctlError(f"{self.path}: not a benchctl run store ({exc})") from exc
        return conn

    def _init_schema(self) -> None:
        c = self._wconn
        if not rd.check_schema(c, str(self.path)):
            return
        try:
            with self._transaction():
                for stmt in rd.schema_sql() + rd.missing_columns(c):
                    c.execute(stmt)
                if c.execute("SELECT COUNT(*) FROM schema_version").fetchone()[0] == 0:
                    c.execute("INSERT INTO schema_version VALUES (?, ?, ?)",
                              (rd.SCHEMA_APPLICATION, rd.SCHEMA_VERSION, rd.utc_iso()))
        except sqlite3.Error as exc:
            raise BenchctlError(f"{self.path}: cannot create the run store: {exc}") from exc

    @contextlib.contextmanager
    def _transaction(self) -> Any:
        with self._wlock:
            self._wconn.execute("BEGIN IMMEDIATE")
            try:
                yield self._wconn
                self._wconn.execute("COMMIT")
            except BaseException:
                if self._wconn.in_transaction:
                    self._wconn.execute("ROLLBACK")
                raise

    def mark_interrupted(self) -> list[int]:
        """Mark runs left ``running`` by a dead writer as ``interrupted``.

        Returns
        -------
        list of int
            The ids marked now.
        """
        with self._rlock, file_errors(self.path):
            dead = rd.dead_runs(self._rconn, self._host, self._boot, HEARTBEAT_TIMEOUT_S)
        marked = []
        for r in dead:
            if r["id"] in self._active:
                continue
            try:
                with self._transaction() as c:
                    cur = c.execute(
                        "UPDATE runs SET status = 'interrupted', ended_utc = ? WHERE id = ? "
                        "AND status = 'running' AND heartbeat_unix IS ?",
                        (r["heartbeat_utc"], r["id"], r["heartbeat_unix"]))
            except sqlite3.DatabaseError as exc:
                if isinstance(exc, sqlite3.OperationalError) and "readonly" in str(exc):
                    break  # a read-only file: report, do not mark
                raise BenchctlError(f"{self.path}: cannot mark run {r['id']} "
                                    f"interrupted: {exc}") from exc
            if cur.rowcount:
                marked.append(int(r["id"]))
        return marked

    # --- writing ----------------------------------------------------------------------

    def start_run(self, metadata: dict) -> int:
        """Record a new run (status ``running``) and return its id.

        ``metadata`` is the snapshot kept with the run (plan, prop with name and diameter,
        motor, ESC, calibration, air-density source, ...); ``host`` and
        ``software_version`` are filled in where missing. ``plan`` and ``prop`` may be
        names or dicts (their ``name``); the prop diameter is ``prop_diameter_m`` or
        ``prop["diameter_m"]``.
        """
        self._check_open()
        meta = dict(metadata)
        meta.setdefault("host", self._host)
        meta.setdefault("software_version", __version__)
        unix, mono = time.time(), time.monotonic()
        try:
            with self._transaction() as c:
                cur = c.execute(
                    "INSERT INTO runs (status, started_utc, started_mono, plan, prop, "
                    "prop_diameter_m, host, pid, boot_id, software_version, metadata, "
                    "heartbeat_utc, heartbeat_unix, heartbeat_mono) "
                    "VALUES ('running', ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (rd.utc_iso(unix), mono, rd.name_of(meta.get("plan"), "name", "path"),
                     rd.name_of(meta.get("prop"), "name"), rd.prop_diameter(meta), self._host,
                     os.getpid(), self._boot, str(meta["software_version"]), rd.dumps(meta),
                     rd.utc_iso(unix), unix, mono))
        except sqlite3.Error as exc:
            raise BenchctlError(f"{self.path}: cannot start a run: {exc}") from exc
        run_id = int(cur.lastrowid or 0)
        with self._qlock:
            self._active.add(run_id)
            self._counts[run_id] = [0, 0, 0]
            self._prop_d[run_id] = rd.prop_diameter(meta)
        self._ensure_writer()
        return run_id

    def add_samples(self, run_id: int, samples: Iterable[Sample]) -> None:
        """Queue samples of any kinds for ``run_id`` (committed by the writer thread)."""
        self._check_writing(run_id)
        tables = rd.SAMPLE_TABLES
        local: dict[str, list[tuple[Any, ...]]] = {}
        n = 0
        for s in samples:
            t = tables.get(type(s))
            if t is None:
                raise TypeError(f"not a benchctl sample: {type(s).__name__}")
            local.setdefault(t.table, []).append((run_id, *t.getter(s)))
            n += 1
        with self._qlock:
            self._counter(run_id)[0] += n
            for table, rows in local.items():
                self._rows.setdefault(table, []).extend(rows)

    def add_event(self, run_id: int, t: float, kind: str, detail: dict | None = None,
                  step: int | None = None) -> None:
        """Queue an event (``step_start``, ``steady``, ``trip``, ``operator``, ...) at ``t``."""
        self._check_writing(run_id)
        row = (run_id, float(t), str(kind), None if step is None else int(step),
               None if detail is None else rd.dumps(detail))
        with self._qlock:
            self._counter(run_id)[2] += 1
            self._events.append(row)

    def add_point(self, run_id: int, point: SteadyPoint | Mapping[str, Any]) -> None:
        """Queue one steady point; keys that are not point columns go to ``extra``.

        ``point`` is a :class:`~benchctl.samples.SteadyPoint` (stored as its
        :meth:`~benchctl.samples.SteadyPoint.to_record`) or a mapping of column names to
        values (any other keys are kept in ``extra`` too). ``prop_diameter_m`` defaults to
        the run's prop diameter.
        """
        self._check_writing(run_id)
        record = point.to_record() if isinstance(point, SteadyPoint) else point
        known = {k: rd.plain(record[k]) for k in rd.POINT_ALL_COLUMNS if k in record}
        extra = {k: v for k, v in record.items() if k not in known}
        if known.get("prop_diameter_m") is None:
            known["prop_diameter_m"] = self._prop_d.get(run_id)
        row = (run_id, *(known.get(k) for k in rd.POINT_ALL_COLUMNS),
               rd.dumps(extra) if extra else None)
        with self._qlock:
            self._counter(run_id)[1] += 1
            self._points.append(row)

    def finish_run(self, run_id: int, status: str, summary: dict | None = None) -> None:
        """Flush everything, then give ``run_id`` its final ``status`` and ``summary``."""
        if status not in FINAL_STATUSES:
            raise ValueError(f"final status must be one of {sorted(FINAL_STATUSES)}, "
                             f"not {status!r}")
        self._check_writing(run_id)
        with self._wlock:
            self._commit(finish=(run_id, status, summary))

    def flush(self) -> None:
        """Commit whatever is queued now (in the calling thread)."""
        self._check_open()
        with self._wlock:
            self._commit()

    def close(self) -> None:
        """Flush, stop the writer thread, close the file.

        Runs still active (no :meth:`finish_run`) are marked ``interrupted``.
        """
        if self._closed:
            return
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join()
        try:
            with self._wlock:
                for run_id in sorted(self._active):
                    self._commit(finish=(run_id, "interrupted", None))
                self._commit()
        finally:
            self._closed = True
            _OPEN_STORES.discard(self)
            self._wconn.close()
            self._rconn.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise BenchctlError(f"{self.path}: run store is closed")

    def _check_writing(self, run_id: int) -> None:
        self._check_open()
        if run_id not in self._active:
            raise ValueError(f"run {run_id} is not being recorded by this store")
        since = self._failing_since
        if since is not None and time.monotonic() - since > HEARTBEAT_TIMEOUT_S:
            raise BenchctlError(f"{self.path}: the run store cannot write: {self._error}")

    def _counter(self, run_id: int) -> list[int]:
        """The run's queued [samples, points, events] (hold ``_qlock``); finished: error."""
        counts = self._counts.get(run_id)
        if counts is None:
            raise ValueError(f"run {run_id} is not being recorded by this store")
        return counts

    def _ensure_writer(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._writer, name="benchctl-runstore",
                                            daemon=True)
            self._thread.start()

    def _writer(self) -> None:
        while not self._stop.wait(self.flush_interval_s):
            try:
                with self._wlock:
                    if not self._closed:
                        self._commit()
            except BenchctlError:
                pass  # recorded by _commit; the rows stay queued for the next attempt
            except Exception as exc:
                self._error = exc
                self._failing_since = self._failing_since or time.monotonic()

    def _commit(self, finish: tuple[int, str, dict | None] | None = None) -> None:
        """One transaction: queued rows, counters and heartbeats, and an optional finish.

        On failure the rows go back to the front of the queue and the error is raised.
        """
        with self._qlock:
            rows, self._rows = self._rows, {}
            events, self._events = self._events, []
            points, self._points = self._points, []
            counts = {r: c.copy() for r, c in self._counts.items()}
            for c in self._counts.values():
                c[:] = [0, 0, 0]
            active = sorted(self._active)
        if not (rows or events or points or active or finish):
            return  # a reader: nothing to write, no write lock taken
        unix, mono = time.time(), time.monotonic()
        try:
            with self._transaction() as c:
                rd.insert_rows(c, rows, events, points)
                for run_id in active:
                    ns, npt, nev = counts.get(run_id, (0, 0, 0))
                    c.execute(
                        "UPDATE runs SET n_samples = n_samples + ?, n_points = n_points + ?, "
                        "n_events = n_events + ?, heartbeat_utc = ?, heartbeat_unix = ?, "
                        "heartbeat_mono = ?, status = 'running', ended_utc = NULL "
                        "WHERE id = ?", (ns, npt, nev, rd.utc_iso(unix), unix, mono, run_id))
                if finish is not None:
                    run_id, status, summary = finish
                    c.execute("UPDATE runs SET status = ?, ended_utc = ?, summary = ? "
                              "WHERE id = ?", (status, rd.utc_iso(unix),
                                               None if summary is None else rd.dumps(summary),
                                               run_id))
        except BaseException as exc:  # also Ctrl-C in a flush: the rows stay queued
            with self._qlock:
                for table, r in rows.items():
                    self._rows[table] = r + self._rows.get(table, [])
                self._events[:0] = events
                self._points[:0] = points
                for run_id, (ns, npt, nev) in counts.items():
                    if run_id in self._counts:
                        q = self._counts[run_id]
                        q[0], q[1], q[2] = q[0] + ns, q[1] + npt, q[2] + nev
            if not isinstance(exc, sqlite3.Error):
                raise
            self._error = exc
            if self._failing_since is None:
                self._failing_since = time.monotonic()
            raise BenchctlError(f"{self.path}: cannot write to the run store: {exc}") from exc
        self._error = self._failing_since = None
        if finish is not None:
            with self._qlock:
                self._active.discard(finish[0])
                self._counts.pop(finish[0], None)

    # --- reading ----------------------------------------------------------------------

    def _read(self) -> sqlite3.Connection:
        self._check_open()
        return self._rconn

    def runs(self) -> pd.DataFrame:
        """One row per run: id, started_utc, ended_utc, status, plan, prop, n_points,
        n_samples (committed counts)."""
        with self._rlock, file_errors(self.path):
            return rd.read_runs(self._read())

    def metadata(self, run_id: int) -> dict:
        """The metadata snapshot given to :meth:`start_run` (plus ``host``,
        ``software_version``)."""
        with self._rlock, file_errors(self.path):
            return rd.loads(rd.run_row(self._read(), str(self.path), run_id)["metadata"])

    def run_info(self, run_id: int) -> dict[str, Any]:
        """The run's record: status, times, pid, host, counts, ``summary``, ``t0`` (the
        host monotonic time at :meth:`start_run`, the time axis of events and samples)."""
        with self._rlock, file_errors(self.path):
            return rd.run_info(rd.run_row(self._read(), str(self.path), run_id))

    def status(self, run_id: int) -> str:
        """``running``, ``completed``, ``tripped``, ``aborted``, ``failed`` or
        ``interrupted``."""
        with self._rlock, file_errors(self.path):
            return str(rd.run_row(self._read(), str(self.path), run_id)["status"])

    def _for_run(self, run_id: int, read: Any, *args: Any) -> pd.DataFrame:
        with self._rlock, file_errors(self.path):
            rd.run_row(self._read(), str(self.path), run_id)  # an unknown id fails here
            return read(self._read(), *args)

    def events(self, run_id: int) -> pd.DataFrame:
        """Columns t, kind, step (nullable int), detail (dict or None), ordered by t."""
        return self._for_run(run_id, rd.read_events, run_id)

    def points(self, run_id: int) -> pd.DataFrame:
        """The steady points: ARCHITECTURE columns, ``*_std``, step, t_start, t_end,
        settle_s, then one column per ``extra`` key."""
        return self._for_run(run_id, rd.read_points, run_id)

    def steady_points(self, run_id: int) -> list[SteadyPoint]:
        """The steady points as :class:`~benchctl.samples.SteadyPoint`, in insertion order
        (:func:`~benchctl.store.read.read_steady_points`: extra keys that are not fields
        are left out; :meth:`points` keeps them)."""
        return self._for_run(run_id, rd.read_steady_points, run_id)

    def samples(self, run_id: int, kind: str) -> pd.DataFrame:
        """Every stored sample of one kind (``lc``, ``pwr``, ``rpm``, ``air``, ``out``,
        ``stat``, ``err``, ``esc``, ``link``): one column per dataclass field, ordered by t."""
        return self._for_run(run_id, rd.read_samples, str(self.path), run_id, kind)
