"""Wind on the real ENAC flight ($BENCHCTL_REFDATA/enac-flight-a, Paparazzi, ENAC UAV lab: see its
PROVENANCE.md). There is no truth, so the estimate is judged by how well the estimated wind
and airspeed scale close the wind triangle over the airborne segment."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from estimation import wind
from estimation.logs import read
from estimation.phases import segment
from estimation.wind.estimate import gps_nis_ratio

NO_VANE = {
    # no usable vane and a raw IMU: the vertical wind is not separable from the body vertical
    # air velocity, so hold it near zero (zero-mean Gauss-Markov, 5 s) instead of letting it
    # wander (a random walk gives a mean "updraft" of 1.7-2.3 m/s over the whole flight)
    "wind_d_tau_s": 5.0,
    "wind_walk_d_m_s_sqrt_s": 0.02,
    "wind_prior_std_d_m_s": 0.1,
}


@pytest.fixture
def enac(enac_dir):
    path = enac_dir / "export_wind_est.csv"
    if not path.is_file():
        pytest.skip(f"{path} is missing")
    log = read(path)
    return log, segment(log).airborne


def _triangle_rms(gps, wind_ned, scale, pitot):
    res = np.linalg.norm(gps - wind_ned, axis=1) - scale * pitot
    return float(np.sqrt(np.mean(res**2)))


def test_enac_wind_closes_the_triangle_within_1_2_m_s(enac):
    log, airborne = enac
    assert len(airborne) == 1
    seg = airborne[0]
    t = log.index.to_numpy()
    rows = (t >= seg.t_start_s) & (t <= seg.t_end_s) & np.isfinite(log["vn"].to_numpy())
    gps = log[["vn", "ve", "vd"]].to_numpy()[rows]
    pitot = log["airspeed_m_s"].to_numpy()[rows]
    # reference: one constant horizontal wind and a fitted scale (PROVENANCE: about 1.4)
    fit = least_squares(lambda p: np.linalg.norm(gps - [p[0], p[1], 0.0], axis=1)
                        - p[2] * pitot, [0.0, 0.0, 1.2])
    constant = float(np.sqrt(np.mean(fit.fun**2)))
    assert 1.3 < constant < 1.6 and fit.x[2] == pytest.approx(1.27, abs=0.02)
    for smooth in (False, True):
        est = wind.estimate(log, smooth=smooth, **NO_VANE)  # otherwise the defaults
        rms = _triangle_rms(gps, est.wind[rows], est.airspeed_scale[rows], pitot)
        assert rms <= 1.2, f"smooth={smooth}: {rms:.3f} m/s"
        assert rms < constant - 0.3
        scale = float(np.median(est.airspeed_scale[rows]))
        # the pitot reads low: 1.098 (1.111 without the heading-offset state); the GPS
        # circles say 1.23 and one constant wind 1.27 (the filter's scale is pulled by the
        # AHRS heading, which drifts by 14 deg over this flight: see README)
        assert 1.05 < scale < 1.35, scale
        # the defaults were adapted: the raw 20 Hz IMU and the AHRS heading (off the GPS
        # course by up to 35 deg in turns) are worse than the default model-error noises
        summary = est.summary()
        assert summary["filter_passes"] > 1
        assert summary["accel_std_m_s2_sqrt_s"] > wind.WindOptions().accel_std_m_s2_sqrt_s
        assert gps_nis_ratio(est.filtered) < 1.25  # consistent after adapting (median NIS)
        mean = est.wind[rows].mean(axis=0)
        # close to the constant-wind fit (N -0.15, E +1.93) and the triangle average of the
        # provenance (N -0.6, E +1.6 m/s)
        assert abs(mean[0] - fit.x[0]) < 0.5 and abs(mean[1] - fit.x[1]) < 0.5
        assert abs(mean[2]) < 0.3
        ok = est.airborne & np.isfinite(est.gps_velocity).all(axis=1) & np.isfinite(est.pitot)
        assert est.summary()["consistency_rms_m_s"] == pytest.approx(_triangle_rms(
            est.gps_velocity[ok], est.wind[ok], est.airspeed_scale[ok], est.pitot[ok]),
            rel=1e-9)
        # the filter starts at take-off: nothing is estimated on the ground
        assert np.isnan(est.wind[t < seg.t_start_s - 5.0]).all()


def test_enac_filter_agrees_with_the_turn_reference_better_than_the_onboard_estimator(enac,
                                                                                       enac_dir):
    """Against the airspeed-free reference (GPS velocity circles; 2 of the 9 full turns are
    steady enough, 9 when the airspeed screening is dropped): the smoothed SR-UKF differs by
    1.92 m/s RMS (2.00 over all 9), the onboard Paparazzi estimator by 3.11 (3.04)."""
    log, _ = enac
    path = enac_dir / "export_wind_est.csv"
    t_on, w_on = wind.onboard_paparazzi_wind(path)
    est = wind.estimate(log, smooth=True, **NO_VANE)
    for relax in ({}, {"max_airspeed_cv": np.inf, "max_fit_rms_m_s": np.inf}):
        ref = wind.turn_reference(log, **relax)
        assert (2 <= ref.n_accepted <= 4) if not relax else ref.n_accepted >= 7
        ours = wind.compare(ref, est.t, est.wind, est.wind_cov)
        onboard = wind.compare(ref, t_on, w_on)
        assert ours.n_turns == onboard.n_turns == ref.n_accepted
        assert ours.rms_difference_m_s < onboard.rms_difference_m_s - 0.5
        assert ours.median_difference_m_s < onboard.median_difference_m_s
        assert ours.n_passed > onboard.n_passed
