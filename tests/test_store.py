"""The run store on real SQLite files: round trips, WAL concurrency, statuses, SIGKILL."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from benchctl import __version__
from benchctl import samples as bs
from benchctl.errors import BenchctlError
from benchctl.store import read as rd
from benchctl.store import write as store
from benchctl.store.write import RunStore

META = {"plan": {"name": "sweep-10x7", "steps": [1100, 1300, 1500]},
        "prop": {"name": "APC 10x7E", "diameter_m": 0.254}, "motor": "T-Motor MN3110",
        "esc": {"type": "dronecan", "node": 11}, "calibration": {"thrust_n_per_count": 1.2e-5},
        "air_density_source": "pitot static+temperature", "note": "Ünïcode ok", "none": None}

ALL_SAMPLES = [
    bs.LoadCellSample(10.0, "daq", 1.25, -0.031, 123456, -2345, 2**40 + 7, 10.002),
    bs.LoadCellSample(10.0005, "daq", 1.5, 0.0, 0, 0, 2**40 + 507, 10.0025),
    bs.RpmSample(10.001, "daq", 7230.5, 8298, 2**40 + 1000, 10.003),
    bs.PowerSample(10.002, "daq", 11.87, 14.2, 2**40 + 2000, 10.004),
    bs.AirSample(10.003, "daq", 61.5, 293.15, 101325.0, 1.2041, 10.1, 2**40 + 3000, 10.005),
    bs.OutputSample(10.004, "daq", 1500, True),
    bs.OutputSample(10.005, "daq", 1000, False),
    bs.BoardStatusSample(10.006, "daq", False, True, 3),
    bs.BoardMessage(10.007, "daq", 0, "ok"),
    bs.BoardMessage(10.008, "daq", 17, "bad checksum, \"quoted\" é"),
    bs.EscTelemetrySample(10.009, "esc", 11.8, 13.9, math.nan, 318.2, 55.5, 2),
    bs.LinkEvent(10.010, "/dev/ttyACM0", False, "unplugged"),
]


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "runs.db"


@pytest.fixture
def rs(db: Path) -> Iterator[RunStore]:
    s = RunStore(db)
    yield s
    s.close()


def equal(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b and type(a) is type(b)


def test_every_sample_kind_round_trips(rs: RunStore) -> None:
    assert {type(s).kind for s in ALL_SAMPLES} == set(rd.SAMPLE_KINDS)  # a test per kind
    run = rs.start_run(META)
    rs.add_samples(run, reversed(ALL_SAMPLES))  # any order, any iterable
    rs.flush()
    for kind in rd.SAMPLE_KINDS:
        want = [s for s in ALL_SAMPLES if s.kind == kind]
        df = rs.samples(run, kind)
        assert list(df.columns) == [f.name for f in dataclasses.fields(type(want[0]))]
        assert len(df) == len(want)
        for row, s in zip(df.itertuples(index=False), want, strict=True):  # ordered by t
            got = type(s)(*[v.item() if hasattr(v, "item") else v for v in row])
            for f in dataclasses.fields(s):
                assert equal(getattr(got, f.name), getattr(s, f.name)), (kind, f.name)
    assert rs.runs().loc[0, "n_samples"] == len(ALL_SAMPLES)


def test_samples_of_other_runs_and_numpy_values_are_kept_apart(rs: RunStore) -> None:
    a, b = rs.start_run({"plan": "a"}), rs.start_run({"plan": "b"})
    lc = ALL_SAMPLES[0]
    odd = dataclasses.replace(lc, t=11.0, thrust_counts=np.int64(5), thrust_n=np.float32(2))
    rs.add_samples(a, [lc, odd, dataclasses.replace(lc, t=12.0)])
    # a value sqlite3 cannot bind at all: the batch is stored as plain values, once
    rs.add_samples(b, [dataclasses.replace(lc, t=1.0, source="other"),
                       dataclasses.replace(lc, t=2.0, torque_counts=Decimal(-7))])
    rs.flush()
    da, dbb = rs.samples(a, "lc"), rs.samples(b, "lc")
    assert list(da["t"]) == [10.0, 11.0, 12.0]
    assert da["thrust_counts"].tolist() == [123456, 5, 123456]  # numbers, not BLOBs
    assert da["thrust_n"].tolist() == [1.25, 2.0, 1.25]
    assert list(dbb["t"]) == [1.0, 2.0] and dbb["torque_counts"].tolist() == [-2345, -7]
    assert list(dbb["source"]) == ["other", "daq"]
    assert rs.samples(a, "rpm").empty
    with pytest.raises(TypeError, match="not a benchctl sample"):
        rs.add_samples(a, [object()])  # type: ignore[list-item]
    with pytest.raises(BenchctlError, match="unknown sample kind 'nope'"):
        rs.samples(a, "nope")


@pytest.mark.realtime  # a writer thread / a killed child process in real time
def test_writer_thread_commits_without_flush(db: Path) -> None:
    w = RunStore(db, flush_interval_s=0.1)
    reader = RunStore(db)
    try:
        run = w.start_run(META)
        w.add_samples(run, ALL_SAMPLES[:2])
        w.add_event(run, 10.0, "step_start", step=0)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and len(reader.samples(run, "lc")) < 2:
            time.sleep(0.02)
        assert len(reader.samples(run, "lc")) == 2
        assert list(reader.events(run)["kind"]) == ["step_start"]
        with RunStore(db) as late:  # opened while the writer is alive and committing
            assert late.status(run) == "running" and late.interrupted_on_open == []
    finally:
        w.close()
        reader.close()


def test_events_round_trip(rs: RunStore) -> None:
    run = rs.start_run(META)
    rs.add_event(run, 12.0, "steady", {"thrust_n": 1.5, "window_s": [11.0, 12.0]}, step=1)
    rs.add_event(run, 10.0, "step_start", {"pwm_us": 1300}, step=1)
    rs.add_event(run, 13.5, "operator", {"action": "abort", "by": "keyboard"})
    rs.add_event(run, 13.0, "trip", {"limit": "current_a", "value": 41.2}, step=2)
    rs.flush()
    ev = rs.events(run)
    assert list(ev["kind"]) == ["step_start", "steady", "trip", "operator"]  # by t
    assert list(ev["t"]) == [10.0, 12.0, 13.0, 13.5]
    assert ev["step"].tolist()[:3] == [1, 1, 2] and ev["step"].isna().tolist()[3]
    assert ev["detail"][1] == {"thrust_n": 1.5, "window_s": [11.0, 12.0]}
    assert ev["detail"][3] == {"action": "abort", "by": "keyboard"}


def test_points_keep_unknown_keys_in_extra(rs: RunStore, db: Path) -> None:
    run = rs.start_run(META)
    p1 = {"airspeed_m_s": 10.1, "rho_kg_m3": 1.2041, "pwm_us": 1300.0, "rpm": 7200.0,
          "thrust_n": np.float64(3.25), "torque_nm": 0.061, "voltage_v": 11.9,
          "current_a": 9.5, "n_samples": np.int64(4000), "thrust_n_std": 0.02, "step": 3,
          "t_start": 20.0, "t_end": 22.0, "settle_s": 0.8,
          "j": 0.33, "comment": "gusty", "limits": {"current_a": 40}}
    p2 = {"thrust_n": 4.0, "prop_diameter_m": 0.3, "j": 0.4}
    rs.add_point(run, p1)
    rs.add_point(run, p2)
    rs.flush()
    pts = rs.points(run)
    assert list(pts.columns[:10]) == list(rd.POINT_COLUMNS)
    assert pts["thrust_n"].tolist() == [3.25, 4.0]
    assert pts["n_samples"][0] == 4000 and pts["step"][0] == 3 and pts["settle_s"][0] == 0.8
    assert pts["prop_diameter_m"].tolist() == [0.254, 0.3]  # run's diameter by default
    assert pts["j"].tolist() == [0.33, 0.4]
    assert pts["comment"][0] == "gusty" and pts["comment"][1] is None
    assert pts["limits"][0] == {"current_a": 40}
    assert math.isnan(pts["torque_nm"][1])
    with sqlite3.connect(db) as c:
        extra = c.execute("SELECT extra FROM points ORDER BY id").fetchall()
    assert rd.loads(extra[0][0]) == {"j": 0.33, "comment": "gusty", "limits": {"current_a": 40}}
    assert rs.runs().loc[0, "n_points"] == 2


def test_metadata_round_trip_and_run_list(rs: RunStore) -> None:
    meta = dict(META, calibration_file=Path("/etc/bench/cal.json"), gain=np.float32(0.5))
    run = rs.start_run(meta)
    got = rs.metadata(run)
    assert {k: got[k] for k in META} == META
    assert got["calibration_file"] == "/etc/bench/cal.json" and got["gain"] == 0.5
    assert got["host"] == socket.gethostname() and got["software_version"] == __version__
    runs = rs.runs()
    assert list(runs.columns) == list(rd.RUN_LIST_COLUMNS)
    row = runs.iloc[0]
    assert (row["id"], row["status"], row["plan"], row["prop"]) == (
        run, "running", "sweep-10x7", "APC 10x7E")
    assert row["started_utc"].endswith("+00:00") and row["ended_utc"] is None
    info = rs.run_info(run)
    assert info["pid"] == os.getpid() and info["prop_diameter_m"] == 0.254


def test_status_transitions(rs: RunStore, db: Path) -> None:
    ids = {s: rs.start_run({"plan": s}) for s in sorted(store.FINAL_STATUSES)}
    for s, run in ids.items():
        assert rs.status(run) == "running"
        rs.finish_run(run, s, {"points": 3} if s == "completed" else None)
        assert rs.status(run) == s
    done = ids["completed"]
    assert rs.run_info(done)["summary"] == {"points": 3}
    assert rs.runs().set_index("id").loc[done, "ended_utc"] is not None
    with pytest.raises(ValueError, match="not being recorded"):
        rs.finish_run(done, "aborted")
    with pytest.raises(ValueError, match="not being recorded"):
        rs.add_samples(done, ALL_SAMPLES[:1])
    live = rs.start_run({"plan": "left open"})
    with pytest.raises(ValueError, match="final status"):
        rs.finish_run(live, "interrupted")
    with pytest.raises(BenchctlError, match="no run 999"):
        rs.status(999)
    rs.close()  # closing with a run still recording: the run did not finish
    with RunStore(db) as again:
        assert again.status(live) == "interrupted"
        assert again.status(done) == "completed"


def test_finish_flushes_everything_first(db: Path) -> None:
    with RunStore(db, flush_interval_s=1.0) as w:
        run = w.start_run(META)
        w.add_samples(run, ALL_SAMPLES)
        w.add_point(run, {"thrust_n": 1.0})
        w.add_event(run, 10.0, "steady", step=0)
        w.finish_run(run, "completed")
        with RunStore(db) as r:
            assert r.runs().iloc[0][["n_samples", "n_points"]].tolist() == [12, 1]
            assert len(r.events(run)) == 1 and r.status(run) == "completed"


def _fake_run(db: Path, **cols: object) -> int:
    """A ``running`` row as a writer would leave it (heartbeat now, this host/boot/pid)."""
    now_u, now_m = time.time(), time.monotonic()
    row = {"status": "running", "started_utc": rd.utc_iso(now_u), "metadata": "{}",
           "host": socket.gethostname(), "pid": os.getpid(), "boot_id": rd.boot_id(),
           "heartbeat_unix": now_u, "heartbeat_mono": now_m,
           "heartbeat_utc": rd.utc_iso(now_u)}
    row.update(cols)
    with sqlite3.connect(db) as c:
        cur = c.execute(f"INSERT INTO runs ({', '.join(row)}) VALUES "
                        f"({', '.join('?' * len(row))})", tuple(row.values()))
    return int(cur.lastrowid or 0)


def test_interrupted_detection(db: Path) -> None:
    RunStore(db).close()
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()  # reaped: its pid is not alive
    now_u, now_m = time.time(), time.monotonic()
    stale = {"heartbeat_unix": now_u - 6, "heartbeat_mono": now_m - 6}
    ids = {
        "live": _fake_run(db),
        "dead_pid": _fake_run(db, pid=child.pid),
        "stale_heartbeat": _fake_run(db, **stale),
        "other_host_fresh": _fake_run(db, host="bench-pc-2", pid=1),
        "other_host_stale": _fake_run(db, host="bench-pc-2", pid=1, **stale),
        "rebooted": _fake_run(db, boot_id="another-boot"),
        "finished": _fake_run(db, status="completed", pid=child.pid),
    }
    with RunStore(db) as s:
        got = {k: s.status(v) for k, v in ids.items()}
        marked = s.interrupted_on_open
        hb = s.run_info(ids["stale_heartbeat"])
    assert got == {"live": "running", "dead_pid": "interrupted",
                   "stale_heartbeat": "interrupted", "other_host_fresh": "running",
                   "other_host_stale": "interrupted",
                   "rebooted": "interrupted" if rd.boot_id() else "running",
                   "finished": "completed"}
    assert sorted(marked) == sorted(ids[k] for k, v in got.items() if v == "interrupted")
    assert hb["ended_utc"] == hb["heartbeat_utc"]  # ended at the last commit


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_zombie_pid_is_not_alive() -> None:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # exited but not reaped yet
        state = Path(f"/proc/{child.pid}/stat").read_text().rsplit(")", 1)[-1].split()[0]
        if state == "Z":
            break
        time.sleep(0.01)
    assert state == "Z"
    assert rd.pid_alive(os.getpid()) is True
    assert rd.pid_alive(child.pid) is False
    child.wait()


def test_live_writer_sets_its_run_back_to_running(db: Path) -> None:
    with RunStore(db) as w:
        run = w.start_run(META)
        with sqlite3.connect(db) as c:  # as a reader would after a >5 s stall
            c.execute("UPDATE runs SET status = 'interrupted' WHERE id = ?", (run,))
        assert w.status(run) == "interrupted"
        w.flush()
        assert w.status(run) == "running"
        w.finish_run(run, "completed")
        assert w.status(run) == "completed"


@pytest.mark.realtime  # a writer thread / a killed child process in real time
def test_reading_while_a_writer_is_active(db: Path) -> None:
    w = RunStore(db, flush_interval_s=0.05)
    run = w.start_run(META)
    stop = threading.Event()
    sent = [0]

    def produce() -> None:
        while not stop.is_set():
            w.add_samples(run, [dataclasses.replace(ALL_SAMPLES[0], t=float(sent[0] + i))
                                for i in range(50)])  # ~10 kHz: 5x the DAQ board
            sent[0] += 50
            time.sleep(0.005)

    th = threading.Thread(target=produce)
    th.start()
    seen = []
    with RunStore(db) as reader:
        try:
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and (len(seen) < 20 or len(set(seen)) < 3):
                seen.append(len(reader.samples(run, "lc")))
        finally:
            stop.set()
            th.join()
            w.finish_run(run, "completed")
            w.close()
        final = reader.samples(run, "lc")
    assert seen == sorted(seen) and seen[-1] > seen[0]
    assert len(set(seen)) >= 3  # the reader saw the table grow while it was written
    assert len(final) == sent[0] and final["t"].tolist() == [float(i) for i in range(sent[0])]


def test_wal_reader_is_not_blocked_by_an_open_write(db: Path) -> None:
    with RunStore(db) as s:
        run = s.start_run(META)
        s.add_samples(run, ALL_SAMPLES[:1])
        s.flush()
        with sqlite3.connect(db) as c:
            assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        other = sqlite3.connect(db, isolation_level=None)
        try:
            other.execute("BEGIN IMMEDIATE")  # another writer holds the write lock
            other.execute("INSERT INTO samples_lc (run_id, t, source) VALUES (?, 99.0, 'x')",
                          (run,))
            t0 = time.monotonic()
            assert len(s.samples(run, "lc")) == 1  # not the uncommitted row, and no wait
            assert time.monotonic() - t0 < 1.0
        finally:
            other.execute("ROLLBACK")
            other.close()


def test_a_failed_commit_keeps_the_rows_for_the_next(db: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(store, "BUSY_TIMEOUT_S", 0.2)
    s = RunStore(db, flush_interval_s=1.0)
    run = s.start_run(META)
    s.add_samples(run, ALL_SAMPLES[:2])
    blocker = sqlite3.connect(db, isolation_level=None)
    blocker.execute("BEGIN IMMEDIATE")
    try:
        with pytest.raises(BenchctlError, match="cannot write to the run store"):
            s.flush()
    finally:
        blocker.execute("ROLLBACK")
        blocker.close()
    s.add_samples(run, ALL_SAMPLES[2:3])
    s.flush()
    assert len(s.samples(run, "lc")) == 2 and len(s.samples(run, "rpm")) == 1
    assert s.runs().loc[0, "n_samples"] == 3
    s.close()


def test_files_that_are_not_stores(tmp_path: Path) -> None:
    text = tmp_path / "notes.db"
    text.write_text("this is not sqlite\n" * 100)
    with pytest.raises(BenchctlError, match=r"notes\.db: not a benchctl run store"):
        RunStore(text)
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as c:
        c.execute("CREATE TABLE customers (id INTEGER)")
    with pytest.raises(BenchctlError, match=r"other\.sqlite: not a benchctl run store"):
        RunStore(other)
    with pytest.raises(BenchctlError, match="no such run store"):
        RunStore(tmp_path / "missing.db", create=False)
    assert not (tmp_path / "missing.db").exists()
    newer = tmp_path / "newer.db"
    RunStore(newer).close()
    with sqlite3.connect(newer) as c:
        c.execute("UPDATE schema_version SET version = 99")
    with pytest.raises(BenchctlError, match="schema version 99 is newer"):
        RunStore(newer)
    empty = tmp_path / "empty.db"
    empty.touch()
    with RunStore(empty) as s:  # an empty file becomes a store
        assert s.runs().empty


def test_a_store_missing_a_new_sample_field_is_extended(db: Path) -> None:
    with RunStore(db) as s:
        run = s.start_run(META)
        s.add_samples(run, ALL_SAMPLES[:1])
    with sqlite3.connect(db) as c:  # as if t_rx had been added to LoadCellSample later
        c.execute("ALTER TABLE samples_lc DROP COLUMN t_rx")
    with RunStore(db) as s:
        df = s.samples(run, "lc")
    assert "t_rx" in df.columns and math.isnan(df["t_rx"][0]) and df["thrust_n"][0] == 1.25


KILL_CHILD = r"""
import sys, time
from benchctl.samples import LoadCellSample
from benchctl.store.write import RunStore
store = RunStore(sys.argv[1])
run = store.start_run({"plan": "sigkill", "prop": {"name": "test", "diameter_m": 0.2}})
print(run, flush=True)
rate, t0, sent, step = 2000.0, time.monotonic(), 0, 0
while True:  # paced by deadline: after each pass, sent == floor(rate * elapsed) + 1
    now = time.monotonic()
    batch = []
    while sent < int((now - t0) * rate) + 1:
        batch.append(LoadCellSample(time.monotonic(), "daq", 1e-3 * sent, 0.0, sent, 0,
                                    500 * sent, now))
        sent += 1
    store.add_samples(run, batch)
    if now - t0 >= 0.5 * step:
        store.add_event(run, now, "step_start", {"pwm_us": 1100 + 100 * step}, step=step)
        step += 1
    time.sleep(0.0005)
