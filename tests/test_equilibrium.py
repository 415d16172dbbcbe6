"""models.equilibrium, the one rotor-equilibrium solver, against the three it replaced.

The reference numbers were computed with the pre-issue-15 code (commit 0c3b4fd) on these
grids: ``benchctl.plan.preview.predict_point`` (its own 400-speed scan and brentq, xtol 1e-9
rad/s, rtol 1e-12), ``hw_sim.steady_points`` (brentq on [1, 1.05 Kv V_oc], xtol 1e-9 rad/s)
and ``models.operating_point`` (bisection to the float resolution). Tolerances: brentq's
xtol of 1e-9 rad/s is < 1e-11 of any speed here, and the references are printed to 10
significant digits (5e-11 relative), so rpm, thrust and current agree to rtol 1e-9 (thrust
and current through omega, with atol 1e-9 near zero); the operating point's sigmas are
central differences with a relative step of 1e-6 (half the float digits lost), so 1e-5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchctl.plan import Plan, predict_point
from estimation.propulsion import fit_motor, fit_propulsion
from hw_sim.steady_points import steady_points
from models import DEFAULT_MOTOR, Esc, Propeller, Supply
from models.equilibrium import drivetrain_balance, rotor_equilibrium, solve_balance
from models.operating_point import operating_point
from models.propeller import APCE_10X7_DIAMETER_M as D
from models.propulsion import coefficients

RTOL, ATOL = 1e-9, 1e-9
PLANS = {
    "p1": Plan("a", "APC 10x7E", 0.254, motor={"kv_rpm_per_v": 1000.0, "r_ohm": 0.05,
                                              "i0_a": 0.8},
               supply={"voltage_v": 16.8, "internal_resistance_ohm": 0.02},
               tunnel={"rho_kg_m3": 1.2}),
    "p2": Plan("b", "APC 10x7E", 0.254, motor={"kv_rpm_per_v": 900.0, "r_ohm": 0.08,
                                              "i0_a": 0.5},
               supply={"voltage_v": 12.6, "internal_resistance_ohm": 0.05},
               esc={"efficiency": 0.9, "regenerative": True, "quiescent_current_a": 0.1}),
}
# (airspeed, pulse, rpm, thrust, bus current) of the old predict_point
PREVIEW = {
    "p1": [(0.0, 1000, 0.0, 0.0, 0.05), (0.0, 1150, 2387.829301, 0.8871245351, 0.4545578099), (0.0, 1500, 7394.71934, 8.507881397, 9.440473458), (0.0, 1700, 9852.751056, 15.10403753, 22.94166828), (0.0, 2000, 12962.79206, 26.14418722, 56.05303568), (12.0, 1000, 0.0, 0.0, 0.05), (12.0, 1150, 2507.81489, -0.2369621234, 0.08687980639), (12.0, 1500, 7458.256986, 6.238987489, 8.846663678), (12.0, 1700, 9900.473318, 12.72064892, 22.36867372), (12.0, 2000, 12999.94581, 23.68096723, 55.51064508), (24.0, 1000, 6350.833407, -0.8870420787, 0.05), (24.0, 1150, 6350.833407, -0.8870420787, 0.05), (24.0, 1500, 7873.447018, 1.64062611, 4.966383013), (24.0, 1700, 10220.92073, 7.442728178, 18.52110611), (24.0, 2000, 13253.29513, 17.89888073, 51.81211494), (30.0, 1000, 7996.663942, -1.291350742, 0.05), (30.0, 1150, 7996.663942, -1.291350742, 0.05), (30.0, 1500, 8278.968127, -0.8067865598, 1.176466105), (30.0, 1700, 10546.50936, 4.432222227, 14.61180869), (30.0, 2000, 13517.04148, 14.42846905, 47.96180325)],  # noqa: E501
    "p2": [(0.0, 1000, 0.0, 0.0, 0.1), (0.0, 1150, 1608.402557, 0.4108869943, 0.3095098424), (0.0, 1500, 5005.842947, 3.980038978, 4.451788646), (0.0, 1700, 6641.09193, 7.005060161, 10.52752618), (0.0, 2000, 8621.014079, 11.80455429, 24.822094), (12.0, 1000, 0.0, 0.0, 0.1), (12.0, 1150, 1680.706422, -0.1086492038, 0.144714707), (12.0, 1500, 5136.74748, 1.938696645, 3.591140829), (12.0, 1700, 6744.441039, 4.808804791, 9.694545457), (12.0, 2000, 8707.173796, 9.507767188, 24.03739712), (24.0, 1000, 0.0, 0.0, 0.1), (24.0, 1150, 1680.706422, -0.1086492038, 0.144714707), (24.0, 1500, 5857.849333, -1.31983373, -0.9416401824), (24.0, 1700, 7386.242755, 0.7304739612, 4.521704907), (24.0, 2000, 9261.231484, 4.91438045, 18.99133439), (30.0, 1000, 0.0, 0.0, 0.1), (30.0, 1150, 1680.706422, -0.1086492038, 0.144714707), (30.0, 1500, 5857.849333, -1.31983373, -0.9416401824), (30.0, 1700, 7972.330139, -1.358927469, -0.1570906141), (30.0, 2000, 9790.373678, 2.48593297, 14.17218872)],  # noqa: E501
}
# (airspeed, pulse, rpm, thrust, bus current) of the old hw_sim.steady_points truth, seed 0
STEADY = [(0.0, 1000, 0.0, -0.0, 0.05), (0.0, 1100, 1600.003544, 0.3865564848, 0.2140584312), (0.0, 1500, 7417.34912, 8.307464916, 9.228980185), (0.0, 1900, 12064.56219, 21.97830556, 42.53970676), (10.0, 1000, 0.0, -0.0, 0.05), (10.0, 1100, 1651.601695, -0.09974512005, 0.1081074022), (10.0, 1500, 7453.268322, 6.708142496, 8.893286712), (10.0, 1900, 12086.97716, 20.28021407, 42.22790664), (20.0, 1000, 0.0, -0.0, 0.05), (20.0, 1100, 5240.309142, -0.6514598668, 0.05), (20.0, 1500, 7694.77272, 3.197128676, 6.636236264), (20.0, 1900, 12241.24686, 16.13371194, 40.08196028), (25.0, 1000, 0.0, -0.0, 0.05), (25.0, 1100, 6622.229076, -0.9252485817, 0.05), (25.0, 1500, 7940.668524, 1.213385997, 4.33814464), (25.0, 1900, 12404.35067, 13.55138416, 37.81312818)]  # noqa: E501
#: Where the old Brent bracket returned the stopped rotor although the propeller windmills
#: (duty 0, V >= 13 m/s): the one intended change, to the highest stable root.
CHANGED = {(20.0, 1000), (25.0, 1000)}
# (pulse, airspeed, rpm, thrust, bus current, rpm sigma) of the old operating_point at
# rho 1.16, V_s 16.8 V, R_s 0.03 ohm on the seed-0 model of the 6 x 8 bench grid; None: NaN
OPERATING = [(1200, 0.0, None, None, None, None), (1200, 16.0, None, None, None, None), (1400, 0.0, 6055.337838, 5.516052049, 5.034150437, 0.5685122555), (1400, 8.0, 6078.467232, 4.48357752, 4.860600369, 0.5664518674), (1400, 16.0, 6236.288713, 2.170654712, 3.676396067, 0.582773659), (1600, 4.0, 8630.627722, 10.90870099, 14.70630178, 0.5670395839), (1600, 12.0, 8684.372998, 8.944791482, 14.16258756, 0.5661629002), (1800, 0.0, 10852.31908, 17.71214078, 30.61424931, 0.6590513514), (1800, 16.0, 10959.83335, 13.8387954, 29.34394448, 0.6539424324), (1950, 8.0, 12291.65372, 21.56720019, 46.14405856, 0.7387506638), (1950, 16.0, 12377.36796, 18.73097269, 45.06674052, 0.7586658312)]  # noqa: E501


@pytest.mark.parametrize("name", sorted(PLANS))
def test_plan_preview_equals_the_old_solver(name: str) -> None:
    for v, pulse, rpm, thrust, current in PREVIEW[name]:
        op = predict_point(PLANS[name], v, pulse)
        assert op is not None
        assert op.rpm == pytest.approx(rpm, rel=RTOL, abs=ATOL), (v, pulse)
        assert op.thrust_n == pytest.approx(thrust, rel=RTOL, abs=ATOL), (v, pulse)
        assert op.current_a == pytest.approx(current, rel=RTOL, abs=ATOL), (v, pulse)


def test_simulator_steady_points_equal_the_old_solver_but_where_the_rotor_windmills() -> None:
    _, t = steady_points([0.0, 10.0, 20.0, 25.0], [1000, 1100, 1500, 1900], seed=0)
    assert len(t) == len(STEADY)
    plan = Plan("s", "sim", D, motor={"kv_rpm_per_v": 1000.0, "r_ohm": 0.05, "i0_a": 0.8},
                supply={"voltage_v": 16.8, "internal_resistance_ohm": 0.02},
                tunnel={"rho_kg_m3": float(t.rho_kg_m3.iloc[0])})
    for (v, pulse, rpm, thrust, current), row in zip(STEADY, t.itertuples(), strict=True):
        assert (row.airspeed_m_s, row.pwm_us) == (v, pulse)
        if (v, pulse) in CHANGED:  # was stopped; now the windmilling root of the preview
            assert rpm == 0.0 and row.rpm > 3000.0 and row.thrust_n < -0.3
            assert row.rpm == pytest.approx(predict_point(plan, v, pulse).rpm, rel=RTOL)
            continue
        assert row.rpm == pytest.approx(rpm, rel=RTOL, abs=ATOL), (v, pulse)
        assert row.thrust_n == pytest.approx(thrust, rel=RTOL, abs=ATOL), (v, pulse)
        assert row.current_a == pytest.approx(current, rel=RTOL, abs=ATOL), (v, pulse)


def test_operating_point_equals_the_old_solver() -> None:
    p, _ = steady_points([0.0, 3.0, 6.0, 9.0, 12.0, 15.0],
                         [1250, 1350, 1450, 1550, 1650, 1750, 1850, 1950], seed=0)
    tab = coefficients(p.airspeed_m_s, p.rho_kg_m3, p.rpm, p.thrust_n, p.torque_nm, D,
                       p.voltage_v, p.current_a)
    motor = fit_motor(p.voltage_v, p.current_a, p.rpm, p.torque_nm, p.pwm_us)
    model = fit_propulsion(tab, D, tab.rpm, motor_fit=motor)
    pulse, v = (np.array([r[i] for r in OPERATING]) for i in (0, 1))
    op = operating_point(model, pulse, v, 1.16, 16.8, 0.03)
    ok = np.array([r[2] is not None for r in OPERATING])
    assert np.array_equal(op.in_range, ok)
    ref = np.array([r[2:] for r in OPERATING if r[2] is not None], dtype=float)
    # the fit of seed-0 points is itself reproduced to ~1e-11 (the steady points are)
    np.testing.assert_allclose(op.rpm[ok], ref[:, 0], rtol=RTOL)
    np.testing.assert_allclose(op.thrust_n[ok], ref[:, 1], rtol=RTOL)
    np.testing.assert_allclose(op.bus_current_a[ok], ref[:, 2], rtol=RTOL)
    np.testing.assert_allclose(op.rpm_std[ok], ref[:, 3], rtol=1e-5)


def test_the_highest_stable_root_of_a_windmilling_rotor() -> None:
    """Duty 0.05 at 24 m/s: f falls through 0 at the motor's low speed and again at the
    windmilling speed; the solver takes the upper one, where f falls (stable)."""
    prop, esc, sup = Propeller(D), Esc(), Supply()
    f = drivetrain_balance(0.05, 24.0, 1.2, DEFAULT_MOTOR, esc, sup, prop)
    w = np.linspace(1.0, 2000.0, 20001)
    fv = f(w)
    falls = np.nonzero((fv[:-1] > 0) & (fv[1:] <= 0))[0]
    assert falls.size == 2  # two stable roots
    eq = rotor_equilibrium(0.05, 24.0, 1.2, DEFAULT_MOTOR, esc, sup, prop)
    assert eq.found and eq.omega_rad_s == pytest.approx(w[falls[-1]], abs=0.2)
    assert abs(float(f(eq.omega_rad_s))) < 1e-12
    assert eq.thrust_n < 0 and eq.propeller_torque_nm < 0  # windmilling


def test_solve_balance_vectorised_and_without_a_root() -> None:
    """f = c - w (root c where c > 0): elementwise roots, NaN and found False for c <= 0;
    the row-by-row path (long inputs) gives the same as the whole grid."""
    c = np.array([-1.0, 0.0, 0.3, 7.0, 123.456])
    res = solve_balance(lambda w: c - w, np.full(5, 1e-3), np.full(5, 200.0))
    assert np.array_equal(res.found, c > 1e-3)
    np.testing.assert_allclose(res.omega_rad_s[res.found], c[c > 1e-3], rtol=1e-14)
    assert np.isnan(res.omega_rad_s[~res.found]).all()
    big = np.linspace(1.0, 150.0, 3000)
    long = solve_balance(lambda w: np.sin(w / 10.0) * big, np.full(3000, 1.0),
                         np.full(3000, 100.0), samples=200)  # 200 x 3000: row by row
    assert long.omega_rad_s.shape == (3000,) and long.found.all()
    assert long.omega_rad_s == pytest.approx(np.full(3000, 10 * math.pi * 3), rel=1e-12)
    with pytest.raises(ValueError, match="samples"):
        solve_balance(lambda w: -w, 0.0, 1.0, samples=1)

