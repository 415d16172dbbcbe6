"""``benchctl runs list|show|export`` as a user meets it, in subprocesses on real stores."""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchctl.samples import (
    AirSample,
    BoardMessage,
    EscTelemetrySample,
    LoadCellSample,
    OutputSample,
    PowerSample,
    RpmSample,
)
from benchctl.store import read as rd
from benchctl.store.write import RunStore

META = {"plan": "sweep-10x7", "prop": {"name": "APC 10x7E", "diameter_m": 0.254},
        "motor": "MN3110", "esc": "KISS 24A", "calibration": "cal-2024-05.json",
        "air_density_source": "pitot"}


def bc(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "benchctl", "runs", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=60)


def one_line_error(r: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    assert r.stdout == ""


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, int]:
    """A store in ``runs.db`` with a completed 3-point run and a tripped empty one."""
    d = tmp_path_factory.mktemp("runs")
    with RunStore(d / "runs.db") as s:
        run = s.start_run(META)
        t0 = s.run_info(run)["t0"]
        rng = np.random.default_rng(3)
        for step, pwm in enumerate((1200, 1400, 1600)):
            s.add_event(run, t0 + 2.0 * step + 0.5, "step_start", {"pwm_us": pwm}, step=step)
            ts = t0 + 2.0 * step + 0.5 + np.arange(50) / 100
            s.add_samples(run, [
                LoadCellSample(float(t), "daq", float(rng.normal(step + 1, 0.01)),
                               float(rng.normal(0.02, 1e-3)), 1000 + i, -i, 500 * i,
                               float(t) + 1e-3) for i, t in enumerate(ts)])
            s.add_samples(run, [RpmSample(float(ts[0]), "daq", 5000.0 + 1000 * step, 12000,
                                          7, float(ts[0])),
                                PowerSample(float(ts[0]), "daq", 11.9, 2.0 + step, 8, 0.5),
                                AirSample(float(ts[0]), "daq", 60.0, 293.0, 101000.0, 1.2,
                                          10.0, 9, 0.6),
                                OutputSample(float(ts[0]), "daq", pwm, True)])
            s.add_event(run, t0 + 2.0 * step + 1.5, "steady", step=step)
            s.add_point(run, {"airspeed_m_s": 10.0, "rho_kg_m3": 1.2, "pwm_us": float(pwm),
                              "rpm": 5000.0 + 1000 * step, "thrust_n": step + 1.0,
                              "thrust_n_std": 0.01, "torque_nm": 0.02, "voltage_v": 11.9,
                              "current_a": 2.0 + step, "n_samples": 50, "step": step,
                              "t_start": float(ts[0]), "t_end": float(ts[-1]),
                              "settle_s": 0.5, "j_advance": 0.3 + 0.1 * step})
        s.add_samples(run, [EscTelemetrySample(t0 + 6.0, "esc", 11.8, 4.0, float("nan"),
                                               310.0, 12.0, 0),
                            BoardMessage(t0 + 6.1, "daq", 17, "bad checksum")])
        s.add_event(run, t0 + 6.2, "operator", {"action": "stop"})
        s.finish_run(run, "completed", {"points": 3})
        tripped = s.start_run({"plan": "hot", "prop": "8x4"})
        s.add_event(tripped, s.run_info(tripped)["t0"] + 0.25, "trip",
                    {"limit": "current_a", "value": 41.0}, step=0)
        s.finish_run(tripped, "tripped")
    return d, run, tripped


def test_help_mentions_the_options(tmp_path: Path) -> None:
    r = bc(tmp_path, "export", "--help")
    assert r.returncode == 0 and "--raw" in r.stdout and "parquet" in r.stdout
    r = bc(tmp_path, "--help")
    assert r.returncode == 0 and all(a in r.stdout for a in ("list", "show", "export"))


def test_list_json_and_text_default_db_in_cwd(bench: tuple[Path, int, int]) -> None:
    d, run, tripped = bench
    r = bc(d, "list", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)  # stdout is only JSON
    assert [(x["id"], x["status"], x["plan"], x["prop"], x["n_points"]) for x in rows] == [
        (run, "completed", "sweep-10x7", "APC 10x7E", 3), (tripped, "tripped", "hot", "8x4", 0)]
    assert rows[0]["n_samples"] == 3 * 54 + 2 and rows[1]["n_samples"] == 0
    r = bc(d, "list")
    assert r.returncode == 0
    lines = r.stdout.splitlines()
    assert lines[0].split()[:3] == ["id", "status", "started_utc"]
    assert lines[1].split()[:2] == [str(run), "completed"] and "APC 10x7E" in lines[1]
    assert lines[2].split()[:2] == [str(tripped), "tripped"]


