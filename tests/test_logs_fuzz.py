"""Damaged flight logs, for every reader: a valid FlightLog or one line naming the file,
within seconds, never a traceback, a hang or an absurd time span (issue 16, items 2 and 5).

Seeds: ``tests/data/fuzz/seeds`` holds synthetic logs written byte by byte in the real PX4
ULog and ArduPilot DataFlash formats by the reader tests (no real ULog or DataFlash log is
installed with pyulog or pymavlink, and none is in the shared data); the Paparazzi property
damages the real ENAC export when ``BENCHCTL_REFDATA`` is set. The damage operators are
those of ``benchmarks/soak_readers.py`` (its 1,000-file soak is the long version of this).
``tests/data/fuzz/<format>/`` is the corpus: damaged files that once hung, crashed or
stretched a log, each with its expected outcome in ``MANIFEST.json``.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import os
import signal
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from estimation import logs
from estimation.logs import LogError, guard
from estimation.logs.frame import MAX_JUMP_S

pytest.importorskip("pymavlink", reason="the DataFlash reader is the optional 'dataflash' extra")

FUZZ = Path(__file__).parent / "data" / "fuzz"
SEEDS = FUZZ / "seeds"
MANIFEST = json.loads((FUZZ / "MANIFEST.json").read_text())
RUN_LIMIT_S = 10.0  # issue 16: no read of a damaged file longer than this (CPU s here)

_spec = importlib.util.spec_from_file_location(
    "soak_readers", Path(__file__).parent.parent / "benchmarks" / "soak_readers.py")
assert _spec is not None and _spec.loader is not None
soak = importlib.util.module_from_spec(_spec)
sys.modules["soak_readers"] = soak
_spec.loader.exec_module(soak)

FAST = settings(max_examples=15, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def _cpu_s() -> float:
    """CPU time of this process and its waited-for children (the parser workers), s."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def read_checked(path: Path) -> object:
    """The FlightLog, or the LogError's message; asserts it is one line naming ``path`` and
    that the read used less than :data:`RUN_LIMIT_S` of CPU (CPU, not wall time: this runs
    on a shared, loaded machine) and ended within a minute of wall time."""
    t0, c0 = time.perf_counter(), _cpu_s()
    try:
        log = logs.read(path)
    except LogError as exc:
        text = str(exc)
        assert "\n" not in text and str(path) in text, text
        out: object = text
    else:
        logs.validate(log)
        t = log.index.to_numpy()
        assert t.size == 0 or np.all(np.diff(t) <= MAX_JUMP_S)
        out = log
    assert _cpu_s() - c0 < RUN_LIMIT_S and time.perf_counter() - t0 < 60.0
    return out


# --- the seeds ------------------------------------------------------------------------------

def test_seeds_are_the_reader_tests_logs() -> None:
    """The committed seeds are exactly what the reader tests write (their provenance)."""
    from test_logs_dataflash import dataflash_bytes, plane_log
    from test_logs_ulog import px4_new, px4_old

    assert (SEEDS / "px4_old.ulg").read_bytes() == px4_old()[0]
    assert (SEEDS / "px4_new.ulg").read_bytes() == px4_new()
    assert (SEEDS / "plane.bin").read_bytes() == dataflash_bytes(plane_log())


# --- random damage: every reader ----------------------------------------------------------

@FAST
@given(st.sampled_from(soak.KINDS), st.integers(0, 2**32 - 1),
       st.sampled_from(["px4_old.ulg", "px4_new.ulg"]))
def test_damaged_ulog_reads_or_fails_in_one_line(tmp_path: Path, kind: str, seed: int,
                                                 name: str) -> None:
    data = soak.mutate((SEEDS / name).read_bytes(), kind, "ulog", np.random.default_rng(seed))
    path = tmp_path / "damaged.ulg"
    path.write_bytes(data)
    read_checked(path)


@FAST
@given(st.sampled_from([k for k in soak.KINDS if k != "header"]), st.integers(0, 2**32 - 1))
def test_damaged_dataflash_reads_or_fails_in_one_line(tmp_path: Path, kind: str,
                                                      seed: int) -> None:
    """(Broken FMT headers make pymavlink loop until the guard stops it, 4 s each: they are
    in the corpus, not drawn here.)"""
    data = soak.mutate((SEEDS / "plane.bin").read_bytes(), kind, "dataflash",
                       np.random.default_rng(seed))
    path = tmp_path / "damaged.bin"
    path.write_bytes(data)
    read_checked(path)


