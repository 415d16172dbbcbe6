"""`benchctl campaign run|report` on a generated campaign (hw_sim.campaign): the tables against
the generator's truth, the cache (a re-run recomputes nothing, a changed log only itself, a
killed run resumes), a failed log recorded and not stopping the rest, a separately started
dask.distributed scheduler with two workers, and the refusals."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchctl.campaign.manifest import load_manifest
from benchctl.campaign.report import phase_truth
from benchctl.errors import BenchctlError
from hw_sim.campaign import WindFieldTruth, campaign_flights, write_campaign
from tests.test_cli import bc, one_line_error

pytestmark = pytest.mark.realtime  # worker processes: their timing depends on the load

N_FLIGHTS, DURATION_S = 4, 150.0


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """4 flights of 150 s (3 aircraft, 120-400 m, 15 min apart) and one log that is not a
    flight log, in one manifest."""
    root = tmp_path_factory.mktemp("campaign")
    flights = campaign_flights(N_FLIGHTS, duration_s=DURATION_S, seed=3)
    manifest = write_campaign(root, flights)
    (root / "logs" / "broken.csv").write_text("time_s,foo\n0,1\n1,2\n")
    with manifest.open("a") as fh:
        fh.write('\n[[flight]]\nlog = "logs/broken.csv"\n')
    return {"root": root, "manifest": manifest, "flights": flights,
            "truth": json.loads((root / "truth.json").read_text())}


def _run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return bc("campaign", "run", *args, timeout=timeout)


@pytest.fixture(scope="module")
def first_run(campaign: dict) -> dict:
    out = campaign["root"] / "out"
    r = _run("--manifest", str(campaign["manifest"]), "-o", str(out), "--workers", "2")
    assert r.returncode == 0, r.stdout + r.stderr
    return {"out": out, "stdout": r.stdout, "summary": json.loads(
        (out / "summary.json").read_text())}


def test_generator_is_deterministic_and_its_wind_is_the_field() -> None:
    a, b = campaign_flights(5, seed=1), campaign_flights(5, seed=1)
    assert a == b and campaign_flights(5, seed=2) != a
    f = WindFieldTruth()
    for s in a:
        mid = s.start_s + s.duration_s / 2
        assert (s.wind_n_m_s, s.wind_e_m_s) == f.at(mid, s.altitude_m)
        for h in (50.0, 700.0):  # the flight's wind at any height is the field's at mid-time
            assert s.wind_at(h) == pytest.approx(f.at(mid, h), abs=1e-12)
        assert sum(p.duration_s for p in s.plan().phases) == pytest.approx(s.duration_s)
        w = s.plan().wind  # what the simulator flies in
        assert (w.shear_n_per_s, w.shear_e_per_s) == (s.shear_n_per_s, s.shear_e_per_s) != (0, 0)
    # the field: shear with height, veer with time (20 deg/h: a quarter turn in 4.5 h)
    n0, e0 = f.at(0.0, f.h0_m)
    assert (n0, e0) == (f.north0_m_s, f.east0_m_s)
    n, e = f.at(4.5 * 3600, f.h0_m)
    assert (n, e) == pytest.approx((-e0, n0), abs=1e-12)


@pytest.mark.timeout(900)
def test_campaign_tables_meet_the_truth_and_record_the_failure(campaign: dict,
                                                              first_run: dict) -> None:
    s = first_run["summary"]
    assert (s["flights"], s["computed"], s["cached"], s["failed"]) == (N_FLIGHTS + 1,
                                                                       N_FLIGHTS + 1, 0, 1)
    assert s["workers"] == 2
    flights = pd.read_parquet(first_run["out"] / "flights.parquet").set_index("flight")
    bad = flights.loc["broken"]
    assert bad["status"] == "failed" and "broken.csv" in bad["reason"]
    assert "\n" not in bad["reason"]
    truth = {f["name"]: f for f in campaign["truth"]["flights"]}
    for name, t in truth.items():
        row = flights.loc[name]
        assert row["status"] == "ok" and row["aircraft"] == t["aircraft"]
        assert np.isfinite(row["cd0"]) and row["cd0_std"] > 0
    # every phase's mean wind against the field at the phase's height (the flights climb
    # 150-500 m through the shear): no turbulence, so within 0.3 m/s (measured 0.02-0.14)
    # and within 3 of its own reported 1-sigma bound (about 0.3 m/s)
    p = phase_truth(pd.read_parquet(first_run["out"] / "phases.parquet"), campaign["truth"])
    err = np.hypot(p["est_wind_n_m_s"] - p["wind_n_m_s"], p["est_wind_e_m_s"] - p["wind_e_m_s"])
    assert set(p["flight"]) == set(truth) and len(p) > 4 * N_FLIGHTS
    assert p["height_m"].max() - p["height_m"].min() > 200  # through the shear
    assert (err < 0.3).all(), p.assign(err=err)
    assert (err < 3 * np.hypot(p["est_wind_n_std_m_s"], p["est_wind_e_std_m_s"])).all()
    ok = flights[flights["status"] == "ok"]
    assert ok["worker_pid"].nunique() == 2  # both workers ran flights; none in this process
    assert os.getpid() not in set(ok["worker_pid"])
    assert (ok["worker_rss_mib"] > 50).all() and (ok["worker_rss_mib"] < 2048).all()
    assert (ok["worker_peak_rss_mib"] >= ok["worker_rss_mib"]).all()
    phases = pd.read_parquet(first_run["out"] / "phases.parquet")
    assert set(phases["flight"]) == set(truth)
    assert phases["altitude_m"].between(400, 1000).all()  # MSL: home 450 m + 120..400 m
    assert phases["campaign_t_s"].notna().all()
    one = json.loads((first_run["out"] / "flights" / "f000.json").read_text())
    assert one["status"] == "ok" and len(one["phases"]) == (phases["flight"] == "f000").sum()


_MEMORY_SCRIPT = """
import json, sys
from benchctl.campaign.analyse import analyse_flight
from benchctl.campaign.manifest import load_manifest
from benchctl.campaign.run import jobs_of
from estimation.logs import read
jobs = [j for j in jobs_of(load_manifest(sys.argv[1])) if j.flight != "broken"]
kept, out = [], []
for i in range(8):
    r = analyse_flight(jobs[i % len(jobs)])
    assert r["status"] == "ok", r["reason"]
    if sys.argv[2] == "keep":  # the fault the check must see: each flight's frame kept
        kept.append(read(jobs[i % len(jobs)].log))
    out.append(r["flight"]["worker_rss_mib"])
