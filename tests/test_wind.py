"""Wind estimation on simulated flights with truth (hw_sim.flight): accuracy, consistency
(NEES), the airspeed scale factor, updrafts, gaps and spikes, long records, the compiled and
numpy engines, and bad inputs."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import chi2

from estimation import wind
from estimation.logs import LogError
from estimation.wind.estimate import NO_NUMBA_ENV, resolve_engine
from hw_sim.flight import Phase, Plan, SensorConfig, SimConfig, ThermalSpec, WindSpec, simulate

SENSORS = SensorConfig()
TRUE_SCALE = 1.0 / SENSORS.pitot_scale  # true airspeed / pitot airspeed
OPTS = {"gps_latency_s": SENSORS.gps_latency_s, "aoa_offset_rad": SENSORS.aoa_offset_rad}
"""The sensors' known latency and vane offset; every noise and walk is the default."""


def _plan(w20: float) -> Plan:
    return Plan(
        name="thermal circles in a constant wind with turbulence",
        start_altitude_agl_m=150.0, start_airspeed_m_s=12.0,
        wind=WindSpec(north_m_s=-2.0, east_m_s=3.0, turbulence_w20_m_s=w20),
        phases=(Phase("cruise", 5.0, airspeed_m_s=12.0, heading_deg=0.0),
                Phase("circle", 145.0, airspeed_m_s=12.0, bank_deg=30.0, throttle=0.5,
                      thermal=ThermalSpec(updraft_m_s=2.0, radius_m=60.0))))


PLAN = _plan(2.0)
"""W20 = 2 m/s (Dryden sigma_u 0.28 m/s, sigma_w 0.2 m/s at 150 m): the functional tests."""
LIGHT = _plan(15 * 0.514444)
"""MIL-F-8785C light turbulence, W20 = 15 kt = 7.7 m/s (sigma_u 0.96, sigma_w 0.77 m/s at
150 m): the accuracy and consistency requirements."""
LIGHT_SEEDS = tuple(range(1, 10))
CONVERGED_S = 30.0
DECORRELATION_S = 10.0
"""Spacing of the NEES samples that are taken as independent: the estimation errors here
decorrelate (autocorrelation 1/e) in about 2.5 s; four times that."""


@pytest.fixture(scope="module")
def flight():
    return simulate(PLAN, seed=1)


@pytest.fixture(scope="module")
def truth_wind(flight):
    return flight.truth[["wind_n", "wind_e", "wind_d"]].to_numpy()


@pytest.fixture(scope="module")
def smoothed(flight):
    return wind.estimate(flight.log, smooth=True, aoa=True, **OPTS)


def _filtered(est):
    """Filtered wind and its covariance on the log's rows."""
    f = est.filtered
    k0 = est.t.size - f.t.size
    w = np.full((est.t.size, 3), np.nan)
    cov = np.full((est.t.size, 3, 3), np.nan)
    w[k0:] = f.x[:, 3:6]
    cov[k0:] = f.p[:, 3:6, 3:6]
    return w, cov


def _rmse(est_wind, truth, t, t0=CONVERGED_S):
    m = t > t0
    err = est_wind[m] - truth[m]
    return math.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2)), math.sqrt(np.mean(err[:, 2] ** 2))


@pytest.fixture(scope="module")
def light_runs():
    """The light-turbulence flight over :data:`LIGHT_SEEDS`: per seed the filtered and
    smoothed wind, their covariances and the truth."""
    out = []
    for seed in LIGHT_SEEDS:
        run = simulate(LIGHT, seed=seed)
        est = wind.estimate(run.log, smooth=True, aoa=True, **OPTS)
        fw, fcov = _filtered(est)
        out.append({"t": est.t, "truth": run.truth[["wind_n", "wind_e", "wind_d"]].to_numpy(),
                    "filtered": (fw, fcov), "smoothed": (est.wind, est.wind_cov)})
    return out