@settings(max_examples=8, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.sampled_from(["bitflip", "truncate", "zero", "duplicate", "splice"]),
       st.integers(0, 2**32 - 1))
def test_damaged_real_paparazzi_export_reads_or_fails_in_one_line(
        tmp_path: Path, enac_dir: Path, kind: str, seed: int) -> None:
    """The real ENAC export (3 MB), damaged."""
    src = (enac_dir / "export_wind_est.csv").read_bytes()
    path = tmp_path / "damaged.csv"
    path.write_bytes(soak.mutate(src, kind, "paparazzi", np.random.default_rng(seed)))
    out = read_checked(path)
    if not isinstance(out, str):
        assert out.attrs["format"] in ("paparazzi-csv", "canonical-csv")


def _canonical_csv(n: int) -> bytes:
    rows = "".join(f"{0.01 * i:.2f},{0.1 * i:.1f},{15 + 0.01 * i:.2f}\n" for i in range(n))
    return b"time_s,gyro_x,airspeed_m_s\n" + rows.encode()


@FAST
@given(st.sampled_from(["bitflip", "truncate", "zero", "duplicate", "splice"]),
       st.integers(0, 2**32 - 1))
def test_damaged_canonical_csv_reads_or_fails_in_one_line(tmp_path: Path, kind: str,
                                                          seed: int) -> None:
    path = tmp_path / "damaged.csv"
    path.write_bytes(soak.mutate(_canonical_csv(300), kind, "csv",
                                 np.random.default_rng(seed)))
    read_checked(path)


# --- one absurd time stamp ----------------------------------------------------------------

def _offsets_ulog_sensor_combined(data: bytes) -> list[int]:
    """File offsets of the timestamp of each sensor_combined data message (msg_id 0)."""
    return [p + 5 for p, size, kind in soak.ulog_messages(data)
            if kind == ord("D") and struct.unpack_from("<H", data, p + 3)[0] == 0]


def _offsets_dataflash_imu0(data: bytes) -> list[int]:
    """File offsets of TimeUS of each IMU message of instance 0 (type 130, I = 0)."""
    return [p + 3 for p, kind in soak.dataflash_messages(data) if kind == 130 and
            data[p + 11] == 0]


@functools.cache
def _good_times(name: str) -> np.ndarray:
    return logs.read(SEEDS / name).index.to_numpy()


def _one_absurd_stamp(tmp_path: Path, name: str, offsets: list[int], index: float,
                      stamp_us: int) -> tuple[np.ndarray, float, object]:
    data = bytearray((SEEDS / name).read_bytes())
    good = _good_times(name)
    at = offsets[int(index * (len(offsets) - 1))]
    (old,) = struct.unpack_from("<Q", data, at)
    struct.pack_into("<Q", data, at, stamp_us)
    path = tmp_path / ("stamp" + Path(name).suffix)
    path.write_bytes(bytes(data))
    return good, old / 1e6, read_checked(path)


def _check_stamp_property(good: np.ndarray, old_s: float, new_s: float, got: object) -> None:
    """Never a time outside the good log's times plus the new one within 1 s of its
    neighbours; a stamp more than 1 s off is dropped with a ``time_split`` gap."""
    assert not isinstance(got, str), got
    t = got.index.to_numpy()  # type: ignore[attr-defined]
    extra = np.setdiff1d(t, good)
    assert extra.size <= 1 and (extra.size == 0 or extra[0] == new_s)
    assert t[-1] - t[0] <= good[-1] - good[0] + 1.0
    if abs(new_s - old_s) > 1.0:
        assert t.size == good.size - 1 and old_s not in t
        (split,) = [g for g in got.attrs["gaps"] if g["kind"] == "time_split"]  # type: ignore[attr-defined]
        assert split["detail"].count("1 samples") == 1


@FAST
@given(st.floats(0.0, 1.0), st.integers(0, 2**64 - 1))
def test_one_absurd_ulog_time_stamp_is_dropped_not_stretched(tmp_path: Path, index: float,
                                                              stamp: int) -> None:
    data = (SEEDS / "px4_old.ulg").read_bytes()
    good, old_s, got = _one_absurd_stamp(tmp_path, "px4_old.ulg",
                                         _offsets_ulog_sensor_combined(data), index, stamp)
    _check_stamp_property(good, old_s, stamp / 1e6, got)


