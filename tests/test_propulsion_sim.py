"""The fits against the simulator's truth: CT(J), CP(J), Kv, R, I0 within their reported
uncertainty over repeated seeds, and the motor fit on real thrust-stand data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchctl.io.fit_inputs import load_sources
from estimation.propulsion import fit_motor, fit_propulsion
from hw_sim.steady_points import steady_points
from models.motor import DEFAULT_MOTOR
from models.motor_fit import EscAssumption
from models.propeller import APCE_10X7, APCE_10X7_DIAMETER_M
from models.propulsion import coefficients

AIRSPEEDS = [0.0, 3.0, 6.0, 9.0, 12.0, 15.0]
PULSES = [1250, 1350, 1450, 1550, 1650, 1750, 1850, 1950]
SEEDS = range(100)


def _fit(seed: int):
    p, _ = steady_points(AIRSPEEDS, PULSES, seed=seed)
    tab = coefficients(p.airspeed_m_s, p.rho_kg_m3, p.rpm, p.thrust_n, p.torque_nm,
                       APCE_10X7_DIAMETER_M, p.voltage_v, p.current_a)
    motor = fit_motor(p.voltage_v, p.current_a, p.rpm, p.torque_nm, p.pwm_us)
    return fit_propulsion(tab, APCE_10X7_DIAMETER_M, tab.rpm, motor_fit=motor)


@pytest.fixture(scope="module")
def z_scores() -> dict[str, np.ndarray]:
    """(estimate - truth) / reported standard error, per seed, for each quantity."""
    z: dict[str, list[float]] = {k: [] for k in ("ct", "cp", "kv", "r", "i0")}
    m0 = DEFAULT_MOTOR
    for seed in SEEDS:
        m = _fit(seed)
        j = 0.5 * sum(m.j_range)  # one J per seed: the seeds' z are independent
        for k, f, true in (("ct", m.ct_fit, APCE_10X7.ct_of(j)),
                           ("cp", m.cp_fit, APCE_10X7.cp_of(j))):
            z[k].append(float((f.predict(j) - true) / f.predict_se(j)))
        mf = m.motor_fit
        z["kv"].append((mf.kv_rpm_per_v - m0.kv_rpm_per_v) / mf.kv_stderr_rpm_per_v)
        z["r"].append((mf.r_ohm - m0.r_ohm) / mf.r_stderr_ohm)
        z["i0"].append((mf.i0_a - m0.i0_a) / mf.i0_stderr_a)
    return {k: np.array(v) for k, v in z.items()}


@pytest.mark.parametrize("quantity", ["ct", "cp", "kv", "r", "i0"])
def test_two_sigma_coverage_over_seeds(z_scores: dict[str, np.ndarray], quantity: str) -> None:
    """95 % expected; binomial(100, 0.95) is below 88 with probability < 0.2 %. The upper
    side: an uncertainty reported 2x too large would cover 100/100 and spread z by 0.5,
    so z's spread must be between 0.6 and 1.4 (a wrong-by-40 % error bar fails)."""
    z = z_scores[quantity]
    coverage = np.mean(np.abs(z) < 2.0)
    assert coverage >= 0.88, (quantity, coverage)
    assert 0.6 < z.std() < 1.4, (quantity, z.std())
    assert abs(z.mean()) < 0.5  # no bias beyond a fraction of the error bar


def test_one_fit_is_close_to_the_truth() -> None:
    m = _fit(1)
    assert m.ct_fit.form == "poly_j_rpm" and m.missing == []
    j = np.linspace(*m.j_range, 9)
    np.testing.assert_allclose(m.ct(j), APCE_10X7.ct_of(j), atol=3e-4)
    np.testing.assert_allclose(m.cp(j), APCE_10X7.cp_of(j), atol=3e-4)
    mf = m.motor_fit
    assert mf.kv_rpm_per_v == pytest.approx(1000.0, rel=1e-3)
    assert mf.r_ohm == pytest.approx(0.05, rel=0.01) and mf.i0_a == pytest.approx(0.8, abs=0.01)
    assert abs(mf.kt_kv_minus_1) < 1e-3 and mf.warnings == []


def test_wrong_esc_end_points_are_flagged() -> None:
    """Telling the fit the ESC spans 1100-1900 us when it spans 1000-2000 breaks the duty:
    the fit must say the model does not hold instead of returning a quiet wrong Kv."""
    p, _ = steady_points(AIRSPEEDS, PULSES, seed=3)
    mf = fit_motor(p.voltage_v, p.current_a, p.rpm, p.torque_nm, p.pwm_us,
                   esc=EscAssumption(1100.0, 1900.0))
    assert mf.warnings


def test_motor_fit_bad_inputs() -> None:
    with pytest.raises(ValueError, match="usable points"):
        fit_motor([16.0] * 3, [5.0] * 3, [6000.0] * 3, [0.1] * 3, [1500.0] * 3)
    with pytest.raises(ValueError, match="different lengths"):
        fit_motor([16.0] * 5, [5.0] * 4, [6000.0] * 5, [0.1] * 5, [1500.0] * 5)
    with pytest.raises(ValueError, match="efficiency"):
        EscAssumption(efficiency=1.5)


def test_motor_constants_of_a_real_280_kv_motor(tyto_dir: Path) -> None:
    """Tyto step test of a T-Motor U7 280 kV (catalogue Kv 280 rpm/V): the fitted Kv is
    within 2 of its standard errors of the catalogue value, and the two motor equations
    agree to 15 %."""
    f = tyto_dir / "T-Motor_U7_280kV_with_T-Motor_P16x54_-_Alex_Cresswell.csv"
    (src,) = load_sources([str(f)], 0.4064, 1.225)
    pts = src.points
    mf = fit_motor(pts.voltage_v, pts.current_a, pts.rpm, pts.torque_nm, pts.pwm_us)
    assert abs(mf.kv_rpm_per_v - 280.0) < 2 * mf.kv_stderr_rpm_per_v
    assert mf.kv_stderr_rpm_per_v < 10.0 and mf.warnings == []