frame = read(jobs[0].log).memory_usage(deep=True).sum() / 2**20
print(json.dumps({"rss": out, "frame_mib": frame}))
"""


def _rss_after_each_flight(manifest: Path, mode: str) -> dict:
    r = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT, str(manifest), mode],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.timeout(600)
def test_a_workers_memory_stops_growing_after_its_first_flights(campaign: dict) -> None:
    """The worker's task, eight flights one after the other in one process: the lowest
    resident memory after flights 6-8 exceeds the lowest after flights 3-5 by less than half
    of one log's frame (2.9 MiB). The lowest, not the last: without any leak the resident
    set steps between two levels 1.8 MiB apart from one flight to the next (415.4 and 417.2
    MiB in a CI replica, where last - third was 1.8 MiB), and a flight can leave a transient
    peak (with frames kept: 341.9, 360.2, 350.6 MiB after flights 3-5); a leak raises the
    floor. The same check with every frame kept (the fault the issue names) sees more than
    two frames."""

    def growth(rss: list[float]) -> float:
        return min(rss[5:8]) - min(rss[2:5])

    clean = _rss_after_each_flight(campaign["manifest"], "clean")
    frame = clean["frame_mib"]
    assert len(clean["rss"]) == 8 and growth(clean["rss"]) < 0.5 * frame, clean
    leaky = _rss_after_each_flight(campaign["manifest"], "keep")
    assert growth(leaky["rss"]) > 2 * frame, leaky


@pytest.mark.timeout(900)
def test_a_rerun_recomputes_nothing_and_a_changed_log_only_itself(campaign: dict,
                                                                  first_run: dict) -> None:
    out = first_run["out"]
    before = pd.read_parquet(out / "flights.parquet")
    r = _run("--manifest", str(campaign["manifest"]), "-o", str(out), "--workers", "2")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert (s["computed"], s["cached"], s["workers"]) == (0, N_FLIGHTS + 1, 0)
    after = pd.read_parquet(out / "flights.parquet")
    pd.testing.assert_frame_equal(before, after)
    # a copy of the campaign with one log changed (its last row dropped): one flight again
    copy = campaign["root"].parent / "campaign-copy"
    shutil.copytree(campaign["root"], copy, ignore=shutil.ignore_patterns("out"))
    shutil.copytree(out / "cache", copy / "out" / "cache")
    log = copy / "logs" / "f001.csv"
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:-1]))
    r = _run("--manifest", str(copy / "campaign.toml"), "-o", str(copy / "out"),
             "--workers", "1")
    assert r.returncode == 0, r.stderr
    s = json.loads((copy / "out" / "summary.json").read_text())
    assert (s["computed"], s["cached"]) == (1, N_FLIGHTS)


@pytest.mark.timeout(900)
def test_a_killed_campaign_resumes_without_redoing_what_was_finished(campaign: dict) -> None:
    out = campaign["root"] / "killed"
    cmd = [sys.executable, "-m", "benchctl", "campaign", "run", "--manifest",
           str(campaign["manifest"]), "-o", str(out), "--workers", "1"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    try:
        deadline = time.monotonic() + 400
        while time.monotonic() < deadline and len(list((out / "cache").glob("*.json"))) < 2:
            time.sleep(0.2)
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    done = {f.name: f.read_bytes() for f in (out / "cache").glob("*.json")}
    assert 2 <= len(done) < N_FLIGHTS + 1, "the campaign should have been killed mid-way"
    r = _run("--manifest", str(campaign["manifest"]), "-o", str(out), "--workers", "2")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["cached"] == len(done) and s["computed"] == N_FLIGHTS + 1 - len(done)
    for name, data in done.items():  # finished results untouched
        assert (out / "cache" / name).read_bytes() == data


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.timeout(900)
def test_the_same_command_runs_on_a_separately_started_scheduler(campaign: dict,
                                                                 first_run: dict) -> None:
    """A dask scheduler and two workers started as their own processes on localhost; the
    campaign's results are those of the local cluster, to the last bit."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                 "--nworkers", "1", "--no-dashboard"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        _wait_workers(addr, 2)
        out = campaign["root"] / "distributed"
        r = _run("--manifest", str(campaign["manifest"]), "-o", str(out), "--scheduler", addr)
        assert r.returncode == 0, r.stdout + r.stderr
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    s = json.loads((out / "summary.json").read_text())
    assert (s["workers"], s["computed"], s["scheduler"]) == (2, N_FLIGHTS + 1, addr)
    # the results, without where and how fast they were computed
    where = ["seconds", "finished_unix_s", "worker_pid", "worker_rss_mib", "worker_peak_rss_mib"]
    a = pd.read_parquet(out / "flights.parquet").drop(columns=where)
    b = pd.read_parquet(first_run["out"] / "flights.parquet").drop(columns=where)
    pd.testing.assert_frame_equal(a, b)


