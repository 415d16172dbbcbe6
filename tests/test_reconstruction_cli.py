"""``benchctl flight reconstruct`` on a simulated ballistic shot written to files."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchctl.cli.flight.reconstruct import add_reconstruct_parser
from benchctl.errors import BenchctlError
from hw_sim.ballistic import ShotConfig, simulate_shot
from hw_sim.ballistic.files import write_shot


def parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_reconstruct_parser(p.add_subparsers(dest="flight_command"))
    return p.parse_args(["reconstruct", *argv])


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    shot = simulate_shot(ShotConfig(seed=2, imu_rate_hz=100.0, duration_s=1.0))
    return write_shot(shot, tmp_path_factory.mktemp("shot"))


def test_reconstruct_writes_csv_and_plot(files, tmp_path) -> None:
    out, png = tmp_path / "recon.csv", tmp_path / "recon.png"
    args = parse([str(files["log"]), "--config", str(files["case"]), "-o", str(out),
                  "--plot", str(png)])
    assert args.func(args) == 0
    fr = pd.read_csv(out, index_col="time_s")
    tr = pd.read_csv(files["truth"], index_col="time_s")
    assert np.abs(fr.pressure_pa - tr.pressure_pa).max() < 500.0
    assert np.sqrt(np.mean((fr.alt_m - tr.alt_m) ** 2)) < 1.0
    assert {"alt_m_sigma", "alt_m_sigma_forward", "alt_m_sigma_backward", "mach"} <= set(fr)
    assert png.stat().st_size > 10_000


def _refused(log: Path, case: Path, text: str, pattern: str, tmp_path: Path) -> None:
    """``flight reconstruct`` with the case file ``text`` stops with a BenchctlError
    matching ``pattern``."""
    case.write_text(text)
    args = parse([str(log), "--config", str(case), "-o", str(tmp_path / "r.csv")])
    with pytest.raises(BenchctlError, match=pattern):
        args.func(args)


def test_bad_case_names_the_key(files, tmp_path) -> None:
    text = files["case"].read_text().replace("sigma_range_m = 1.0", "sigma_range_m = -1.0")
    bad = tmp_path / "bad.toml"
    _refused(files["log"], bad, text,
             r"bad.toml: \[radar\] sigma_range_m must be a positive number", tmp_path)
    _refused(files["log"], bad, text.replace("[imu]", "[imux]"), r"missing section \[imu\]",
             tmp_path)


# --------------------------------------------------------------------------------------
# small-UAV case with the optional wind / IMU-bias / pitot-scale states from the TOML

UAV_CASE = """
[states]
wind = true
imu_bias = true
pitot_scale = true

[prior]
position_ned_m = {pos}
velocity_ned_m_s = {vel}
euler_deg = {euler}
pressure_pa = {p}
density_kg_m3 = {rho}

[prior_sigma]
position_m = 3.0
velocity_m_s = 1.0
attitude_deg = 3.0
pressure_pa = 500.0
density_kg_m3 = 0.1
wind_m_s = 5.0
accel_bias_m_s2 = 0.1
gyro_bias_deg_s = 0.5
pitot_scale = 0.1

[imu]
accel_sigma_m_s2 = 0.05
gyro_sigma_deg_s = 0.1146
pressure_walk_pa = 2.0
density_walk_kg_m3 = 0.001
wind_walk_m_s = 0.1

[gps]
sigma_position_m = 1.0
sigma_velocity_m_s = 0.1
columns = ["gps_n", "gps_e", "gps_d", "vn", "ve", "vd"]

[baro]
sigma_pa = 2.0
column = "static_pressure_pa"

[pitot]
sigma_m_s = 0.15
column = "airspeed_m_s"

