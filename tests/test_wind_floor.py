"""The turbulence floor of a calibration learned on circles (:mod:`estimation.wind.floor`):
the structure-function fit against a known random walk, the gust rate and the turn radius
against the simulator's, the floor in the bounds, the warning, and the noises measured from
the log."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimation import wind
from estimation.wind.floor import structure_fit, turn_radius
from hw_sim.flight import Phase, Plan, SensorConfig, SimConfig, ThermalSpec, WindSpec, simulate
from hw_sim.flight.wind import dryden_scales

SENSORS = SensorConfig()
OPTS = {"smooth": True, "aoa": True, "gps_latency_s": SENSORS.gps_latency_s,
        "aoa_offset_rad": SENSORS.aoa_offset_rad}


def _circles(w20: float) -> Plan:
    return Plan(
        name="thermal circles", start_altitude_agl_m=150.0, start_airspeed_m_s=12.0,
        wind=WindSpec(north_m_s=-2.0, east_m_s=3.0, turbulence_w20_m_s=w20),
        phases=(Phase("cruise", 5.0, airspeed_m_s=12.0, heading_deg=0.0),
                Phase("circle", 145.0, airspeed_m_s=12.0, bank_deg=30.0, throttle=0.5,
                      thermal=ThermalSpec(updraft_m_s=2.0, radius_m=60.0))))


@pytest.fixture(scope="module")
def flights():
    """Calm, light and moderate turbulence (seed 2: the moderate flight whose gusts' circle
    harmonic is a +4.6 % scale error, ``benchmarks/wind_turn_alias.py``)."""
    return {w20: simulate(_circles(w20), SimConfig(sensors=SENSORS), seed=2)
            for w20 in (0.0, 7.7, 15.4)}


def _true_rate(run, w20: float) -> float:
    sc = dryden_scales(float(run.truth["alt_m"].to_numpy()[3000:].mean()), w20)
    return sc.sigma_u_m_s ** 2 / sc.length_u_m


def test_the_fit_finds_a_known_walk_and_white_noise() -> None:
    """A random-walk wind of 0.3 m/s/sqrt(s) along and down, white noise of 0.2 m/s, fixes at
    5 Hz on a straight path at 12 m/s: ``g = q^2 / (2 V)`` = 0.00375 and ``c0 = 2 sigma^2`` =
    0.08, found within 15 % and 12 % (10,000 fixes; over 20 seeds of 3000 fixes the spread
    was 7-9 % and 5-6 %, so about 4 % and 3 % here)."""
    rng = np.random.default_rng(3)
    n, dt, v, q, s = 10_000, 0.2, 12.0, 0.3, 0.2
    t = np.arange(n) * dt
    air = np.tile([v, 0.0, 0.0], (n, 1))
    w = np.cumsum(q * math.sqrt(dt) * rng.standard_normal((n, 3)), axis=0)
    w += s * rng.standard_normal((n, 3))
    g, c0, gd, c0d = structure_fit(t, w, air)
    assert g == pytest.approx(q * q / (2 * v), rel=0.15)
    assert gd == pytest.approx(q * q / (2 * v), rel=0.15)
    assert c0 == pytest.approx(2 * s * s, rel=0.12)
    assert c0d == pytest.approx(2 * s * s, rel=0.12)
    # too short a record: no figure rather than a wrong one
    assert all(math.isnan(x) for x in structure_fit(t[:5], w[:5], air[:5]))


def test_the_radius_is_that_of_the_flown_circle(flights) -> None:
    """30 deg of bank at 12 m/s: ``V^2 / (g tan 30)`` = 25.4 m within 15 % (the thermal's
    climb and the wind change the turn rate; measured 25.4-26 m)."""
    run = flights[0.0]
    truth = run.truth
    t = np.arange(len(truth)) * 0.01
    r, frac = turn_radius(t, truth["yaw"].to_numpy(), truth["airspeed_m_s"].to_numpy(),
                          np.ones(len(truth), dtype=bool))
    assert r == pytest.approx(12.0 ** 2 / (9.80665 * math.tan(math.radians(30))), rel=0.15)
    assert frac > 0.9
    straight = np.zeros(len(truth))
    assert turn_radius(t, straight, truth["airspeed_m_s"].to_numpy(),
                       np.ones(len(truth), dtype=bool))[0] == math.inf


def test_the_gust_rate_is_the_simulators(flights) -> None:
    """The rate measured from the log's wind triangle against ``sigma_u^2 / L_u`` of the
    simulator's MIL-F-8785C field at the flight's mean height: zero in calm air (below 2e-4;
    measured 0), within a factor 1.6 in light and 2.5 in moderate turbulence (measured on 4
    seeds: 1.05-1.42 and 1.09-2.46: the fit also takes the aircraft's response and the
    field's curvature)."""
    rates = {w20: wind.estimate(run.log, **OPTS).turbulence_floor.gust_rate_m_s2
             for w20, run in flights.items()}
    assert rates[0.0] < 2e-4
    for w20, limit in ((7.7, 1.6), (15.4, 2.5)):
        ratio = rates[w20] / _true_rate(flights[w20], w20)
        assert 1 / limit < ratio < limit, (w20, ratio)


def test_the_floor_widens_the_bounds_by_what_the_gusts_hold(flights) -> None:
    """Moderate turbulence, seed 2: without the floor the smoothed wind's horizontal error is
    many times its sigma and a warning names the floor; with it, the scale's and the heading
    offset's sigmas include ``sigma_h / V`` and the scale error is within 3 of its sigma."""
    run = flights[15.4]
    plain = wind.estimate(run.log, **OPTS)
    floored = wind.estimate(run.log, turbulence_floor=True, **OPTS)
    fl = floored.turbulence_floor
    assert 0.2 < fl.wind_std_m_s < 0.6
    err = plain.airspeed_scale[-1] * SENSORS.pitot_scale - 1.0
    assert abs(err) > 5 * plain.airspeed_scale_std[-1]
    assert any("turbulence on these circles" in w for w in plain.summary()["warnings"])
    assert not any("turbulence on these" in w for w in floored.summary()["warnings"])
    rel = floored.airspeed_scale_std[-1] / floored.airspeed_scale[-1]
    assert rel == pytest.approx(math.hypot(plain.airspeed_scale_std[-1] /
                                           plain.airspeed_scale[-1], fl.relative), rel=1e-9)
    assert abs(err) < 3 * floored.airspeed_scale_std[-1]
    k = floored.t > 30
    assert np.all(floored.wind_cov[k, 0, 0] + floored.wind_cov[k, 1, 1] >=
                  plain.wind_cov[k, 0, 0] + plain.wind_cov[k, 1, 1] + 1.99 * fl.wind_std_m_s ** 2)
    s = floored.summary()["turbulence_floor"]
    assert s["applied"] and s["scale_floor"] == pytest.approx(fl.relative)


def test_calm_air_has_no_floor_and_its_noise_is_measured(flights) -> None:
    """Calm air: no floor and no warning; with ``noise_from_log`` the wind walk falls to its
    minimum (0.01) and the stated GPS and pitot noises to the simulator's white noise along
    the track (``2 (0.05^2 + 0.15^2)``; within 15 %), and the wind error halves at least
    (measured 0.04 -> 0.01 m/s median)."""
    run = flights[0.0]
    est = wind.estimate(run.log, noise_from_log=True, **OPTS)
    plain = wind.estimate(run.log, **OPTS)
    assert plain.turbulence_floor.wind_std_m_s < 0.03
    assert not any("turbulence on these" in w for w in plain.summary()["warnings"])
    noise = est.summary()["noise"]
    assert noise["from_log"] and noise["wind_walk_h_m_s_sqrt_s"] == pytest.approx(0.01)
    white = 2 * (noise["gps_vel_std_h_m_s"] ** 2 + noise["airspeed_std_m_s"] ** 2)
    assert white == pytest.approx(2 * (0.05 ** 2 + 0.15 ** 2), rel=0.15)
    truth = run.truth[["wind_n", "wind_e"]].to_numpy()
    m = est.t > 30

    def med(e):
        d = e.wind[m, :2] - truth[m]
        return float(np.median(np.hypot(d[:, 0], d[:, 1])))

    assert med(est) < 0.5 * med(plain)
    assert est.filter_passes >= 2


@pytest.mark.parametrize("key", ["turbulence_floor", "noise_from_log"])
def test_bad_floor_options(flights, key: str) -> None:
    with pytest.raises(ValueError, match=f"wind option {key} must be true or false"):
        wind.estimate(flights[0.0].log, **{key: "yes"})