@FAST
@given(st.floats(0.0, 1.0), st.integers(0, 2**64 - 1))
def test_one_absurd_dataflash_time_stamp_is_dropped_not_stretched(tmp_path: Path,
                                                                   index: float,
                                                                   stamp: int) -> None:
    data = (SEEDS / "plane.bin").read_bytes()
    good, old_s, got = _one_absurd_stamp(tmp_path, "plane.bin", _offsets_dataflash_imu0(data),
                                         index, stamp)
    _check_stamp_property(good, old_s, stamp / 1e6, got)


@FAST
@given(st.integers(0, 49), st.floats(-1e12, 1e12), st.sampled_from(["csv", "paparazzi"]))
def test_one_bad_text_time_is_rejected_naming_its_line(tmp_path: Path, row: int, value: float,
                                                       kind: str) -> None:
    """Text logs have no file order to recover from: a time that does not strictly increase
    or jumps more than MAX_JUMP_S forward is an error naming its line (or the next one)."""
    t = np.round(np.arange(50) * 0.05, 2)
    times = [repr(float(x)) for x in t]
    times[row] = repr(value)
    if kind == "csv":
        text = "time_s,airspeed_m_s\n" + "".join(f"{s},15.0\n" for s in times)
    else:
        text = "Time\tAIR_DATA:tas\n" + "".join(f"{s}\t15.0\n" for s in times)
    path = tmp_path / "t.csv"
    path.write_text(text)
    new = t.copy()
    new[row] = value
    d = np.diff(new)
    fine = bool(np.all(d > 0) and np.all(d <= MAX_JUMP_S))
    got = read_checked(path)
    if fine:
        assert not isinstance(got, str), got
        np.testing.assert_array_equal(got.index.to_numpy(), new)  # type: ignore[attr-defined]
    else:
        assert isinstance(got, str)
        assert f"line {row + 2}" in got or f"line {row + 3}" in got, got


# --- the corpus ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(MANIFEST))
def test_corpus_file_gives_its_recorded_outcome(name: str) -> None:
    expect = MANIFEST[name]
    got = read_checked(FUZZ / name)
    if expect["outcome"] == "ok":
        assert not isinstance(got, str), got
        assert len(got) == expect["rows"]  # type: ignore[arg-type]
        kinds = sorted({g["kind"] for g in got.attrs["gaps"]})  # type: ignore[attr-defined]
        assert kinds == expect["gap_kinds"]
    else:
        assert isinstance(got, str) and expect["contains"] in got, got


def test_corpus_is_small() -> None:
    size = sum(p.stat().st_size for p in FUZZ.rglob("*") if p.is_file())
    assert size < 1_000_000, size


# --- the guard itself ---------------------------------------------------------------------

def _hog() -> bytes:
    return bytes(2 * guard.memory_limit_b(0))


def _sleep() -> None:
    time.sleep(60)


def _spin() -> None:
    while True:
        pass


def _crash() -> None:
    os.kill(os.getpid(), signal.SIGSEGV)


def _fine(x: int) -> dict:
    return {"x": np.arange(x)}


@pytest.mark.skipif(not guard.enabled(), reason="no fork on this platform")
def test_guard_bounds_memory_time_and_crashes(monkeypatch: pytest.MonkeyPatch) -> None:
    path = SEEDS / "plane.bin"
    np.testing.assert_array_equal(guard.run_guarded(_fine, (5,), path=path, library="x")["x"],
                                  np.arange(5))
    with pytest.raises(LogError, match=r"plane.bin: x needed more than 384 MiB"):
        guard.run_guarded(_hog, (), path=path, library="x")
    with pytest.raises(LogError, match=r"plane.bin: x crashed on this file \(signal SIGSEGV\)"):
        guard.run_guarded(_crash, (), path=path, library="x")
    monkeypatch.setattr(guard, "BASE_TIME_S", 0.2)  # 1 s of CPU: 11501 bytes at 0.03 MB/s
    t0 = time.perf_counter()
    with pytest.raises(LogError, match=r"x used 1 s of CPU on this 11501-byte file without"):
        guard.run_guarded(_spin, (), path=path, library="x")
    monkeypatch.setattr(guard, "WALL_EXTRA_S", 0.5)  # a worker that blocks: the wall bound
    with pytest.raises(LogError, match=r"x did not finish within 3.5 s for this 11501-byte"):
        guard.run_guarded(_sleep, (), path=path, library="x")
    assert time.perf_counter() - t0 < 15.0
