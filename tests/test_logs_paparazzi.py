"""The Paparazzi CSV export reader: the ENAC flight (reference data) and synthetic exports.

ENAC data: enacuavlab/UKF_Wind_Estimation, a Paparazzi fixed-wing flight near Toulouse
(see its PROVENANCE.md; not in the project, no licence: read from
``$BENCHCTL_REFDATA/enac-flight-a``, e.g. ../shared/data).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from estimation import logs
from estimation.logs import LogError

ENAC = "export_wind_est.csv"  # in enac-flight-a/
GPS_RAW = ["GPS_lat(deg)", "GPS_long(deg)", "GPS:climb", "GPS:speed", "GPS:course"]
EARTH_RADIUS_M = 6_371_000.0  # mean radius; enough for a 2 km flight


@pytest.fixture(scope="module")
def enac(enac_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The ENAC export read once per module (skipped with the reason where
    ``BENCHCTL_REFDATA`` does not hold it: conftest's ``enac_dir``)."""
    path = enac_dir / ENAC
    if not path.is_file():
        pytest.skip(f"{enac_dir} has no {ENAC}")
    return logs.read(path), pd.read_csv(path, sep="\t")


def test_enac_reads_with_its_columns_and_units(enac: tuple) -> None:
    log, raw = enac
    assert log.attrs["format"] == "paparazzi-csv"
    assert list(log.columns) == ["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z",
                                 "roll", "pitch", "yaw", "vn", "ve", "vd", "lat_deg", "lon_deg",
                                 "airspeed_m_s", "aoa"]
    assert len(log) == len(raw) == 13_655
    np.testing.assert_array_equal(log.index.to_numpy(), raw["Time"].to_numpy())
    np.testing.assert_array_equal(log["gyro_y"].to_numpy(), raw["IMU_GYRO:gq"].to_numpy())
    np.testing.assert_array_equal(log["yaw"].to_numpy(), raw["ATTITUDE:psi"].to_numpy())
    assert log.attrs["sources"]["gyro_x"] == "IMU_GYRO:gp (rad/s), as is"
    assert "GPS:course (decideg" in log.attrs["sources"]["ve"]
    assert "EAS" in log.attrs["sources"]["airspeed_m_s"]
    assert {"WIND_INFO_RET:north", "IMU_MAG:mx", "UTC"} <= set(log.attrs["unused"])
    assert "GPS:alt" in log.attrs["missing"]["alt_m"]
    assert log.attrs["gaps"] == []  # a regular 20 Hz export, GPS every 0.2-0.4 s
    # on the ground before take-off the accelerometer reads about -g on z (body FRD)
    ground = log.loc[:100.0]
    assert ground["accel_z"].median() == pytest.approx(-9.81, abs=0.15)
    # PROVENANCE: airborne (airspeed > 8 m/s) t = 287-636 s, median airspeed 13.1 m/s,
    # median ground speed 16.4 m/s
    air = log.loc[287.0:636.0]
    assert air["airspeed_m_s"].median() == pytest.approx(13.1, abs=0.1)
    assert np.hypot(air["vn"], air["ve"]).median() == pytest.approx(16.4, abs=0.2)


def test_enac_ned_velocity_agrees_with_raw_course_and_speed(enac: tuple) -> None:
    log, raw = enac
    fresh = log["vn"].notna().to_numpy()
    speed = raw["GPS:speed"].to_numpy()[fresh] / 100.0
    course = np.radians(raw["GPS:course"].to_numpy()[fresh] / 10.0)
    vn, ve = log["vn"].to_numpy()[fresh], log["ve"].to_numpy()[fresh]
    np.testing.assert_allclose(np.hypot(vn, ve), speed, rtol=0, atol=1e-12)
    moving = speed > 0.5
    d = np.angle(np.exp(1j * (np.arctan2(ve, vn)[moving] - course[moving])))
    np.testing.assert_allclose(d, 0.0, atol=1e-12)  # course clockwise from north
    np.testing.assert_allclose(log["vd"].to_numpy()[fresh],
                               -raw["GPS:climb"].to_numpy()[fresh] / 100.0, atol=1e-12)