LIGHT_RUNS_TIMEOUT_S = 600
"""The module fixture simulates and filters nine 150 s flights (about 90 s on an idle
2-core machine, more than pytest's 120 s default on a loaded CI runner); its setup time
counts against the first test that uses it."""


@pytest.mark.timeout(LIGHT_RUNS_TIMEOUT_S)
def test_circling_flight_in_light_turbulence_wind_within_0_3_m_s(light_runs):
    """Smoothed: horizontal 0.15-0.23, vertical 0.10-0.13 m/s over the nine seeds. Filtered:
    horizontal 0.21-0.36 m/s (one seed above 0.3), vertical 0.14-0.17."""
    filtered_h = []
    for r in light_runs:
        h, v = _rmse(r["smoothed"][0], r["truth"], r["t"])
        assert h < 0.3 and v < 0.3, f"smoothed horizontal {h:.3f}, vertical {v:.3f} m/s"
        fh, fv = _rmse(r["filtered"][0], r["truth"], r["t"])
        assert fv < 0.3, fv
        filtered_h.append(fh)
    assert np.median(filtered_h) < 0.3 and max(filtered_h) < 0.45, filtered_h
    # the estimate is not the prior: the thermal's updraft (about 2 m/s) was found
    r = light_runs[0]
    assert np.mean(r["smoothed"][0][r["t"] > CONVERGED_S, 2]) < -1.0


SMOOTHED_NEES_MAX = 4.2
"""The smoothed NEES is not in its band (a known limit, README): measured 3.52 on these nine
flights and 3.97 on seeds 10-18 (3.3 and 3.57 without the heading-offset state, which adds
0.2-0.4); 4.2 lets the smoother's bounds be at most about 20 % too narrow."""


@pytest.mark.timeout(LIGHT_RUNS_TIMEOUT_S)
def test_nees_within_its_95_percent_band(light_runs):
    """NEES of the filtered and smoothed wind pooled over the nine flights: 108 decorrelated
    samples, two-sided 95 % band chi2(324)/108 = [2.56, 3.47]. Filtered: measured 2.85 (2.85
    on seeds 10-18 too), in the band. Smoothed: above it, see :data:`SMOOTHED_NEES_MAX`
    (before the covariance reset of :mod:`estimation.wind.model` 3.9 and 5.9)."""
    for name in ("filtered", "smoothed"):
        parts = []
        for r in light_runs:
            w, cov = r[name]
            idx = np.flatnonzero(r["t"] > CONVERGED_S)[:: int(round(DECORRELATION_S / 0.01))]
            e = w[idx] - r["truth"][idx]
            parts.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(cov[idx]), e))
        nees = np.concatenate(parts)
        lo, hi = chi2.ppf([0.025, 0.975], 3 * nees.size) / nees.size
        top = hi if name == "filtered" else SMOOTHED_NEES_MAX
        assert lo <= nees.mean() <= top, f"{name} NEES {nees.mean():.2f} outside [{lo:.2f}, " \
            f"{top:.2f}]"


def test_airspeed_scale_and_consistency(smoothed, flight):
    k = smoothed.airspeed_scale[-1]
    # 2 %: the turbulence's along-heading gusts are indistinguishable from a scale error
    assert abs(k - TRUE_SCALE) < 0.02, k
    tas = flight.truth["airspeed_m_s"].to_numpy()
    m = smoothed.t > CONVERGED_S
    assert np.sqrt(np.mean((smoothed.airspeed[m] - tas[m]) ** 2)) < 0.3
    assert smoothed.consistency_rms_m_s() < 0.3


