"""The operating point of a fitted drive against the simulator's truth and a real Tyto step
test: rpm, thrust and current from throttle, supply and airspeed, with 1-sigma bounds that
cover the truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchctl.cli import main
from estimation.propulsion import fit_motor, fit_propulsion, load_model, save_model
from hw_sim.bench import SimConfig
from hw_sim.flight import SimConfig as FlightSimConfig
from hw_sim.physics import BenchConfig
from hw_sim.steady_points import steady_points
from models.motor_fit import MotorFit
from models.operating_point import operating_point
from models.propeller import APCE_10X7_DIAMETER_M
from models.propulsion import PropulsionModel, coefficients
from models.supply import Supply

D = APCE_10X7_DIAMETER_M
BENCH = ([0.0, 3.0, 6.0, 9.0, 12.0, 15.0], [1250, 1350, 1450, 1550, 1650, 1750, 1850, 1950])
OFF_GRID = ([0.0, 7.5, 10.5, 13.5], [1400, 1600, 1800])  # between the bench's points
SUPPLY = SimConfig().bench.supply
U7 = "T-Motor_U7_280kV_with_T-Motor_P16x54_-_Alex_Cresswell.csv"


def _model(seed: int, bench: tuple = BENCH) -> PropulsionModel:
    p, _ = steady_points(*bench, seed=seed)
    tab = coefficients(p.airspeed_m_s, p.rho_kg_m3, p.rpm, p.thrust_n, p.torque_nm, D,
                       p.voltage_v, p.current_a)
    motor = fit_motor(p.voltage_v, p.current_a, p.rpm, p.torque_nm, p.pwm_us)
    return fit_propulsion(tab, D, tab.rpm, motor_fit=motor)


def _predict(m: PropulsionModel, t: pd.DataFrame, **kw):
    return operating_point(m, t.pwm_us, t.airspeed_m_s, t.rho_kg_m3, SUPPLY.open_circuit_v,
                           SUPPLY.internal_resistance_ohm, **kw)


@pytest.fixture(scope="module")
def runs() -> list[tuple[PropulsionModel, pd.DataFrame]]:
    return [(_model(seed), steady_points(*OFF_GRID, seed=1000 + seed)[1]) for seed in range(12)]


def test_operating_point_matches_the_simulator(runs) -> None:
    # the simulator's equilibrium (hw_sim.steady_points: Brent on its own drivetrain) at
    # points the fit never saw; measured errors are 1e-4 (rpm) and 6e-4 (thrust, current)
    for m, t in runs:
        op = _predict(m, t)
        assert op.in_range.all()
        np.testing.assert_allclose(op.rpm, t.rpm, rtol=5e-4)
        np.testing.assert_allclose(op.thrust_n, t.thrust_n, rtol=2e-3, atol=2e-3)
        np.testing.assert_allclose(op.bus_current_a, t.current_a, rtol=2e-3)
        np.testing.assert_allclose(op.bus_voltage_v, t.voltage_v, atol=2e-3)  # supply sag
        np.testing.assert_allclose(op.electrical_power_w, op.bus_voltage_v * op.bus_current_a)
        moving = t.airspeed_m_s.to_numpy() > 0
        np.testing.assert_allclose(op.eta_total[moving], (op.thrust_n * t.airspeed_m_s
                                                          / op.electrical_power_w)[moving])


def test_bounds_from_the_covariances_are_consistent_on_the_simulator(runs) -> None:
    # the simulator follows the fitted forms exactly, so without the lack-of-fit terms the
    # bounds should be right: measured over 20 seeds |z| < 2 for 90-96 %, z std 0.95-1.17
    for name, std, col in (("rpm", "rpm_std", "rpm"), ("thrust_n", "thrust_std_n", "thrust_n"),
                           ("bus_current_a", "bus_current_std_a", "current_a")):
        z = []
        for m, t in runs:
            op = _predict(m, t, lack_of_fit=False)
            z.append((getattr(op, name) - t[col].to_numpy()) / getattr(op, std))
        z = np.concatenate(z)
        assert np.mean(np.abs(z) < 2) >= 0.85, name
        assert 0.6 < z.std() < 1.5, name
    # the default adds each fit's RMS residual as lack of fit: wider, never narrower
    m, t = runs[0]
    wide, narrow = _predict(m, t), _predict(m, t, lack_of_fit=False)
    assert np.all(wide.thrust_std_n > narrow.thrust_std_n)
    assert np.all(wide.rpm_std > narrow.rpm_std)


@pytest.fixture
def u7(tyto_dir: Path, tmp_path: Path) -> tuple[PropulsionModel, pd.DataFrame]:
    src = tyto_dir / U7
    out = tmp_path / "u7.json"
    assert main(["fit", str(src), "--diameter-m", "0.4064", "--rho", "1.2",
                 "-o", str(out)]) == 0
    d = pd.read_csv(src)
    return load_model(out), d[d["Rotation speed (rpm)"] > 100]


def test_real_tyto_step_test_is_reproduced_within_its_bounds(u7) -> None:
    # T-Motor U7 280 kV on a 16x5.4 (static): every logged step predicted from the throttle
    # and the logged bus voltage. Measured: median error rpm 0.6 %, current 2.7 %, thrust
    # 2.8 %; 94 % within 2 sigma for each; 17 of 19 steps inside the fitted rpm range.
    m, d = u7
    op = operating_point(m, d["Throttle (µs)"], 0.0, 1.2, d["Voltage (V)"])
    ok = op.in_range
    assert ok.sum() >= 15
    thrust = d["Thrust (kgf)"].to_numpy() * 9.80665
    for pred, std, meas, med in ((op.rpm, op.rpm_std, d["Rotation speed (rpm)"], 0.015),
                                 (op.bus_current_a, op.bus_current_std_a, d["Current (A)"],
                                  0.05), (op.thrust_n, op.thrust_std_n, thrust, 0.05)):
        meas = np.asarray(meas, dtype=float)[ok]
        assert np.median(np.abs(pred[ok] / meas - 1)) < med
        assert np.mean(np.abs(pred[ok] - meas) / std[ok] < 2) >= 0.85
    # without the lack-of-fit terms the real drive is outside 2 sigma far more often (53-59 %
    # inside): why they are the default
    bare = operating_point(m, d["Throttle (µs)"], 0.0, 1.2, d["Voltage (V)"], lack_of_fit=False)
    inside = np.abs(bare.rpm - d["Rotation speed (rpm)"].to_numpy()) / bare.rpm_std < 2
    assert np.mean(inside[ok]) < 0.75


def test_windmilling_points_do_not_bias_the_motor_fit() -> None:
    # the glider's drive (900 rpm/V, 80 mOhm, 0.5 A) on a 7 x 7 grid up to 24 m/s: at low
    # throttle and high speed the propeller drives the motor (6 points, torque < 0, I_m = 0
    # behind the non-regenerative ESC); they had biased Kv by +7 % and R by +50 %
    pt = FlightSimConfig().powertrain
    bench = SimConfig(bench=BenchConfig(
        propeller=pt.propeller, motor=pt.motor, esc=pt.esc,
        supply=Supply(pt.battery.open_circuit_v(0.2), pt.battery.internal_resistance_ohm)))
    p, t = steady_points([0.0, 4.0, 8.0, 12.0, 16.0, 20.0, 24.0],
                         [1300, 1400, 1500, 1600, 1700, 1800, 1900], config=bench, seed=1000)
    assert (t.torque_nm < 0).sum() == 6
    m = fit_motor(p.voltage_v, p.current_a, p.rpm, p.torque_nm, p.pwm_us)
    assert m.n == len(p) - 6
    assert m.kv_rpm_per_v == pytest.approx(pt.motor.kv_rpm_per_v, rel=2e-3)
    assert m.r_ohm == pytest.approx(pt.motor.r_ohm, rel=0.02)
    assert m.i0_a == pytest.approx(pt.motor.i0_a, rel=0.02)


def test_outside_the_bench_data_is_flagged_not_extrapolated() -> None:
    m = _model(0, ([0.0, 4.0, 8.0], [1300, 1400, 1500, 1600]))
    op = operating_point(m, [1450, 1900, 1300], [4.0, 4.0, 30.0], 1.2, SUPPLY.open_circuit_v)
    assert op.in_range.tolist() == [True, False, False]  # rpm beyond the fit; J beyond it
    assert np.isfinite(op.rpm[0]) and np.isnan(op.rpm[1:]).all()
    assert np.isnan(op.thrust_n[1:]).all() and np.isnan(op.bus_current_a[1:]).all()


def test_bad_inputs_are_refused() -> None:
    m = _model(0)
    for kw, word in (({"airspeed_m_s": -1.0}, "airspeed_m_s"), ({"rho_kg_m3": 0.0}, "rho"),
                     ({"source_voltage_v": np.nan}, "source_voltage_v"),
                     ({"source_resistance_ohm": -0.1}, "source_resistance_ohm")):
        args = {"pulse_us": 1500.0, "airspeed_m_s": 5.0, "rho_kg_m3": 1.2,
                "source_voltage_v": 16.0} | kw
        with pytest.raises(ValueError, match=word):
            operating_point(m, **args)
    no_motor = PropulsionModel.from_dict(m.to_dict() | {"motor": {}})
    with pytest.raises(ValueError, match="motor"):
        operating_point(no_motor, 1500.0, 5.0, 1.2, 16.0)


def test_motor_covariances_round_trip_and_old_files_still_work(tmp_path: Path) -> None:
    m = _model(1)
    doc = m.motor_fit.to_dict()
    again = MotorFit.from_dict(json.loads(json.dumps(doc)))
    assert again == m.motor_fit
    c = np.asarray(again.cov_inv_kv_r)
    assert c[0, 1] != 0 and np.allclose(c, c.T)  # 1/Kv and R are correlated
    with pytest.raises(ValueError, match="cov_inv_kv_r"):
        MotorFit.from_dict(doc | {"cov_inv_kv_r": [[1.0, 2.0]]})
    old = {k: v for k, v in doc.items() if not k.startswith("cov_")}  # a file from before
    m_old = PropulsionModel.from_dict(m.to_dict() | {"motor": old})
    a = operating_point(m, 1600.0, 8.0, 1.2, 16.0)
    b = operating_point(m_old, 1600.0, 8.0, 1.2, 16.0)
    np.testing.assert_allclose(b.rpm, a.rpm, rtol=1e-12)  # same point, other bounds
    assert np.isfinite(b.rpm_std) and b.rpm_std != a.rpm_std


def test_cli_table_csv_and_plot(tmp_path: Path, capsys) -> None:
    model = tmp_path / "m.json"
    save_model(_model(2), model)
    csv, png = tmp_path / "op.csv", tmp_path / "op.png"
    truth = steady_points([0.0, 8.0], [1400, 1700], seed=0)[1]
    rc = main(["operating-point", str(model), "--voltage", "16.8", "--source-resistance",
               "0.02", "--throttle", "1400", "1700", "--airspeed", "0", "8", "40",
               "--rho", repr(float(truth.rho_kg_m3[0])), "-o", str(csv), "--plot", str(png)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "outside the model's range" in out and "2 of 6 points" in out
    df = pd.read_csv(csv)
    assert len(df) == 6 and df.in_range.sum() == 4
    got = df[df.in_range].sort_values(["airspeed_m_s", "pwm_us"])
    np.testing.assert_allclose(got.rpm, truth.rpm, rtol=5e-4)
    assert png.stat().st_size > 10_000
    assert main(["operating-point", str(model), "--voltage", "16.8", "--throttle", "1500",
                 "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["pwm_us"] == 1500 and rows[0]["rpm"] > 0


@pytest.mark.parametrize("argv, word", [
    (["--voltage", "0", "--throttle", "1500"], "--voltage"),
    (["--voltage", "12", "--throttle", "1500", "--airspeed", "-3"], "--airspeed"),
    (["--voltage", "12", "--throttle", "1500", "--rho", "-1"], "--rho"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys, argv, word) -> None:
    model = tmp_path / "m.json"
    save_model(_model(3), model)
    assert main(["operating-point", str(model), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0]


def test_cli_model_without_motor_or_missing_file(tmp_path: Path, capsys) -> None:
    doc = _model(4).to_dict() | {"motor": {}}
    path = tmp_path / "nomotor.json"
    path.write_text(json.dumps(doc))
    for target, word in ((path, "motor"), (tmp_path / "missing.json", "missing.json")):
        assert main(["operating-point", str(target), "--voltage", "12", "--throttle",
                     "1500"]) == 2
        assert word in capsys.readouterr().err
