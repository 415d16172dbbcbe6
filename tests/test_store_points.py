"""Steady points in the run store: a typed SteadyPoint in, the same rows and files out as the
dict points of before (hashes recorded from the old code), and read back equal."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sqlite3
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from benchctl import samples as bs
from benchctl.store import read as rd
from benchctl.store.write import RunStore
from tests.test_store import META, equal


@pytest.fixture
def rs(tmp_path: Path) -> Iterator[RunStore]:
    s = RunStore(tmp_path / "runs.db")
    yield s
    s.close()

# --- steady points: SteadyPoint in, the same rows and files out ---------------------------

D_GOLDEN = 0.254


def _dwell(k: int, airspeed: float, rpm: float, air: bool, tach: bool) -> list[bs.Sample]:
    """A deterministic dwell window (seeded noise) of the simulator's APC 10x7 at ``rpm``."""
    from models.propeller import APCE_10X7

    rng = np.random.default_rng(100 + k)
    n, rho = rpm / 60.0, 1.2
    j = airspeed / (n * D_GOLDEN)
    thrust = float(APCE_10X7.ct_of(j)) * rho * n**2 * D_GOLDEN**4
    torque = float(APCE_10X7.cp_of(j)) * rho * n**2 * D_GOLDEN**5 / (2 * np.pi)
    out: list[bs.Sample] = []
    for i in range(64):
        t = 10.0 * k + i / 64
        out.append(bs.LoadCellSample(t, "daq", thrust + 0.02 * rng.standard_normal(),
                                     torque + 0.001 * rng.standard_normal(), 1000 + i, -i,
                                     i * 15625, t))
        if i % 4:
            continue
        v = 11.5 - 0.01 * k
        out.append(bs.PowerSample(t, "daq", v + 0.01 * rng.standard_normal(),
                                  torque * 2 * np.pi * n / (0.8 * v) + 0.3
                                  + 0.05 * rng.standard_normal(), i * 15625, t))
        r = rpm + 5 * rng.standard_normal()
        if tach:
            out.append(bs.RpmSample(t, "daq", r, int(6e7 / r), i * 15625, t))
        out.append(bs.EscTelemetrySample(t, "esc", v, 1.0, r + 3.0, 300.0 + 0.1 * i,
                                         10.0 + i, 0))
        if air:
            dp = 0.5 * rho * airspeed**2 + 0.3 * rng.standard_normal()
            out.append(bs.AirSample(t, "daq", dp, 293.15, 101325.0, rho,
                                    float(np.sqrt(2 * max(dp, 0) / rho)), i * 15625, t))
    return out


def golden_run(db: Path) -> list[bs.SteadyPoint]:
    """Run 1 of ``db``: 11 points as the controller makes them (average_point + its
    bookkeeping); point 3 has no tach (ESC rpm), point 10 no pitot."""
    from benchctl.bench.steady import average_point

    points = []
    with RunStore(db) as s:
        run = s.start_run({"plan": "golden", "prop": {"name": "APC 10x7E",
                                                      "diameter_m": D_GOLDEN}})
        for k in range(11):
            p = average_point(_dwell(k, 2.0 * k, 6000.0 + 300 * k, k != 10, k != 3),
                              1100 + 100 * k, D_GOLDEN)
            p = dataclasses.replace(p, step=k, t_start=10.0 * k, t_end=10.0 * k + 1,
                                    settle_s=0.5 + k / 8, steady=k != 3,
                                    airspeed_setpoint_m_s=2.0 * k)
            s.add_point(run, p)
            points.append(p)
        s.finish_run(run, "completed")
    return points


def _sha(text: str) -> str:

    return hashlib.sha256(text.encode()).hexdigest()


def test_steady_points_store_and_export_exactly_as_the_dict_points_did(tmp_path: Path) -> None:
    """The stored rows, ``runs export`` CSV and ``runs show --json`` points of a run of
    SteadyPoints are byte for byte those of the same run written with the dict averager
    (sha256 of each, recorded with that code before SteadyPoint)."""
    from tests.test_cli import bc

    db = tmp_path / "runs.db"
    points = golden_run(db)
    assert points[3].rpm == pytest.approx(points[3]["rpm"]) and points[10].n_air_samples is None
    with sqlite3.connect(db) as c:
        rows = c.execute("SELECT * FROM points ORDER BY id").fetchall()
    assert _sha(repr(rows)) == "6ffcef9dd8f3e3eee5e22e7170946776fa42ecf5f2e848c0f95c0ba2605d2568"
    assert rd.loads(rows[0][-1]) == {  # what is not a typed column: extra, in field order
        "esc_temperature_k": 303.0, "esc_temperature_k_std": pytest.approx(1.9043809),
        "dynamic_pressure_pa": pytest.approx(-0.0620549), "dynamic_pressure_pa_std":
        pytest.approx(0.2676015), "n_air_samples": 16.0, "steady": True,
        "airspeed_setpoint_m_s": 0.0}
    csv = tmp_path / "p.csv"
    assert bc("runs", "export", "1", "--db", str(db), "-o", str(csv)).returncode == 0
    assert _sha(csv.read_text()) == (
        "7908fec872a123a656fc86185ad424c0e4d05b9333b13e5cec853431c9cdbda9")
    show = bc("runs", "show", "1", "--db", str(db), "--json")
    assert _sha(json.dumps(json.loads(show.stdout)["points"])) == (
        "dd89cf091e9ef6cebb90c1e076b8abc914e1eca63003aae8d2ed9af9440ae5ee")


def test_steady_points_read_back_equal(rs: RunStore) -> None:
    """add_point(SteadyPoint) then steady_points(): the same points (NaN where NaN); a dict
    point of the old form reads as a SteadyPoint with NaN for what it lacks."""
    from benchctl.bench.steady import average_point

    run = rs.start_run(META)
    p = dataclasses.replace(average_point(_dwell(1, 4.0, 6500.0, True, True), 1300, D_GOLDEN),
                            step=1)
    bare = average_point(_dwell(2, 0.0, 6000.0, False, False), 1200, D_GOLDEN)
    rs.add_point(run, p)
    rs.add_point(run, bare)
    rs.add_point(run, {"thrust_n": 4.0, "pwm_us": 1500, "j": 0.4, "steady": 0})
    rs.flush()
    got = rs.steady_points(run)
    for a, b in zip(got[:2], (p, bare), strict=True):
        assert all(equal(getattr(a, f.name), getattr(b, f.name))
                   for f in dataclasses.fields(bs.SteadyPoint)), (a, b)
    assert bare.step is None and got[1].dynamic_pressure_pa is None and math.isnan(bare.rho_kg_m3)
    old = got[2]
    assert (old.thrust_n, old.pwm_us, old.n_samples, old.steady) == (4.0, 1500.0, 0, False)
    assert old.prop_diameter_m == 0.254 and math.isnan(old.rpm) and old.step is None
    assert len(rs.points(run)) == 3 and rs.points(run)["j"].tolist()[2] == 0.4