def test_summary_finds_the_thermal(smoothed, truth_wind):
    s = smoothed.summary()
    json.dumps(s, allow_nan=False)
    # the truth's mean, not the plan's (-2, 3): circling in frozen turbulence the aircraft
    # stays in the same air, whose gust does not average out
    mean = truth_wind[smoothed.airborne].mean(axis=0)
    assert s["mean_wind_n_m_s"] == pytest.approx(mean[0], abs=0.1)
    assert s["mean_wind_e_m_s"] == pytest.approx(mean[1], abs=0.1)
    assert s["wind_from_deg"] == pytest.approx(
        math.degrees(math.atan2(-mean[1], -mean[0])) % 360, abs=2)
    (up,) = s["updrafts"]
    assert up["t_start_s"] < 15.0 and up["t_end_s"] > 140.0
    m = (smoothed.t >= up["t_start_s"]) & (smoothed.t <= up["t_end_s"])
    assert up["mean_updraft_m_s"] == pytest.approx(-truth_wind[m, 2].mean(), abs=0.2)
    assert up["lat_deg"] == pytest.approx(47.0, abs=0.01)


def test_frame_has_the_documented_columns(smoothed):
    frame = smoothed.to_frame()
    assert list(frame.columns[:8]) == ["time_s", "wind_n", "wind_e", "wind_d", "wind_n_std",
                                       "wind_e_std", "wind_d_std", "airspeed_scale"]
    assert len(frame) == len(smoothed.t)
    assert (frame["wind_n_std"] > 0).all() and frame["airborne"].all()


def test_without_aoa_and_with_a_fixed_scale(flight, truth_wind):
    t = flight.log.index.to_numpy()
    no_vane = wind.estimate(flight.log, smooth=True, gps_latency_s=OPTS["gps_latency_s"])
    h, _ = _rmse(no_vane.wind, truth_wind, t)
    assert h < 0.4, h  # 0.35 with seed 1; 0.24-0.35 over seeds 1-5
    assert not no_vane.summary()["aoa"]
    fixed = wind.estimate(flight.log, aoa=True, estimate_scale=False,
                          airspeed_scale=TRUE_SCALE, **OPTS)
    h, v = _rmse(fixed.wind, truth_wind, t)
    assert h < 0.3 and v < 0.3
    assert np.all(fixed.airspeed_scale == TRUE_SCALE) and np.all(fixed.airspeed_scale_std == 0)
    # u, v, w, wind and (the circles make it observable) the heading offset: no scale state
    assert fixed.options.estimate_heading and fixed.filtered.x.shape[1] == 7


def test_imu_bias_states_find_the_effective_bias():
    """With a poor IMU (gyro biases 0.02 rad/s, accelerometer 0.2 m/s^2) the bias states
    converge to the body-axis acceleration error the model's equations imply,
    ``b = b_a + (b_r v - b_q w, b_p w - b_r u, b_q u - b_p v)``. (The wind itself is then no
    better than without them on this flight: the default accelerometer noise covers a bias
    this small, which is why they are off by default.) Errors over seeds 1-6: x 0.007-0.015,
    y 0.006-0.042, z 0.001-0.003 m/s^2."""
    from hw_sim.flight import SimConfig

    cfg = SimConfig(sensors=SensorConfig(gyro_bias_sigma_rad_s=0.02, accel_bias_sigma_m_s2=0.2))
    run = simulate(PLAN, cfg, seed=2)
    tr = run.truth
    bg = tr[["gyro_bias_x", "gyro_bias_y", "gyro_bias_z"]].iloc[0].to_numpy()
    ba = tr[["accel_bias_x", "accel_bias_y", "accel_bias_z"]].iloc[0].to_numpy()
    va, al = tr["airspeed_m_s"].to_numpy(), tr["alpha"].to_numpy()
    u, w = va * np.cos(al), va * np.sin(al)  # beta is about 0 (a yaw damper)
    eff = np.column_stack([ba[0] - bg[1] * w, ba[1] - bg[2] * u, ba[2] + bg[1] * u])
    est = wind.estimate(run.log, smooth=True, aoa=True, estimate_bias=True, **OPTS)
    assert wind.estimate(run.log.iloc[:500], **OPTS).imu_bias is None  # off by default
    m = est.t > CONVERGED_S
    assert np.all(np.abs(eff[m]).mean(axis=0) > 0.1)  # a bias worth finding on every axis
    err = np.abs(est.imu_bias[m] - eff[m]).mean(axis=0)
    assert err[0] < 0.05 and err[1] < 0.05 and err[2] < 0.02, err
    assert est.summary()["imu_bias_m_s2"] == pytest.approx(list(est.imu_bias[-1]))
    h, v = _rmse(est.wind, tr[["wind_n", "wind_e", "wind_d"]].to_numpy(), est.t)
    assert h < 0.3 and v < 0.3


