"""The propulsion model in flight against the simulator's truth: thrust from rpm, and from
electrical power alone (operating point solved), with uncertainties that cover the truth."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.propulsion import fit_propulsion
from hw_sim.steady_points import steady_points
from models.propeller import APCE_10X7_DIAMETER_M
from models.propulsion import CoefficientTable, coefficients
from models.propulsion_flight import thrust_in_flight

D = APCE_10X7_DIAMETER_M
BENCH = ([0.0, 3.0, 6.0, 9.0, 12.0, 15.0], [1250, 1350, 1450, 1550, 1650, 1750, 1850, 1950])
FLIGHT = ([7.5, 10.5, 13.5], [1400, 1600, 1800])  # operating points between the bench's


def _model(seed: int):
    p, _ = steady_points(*BENCH, seed=seed)
    tab = coefficients(p.airspeed_m_s, p.rho_kg_m3, p.rpm, p.thrust_n, p.torque_nm, D,
                       p.voltage_v, p.current_a)
    return fit_propulsion(tab, D, tab.rpm)


@pytest.fixture(scope="module")
def runs():
    out = []
    for seed in range(12):
        _, t = steady_points(*FLIGHT, seed=1000 + seed)
        out.append((_model(seed), t))
    return out


def test_thrust_from_rpm_covers_the_truth(runs) -> None:
    z = []
    for m, t in runs:
        r = thrust_in_flight(m, t.airspeed_m_s, t.rho_kg_m3, rpm=t.rpm)
        assert r.method == "rpm" and r.in_range.all()
        np.testing.assert_allclose(r.thrust_n, t.thrust_n, rtol=2e-3)
        np.testing.assert_allclose(r.power_w, r.thrust_n * t.airspeed_m_s)
        z += list((r.thrust_n - t.thrust_n) / r.thrust_std_n)
    z = np.array(z)
    assert np.mean(np.abs(z) < 2) >= 0.85 and 0.5 < z.std() < 1.5


def test_thrust_from_electrical_power_solves_the_operating_point(runs) -> None:
    z = []
    for m, t in runs:
        p_el = t.voltage_v * t.current_a
        r = thrust_in_flight(m, t.airspeed_m_s, t.rho_kg_m3, electrical_power_w=p_el)
        assert r.method == "eta_total" and r.in_range.all()
        np.testing.assert_allclose(r.rpm, t.rpm, rtol=0.02)  # the solved operating point
        np.testing.assert_allclose(r.thrust_n, t.thrust_n, rtol=0.04)
        z += list((r.thrust_n - t.thrust_n) / r.thrust_std_n)
    z = np.abs(np.array(z))
    assert np.mean(z < 2) >= 0.9  # conservative: the eta_total surface's scatter is included


def test_out_of_range_is_flagged_not_extrapolated() -> None:
    m = _model(0)
    r = thrust_in_flight(m, [10.0, 60.0], 1.2, rpm=[8000.0, 3000.0])
    assert r.in_range.tolist() == [True, False]
    assert np.isfinite(r.thrust_n[0]) and np.isnan(r.thrust_n[1])
    r = thrust_in_flight(m, [10.0, 10.0], 1.2, electrical_power_w=[150.0, 1e6])
    assert r.in_range.tolist() == [True, False]  # 1 MW: no J in the range


def test_bad_requests() -> None:
    m = _model(0)
    with pytest.raises(ValueError, match="rpm or the electrical power"):
        thrust_in_flight(m, 10.0, 1.2)
    thrust_only = fit_propulsion(CoefficientTable.from_nondimensional(
        np.linspace(0.1, 0.7, 30), np.linspace(0.1, 0.02, 30), np.linspace(0.05, 0.03, 30)), D)
    with pytest.raises(ValueError, match="eta_total"):
        thrust_in_flight(thrust_only, 10.0, 1.2, electrical_power_w=100.0)
    p, _ = steady_points([0.0], [1300, 1400, 1500, 1600, 1700], seed=0)
    tab = coefficients(0.0, p.rho_kg_m3, p.rpm, p.thrust_n, p.torque_nm, D)
    static = fit_propulsion(tab, D, tab.rpm)
    with pytest.raises(ValueError, match="static"):
        thrust_in_flight(static, 10.0, 1.2, rpm=6000.0)
