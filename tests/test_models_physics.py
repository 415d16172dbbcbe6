"""Physics checks of the ``models`` package against published reference values.

Reference data for the propeller fit is the UIUC vol. 1 subset carried in the package
(``benchctl/data/reference/uiuc-vol1``, conftest's ``uiuc_dir``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from models import (
    APCE_10X7,
    APCE_10X7_DIAMETER_M,
    DEFAULT_MOTOR,
    DCMotor,
    Esc,
    Propeller,
    PropellerCoefficients,
    Supply,
    air_density,
    airspeed_from_dynamic_pressure,
    electrical_state,
    isa,
    shaft_acceleration,
)
from models.atmosphere import dynamic_viscosity, pressure_altitude, saturation_vapour_pressure_pa


def sig4(x: float) -> str:
    return f"{x:.4g}"


# U.S. Standard Atmosphere 1976 / ICAO Doc 7488, tabulated by geopotential altitude H:
# H (m): (T K, p Pa, rho kg/m^3)
USSA76 = {
    0.0: (288.15, 101325.0, 1.2250),
    5000.0: (255.65, 54019.9, 0.73612),
    11000.0: (216.65, 22632.1, 0.36392),
}


@pytest.mark.parametrize("h", sorted(USSA76))
def test_isa_matches_us_standard_atmosphere_1976(h: float) -> None:
    t_ref, p_ref, rho_ref = USSA76[h]
    s = isa(h)
    # at least 4 significant figures (the tabulated values carry 5-6)
    assert s.temperature_k == pytest.approx(t_ref, rel=1e-5)
    assert s.pressure_pa == pytest.approx(p_ref, rel=1e-5)
    assert s.density_kg_m3 == pytest.approx(rho_ref, rel=5e-5)


def test_isa_sea_level_sound_speed_viscosity_and_vectorisation() -> None:
    s = isa(np.array([0.0, 11000.0, 20000.0]))
    assert s.temperature_k.shape == (3,)
    # USSA76: a0 = 340.29 m/s, mu0 = 1.7894e-5 Pa s; 20 km: p = 5474.9 Pa, rho = 0.088035
    assert s.speed_of_sound_m_s[0] == pytest.approx(340.294, abs=1e-3)
    assert s.dynamic_viscosity_pa_s[0] == pytest.approx(1.7894e-5, rel=2e-4)
    assert s.pressure_pa[2] == pytest.approx(5474.9, rel=1e-4)
    assert s.density_kg_m3[2] == pytest.approx(0.088035, rel=1e-4)
    assert dynamic_viscosity(273.15) == pytest.approx(1.716e-5)


def test_isa_temperature_offset_keeps_pressure_and_lowers_density() -> None:
    std, hot = isa(1000.0), isa(1000.0, delta_t_k=15.0)
    assert hot.pressure_pa == pytest.approx(std.pressure_pa)
    assert hot.temperature_k == pytest.approx(std.temperature_k + 15.0)
    ratio = std.temperature_k / hot.temperature_k
    assert hot.density_kg_m3 == pytest.approx(std.density_kg_m3 * ratio)


def test_pressure_altitude_inverts_isa() -> None:
    h = np.array([-610.0, 0.0, 1234.5, 11000.0, 15000.0, 20000.0])
    np.testing.assert_allclose(pressure_altitude(isa(h).pressure_pa), h, atol=1e-6)
    assert pressure_altitude(101325.0) == pytest.approx(0.0, abs=1e-9)


def test_humid_air_density_at_30c_saturated() -> None:
    # Dry: p / (R T) = 101325 / (287.05 * 303.15) = 1.1644 kg/m^3.
    # Saturated: e_s(30 C) = 4.2470 kPa (IAPWS-95 steam tables; Buck 1981 gives 4.2435 kPa);
    # virtual-temperature form rho = rho_dry (1 - 0.378 e / p) = 1.1459 kg/m^3.
    t = 303.15
    dry = air_density(101325.0, t)
    wet = air_density(101325.0, t, relative_humidity=1.0)
    assert sig4(dry) == "1.164"
    assert saturation_vapour_pressure_pa(t) == pytest.approx(4247.0, rel=1e-3)
    assert wet == pytest.approx(dry * (1.0 - 0.378 * 4247.0 / 101325.0), abs=3e-4)
    assert sig4(wet) == "1.146"
    assert air_density([101325.0, 101325.0], t, [0.0, 0.5]).shape == (2,)


def test_airspeed_from_dynamic_pressure() -> None:
    v = airspeed_from_dynamic_pressure(np.array([0.5 * 1.225 * 20.0**2, 0.0, -3.0]), 1.225)
    np.testing.assert_allclose(v, [20.0, 0.0, 0.0])


def test_apce_10x7_fit_reproduces_uiuc_5000rpm_data(uiuc_dir: Path) -> None:
    d = uiuc_dir
    files = sorted(d.glob("apce_10x7_pg08*_50*.txt"))
    assert len(files) == 2, f"expected the two ~5000 rpm UIUC runs in {d}, found {files}"
    fwd = np.vstack([np.loadtxt(f, skiprows=1) for f in files])
    static = np.loadtxt(d / "apce_10x7_static_pg0811.txt", skiprows=1)
    s = static[np.argmin(np.abs(static[:, 0] - 5000.0))]
    j = np.r_[0.0, fwd[:, 0]]
    for col, ref, fun in ((1, s[1], APCE_10X7.ct_of), (2, s[2], APCE_10X7.cp_of)):
        y = np.r_[ref, fwd[:, col]]
        rmse = float(np.sqrt(np.mean((fun(j) - y) ** 2)))
        assert rmse < 0.004, (col, rmse)
    assert np.nanmax(APCE_10X7.eta_of(fwd[:, 0])) == pytest.approx(fwd[:, 3].max(), abs=0.03)


def test_apce_10x7_shape_monotone_and_windmilling_at_j_max() -> None:
    j = np.linspace(0.0, APCE_10X7.j_max, 2001)
    ct, cp = APCE_10X7.ct_of(j), APCE_10X7.cp_of(j)
    assert np.all(np.diff(ct) < 0.0)
    assert np.all(np.diff(cp) <= 0.0)
    assert -0.05 < ct[-1] < 0.0 and -0.05 < cp[-1] < 0.0
    assert APCE_10X7.ct_of(5.0) == ct[-1]  # clamped beyond j_max
    assert math.isnan(APCE_10X7.eta_of(APCE_10X7.j_max))
    assert APCE_10X7.eta_of(0.0) == 0.0


def test_propeller_forces_and_advance_ratio() -> None:
    prop = Propeller(APCE_10X7_DIAMETER_M)
    n, d, rho = 5000.0 / 60.0, APCE_10X7_DIAMETER_M, 1.225
    assert prop.thrust_n(rho, n) == pytest.approx(0.112141 * rho * n**2 * d**4)
    assert prop.advance_ratio(10.0, n) == pytest.approx(10.0 / (n * d))
    np.testing.assert_array_equal(prop.advance_ratio(10.0, [0.0, -1.0]), APCE_10X7.j_max)
    q, p = prop.torque_nm(rho, n, 8.0), prop.power_w(rho, n, 8.0)
    assert p == pytest.approx(2.0 * np.pi * n * q)
    assert prop.thrust_n(rho, 0.0, 10.0) == 0.0
    assert prop.torque_nm(rho, 20.0, 15.0) < 0.0  # J = 2.95 > j_max: windmilling


def test_motor_no_load_speed_is_kv_times_v_minus_i0_r() -> None:
    motor, esc, supply, duty = DEFAULT_MOTOR, Esc(), Supply(), 0.7
    omega = brentq(
        lambda w: electrical_state(duty, w, motor, esc, supply).motor_torque_nm,
        1.0,
        3000.0,
        xtol=1e-12,
    )
    # Independent closed form: I_m = I0 at zero torque -> bus current, bus and motor voltages.
    i_bus = duty * motor.i0_a / esc.efficiency + esc.quiescent_current_a
    v_m = duty * (supply.open_circuit_v - supply.internal_resistance_ohm * i_bus)
    kv = motor.kv_rpm_per_v * 2.0 * np.pi / 60.0
    assert omega == pytest.approx(kv * (v_m - motor.i0_a * motor.r_ohm), rel=1e-9)
    assert motor.no_load_speed_rad_s(v_m) == pytest.approx(omega, rel=1e-9)


def test_motor_constants_and_static_friction() -> None:
    m = DCMotor(kv_rpm_per_v=60.0 / (2.0 * np.pi), r_ohm=0.1, i0_a=1.0, inertia_kg_m2=1e-4)
    assert m.kv_rad_s_per_v == pytest.approx(1.0) and m.kt_nm_per_a == pytest.approx(1.0)
    np.testing.assert_allclose(m.shaft_torque_nm([0.5, -0.5, 3.0, -3.0], 0.0), [0, 0, 2, -2])
    np.testing.assert_allclose(m.shaft_torque_nm([0.5, 0.5], [10.0, -10.0]), [-0.5, 1.5])
    assert m.current_a(12.0, 10.0) == pytest.approx(20.0)


@pytest.mark.parametrize(("duty", "omega", "regen"), [(0.8, 900.0, False), (0.3, 1200.0, True)])
def test_electrical_state_satisfies_network_and_power_balance(
    duty: float, omega: float, regen: bool
) -> None:
    motor, esc, supply = DEFAULT_MOTOR, Esc(regenerative=True), Supply()
    s = electrical_state(duty, omega, motor, esc, supply)
    assert (s.motor_current_a < 0.0) == regen
    assert s.bus_voltage_v == pytest.approx(supply.terminal_voltage_v(s.bus_current_a))
    assert s.motor_voltage_v == pytest.approx(duty * s.bus_voltage_v)
    assert s.motor_current_a == pytest.approx(motor.current_a(s.motor_voltage_v, omega))
    p_m = s.motor_voltage_v * s.motor_current_a
    p_conv = s.bus_voltage_v * (s.bus_current_a - esc.quiescent_current_a)
    assert p_conv == pytest.approx(p_m * esc.efficiency if regen else p_m / esc.efficiency)


def test_loaded_steady_state_energy_balance() -> None:
    motor, esc, supply = DEFAULT_MOTOR, Esc(), Supply(open_circuit_v=12.6)
    prop, rho, v, duty = Propeller(APCE_10X7_DIAMETER_M), 1.2, 5.0, 0.9
    args = (v, rho, motor, esc, supply, prop)
    omega = brentq(lambda w: shaft_acceleration(duty, w, *args), 10.0, 2000.0, xtol=1e-10)
    s = electrical_state(duty, omega, motor, esc, supply)
    p_prop = prop.power_w(rho, omega / (2.0 * np.pi), v)
    assert s.motor_torque_nm * omega == pytest.approx(p_prop, rel=1e-8)
    # Voc I_bus = R_s I_bus^2 + V_bus I_q + (I_m^2 R_m + Kt I0 omega + P_prop) / eta
    losses_m = s.motor_current_a**2 * motor.r_ohm + motor.kt_nm_per_a * motor.i0_a * omega
    rhs = (
        supply.internal_resistance_ohm * s.bus_current_a**2
        + s.bus_voltage_v * esc.quiescent_current_a
        + (losses_m + p_prop) / esc.efficiency
    )
    assert supply.open_circuit_v * s.bus_current_a == pytest.approx(rhs, rel=1e-9)
    assert 5000.0 < omega * 60.0 / (2.0 * np.pi) < 12000.0  # plausible 10x7 on 3S


def test_esc_and_supply_basics() -> None:
    esc = Esc()
    np.testing.assert_allclose(
        esc.duty_of_pulse([900.0, 1000.0, 1250.0, 2000.0, 2100.0]), [0.0, 0.0, 0.25, 1.0, 1.0]
    )
    assert esc.slew(0.2, 1.0, 0.01) == pytest.approx(0.24)
    assert esc.slew(0.2, 0.21, 0.01) == pytest.approx(0.21)
    assert esc.slew(0.5, 0.0, 0.05) == pytest.approx(0.3)
    assert esc.bus_current_a(0.5, 10.0) == pytest.approx(5.0 / 0.97 + 0.05)
    assert esc.bus_current_a(0.5, -10.0) == pytest.approx(-5.0 * 0.97 + 0.05)
    assert Supply().terminal_voltage_v(10.0) == pytest.approx(16.6)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: isa(20001.0), "altitude_m"),
        (lambda: isa(-700.0), "altitude_m"),
        (lambda: air_density(-1.0, 288.0), "pressure_pa"),
        (lambda: air_density(101325.0, 0.0), "temperature_k"),
        (lambda: air_density(101325.0, 288.0, 1.5), "relative_humidity"),
        (lambda: pressure_altitude(1000.0), "pressure_pa"),
        (lambda: airspeed_from_dynamic_pressure(10.0, 0.0), "density_kg_m3"),
        (lambda: Propeller(0.0), "diameter_m"),
        (lambda: PropellerCoefficients(ct=(0.1,), cp=(0.05,), j_max=-1.0), "j_max"),
        (lambda: DCMotor(0.0, 0.05, 0.8, 3e-5), "kv_rpm_per_v"),
        (lambda: DCMotor(1000.0, -0.05, 0.8, 3e-5), "r_ohm"),
        (lambda: DCMotor(1000.0, 0.05, -0.1, 3e-5), "i0_a"),
        (lambda: DCMotor(1000.0, 0.05, 0.8, 0.0), "inertia_kg_m2"),
        (lambda: Esc(efficiency=1.2), "efficiency"),
        (lambda: Esc(pulse_min_us=2000.0, pulse_max_us=1000.0), "pulse_max_us"),
        (lambda: Esc().slew(0.0, 1.0, -0.1), "dt_s"),
        (lambda: Supply(open_circuit_v=0.0), "open_circuit_v"),
        (lambda: electrical_state(1.1, 0.0, DEFAULT_MOTOR, Esc(), Supply()), "duty"),
    ],
)
def test_bad_inputs_raise_value_error_naming_parameter(call, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        call()


def test_non_regenerative_esc_blocks_reverse_current() -> None:
    """Diode freewheeling: back-EMF above d V_bus gives zero motor current, not braking."""
    motor, supply = DEFAULT_MOTOR, Supply()
    s = electrical_state(0.3, 1200.0, motor, Esc(regenerative=False), supply)
    assert s.motor_current_a == 0.0
    assert s.bus_current_a == pytest.approx(Esc().quiescent_current_a)
    assert s.motor_torque_nm == pytest.approx(-motor.kt_nm_per_a * motor.i0_a)


def test_scalar_fast_paths_equal_the_array_paths() -> None:
    """The simulator calls the models with Python floats (a fast path); arrays take numpy.
    Both must give the same numbers, edge cases included (omega = 0, I = 0, regenerating,
    J beyond j_max, n = 0)."""
    from dataclasses import replace

    from models.drivetrain import electrical_state
    from models.esc import Esc
    from models.motor import DEFAULT_MOTOR
    from models.propeller import APCE_10X7_DIAMETER_M, Propeller
    from models.supply import Supply

    rng = np.random.default_rng(5)
    prop = Propeller(APCE_10X7_DIAMETER_M)
    cases = [(float(d), float(w)) for d, w in zip(rng.uniform(0, 1, 40),
                                                   rng.uniform(-200, 2000, 40), strict=True)]
    cases += [(0.0, 0.0), (0.5, 0.0), (0.0, 500.0), (0.2, 1600.0), (1.0, 0.0)]
    for esc in (Esc(), replace(Esc(), regenerative=True)):
        for d, w in cases:
            s = electrical_state(d, w, DEFAULT_MOTOR, esc, Supply())
            a = electrical_state(np.array([d]), np.array([w]), DEFAULT_MOTOR, esc, Supply())
            for f in ("bus_voltage_v", "bus_current_a", "motor_voltage_v", "motor_current_a",
                      "motor_torque_nm"):
                assert getattr(s, f) == pytest.approx(float(getattr(a, f)[0]), abs=1e-12), f
    for i, w in [(0.0, 0.0), (0.5, 0.0), (-2.0, 0.0), (3.0, 10.0), (3.0, -10.0)]:
        assert DEFAULT_MOTOR.shaft_torque_nm(i, w) == pytest.approx(
            float(DEFAULT_MOTOR.shaft_torque_nm(np.array([i]), np.array([w]))[0]), abs=1e-15)
    for n, v in [(0.0, 5.0), (100.0, 0.0), (100.0, 20.0), (20.0, 30.0), (150.0, 8.0)]:
        for fn in (prop.thrust_n, prop.torque_nm, prop.power_w):
            assert fn(1.2, n, v) == pytest.approx(float(fn(1.2, np.array([n]),
                                                           np.array([v]))[0]), rel=1e-12)