def test_enac_keeps_only_fresh_gps_samples(enac: tuple) -> None:
    log, raw = enac
    g = raw[GPS_RAW].to_numpy()
    changed = np.concatenate(([True], np.any(g[1:] != g[:-1], axis=1)))
    fresh = log["vn"].notna().to_numpy()
    np.testing.assert_array_equal(fresh, changed)
    for c in ("ve", "vd", "lat_deg", "lon_deg"):
        np.testing.assert_array_equal(log[c].notna().to_numpy(), changed)
    rate = fresh.sum() / (log.index[-1] - log.index[0])
    assert 4.5 < rate < 5.1  # PROVENANCE: GPS at about 4.7-5 Hz
    assert f"{fresh.sum()} fresh gps samples" in log.attrs["sources"]["vn"]


def test_enac_gps_velocity_matches_the_track_it_flew(enac: tuple) -> None:
    """Independent check of the course convention: velocity from differentiating the GPS
    positions (1 s central differences) against vn/ve over the airborne segment."""
    log, _ = enac
    g = log[["vn", "ve", "lat_deg", "lon_deg"]].dropna()
    t = g.index.to_numpy()
    north = np.radians(g["lat_deg"].to_numpy()) * EARTH_RADIUS_M
    east = np.radians(g["lon_deg"].to_numpy()) * EARTH_RADIUS_M * np.cos(np.radians(43.46))
    k = 5
    dt = t[2 * k:] - t[:-2 * k]
    vn_track = (north[2 * k:] - north[:-2 * k]) / dt
    ve_track = (east[2 * k:] - east[:-2 * k]) / dt
    mid = t[k:-k]
    air = (mid > 287.0) & (mid < 636.0)
    err_n = np.abs(vn_track - g["vn"].to_numpy()[k:-k])[air]
    err_e = np.abs(ve_track - g["ve"].to_numpy()[k:-k])[air]
    assert np.median(err_n) < 0.6 and np.median(err_e) < 0.6  # of a ~16 m/s ground speed