def test_show_json(bench: tuple[Path, int, int]) -> None:
    d, run, _ = bench
    r = bc(d, "show", str(run), "--db", str(d / "runs.db"), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert {k: out["metadata"][k] for k in META} == META
    assert out["run"]["status"] == "completed" and out["run"]["summary"] == {"points": 3}
    ev = out["events"]
    assert [e["kind"] for e in ev[:3]] == ["step_start", "steady", "step_start"]
    assert [round(e["t_s"], 6) for e in ev[:3]] == [0.5, 1.5, 2.5]  # from run start
    assert ev[0]["detail"] == {"pwm_us": 1200} and ev[-1]["step"] is None
    pts = out["points"]
    assert [p["thrust_n"] for p in pts] == [1.0, 2.0, 3.0]
    assert [round(p["j_advance"], 9) for p in pts] == [0.3, 0.4, 0.5]
    assert pts[0]["prop_diameter_m"] == 0.254 and pts[0]["rpm_std"] is None  # NaN -> null


def test_show_text(bench: tuple[Path, int, int]) -> None:
    d, _, tripped = bench
    r = bc(d, "show", str(tripped))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"run {tripped}: tripped")
    assert "  plan: hot" in r.stdout and "points (0" in r.stdout
    trip = next(line for line in r.stdout.splitlines() if " trip " in line)
    assert trip.split()[:3] == ["0.250", "trip", "0"] and '"limit": "current_a"' in trip


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_points(bench: tuple[Path, int, int], tmp_path: Path, fmt: str) -> None:
    d, run, _ = bench
    r = bc(tmp_path, "export", str(run), "--db", str(d / "runs.db"), "--format", fmt)
    assert r.returncode == 0, r.stderr
    path = tmp_path / f"run-{run}-points.{fmt}"
    assert r.stdout.split() == [path.name]
    got = pd.read_csv(path) if fmt == "csv" else pd.read_parquet(path)
    assert list(got.columns[:10]) == list(rd.POINT_COLUMNS)
    with RunStore(d / "runs.db") as s:
        want = s.points(run)
    assert list(got.columns) == list(want.columns)
    for c in want.columns:
        np.testing.assert_array_equal(got[c].to_numpy(float), want[c].to_numpy(float), c)


def test_export_points_to_a_named_file(bench: tuple[Path, int, int], tmp_path: Path) -> None:
    d, run, _ = bench
    r = bc(d, "export", str(run), "-o", str(tmp_path / "sub" / "pts.csv"))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(tmp_path / "sub" / "pts.csv")
    assert pd.read_csv(tmp_path / "sub" / "pts.csv")["pwm_us"].tolist() == [1200, 1400, 1600]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_raw(bench: tuple[Path, int, int], tmp_path: Path, fmt: str) -> None:
    d, run, _ = bench
    out = tmp_path / "raw"
    r = bc(d, "export", str(run), "--raw", "--format", fmt, "-o", str(out))
    assert r.returncode == 0, r.stderr
    kinds = ["lc", "rpm", "pwr", "air", "out", "err", "esc"]  # the streams with samples
    assert sorted(Path(p).name for p in r.stdout.split()) == sorted(
        [f"run-{run}-{k}.{fmt}" for k in kinds] + [f"run-{run}-events.{fmt}"])
    read = pd.read_csv if fmt == "csv" else pd.read_parquet
    with RunStore(d / "runs.db") as s:
        for k in kinds:
            got, want = read(out / f"run-{run}-{k}.{fmt}"), s.samples(run, k)
            assert list(got.columns) == list(want.columns)
            for c in want.columns:
                if want[c].dtype == object:
                    assert got[c].tolist() == want[c].tolist(), (k, c)
                else:
                    np.testing.assert_array_equal(got[c].to_numpy(want[c].dtype),
                                                  want[c].to_numpy(), f"{k}.{c}")
        ev = read(out / f"run-{run}-events.{fmt}")
        assert ev["kind"].tolist() == s.events(run)["kind"].tolist()
        assert json.loads(ev["detail"][0]) == {"pwm_us": 1200}


def test_errors_are_one_line_with_exit_2(bench: tuple[Path, int, int],
                                         tmp_path: Path) -> None:
    d, run, _ = bench
    db = str(d / "runs.db")
    (tmp_path / "notes.db").write_text("not sqlite at all\n" * 50)
    with sqlite3.connect(tmp_path / "app.db") as c:
        c.execute("CREATE TABLE users (id INTEGER)")
    (tmp_path / "afile").write_text("x")
    cases = [  # (cwd, args, needles)
        (tmp_path, ["list"], ["runs.db", "no such run store"]),
        (tmp_path, ["show", "1", "--db", "nope.db"], ["nope.db", "no such run store"]),
        (d, ["show", "999"], ["no run 999"]),
        (d, ["export", "999"], ["no run 999"]),
        (d, ["export", str(run), "--format", "xlsx"], ["--format", "xlsx", "csv"]),
        (d, ["show", "abc"], ["invalid int value"]),
        (d, ["frobnicate"], ["frobnicate"]),
        (tmp_path, ["list", "--db", "notes.db", "--json"],
         ["notes.db", "not a benchctl run store"]),
        (tmp_path, ["show", "1", "--db", "app.db"], ["app.db", "not a benchctl run store"]),
        (tmp_path, ["export", str(run), "--db", db, "--raw", "-o", "afile"],
         ["afile", "directory"]),
    ]
    procs = [subprocess.Popen([sys.executable, "-m", "benchctl", "runs", *args], cwd=cwd,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for cwd, args, _ in cases]
    for p, (_, args, needles) in zip(procs, cases, strict=True):
        out, err = p.communicate(timeout=60)
        one_line_error(subprocess.CompletedProcess(args, p.returncode, out, err), *needles)
    assert not list(d.glob("run-999-*")) and not (tmp_path / "nope.db").exists()


def test_list_marks_a_dead_writers_run_interrupted(tmp_path: Path) -> None:
    RunStore(tmp_path / "runs.db").close()
    now_u, now_m = time.time(), time.monotonic()
    with sqlite3.connect(tmp_path / "runs.db") as c:  # a live pid, silent for 10 s
        c.execute("INSERT INTO runs (status, started_utc, metadata, host, pid, boot_id, "
                  "heartbeat_unix, heartbeat_mono) VALUES ('running', ?, '{}', ?, ?, ?, ?, ?)",
                  (rd.utc_iso(now_u - 20), socket.gethostname(), os.getpid(), rd.boot_id(),
                   now_u - 10, now_m - 10))
    r = bc(tmp_path, "list", "--json")
    assert r.returncode == 0, r.stderr
    assert [x["status"] for x in json.loads(r.stdout)] == ["interrupted"]