def _wait_workers(addr: str, n: int) -> None:
    from dask.distributed import Client

    deadline = time.monotonic() + 60
    with Client(addr, timeout=30) as c:
        while len(c.scheduler_info()["workers"]) < n:
            assert time.monotonic() < deadline, "the workers did not join the scheduler"
            time.sleep(0.2)


@pytest.mark.timeout(300)
def test_campaign_report_holds_the_tables_and_the_truth(campaign: dict, first_run: dict,
                                                        tmp_path: Path) -> None:
    from benchctl.report import read_report_data, table_frame

    html = tmp_path / "c.html"
    r = bc("campaign", "report", str(first_run["out"]), "-o", str(html), "--truth",
           str(campaign["root"] / "truth.json"))
    assert r.returncode == 0, r.stderr
    data = read_report_data(html)
    flights = pd.read_parquet(first_run["out"] / "flights.parquet")
    t = table_frame(data, "flights")
    np.testing.assert_array_equal(t["wind_n_m_s"].to_numpy(float),  # NaN: the failed log
                                  flights["wind_n_m_s"].to_numpy(float))
    bands = table_frame(data, "wind_truth")
    phases = pd.read_parquet(first_run["out"] / "phases.parquet")
    assert bands["phases"].sum() == phases["wind_n_m_s"].notna().sum()
    assert bands["flights"].max() <= N_FLIGHTS and len(bands) >= 3  # 150-500 m: 3+ bands
    assert (bands["rmse"] < 0.3).all()
    polar = table_frame(data, "polar_per_aircraft")
    assert set(polar["aircraft"]) == {f.aircraft for f in campaign["flights"]}
    # the generator's polar beside the pooled one, within 4 pooled SE and (1 or 2 flights of
    # 150 s per aircraft, errors measured 0.4-1.5 %) 10 % for CD0 and k, 2 % for the pitot
    # scale (measured 0.4-0.8 %; the 200 flights of the benchmark resolve its 0.6 % bias)
    true = campaign["truth"]["aircraft"]
    for r in polar.itertuples():
        assert r.truth == true[r.aircraft][r.parameter]
        assert r.error_pct == pytest.approx(100 * (r.pooled - r.truth) / r.truth)
        if r.parameter in ("airspeed_scale", "cd0", "k"):
            assert abs(r.error_per_se) < 4, r
            assert abs(r.error_pct) < (2 if r.parameter == "airspeed_scale" else 10), r
    assert "failed: broken:" in html.read_text()