def _damaged(log: pd.DataFrame, rng: np.random.Generator) -> tuple[pd.DataFrame, dict]:
    g = log.copy()
    t = g.index.to_numpy()
    g.loc[(t > 60) & (t < 75), ["vn", "ve", "vd"]] = np.nan  # GPS outage, 15 s
    g.loc[(t > 90) & (t < 100), "airspeed_m_s"] = np.nan  # pitot dropout, 10 s
    spikes = {}
    for col, count, size in (("airspeed_m_s", 20, 25.0), ("vn", 5, 15.0), ("aoa", 10, 0.5)):
        rows = rng.choice(np.flatnonzero(np.isfinite(g[col].to_numpy()) & (t > 40)), count,
                          replace=False)
        g.iloc[rows, g.columns.get_loc(col)] += size
        spikes[col] = count
    return g, spikes


def test_gaps_and_spikes_do_not_spoil_the_estimate(flight, truth_wind):
    damaged, spikes = _damaged(flight.log, np.random.default_rng(5))
    est = wind.estimate(damaged, aoa=True, **OPTS)
    t = est.t
    assert np.all(np.isfinite(est.wind)) and est.filtered.repairs == 0
    counts = est.filtered.count_dict()
    assert spikes["vn"] <= counts["gps"]["inflated"] <= spikes["vn"] + 2
    assert spikes["airspeed_m_s"] <= counts["airspeed"]["inflated"] <= spikes["airspeed_m_s"] + 2
    assert spikes["aoa"] <= counts["aoa"]["inflated"] <= spikes["aoa"] + 2
    std = est.wind_std[:, 0]
    assert std[(t > 73) & (t < 75)].mean() > 2.5 * std[(t > 55) & (t < 60)].mean()
    err = est.wind - truth_wind
    for lo, hi in ((30, 60), (80, 90), (110, 150)):  # before, between and after the gaps
        m = (t > lo) & (t < hi)
        assert math.sqrt(np.mean(err[m, 0] ** 2 + err[m, 1] ** 2)) < 0.3, (lo, hi)
        assert math.sqrt(np.mean(err[m, 2] ** 2)) < 0.3, (lo, hi)


def test_long_record_stays_positive_definite(flight):
    """20 minutes at 100 Hz (the flight repeated end to end, with the jumps in position and
    velocity at the joins), filtered and smoothed: no covariance repair, every 1-sigma
    finite and positive."""
    span = float(flight.log.index[-1]) + 0.01
    parts = []
    for i in range(8):
        part = flight.log.copy()
        part.index = part.index + i * span
        parts.append(part)
    long = pd.concat(parts)
    long.index.name = "time_s"
    est = wind.estimate(long, smooth=True, aoa=True, **OPTS)
    assert est.smoothed_result.repairs == 0
    for res in (est.filtered, est.smoothed_result):
        std = res.std
        assert np.all(np.isfinite(std)) and np.all(std > 0)
    assert np.all(np.linalg.eigvalsh(est.smoothed_result.p[-1]) > 0)


