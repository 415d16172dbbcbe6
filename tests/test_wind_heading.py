"""The wind filter on logs it was not tuned for: an AHRS heading offset, a pitot gain far from
1, a straight-and-level log (the pitot gain and the offset not observable), the innovation
diagnostics, the hold-out check, and the compiled and numpy engines with the new state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimation import wind
from estimation.wind.holdout import holdout
from estimation.wind.observability import assess
from hw_sim.flight import Phase, Plan, SensorConfig, SimConfig, ThermalSpec, WindSpec, simulate

HEADING_RAD = math.radians(5.0)
PITOT = 0.8
SENSORS = SensorConfig(heading_offset_rad=HEADING_RAD, pitot_scale=PITOT)
OPTS = {"gps_latency_s": SENSORS.gps_latency_s, "aoa_offset_rad": SENSORS.aoa_offset_rad}
LIGHT_W20 = 7.7
SLOW_FIXTURE_S = 600


def _circles(w20: float, seconds: float = 145.0) -> Plan:
    return Plan(
        name="thermal circles", start_altitude_agl_m=150.0, start_airspeed_m_s=12.0,
        wind=WindSpec(north_m_s=-2.0, east_m_s=3.0, turbulence_w20_m_s=w20),
        phases=(Phase("cruise", 5.0, airspeed_m_s=12.0, heading_deg=0.0),
                Phase("circle", seconds, airspeed_m_s=12.0, bank_deg=30.0, throttle=0.5,
                      thermal=ThermalSpec(updraft_m_s=2.0, radius_m=60.0))))


@pytest.fixture(scope="module")
def offset_flight():
    """Light turbulence, the AHRS heading 5 deg high, the pitot reading 0.8 x true."""
    return simulate(_circles(LIGHT_W20), SimConfig(sensors=SENSORS), seed=1)


@pytest.fixture(scope="module")
def straight_flight():
    plan = Plan(name="straight and level", start_altitude_agl_m=150.0,
                start_airspeed_m_s=12.0,
                wind=WindSpec(north_m_s=-2.0, east_m_s=3.0, turbulence_w20_m_s=LIGHT_W20),
                phases=(Phase("cruise", 90.0, airspeed_m_s=12.0, heading_deg=30.0),))
    return simulate(plan, SimConfig(sensors=SENSORS), seed=2)


def _median_error(est, run, t0=30.0):
    truth = run.truth[["wind_n", "wind_e"]].to_numpy()
    m = est.t > t0
    e = est.wind[m, :2] - truth[m]
    return float(np.median(np.hypot(e[:, 0], e[:, 1])))


@pytest.mark.timeout(SLOW_FIXTURE_S)
def test_heading_offset_and_pitot_gain_found_on_circles(offset_flight):
    """Measured (seed 1): heading 5.09 +- 0.22 deg, scale within 0.8 %, median horizontal
    error 0.17 m/s; without the heading state 0.98 m/s (5 deg of 12 m/s is 1.05 m/s)."""
    est = wind.estimate(offset_flight.log, smooth=True, aoa=True, **OPTS)
    s = est.summary()
    assert s["estimated"] == {"airspeed_scale": True, "heading_offset": True}
    # no observability warning; the one warning is the turbulence floor (1.2 % of scale,
    # 2.7 times the reported sigma: estimation.wind.floor)
    assert len(s["warnings"]) == 1 and "turbulence on these circles" in s["warnings"][0]
    assert abs(s["heading_offset_deg"] - 5.0) < 1.0, s["heading_offset_deg"]
    assert 0.05 < s["heading_offset_std_deg"] < 1.0
    assert abs(s["airspeed_scale"] * PITOT - 1.0) < 0.02, s["airspeed_scale"]
    assert _median_error(est, offset_flight) < 0.3
    blind = wind.estimate(offset_flight.log, smooth=True, aoa=True, estimate_heading=False,
                          **OPTS)
    assert blind.heading_offset is not None and np.all(blind.heading_offset[est.airborne] == 0)
    assert _median_error(blind, offset_flight) > 0.6  # the offset is what the state removes


def test_straight_and_level_gives_warnings_not_a_confident_gain(straight_flight):
    est = wind.estimate(straight_flight.log, smooth=True, aoa=True, **OPTS)
    s = est.summary()
    assert s["estimated"] == {"airspeed_scale": False, "heading_offset": False}
    assert len(s["warnings"]) == 2
    assert "pitot gain not observable" in s["warnings"][0]
    assert "heading offset not observable" in s["warnings"][1]
    air = est.airborne
    assert np.all(est.airspeed_scale[air] == 1.0)  # held at the prior, not fitted
    obs = s["observability"]
    assert obs["scale_crb_std"] > 0.03 and obs["heading_crb_std_deg"] > 1.5
    assert all(w["heading_diversity"] < 0.05 for w in obs["windows"])
    # a user who insists gets the estimate (and the warning stays in the observability)
    forced = wind.estimate(straight_flight.log, aoa=True, estimate_scale=True, **OPTS)
    assert forced.options.estimate_scale and not forced.options.estimate_heading


def _circle_arrays(n_rows: int, seconds_per_turn: float, dt: float = 0.1):
    t = np.arange(n_rows) * dt
    yaw = np.angle(np.exp(1j * 2 * np.pi * t / seconds_per_turn)) \
        if seconds_per_turn else np.zeros(n_rows)
    return t, yaw, np.zeros(n_rows), np.full(n_rows, 12.0), np.ones(n_rows, bool), \
        np.ones(n_rows, bool)


def test_observability_bounds_match_the_closed_form_on_a_circle():
    """A circle covered uniformly in each 30 s window: the wind's information vanishes from
    the scale's and the heading's, so sigma_s = sigma / (p sqrt(N)) and sigma_dpsi =
    sigma / (s0 p sqrt(N)) with N the fixes taken (one per 2 s)."""
    t, yaw, pitch, pitot, fix, air = _circle_arrays(3000, 30.0)  # 300 s, 10 windows
    obs = assess(t, yaw, pitch, pitot, fix, air, scale=1.25)
    n_total = sum(w.fixes for w in obs.windows)
    assert n_total == 150 and len(obs.windows) == 10
    assert obs.scale_std == pytest.approx(0.5 / (12.0 * math.sqrt(n_total)), rel=0.03)
    assert obs.heading_std_rad == pytest.approx(0.5 / (1.25 * 12.0 * math.sqrt(n_total)),
                                                rel=0.03)
    assert all(w.heading_diversity > 0.95 for w in obs.windows)
    straight = assess(*_circle_arrays(3000, 0.0))
    assert math.isinf(straight.scale_std) and not straight.scale_observable
    assert len(straight.warnings) == 2


def test_innovation_diagnostics_see_a_bad_gps(offset_flight):
    """A GPS whose velocity noise is 0.5 m/s instead of 0.05 raises its NIS several-fold
    and the fraction above its band; the clean GPS's standardised innovations pass the
    Ljung-Box test, a GPS error correlated over a few fixes fails it."""
    clean = wind.estimate(offset_flight.log, aoa=True, **OPTS).summary()["innovations"]
    log = offset_flight.log.copy()
    rng = np.random.default_rng(0)
    fix = np.isfinite(log["vn"].to_numpy())
    log.loc[fix, "vn"] += rng.normal(0.0, 0.5, fix.sum())
    noisy = wind.estimate(log, aoa=True, **OPTS).summary()["innovations"]
    assert noisy["gps"]["mean_nis"] > 3.0 * clean["gps"]["mean_nis"]
    assert noisy["gps"]["above_band"] > clean["gps"]["above_band"] + 0.1
    assert clean["gps"]["ljung_box_p"] > 0.01
    assert clean["gps"]["innovation_rms"] < 0.9  # the data-sheet noises are conservative
    # an AR(1) error with a 2 s correlation time (0.9 per fix at 5 Hz), too fast for the wind
    # walk to follow and too slow to be white: the standardised innovations come in runs
    wavy = offset_flight.log.copy()
    e = np.zeros(fix.sum())
    w = rng.normal(0.0, 0.3 * math.sqrt(1 - 0.9**2), e.size)
    for i in range(1, e.size):
        e[i] = 0.9 * e[i - 1] + w[i]
    wavy.loc[fix, "ve"] += e
    corr = wind.estimate(wavy, aoa=True, **OPTS).summary()["innovations"]
    assert corr["gps"]["ljung_box_p"] < 1e-3
    # measured: lag-1 0.17 against 0.005 clean (the filter takes part of the error up)
    assert corr["gps"]["autocorrelation_lag1"][1] > clean["gps"]["autocorrelation_lag1"][1] \
        + 0.1
    # a biased GPS east velocity (0.5 m/s) shows in the innovations' mean until the wind
    # absorbs it: the mean stays near zero, which is why a bias is no test of the wind
    assert abs(clean["gps"]["innovation_mean"][1]) < 0.3
    assert set(clean) == {"gps", "airspeed", "aoa", "sideslip"}


def test_holdout_prefers_the_calibration_of_the_other_half(offset_flight):
    """Calibration from one half, scored on the other half's turns against the airspeed-free
    reference: close to in sample, far better than none (the pitot reads 0.8 x true)."""
    h = holdout(offset_flight.log, aoa=True, **OPTS)
    for half in h.halves:
        assert half.turns >= 3
        assert abs(half.airspeed_scale * PITOT - 1.0) < 0.03
        assert abs(half.heading_offset_deg - 5.0) < 1.0
        assert half.held_out.airspeed_rms_m_s < 0.8
        assert half.held_out.airspeed_rms_m_s < 0.4 * half.uncalibrated.airspeed_rms_m_s
        assert half.held_out.heading_rms_deg < half.uncalibrated.heading_rms_deg - 2.0
    d = h.to_dict()
    assert d["halves"][0]["fit"] == "first" and d["halves"][1]["score"] == "first"


def test_holdout_needs_enough_flight(offset_flight):
    with pytest.raises(ValueError, match="hold-out: needs at least 40 s"):
        holdout(offset_flight.log.iloc[:4000], aoa=True, **OPTS)


def test_engines_agree_with_the_heading_state_and_the_walk_adaptation(offset_flight):
    log = offset_flight.log.iloc[:3000]  # 30 s
    kw = dict(aoa=True, smooth=True, estimate_heading=True, estimate_scale=True,
              adapt_wind_walk=True, **OPTS)
    a = wind.estimate(log, engine="numba", **kw)
    b = wind.estimate(log, engine="numpy", **kw)
    assert a.filtered.x.shape[1] == 8
    np.testing.assert_allclose(a.filtered.x, b.filtered.x, atol=1e-9)
    np.testing.assert_allclose(a.wind, b.wind, atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(a.wind_walk, b.wind_walk, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(a.filtered.innovations, b.filtered.innovations, atol=1e-7,
                               equal_nan=True)
    assert np.isfinite(a.filtered.innovations[:, 0]).sum() >= 140  # a GPS fix every 0.2 s
    air = a.airborne & (a.t > 10.0)
    assert not np.allclose(a.wind_walk[air, 0], 0.3)  # the walk was adapted


@pytest.mark.parametrize("key, value, match", [
    ("estimate_heading", "yes", "estimate_heading must be true, false or None"),
    ("heading_offset_rad", float("nan"), "heading_offset_rad must be a finite number"),
    ("heading_walk_rad_sqrt_s", 0.0, "heading_walk_rad_sqrt_s must be a finite number > 0"),
    ("wind_walk_min_m_s_sqrt_s", 5.0, "must not exceed"),
])
def test_bad_heading_and_walk_options(offset_flight, key, value, match):
    with pytest.raises(ValueError, match=match):
        wind.estimate(offset_flight.log.iloc[:500], **{key: value})


def test_simulator_heading_offset_is_what_the_log_shows(offset_flight):
    truth_yaw = offset_flight.truth["yaw"].to_numpy()
    logged = offset_flight.log["yaw"].to_numpy()
    d = np.angle(np.exp(1j * (logged - truth_yaw)))
    assert np.mean(d) == pytest.approx(HEADING_RAD, abs=2e-4)  # noise 0.002 rad per row
    with pytest.raises(ValueError, match="heading_offset_rad"):
        SensorConfig(heading_offset_rad=4.0)


def test_walk_adaptation_whitens_the_gps_innovations(offset_flight):
    """Mehra's criterion: in calm air the default walk (0.3) over-corrects (GPS innovations
    negatively correlated, lag 1 about -0.3); adapted, the walk falls and the correlation
    moves towards zero. In light turbulence the default is about right and stays so."""
    calm = simulate(_circles(0.0, seconds=115.0), SimConfig(sensors=SENSORS), seed=3)
    fixed = wind.estimate(calm.log, aoa=True, **OPTS)
    adapted = wind.estimate(calm.log, aoa=True, adapt_wind_walk=True, **OPTS)
    rho_fixed = np.mean(fixed.summary()["innovations"]["gps"]["autocorrelation_lag1"][:2])
    rho_adapted = np.mean(adapted.summary()["innovations"]["gps"]["autocorrelation_lag1"][:2])
    assert rho_fixed < -0.15 and rho_adapted > rho_fixed + 0.05
    assert adapted.wind_walk[-1, 0] < 0.15
    light = wind.estimate(offset_flight.log, aoa=True, adapt_wind_walk=True, **OPTS)
    assert 0.15 < light.wind_walk[-1, 0] < 0.5


def test_a_known_heading_offset_is_applied_when_held(offset_flight):
    """``heading_offset_rad`` with ``estimate_heading=False``: the yaw is corrected before the
    model, so the known 5 deg removes the error the estimated state removes."""
    held = wind.estimate(offset_flight.log, smooth=True, aoa=True, estimate_heading=False,
                         heading_offset_rad=HEADING_RAD, **OPTS)
    assert held.summary()["heading_offset_deg"] == pytest.approx(5.0)
    assert held.filtered.x.shape[1] == 7  # no heading state
    assert _median_error(held, offset_flight) < 0.3
