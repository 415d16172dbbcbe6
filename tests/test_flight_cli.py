"""``benchctl flight info``: a small canonical CSV written here, the real ENAC flight, bad files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchctl import cli
from tests.test_segment import AIRBORNE_TOL_S, EDGE_TOL_S, TRUTH, flight

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def csv_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic flight of test_segment at 20 Hz (4,000 rows) as a canonical CSV."""
    path = tmp_path_factory.mktemp("flight") / "flight.csv"
    flight(seed=5, imu_hz=20.0).to_csv(path)
    return path


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(["flight", "info", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_info_json(csv_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "flight.png"
    code, out, err = run(capsys, str(csv_log), "--json", "--plot", str(png))
    assert code == 0, err
    info = json.loads(out)  # stdout is only JSON
    assert info["rows"] == 4000
    assert info["duration_s"] == pytest.approx(199.95)
    cols = info["columns"]
    assert cols["gyro_z"]["group"] == "imu" and cols["gyro_z"]["rate_hz"] == pytest.approx(20)
    assert cols["airspeed_m_s"]["rate_hz"] == pytest.approx(10.0)
    assert cols["vd"]["group"] == "gps" and cols["vd"]["rate_hz"] == pytest.approx(5.0)
    assert cols["vd"]["n"] == 1000
    assert "accel_x" not in cols and "current_a" not in cols
    phases = info["segmentation"]["phases"]
    assert [p["kind"] for p in phases] == ["airborne"] + [k for k, _, _ in TRUTH]
    assert phases[0]["t_start_s"] == pytest.approx(20.0, abs=AIRBORNE_TOL_S)
    for p, (_, t0, t1) in zip(phases[1:], TRUTH, strict=True):
        assert abs(p["t_start_s"] - t0) <= EDGE_TOL_S and abs(p["t_end_s"] - t1) <= EDGE_TOL_S
    assert info["plot"] == str(png)
    assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 20_000


def test_info_text(csv_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, str(csv_log))
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith(f"log       {csv_log}") and "4000 rows" in lines[0]
    assert any(ln.split()[:3] == ["imu", "20.0", "Hz"] and "gyro_z" in ln for ln in lines)
    assert any(ln.split()[:3] == ["gps", "5.0", "Hz"] and "vd" in ln for ln in lines)
    rows = [ln.split() for ln in lines if ln.startswith("  ") and ln.split()[0] in
            ("airborne", "glide", "cruise", "turn")]
    assert [r[0] for r in rows] == ["airborne", "cruise", "glide", "turn", "glide"]
    assert float(rows[2][4]) == pytest.approx(12.0, abs=0.2)  # glide airspeed, m/s
    assert "found: 1 airborne, 2 glide, 1 cruise, 1 turn" in out


def test_set_changes_the_thresholds(csv_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, str(csv_log), "--json", "--set", "turn_rate_min_rad_s=0.5")
    assert code == 0
    info = json.loads(out)
    assert "turn" not in [p["kind"] for p in info["segmentation"]["phases"]]
    assert info["segmentation"]["options"]["turn_rate_min_rad_s"] == 0.5
    code, _, err = run(capsys, str(csv_log), "--set", "bank_limit=0.3")
    assert code == 2 and len(err.splitlines()) == 1 and "bank_limit_rad" in err
    code, _, err = run(capsys, str(csv_log), "--set", "window_s=0")
    assert code == 2 and "window_s must be > 0" in err


@pytest.mark.parametrize("content", [b"", b"time_s,airspeed_m_s\n0.0,abc\n1.0,12\n",
                                     b"\x00\x01\x02 not a flight log at all \xff\xfe"])
def test_bad_file_is_one_line_and_exit_2(tmp_path: Path, content: bytes,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_bytes(content)
    code, out, err = run(capsys, str(bad), "--json")
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1
    assert err.startswith("benchctl flight: error:") and "bad.csv" in err


def test_missing_file_and_unusable_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                       ) -> None:
    code, _, err = run(capsys, str(tmp_path / "nope.csv"))
    assert code == 2 and len(err.splitlines()) == 1 and "nope.csv" in err
    still = tmp_path / "attitude-only.csv"
    still.write_text("time_s,roll\n0.0,0.1\n0.1,0.1\n0.2,0.1\n")
    code, _, err = run(capsys, str(still))
    assert code == 2 and len(err.splitlines()) == 1
    assert "attitude-only.csv" in err and "needs airspeed_m_s or vn and ve" in err


def test_enac_flight(enac_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The ENAC Paparazzi flight (ENAC UAV lab, enacuavlab/UKF_Wind_Estimation):
    PROVENANCE.md gives airspeed > 8 m/s for t = 287-636 s, 20 Hz rows, GPS at ~4.7 Hz."""
    log = enac_dir / "export_wind_est.csv"
    png = tmp_path / "enac.png"
    code, out, err = run(capsys, str(log), "--json", "--plot", str(png))
    assert code == 0, err
    info = json.loads(out)
    assert info["duration_s"] == pytest.approx(682.7, abs=0.1)
    assert info["columns"]["gyro_x"]["rate_hz"] == pytest.approx(20.0, rel=0.01)
    assert 3.5 < info["columns"]["vn"]["rate_hz"] < 6.0
    seg = info["segmentation"]
    (air,) = [p for p in seg["phases"] if p["kind"] == "airborne"]
    assert air["t_start_s"] == pytest.approx(287.0, abs=3.0)
    assert air["t_end_s"] == pytest.approx(636.0, abs=3.0)
    assert "throttle or current_a" in seg["unavailable"]["glide"]
    assert png.read_bytes()[:8] == PNG_MAGIC
