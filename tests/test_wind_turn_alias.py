"""The gusts' first harmonic along a circle, which circling flight cannot tell from a pitot-gain
and a heading error (:mod:`hw_sim.flight.turn_alias`): the closed form against the frozen
field it describes, the fit against a planted calibration error, and the wind filter's scale
error in moderate turbulence against the oracle's part."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimation import wind
from hw_sim.flight import Phase, Plan, SensorConfig, SimConfig, ThermalSpec, WindSpec, simulate
from hw_sim.flight.turbulence import frozen_turbulence
from hw_sim.flight.turn_alias import calibration_alias, one_circle_alias_std
from hw_sim.flight.wind import dryden_scales

RADIUS_M, SPEED_M_S = 25.0, 12.0


def _circle(n: int = 360) -> tuple[np.ndarray, np.ndarray]:
    """Air-mass positions (n, 3) on a horizontal circle and the air velocity (n, 2) along it."""
    th = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    x = np.column_stack([RADIUS_M * np.cos(th), RADIUS_M * np.sin(th), np.zeros(n)])
    return x, SPEED_M_S * np.column_stack([-np.sin(th), np.cos(th)])


def test_the_one_circle_spread_is_that_of_the_frozen_field() -> None:
    """300 fields of the simulator's frozen turbulence (moderate, W20 15.4 m/s at 200 m), each
    fitted on one circle: the spread of ``ds`` and ``dpsi`` equals the closed form within
    15 % (the standard error of a standard deviation from 300 draws is 4 %; measured with 600
    fields: 2.60 % and 2.56 % against 2.63 %)."""
    rng = np.random.default_rng(5)
    x, a = _circle()
    fits = np.array([calibration_alias(frozen_turbulence(200.0, 15.4, 1.0, 0.0, rng)
                                       .at_many(x)[:, :2], a) for _ in range(300)])
    sc = dryden_scales(200.0, 15.4)
    expected = one_circle_alias_std(sc.sigma_u_m_s, sc.length_u_m, RADIUS_M, SPEED_M_S)
    assert 0.02 < expected < 0.03
    assert fits[:, 0].std() == pytest.approx(expected, rel=0.15)
    assert fits[:, 1].std() == pytest.approx(expected, rel=0.15)
    # the small-radius form 4 sigma^2 R / (3 pi L), within 10 % at R / L = 0.09
    approx = math.sqrt(4 * sc.sigma_u_m_s ** 2 * RADIUS_M / (3 * math.pi * sc.length_u_m))
    assert approx / SPEED_M_S == pytest.approx(expected, rel=0.1)


def test_the_fit_finds_a_planted_scale_and_heading_error() -> None:
    """A wind ``W0 + 0.03 a + 0.02 (k x a)`` plus white noise: both found within 1e-3, with
    the signs of the module docstring (``k x a`` is ``a`` turned from north to east)."""
    rng = np.random.default_rng(1)
    _, a = _circle(500)
    k_x_a = np.column_stack([-a[:, 1], a[:, 0]])
    w = np.array([-2.0, 3.0]) + 0.03 * a + 0.02 * k_x_a + 0.05 * rng.standard_normal(a.shape)
    ds, dpsi = calibration_alias(w, a)
    assert ds == pytest.approx(0.03, abs=1e-3) and dpsi == pytest.approx(0.02, abs=1e-3)
    assert calibration_alias(np.tile([-2.0, 3.0], (500, 1)), a) == pytest.approx((0, 0),
                                                                                abs=1e-12)


def test_the_filters_scale_error_in_moderate_turbulence_is_the_gusts_harmonic() -> None:
    """Six circling flights in moderate turbulence (the flights of
    ``benchmarks/wind_accuracy.py``): the filter's final airspeed-scale error follows the
    oracle's ``ds`` from the true wind, correlation above 0.8 (measured 0.93; 0.95 on 9 seeds
    in the benchmark). (Its RMS, 3.9 %, is nine times the sigma it reports, 0.43 %: the
    benchmark's figure, not asserted here.)"""
    sensors = SensorConfig()
    plan = Plan(name="thermal circles", start_altitude_agl_m=150.0, start_airspeed_m_s=12.0,
                wind=WindSpec(north_m_s=-2.0, east_m_s=3.0, turbulence_w20_m_s=15.4),
                phases=(Phase("cruise", 5.0, airspeed_m_s=12.0, heading_deg=0.0),
                        Phase("circle", 145.0, airspeed_m_s=12.0, bank_deg=30.0,
                              throttle=0.5, thermal=ThermalSpec(updraft_m_s=2.0,
                                                                radius_m=60.0))))
    err, ds = [], []
    for seed in range(1, 7):
        run = simulate(plan, SimConfig(sensors=sensors), seed=seed)
        m = np.arange(len(run.truth)) * 0.01 > 30.0
        w = run.truth[["wind_n", "wind_e"]].to_numpy()[m]
        ds.append(calibration_alias(w, run.truth[["vn", "ve"]].to_numpy()[m] - w)[0])
        est = wind.estimate(run.log, smooth=True, aoa=True, gps_latency_s=sensors.gps_latency_s,
                            aoa_offset_rad=sensors.aoa_offset_rad)
        err.append(est.airspeed_scale[-1] * sensors.pitot_scale - 1.0)
    assert np.corrcoef(err, ds)[0, 1] > 0.8


@pytest.mark.parametrize("args, match", [
    ((np.zeros((10, 2)), np.zeros((9, 2))), "both be"),
    ((np.zeros((3, 2)), np.zeros((3, 2))), "N >= 4"),
    ((np.zeros((10, 3)), np.zeros((10, 3))), "both be"),
])
def test_bad_fit_inputs(args: tuple[np.ndarray, np.ndarray], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        calibration_alias(*args)


@pytest.mark.parametrize("args", [(-1.0, 300.0, 25.0, 12.0), (math.nan, 300.0, 25.0, 12.0),
                                  (1.0, 0.0, 25.0, 12.0),
                                  (1.0, 300.0, 0.0, 12.0), (1.0, 300.0, 25.0, math.nan)])
def test_bad_circle_inputs(args: tuple[float, float, float, float]) -> None:
    with pytest.raises(ValueError, match="must be"):
        one_circle_alias_std(*args)
    assert one_circle_alias_std(0.0, 300.0, 25.0, 12.0) == 0.0