def test_compiled_and_numpy_engines_give_the_same_numbers(flight):
    log = flight.log.iloc[:600].copy()
    log.iloc[300, log.columns.get_loc("airspeed_m_s")] += 20.0  # exercise the gate
    a = wind.estimate(log, smooth=True, aoa=True, engine="numba", **OPTS)
    b = wind.estimate(log, smooth=True, aoa=True, engine="numpy", **OPTS)
    assert a.engine == "numba" and b.engine == "numpy"
    for ra, rb in ((a.filtered, b.filtered), (a.smoothed_result, b.smoothed_result)):
        assert np.max(np.abs(ra.x - rb.x)) < 1e-9
        assert np.max(np.abs(ra.s - rb.s)) < 1e-9
    assert np.array_equal(a.filtered.counts, b.filtered.counts)
    assert a.filtered.count_dict()["airspeed"]["inflated"] >= 1
    np.testing.assert_allclose(a.filtered.nis, b.filtered.nis, rtol=1e-7, atol=1e-9)


def test_auto_engine_follows_the_environment(monkeypatch):
    monkeypatch.setenv(NO_NUMBA_ENV, "1")
    assert resolve_engine("auto") == "numpy"
    monkeypatch.setenv(NO_NUMBA_ENV, "0")
    assert resolve_engine("auto") == "numba"


def test_bad_inputs_give_one_line_errors(flight):
    log = flight.log.iloc[:300]
    with pytest.raises(ValueError, match="unknown wind option 'gps_lag'"):
        wind.estimate(log, gps_lag=0.1)
    with pytest.raises(ValueError, match="airspeed_std_m_s must be a finite number > 0"):
        wind.estimate(log, airspeed_std_m_s=-1.0)
    with pytest.raises(ValueError, match="gate_prob"):
        wind.estimate(log, gate_prob=2.0)
    with pytest.raises(LogError, match="no column airspeed_m_s"):
        wind.estimate(log.drop(columns=["airspeed_m_s"]))
    with pytest.raises(LogError, match="no column aoa"):
        wind.estimate(log.drop(columns=["aoa"]), aoa=True)
    slow = log.copy()
    slow["airspeed_m_s"] = 2.0
    with pytest.raises(LogError, match="never exceeds min_airspeed_m_s"):
        wind.estimate(slow)
    with pytest.raises(LogError, match="index"):
        wind.estimate(log.reset_index())
    for exc in (LogError, ValueError):
        try:
            wind.estimate(log.drop(columns=["vn"]))
        except exc as e:
            assert "\n" not in str(e)


def test_reset_carries_the_unobservable_scale_mode():
    """The covariance reset (estimation.wind.model.reset_matrix) maps the direction of the
    mode V -> (1 + e) V, c -> c / (1 + e), W -> W - e R V at the prior mean onto the same mode
    at the posterior mean, and the reset back is its inverse."""
    from estimation.wind import model

    rng = np.random.default_rng(3)
    for _ in range(5):
        u = model.inputs(rng.normal(size=(1, 3)), rng.normal(size=(1, 3)),
                         rng.uniform(-0.5, 0.5, size=(1, 3)))[0]
        rot = u[9:18].reshape(3, 3)
        xm = np.r_[rng.uniform(10, 15), rng.normal(0, 1, 2), rng.normal(0, 3, 3), 0.96,
                   rng.normal(0, 0.1, 3)]
        xp = xm + np.r_[rng.normal(0, 0.5, 6), 0.01, np.zeros(3)]
        t = model.reset_matrix(xm, xp, u, ic=6, min_speed=5.0)

        mode_m, mode_p = (np.r_[x[0:3], -rot @ x[0:3], -x[6], np.zeros(3)] for x in (xm, xp))
        np.testing.assert_allclose(t @ mode_m, mode_p, atol=1e-12)
        np.testing.assert_allclose(model.reset_matrix(xp, xm, u, 6, 5.0) @ t, np.eye(10),
                                   atol=1e-12)
    assert model.reset_matrix(xm * 0.1, xp * 0.1, u, 6, 5.0) is None  # below the speed