"""


@pytest.mark.timeout(60)
@pytest.mark.realtime  # a writer thread / a killed child process in real time
def test_sigkill_mid_sweep_keeps_every_sample_up_to_a_second_before(db: Path) -> None:
    child = subprocess.Popen([sys.executable, "-c", KILL_CHILD, str(db)],
                             stdout=subprocess.PIPE, text=True)
    try:
        run = int(child.stdout.readline())  # type: ignore[union-attr]
        time.sleep(1.0)
        with RunStore(db) as live:  # another process, reading while the child writes
            assert live.status(run) == "running" and live.interrupted_on_open == []
            assert len(live.samples(run, "lc")) > 1000
        time.sleep(1.0)
        assert child.poll() is None, "the recorder died before the kill"
        t_kill = time.monotonic()
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.kill()
        child.wait()
        child.stdout.close()  # type: ignore[union-attr]
    assert child.returncode == -signal.SIGKILL
    with RunStore(db) as s:  # opens without error
        assert s.status(run) == "interrupted" and s.interrupted_on_open == [run]
        lc = s.samples(run, "lc")
        events = s.events(run)
        n_listed = int(s.runs().loc[0, "n_samples"])
    with sqlite3.connect(db) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    t_first, t_last = float(lc["t"].iloc[0]), float(lc["t"].iloc[-1])
    assert t_kill - 1.0 <= t_last < t_kill
    # every sample up to the last committed one: the sequence numbers have no hole
    assert lc["thrust_counts"].tolist() == list(range(len(lc)))
    assert n_listed == len(lc)
    # The child paces by deadline, so the count tracks 2 kHz * elapsed; what a stall delays
    # is stamped late but still counted. 5 % (100 samples = a 50 ms stall) is the margin.
    expected = 2000.0 * (t_last - t_first) + 1
    print(f"sigkill: {len(lc)} samples, expected {expected:.0f}, t_kill - t_last = "
          f"{t_kill - t_last:.3f} s")
    assert abs(len(lc) - expected) <= 0.05 * expected, (len(lc), expected)
    assert len(lc) > 2000  # at least a second of data was recorded
    assert events["step"].tolist()[:3] == [0, 1, 2]