def export(tmp_path: Path, header: list[str], rows: list[list[object]], name: str = "p.csv"
           ) -> Path:
    path = tmp_path / name
    lines = ["\t".join(header)] + ["\t".join(str(v) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_unit_conversions_of_other_messages(tmp_path: Path) -> None:
    header = ["Time", "IMU_GYRO_SCALED:gp", "IMU_GYRO_SCALED:gq", "IMU_GYRO_SCALED:gr",
              "IMU_ACCEL_SCALED:ax", "IMU_ACCEL_SCALED:ay", "IMU_ACCEL_SCALED:az",
              "GPS_INT:lat", "GPS_INT:lon", "GPS:alt", "GPS:speed", "GPS:course", "GPS:climb",
              "AIR_DATA:airspeed", "AIR_DATA:pressure", "AIR_DATA:temp", "AIR_DATA:amsl_baro",
              "BAT:voltage", "BAT:amps", "BAT:throttle", "ESC:rpm", "AOA:angle"]
    rows = [[0.0, 4096, -2048, 0, 0, 0, -10045, 434620011, 12730022, 151230, 1500, 900, -120,
             14.0, 90000.0, 10.0, 980.5, 123, 7, 4800, 6000, 0.05]]
    log = logs.read(export(tmp_path, header, rows))
    r = log.iloc[0]
    assert (r.gyro_x, r.gyro_y, r.gyro_z) == (1.0, -0.5, 0.0)
    assert r.accel_z == pytest.approx(-10045 / 1024)
    assert r.lat_deg == pytest.approx(43.4620011, abs=1e-12)
    assert r.lon_deg == pytest.approx(1.2730022, abs=1e-12)
    assert r.alt_m == pytest.approx(151.23)  # mm (current messages.xml)
    assert r.vn == pytest.approx(0.0, abs=1e-12) and r.ve == pytest.approx(15.0)  # due east
    assert r.vd == pytest.approx(1.2)  # climbing -1.2 m/s -> descending
    rho = 90000.0 / (287.05287 * 283.15)  # p / (R T), dry air
    assert r.airspeed_m_s == pytest.approx(14.0 * np.sqrt(1.225 / rho), rel=1e-9)
    assert r.static_pressure_pa == 90000.0 and r.air_temp_k == pytest.approx(283.15)
    assert r.baro_alt_m == 980.5
    assert (r.voltage_v, r.current_a) == (pytest.approx(12.3), 7.0)
    assert r.throttle == 0.5 and r.rpm == 6000.0 and r.aoa == 0.05
    assert log.attrs["sources"]["throttle"] == "BAT:throttle (pprz), / 9600 (MAX_PPRZ)"
    old = logs.read(export(tmp_path, header, rows, "old.csv"), gps_alt_unit="cm")
    assert old["alt_m"].iloc[0] == pytest.approx(1512.3)


def test_sample_and_hold_groups(tmp_path: Path) -> None:
    header = ["Time", "AIR_DATA:airspeed", "GPS:speed", "GPS:course", "ENERGY:voltage"]
    rows = [[0.0, 10, 100, 0, 12], [0.05, 10, 100, 0, 12], [0.1, 11, 200, 0, 12],
            [0.15, 11, 200, 0, 11.9], [0.2, 11, 200, 900, 11.9]]
    path = export(tmp_path, header, rows)
    default = logs.read(path)
    assert default["vn"].notna().tolist() == [True, False, True, False, True]
    assert default["airspeed_m_s"].notna().all()  # not in a held group by default
    both = logs.read(path, held=("gps", "air_data", "battery"))
    assert both["airspeed_m_s"].notna().tolist() == [True, False, True, False, False]
    assert both["voltage_v"].notna().tolist() == [True, False, False, True, False]
    with pytest.raises(LogError, match="unknown held group 'wind'"):
        logs.read(path, held=("wind",))
    with pytest.raises(LogError, match="no option 'hold'"):
        logs.read(path, hold=("gps",))


@pytest.mark.parametrize(("header", "rows", "parts"), [
    (["t", "IMU_GYRO:gp"], [[0, 1]], ("no Time column",)),
    (["Time", "FOO:bar"], [[0, 1]], ("no known Paparazzi message field",)),
    (["Time", "IMU_GYRO:gp", "IMU_GYRO:gq", "IMU_GYRO:gr"], [[0, 1, 2, 3], [0.1, 1, "x", 3]],
     ("line 3, column IMU_GYRO:gq", "'x' is not a number")),
    (["Time", "AOA:angle"], [[0, 1], [0, 2]], ("line 3: time_s 0.0 is not after",)),
    (["Time", "AOA:angle"], [[0, 1], [0.1]], ("line 3 has 1 fields, the header has 2",)),
])
def test_user_mistakes(tmp_path: Path, header: list[str], rows: list, parts: tuple) -> None:
    path = export(tmp_path, header, rows)
    with pytest.raises(LogError) as exc:
        logs.read(path, format="paparazzi-csv")
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg
    for p in parts:
        assert p in msg, msg


def test_unused_text_columns_and_missing_fields_are_reported(tmp_path: Path) -> None:
    header = ["Time", "UTC", "IMU_GYRO:gp", "IMU_GYRO:gq", "AOA:angle"]
    path = export(tmp_path, header, [[0, "13:03:28.386", 1, 2, 0.1], [0.1, "x", 1, 2, 0.2]])
    log = logs.read(path)
    assert list(log.columns) == ["aoa"] and log.attrs["unused"] == ["UTC", "IMU_GYRO:gp",
                                                                     "IMU_GYRO:gq"]
    assert log.attrs["missing"]["gyro_z"] == ("incomplete Paparazzi fields: IMU_GYRO:gr "
                                              "missing (has IMU_GYRO:gp, IMU_GYRO:gq)")
    with pytest.raises(LogError) as exc:
        logs.require(log, ["aoa", "gyro_x"])
    assert "no column gyro_x (incomplete Paparazzi fields: IMU_GYRO:gr missing" in str(exc.value)


SAMPLE = ("Time\tIMU_GYRO:gp\tIMU_GYRO:gq\tIMU_GYRO:gr\tGPS:speed\tGPS:course\tGPS:climb\n"
          + "".join(f"{i * 0.05:.2f}\t0.{i}\t-0.{i}\t0.0{i}\t{1000 + 10 * (i // 4)}\t"
                    f"{(i // 4) * 100}\t-5\n" for i in range(40))).encode()


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])
@given(st.integers(0, len(SAMPLE)), st.binary(max_size=40))
def test_cut_or_corrupted_exports_read_as_a_prefix_or_fail_cleanly(
        tmp_path: Path, cut: int, junk: bytes) -> None:
    full = tmp_path / "full.csv"
    full.write_bytes(SAMPLE)
    ref = logs.read(full)
    path = tmp_path / "cut.csv"
    path.write_bytes(SAMPLE[:cut] + junk)
    try:
        log = logs.read(path, format="paparazzi-csv")
    except LogError as exc:
        assert "\n" not in str(exc)
        return
    logs.validate(log)
    if not junk:
        m = len(log)
        pd.testing.assert_frame_equal(log[["gyro_x", "gyro_y", "gyro_z"]],
                                      ref[["gyro_x", "gyro_y", "gyro_z"]].iloc[:m])