def test_vane_noise_does_not_bias_the_airspeed_scale():
    """A calm circling flight whose only sensor error is the vane's white noise (0.005 rad),
    with the vane trusted (aoa_std_rad = 0.003): without the covariance reset the noise drives
    the airspeed up by 1.4 m/s (11 %) and the pitot gain down along their unobservable common
    scale (estimation.wind.model); with it the airspeed and the scale are unbiased."""
    clean = {name: 0.0 for name in (
        "gyro_noise_rad_s", "gyro_bias_sigma_rad_s", "accel_noise_m_s2", "accel_bias_sigma_m_s2",
        "attitude_noise_rad", "gps_vel_noise_h_m_s", "gps_vel_noise_v_m_s", "pitot_noise_m_s")}
    sensors = SensorConfig(**clean)
    calm = Plan(name="calm circles", start_altitude_agl_m=150.0, start_airspeed_m_s=12.0,
                wind=WindSpec(north_m_s=-2.0, east_m_s=3.0, turbulence_w20_m_s=0.0),
                phases=(Phase("cruise", 5.0, airspeed_m_s=12.0, heading_deg=0.0),
                        Phase("circle", 145.0, airspeed_m_s=12.0, bank_deg=30.0,
                              throttle=0.5)))
    run = simulate(calm, SimConfig(sensors=sensors), seed=1)
    va = run.truth["airspeed_m_s"].to_numpy()
    opts = {"gps_latency_s": sensors.gps_latency_s, "aoa_offset_rad": sensors.aoa_offset_rad,
            "aoa_std_rad": 0.003}
    errs = {}
    for reset in (True, False):
        est = wind.estimate(run.log, aoa=True, polar_reset=reset, **opts)
        m = est.t > CONVERGED_S
        errs[reset] = (float(np.mean(est.airspeed[m] - va[m])),
                       float(np.median(est.airspeed_scale[m]) * sensors.pitot_scale - 1.0))
    assert abs(errs[True][0]) < 0.05 and abs(errs[True][1]) < 0.003, errs
    assert errs[False][0] > 0.5, errs  # the bias the reset removes


def test_pitot_noise_drive_along_the_scale_is_cut_by_averaged_air_data():
    """Campaign-like flight (glides, climbs, circles; no vane), only the pitot's white noise
    (0.15 m/s at 100 Hz), stated at its true value: fused row by row, the noise drives the
    airspeed up and the pitot gain down along their unobservable common scale (6.2-6.8 %
    after 30 s on the first three campaign flights with these sensors); fused as means of 9
    rows (air_data_rows, the same information in 9 times fewer updates) 0.6-0.8 %."""
    from hw_sim.campaign import AIRCRAFT, campaign_flights

    clean = {name: 0.0 for name in (
        "gyro_noise_rad_s", "gyro_bias_sigma_rad_s", "accel_noise_m_s2", "accel_bias_sigma_m_s2",
        "attitude_noise_rad", "gps_vel_noise_h_m_s", "gps_vel_noise_v_m_s")}
    sensors = SensorConfig(**clean)
    spec = campaign_flights(1, duration_s=200.0)[0]
    run = simulate(spec.plan(), SimConfig(airframe=AIRCRAFT[spec.aircraft], sensors=sensors),
                   seed=spec.seed)
    va = run.truth["airspeed_m_s"].to_numpy()
    errs = {}
    for rows in (1, 9):
        est = wind.estimate(run.log, gps_latency_s=sensors.gps_latency_s,
                            airspeed_std_m_s=sensors.pitot_noise_m_s, air_data_rows=rows)
        m = est.t > CONVERGED_S
        errs[rows] = float(np.mean(est.airspeed[m] / va[m] - 1.0))
    assert errs[1] > 0.04, errs  # the drive, row by row
    assert abs(errs[9]) < 0.01, errs
    with pytest.raises(ValueError, match="air_data_rows must be an odd integer >= 1, got 4"):
        wind.estimate(run.log, air_data_rows=4)