def test_manifest_mistakes_name_the_file_and_key(tmp_path: Path) -> None:
    log = tmp_path / "a.csv"
    log.write_text("time_s\n0\n")
    cases = {
        "[campain]\n": "unknown table 'campain'",
        '[[flight]]\nlog = "missing.csv"\n': "flight[0].log",
        '[[flight]]\nlog = "a.csv"\naircraft = "x"\n': "aircraft 'x' is not one of",
        '[campaign]\nanalyses = ["wnd"]\n[[flight]]\nlog = "a.csv"\n': "analyses",
        '[[flight]]\nlog = "a.csv"\nstart = 3\n': "unknown key 'start'",
        "[[flight]]\n": "missing 'log'",
        "": "the campaign has no flight",
    }
    for text, needle in cases.items():
        m = tmp_path / "m.toml"
        m.write_text(text)
        with pytest.raises(BenchctlError, match="m.toml") as exc:
            load_manifest(m)
        assert needle in str(exc.value), (text, exc.value)


def test_bad_campaign_arguments_are_one_line(tmp_path: Path) -> None:
    one_line_error(_run("-o", str(tmp_path)), "no flight")
    one_line_error(_run(str(tmp_path / "none.csv"), "-o", str(tmp_path)), "none.csv")
    one_line_error(_run(__file__, "-o", str(tmp_path), "--workers", "0"), "--workers")
    one_line_error(_run(__file__, "-o", str(tmp_path), "--analyses", "wind,polar"),
                   "analyses")
    one_line_error(bc("campaign", "report", str(tmp_path), "-o", str(tmp_path / "r.html")),
                   "not a campaign folder")