[sideslip]
sigma_deg = 1.0
column = "beta_zero"
"""


@pytest.fixture(scope="module")
def uav_files(tmp_path_factory):
    """A 16 s windy flight (3 s straight, a 30 deg bank circle) at 50 Hz, as CSV + TOML."""
    from hw_sim.flight.frames import ned_to_geodetic
    from hw_sim.flight.plan import Phase, Plan, WindSpec
    from hw_sim.flight.sensors import SensorConfig
    from hw_sim.flight.sim import SimConfig, simulate

    cfg = SimConfig(sensors=SensorConfig(gps_latency_s=0.0), dt_s=0.02)
    plan = Plan(phases=(Phase("cruise", 3.0, "cruise", airspeed_m_s=13.0, heading_deg=0.0),
                        Phase("circle", 13.0, "circle", airspeed_m_s=13.0, bank_deg=30.0)),
                wind=WindSpec(north_m_s=2.0, east_m_s=-2.2), start_airspeed_m_s=13.0)
    run = simulate(plan, cfg, seed=4)
    log = run.log.copy()
    lat1, lon1, _ = ned_to_geodetic(1.0, 1.0, 0.0, cfg.home_lat_deg, cfg.home_lon_deg,
                                    cfg.home_alt_m)
    log["gps_n"] = (log.lat_deg - cfg.home_lat_deg) / (lat1 - cfg.home_lat_deg)
    log["gps_e"] = (log.lon_deg - cfg.home_lon_deg) / (lon1 - cfg.home_lon_deg)
    log["gps_d"] = cfg.home_alt_m - log.alt_m
    log["beta_zero"] = np.where(np.arange(len(log)) % 10 == 0, 0.0, np.nan)
    d = tmp_path_factory.mktemp("uav")
    log.to_csv(d / "log.csv")
    t0 = run.truth.iloc[0]
    def toml_list(v) -> str:
        return "[" + ", ".join(repr(float(a)) for a in v) + "]"

    (d / "case.toml").write_text(UAV_CASE.format(
        pos=toml_list([t0.pos_n_m, t0.pos_e_m, t0.pos_d_m]), vel=toml_list([t0.vn, t0.ve, t0.vd]),
        euler=toml_list(np.degrees([t0.yaw, t0.pitch, t0.roll])),
        p=float(t0.pressure_pa + 200.0), rho=float(1.05 * t0.rho_kg_m3)))
    return d, run


def test_uav_case_with_wind_and_bias_states(uav_files, tmp_path) -> None:
    """The TOML's [states] add the wind, bias and scale columns; the wind after the circle
    within 0.3 m/s of the truth (~3 sigma; the in-memory test of
    tests/test_reconstruction_uav.py has the detailed figures)."""
    d, run = uav_files
    out = tmp_path / "recon.csv"
    args = parse([str(d / "log.csv"), "--config", str(d / "case.toml"), "-o", str(out)])
    assert args.func(args) == 0
    fr = pd.read_csv(out, index_col="time_s")
    assert {"wind_n", "wind_e", "wind_d_sigma", "accel_bias_x", "gyro_bias_z",
            "pitot_scale"} <= set(fr)
    end = fr.iloc[-1]
    assert abs(end.wind_n - 2.0) < 0.3 and abs(end.wind_e + 2.2) < 0.3
    assert abs(end.gyro_bias_x - run.biases.gyro[0]) < 3.0 * end.gyro_bias_x_sigma


def test_uav_case_bad_state_keys_are_named(uav_files, tmp_path) -> None:
    d, _ = uav_files
    text = (d / "case.toml").read_text()
    for old, new, pattern in (
            ("imu_bias = true", "imu_biases = true",
             r"bad.toml: \[states\] unknown key 'imu_biases'"),
            ("wind = true", 'wind = "yes"', r"\[states\] wind must be true or false"),
            ("pitot_scale = true", "pitot_scale = false",
             r"\[prior_sigma\] pitot_scale needs \[states\] pitot_scale = true"),
            ("wind_walk_m_s = 0.1", "wind_walk_m_s = -0.1",
             r"\[imu\] wind_walk_m_s must be a number >= 0")):
        assert old in text
        _refused(d / "log.csv", tmp_path / "bad.toml", text.replace(old, new), pattern,
                 tmp_path)


def test_pressure_table_beside_the_reference(files, tmp_path, capsys) -> None:
    out = tmp_path / "recon.csv"
    args = parse([str(files["log"]), "--config", str(files["case"]), "-o", str(out),
                  "--reference", str(files["truth"]), "--table-step", "5"])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    rows = [ln.split() for ln in text.splitlines() if ln[:7].strip().replace(".", "").isdigit()]
    assert len(rows) >= 3
    fr = pd.read_csv(out)
    assert sum(int(r[1]) for r in rows) == len(fr)  # every sample in one band
    for r in rows:
        p, sigma, ref, diff = float(r[2]), float(r[3]), float(r[4]), float(r[5])
        assert diff == pytest.approx(p - ref, abs=0.15)
        assert abs(diff) < 500.0 and sigma > 0  # the requirement: within 0.5 kPa


def test_pressure_profile_bands_and_interpolation() -> None:
    from estimation.reconstruction.profile import pressure_profile

    alt = np.linspace(100.0, 200.0, 101)
    frame = pd.DataFrame({"alt_m": alt, "pressure_pa": 1e5 - 12.0 * alt,
                          "pressure_pa_sigma": np.full(alt.size, 50.0)})
    ref = pd.DataFrame({"alt_m": [0.0, 150.0, 300.0], "pressure_pa": [1e5, 1e5 - 1800.0,
                                                                      1e5 - 3600.0]})
    tab = pressure_profile(frame, ref.iloc[::-1], step_m=25.0)
    assert list(tab.samples) == [25, 25, 25, 26]  # the top sample joins the last band
    # the reference is linear like the frame: the differences vanish
    np.testing.assert_allclose(tab.difference_pa, 0.0, atol=1e-9)
    np.testing.assert_allclose(tab.pressure_pa_sigma, 50.0)
    short = pressure_profile(frame, ref.iloc[:2])  # reference only up to 150 m
    assert np.isnan(short.reference_pa.iloc[-1]) and np.isfinite(short.reference_pa.iloc[0])
    with pytest.raises(ValueError, match="reference: no column 'pressure_pa'"):
        pressure_profile(frame, ref[["alt_m"]])
    with pytest.raises(ValueError, match="step_m"):
        pressure_profile(frame, step_m=0.0)


def test_bad_reference_is_one_line(files, tmp_path) -> None:
    args = parse([str(files["log"]), "--config", str(files["case"]), "-o",
                  str(tmp_path / "r.csv"), "--reference", str(files["log"])])
    with pytest.raises(BenchctlError, match="reference: no column 'alt_m'"):
        args.func(args)
    args = parse([str(files["log"]), "--config", str(files["case"]), "-o",
                  str(tmp_path / "r.csv"), "--reference", str(tmp_path / "missing.csv")])
    with pytest.raises(BenchctlError, match="missing.csv"):
        args.func(args)


def test_cp_database_states_from_the_case(files, tmp_path) -> None:
    """The shot's case file (hw_sim.ballistic.files) turns on the Cp scale and offsets;
    they come out as columns with their sigmas, below the prior (2 %, 0.01)."""
    assert "cp_scale = true" in files["case"].read_text()
    out = tmp_path / "recon.csv"
    args = parse([str(files["log"]), "--config", str(files["case"]), "-o", str(out)])
    assert args.func(args) == 0
    fr = pd.read_csv(out, index_col="time_s")
    assert {"cp_scale", "cp_scale_sigma", *(f"cp_offset_{i}" for i in range(1, 6))} <= set(fr)
    assert fr.cp_scale_sigma.max() < 0.02 and fr.cp_offset_1_sigma.max() < 0.01


def test_bad_cp_keys_are_named(files, tmp_path) -> None:
    text = files["case"].read_text()
    bad = files["case"].parent / "bad.toml"  # beside the shot's Cp table
    for old, new, pattern in (
            ("cp_scale = true", 'cp_scale = "yes"', r"bad.toml: \[states\] cp_scale must be "
                                                    "true or false"),
            ("[prior]\n", "[prior]\ncp_offset = [0.0, 0.0]\n",
             r"\[prior\] cp_offset must be a list of 5 numbers"),
            ("[prior_sigma]\n", "[prior_sigma]\ncp_scale = -0.02\n",
             r"\[prior_sigma\] cp_scale must be a positive number"),
            ("cp_offset = true\n\n[prior]\n", "\n[prior]\ncp_offset = [0, 0, 0, 0, 0]\n",
             r"\[prior\] cp_offset needs \[states\] cp_offset = true"),
            ("[ports]", "[portsx]", r"\[states\] cp_scale needs a \[ports\] section"),
            ("sigma_cp = 0.001", "sigma_cp = -1.0", r"\[ports\] sigma_cp must be a number >= 0")):
        assert old in text, old
        _refused(files["log"], bad, text.replace(old, new, 1), pattern, tmp_path)
