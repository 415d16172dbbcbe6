"""The full-turn wind reference (estimation.wind.turns) and the comparison with it
(estimation.wind.turn_compare): exact circles, simulated circling flights in calm air and in
light turbulence (centre vs truth and its sigma's coverage, pitot scale, heading offset),
unsteady and straight flights, bad inputs, and the real ENAC Paparazzi flight."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import chi2

from estimation import logs
from estimation.logs import LogError
from estimation.wind import compare, onboard_paparazzi_wind, turn_reference
from estimation.wind.turns import find_turns
from hw_sim.flight import Phase, Plan, SensorConfig, WindSpec, simulate

SENSORS = SensorConfig()
TRUE_SCALE = 1.0 / SENSORS.pitot_scale  # true / pitot airspeed
LATENCY_S = SENSORS.gps_latency_s
SIM_TIMEOUT_S = 600
"""The module's simulated flights (five 150 s flights, two short ones: about 30 s on an idle
machine) are built by the first test that uses them; pytest's 120 s default is too tight on a
loaded runner."""
OFFSET_RAD = math.radians(5.0)
ENAC = "export_wind_est.csv"  # in enac-flight-a/
TRIANGLE_WIND = (-0.15, 1.93)
"""The constant-wind triangle fit of the ENAC flight (an earlier review: |v_gps - W| =
k pitot over the airborne part; recomputed here with the circle-fit code: N -0.16, E +1.96,
k 1.267)."""


# --------------------------------------------------------------------------- exact circles

def _synthetic(duration_s: float = 60.0, rate_rad_s: float = 0.4, wind=(-2.0, 3.0),
               v: float = 12.0, noise: float = 0.0, yaw_offset_rad: float = 0.0,
               keep=None, seed: int = 0) -> pd.DataFrame:
    """A FlightLog of a constant-rate turn at constant airspeed in a constant wind: 20 Hz
    rows, GPS every 4th row; pitot 1.25 x true (scale 0.8); yaw = air course + offset."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 0.05)
    chi = rate_rad_s * t
    gps = (np.arange(t.size) % 4 == 0) & (keep(chi) if keep else True)
    vn = np.where(gps, wind[0] + v * np.cos(chi) + noise * rng.standard_normal(t.size), np.nan)
    ve = np.where(gps, wind[1] + v * np.sin(chi) + noise * rng.standard_normal(t.size), np.nan)
    return pd.DataFrame({"roll": np.full(t.size, 0.5 * np.sign(rate_rad_s)),
                         "yaw": np.angle(np.exp(1j * (chi + yaw_offset_rad))),
                         "vn": vn, "ve": ve, "vd": np.where(gps, 0.0, np.nan),
                         "airspeed_m_s": np.full(t.size, 1.25 * v)},
                        index=pd.Index(t, name="time_s"))


@pytest.mark.parametrize("rate", [0.4, -0.4])
def test_exact_circle_gives_the_wind_radius_scale_and_offset(rate):
    ref = turn_reference(_synthetic(rate_rad_s=rate, yaw_offset_rad=OFFSET_RAD))
    # 24 rad of course in 60 s: three full turns, the rest is not one
    assert (ref.n_found, ref.n_accepted) == (3, 3)
    f = ref.to_frame()
    assert (f.direction == np.sign(rate)).all()
    np.testing.assert_allclose(f[["wind_n", "wind_e"]], [[-2.0, 3.0]] * 3, atol=1e-6)
    np.testing.assert_allclose(f.radius_m_s, 12.0, atol=1e-6)
    np.testing.assert_allclose(f.pitot_scale, 0.8, atol=1e-6)
    # the sign convention: AHRS yaw clockwise of the air course by 5 deg gives +5 deg
    np.testing.assert_allclose(f.heading_offset_rad, OFFSET_RAD, atol=1e-6)
    assert ref.heading_offset_rad == pytest.approx(OFFSET_RAD, abs=1e-6)
    assert (f.duration_s < 2 * np.pi / 0.4 + 0.3).all() and (f.n_fixes >= 78).all()


def test_noisy_circle_sigma_matches_the_white_noise_bound():
    """White GPS noise 0.1 m/s: the centre's error over 40 turns has the sigma it states
    (normalised RMS 0.8-1.25 is the 99.9 % band of chi2(80)/80), which is the white bound
    2 s^2 / N (the coloured correction finds nothing to correct)."""
    ref = turn_reference(_synthetic(duration_s=640.0, noise=0.1, seed=3))
    f = ref.to_frame()
    assert ref.n_accepted == 40
    z = np.concatenate([(f.wind_n + 2.0) / f.wind_n_std, (f.wind_e - 3.0) / f.wind_e_std])
    assert 0.8 < math.sqrt(np.mean(z ** 2)) < 1.25, z
    np.testing.assert_allclose(f.wind_n_std, 0.1 * np.sqrt(2 / f.n_fixes), rtol=0.25)


def test_a_gap_in_the_circle_is_rejected_or_cuts_the_turn():
    keep = lambda chi: np.mod(chi, 2 * np.pi) >= np.pi / 2  # noqa: E731 - a quarter missing
    assert turn_reference(_synthetic(keep=keep)).n_found == 0  # 3.9 s without a fix
    ref = turn_reference(_synthetic(keep=keep), max_fix_gap_s=10.0)
    assert ref.n_found == 3 and ref.n_accepted == 0
    assert ref.rejection_counts == {"course_gap": 3}
    assert (ref.to_frame(rejected=True).course_gap_rad > np.radians(85)).all()


def test_s_turns_and_racetracks():
    t = np.arange(0.0, 100.0, 0.2)
    # S-turns: +-120 deg weaves never add up to a full turn in one direction
    assert find_turns(t, np.radians(120) * np.sin(0.3 * t)) == []
    # a racetrack: 180 deg turns and straight legs with +-10 deg corrections is one-way
    chi = np.pi * np.floor(t / 20) + np.pi * np.clip((t % 20) / 8, 0, 1)
    chi += np.radians(10) * np.sin(2.0 * t) * ((t % 20) > 8)
    wins = find_turns(t, chi)
    assert len(wins) == 2 and all(d == 1 for _, _, d in wins)
    assert wins[1][0] == wins[0][1] + 1  # consecutive, not overlapping


def test_bad_inputs():
    log = _synthetic()
    for col in ("vn", "airspeed_m_s"):
        with pytest.raises(LogError, match=col):
            turn_reference(log.drop(columns=col))
    empty = log.assign(ve=np.nan)
    with pytest.raises(LogError, match="ve has no value"):
        turn_reference(empty)
    short = turn_reference(log.iloc[:3])
    assert short.n_found == 0 and short.to_frame().empty
    assert turn_reference(log.assign(airspeed_m_s=3.0)).n_found == 0  # on the ground
    assert turn_reference(log.drop(columns=["yaw", "roll", "vd"])).n_accepted == 3


# --------------------------------------------------------------------------- compare()

@pytest.fixture(scope="module")
def exact_ref():
    return turn_reference(_synthetic())


def test_compare_constant_offset_is_exact(exact_ref):
    t = np.arange(0.0, 60.0, 0.1)
    wind = np.tile([-2.0 + 0.3, 3.0 + 0.4, 0.5], (t.size, 1))
    cmp = compare(exact_ref, t, wind, np.tile(np.eye(3), (t.size, 1, 1)))
    np.testing.assert_allclose(cmp.difference, [[0.3, 0.4]] * 3, atol=1e-6)
    np.testing.assert_allclose(cmp.mahalanobis2, 0.25, rtol=1e-6)  # C_ref is ~0 here
    assert cmp.verdict == ("wind agrees with the turn reference on 3 of 3 turns (95 % "
                           "ellipse); RMS difference 0.50 m/s, median 0.50 m/s")
    assert cmp.threshold == pytest.approx(chi2.ppf(0.95, 2))
    frame = cmp.to_frame()
    assert len(frame) == 3 and frame.passed.all()
    assert (frame.n_samples > 140).all() and np.allclose(frame.est_n_std, 1.0)


def test_compare_pass_and_fail(exact_ref):
    t = np.arange(0.0, 60.0, 0.1)
    cov = np.tile(np.diag([0.04, 0.09, 1.0]), (t.size, 1, 1))
    near = compare(exact_ref, t, np.tile([-2.0 + 0.3, 3.0 + 0.4, 0.0], (t.size, 1)), cov)
    far = compare(exact_ref, t, np.tile([-2.0 + 0.3, 3.0 + 0.6, 0.0], (t.size, 1)), cov)
    # d^T C^-1 d: 0.09/0.04 + 0.16/0.09 = 4.03 passes; 2.25 + 0.36/0.09 = 6.25 fails
    np.testing.assert_allclose(near.mahalanobis2, 0.09 / 0.04 + 0.16 / 0.09, rtol=1e-6)
    assert near.n_passed == 3 and far.n_passed == 0
    assert far.verdict.startswith("wind agrees with the turn reference on 0 of 3 turns")
    # no estimate in the first turn's window: left out of the counts, said in the verdict
    w = np.tile([-2.0, 3.0, 0.0], (t.size, 1))
    w[t <= exact_ref.turns[0].t_end_s] = np.nan
    part = compare(exact_ref, t, w, cov)
    assert part.n_turns == 2 and part.n_passed == 2 and not part.passed[0]
    assert part.verdict.endswith("no estimate in 1 turn(s)")
    with pytest.raises(ValueError, match="wind_cov"):
        compare(exact_ref, t, w, np.zeros((t.size, 3)))
    none = compare(turn_reference(_synthetic(duration_s=10.0)), t, w)
    assert none.n_turns == 0 and none.verdict.startswith("no turn to compare")


def test_onboard_reader(tmp_path):
    p = tmp_path / "export.csv"
    p.write_text("Time\tWIND_INFO_RET:north\tWIND_INFO_RET:east\tWIND_INFO_RET:up\n"
                 "1.0\t0.5\t-1.5\t0.25\n1.05\t0.6\t-1.4\t\n")
    t, w = onboard_paparazzi_wind(p)
    np.testing.assert_allclose(t, [1.0, 1.05])
    np.testing.assert_allclose(w[0], [0.5, -1.5, -0.25])
    assert np.isnan(w[1, 2])
    p.write_text("Time\tWIND_INFO_RET:north\n1.0\t0.5\n")
    with pytest.raises(LogError, match="WIND_INFO_RET:east"):
        onboard_paparazzi_wind(p)


# --------------------------------------------------------------------------- simulated flights

def _circles(w20: float) -> Plan:
    return Plan(
        name="right, then left circles in a constant wind", start_altitude_agl_m=150.0,
        start_airspeed_m_s=12.0, wind=WindSpec(north_m_s=-2.0, east_m_s=3.0,
                                               turbulence_w20_m_s=w20),
        phases=(Phase("cruise", 5.0, airspeed_m_s=12.0, heading_deg=0.0),
                Phase("circle", 70.0, airspeed_m_s=12.0, bank_deg=30.0, throttle=0.6),
                Phase("circle", 70.0, airspeed_m_s=12.0, bank_deg=-30.0, throttle=0.6)))


LIGHT_W20 = 15 * 0.514444
"""MIL-F-8785C light turbulence, W20 = 15 kt (sigma_u about 1 m/s at 150 m)."""
LIGHT_SEEDS = (1, 2, 3)


def _rotated(log: pd.DataFrame, rad: float = OFFSET_RAD) -> pd.DataFrame:
    """The log with its AHRS yaw turned clockwise by ``rad`` (wrapped to (-pi, pi])."""
    return log.assign(yaw=np.angle(np.exp(1j * (log["yaw"].to_numpy() + rad))))


def _truth(run, turn) -> tuple[np.ndarray, float]:
    """Truth over a turn's GPS fixes (at their own time, the latency earlier): the mean wind
    (N, E) and circmean(true yaw - true air course)."""
    fix_t = run.log["vn"].dropna().index.to_numpy()
    fix_t = fix_t[(fix_t >= turn.t_start_s) & (fix_t <= turn.t_end_s)] - LATENCY_S
    tr = run.truth.iloc[np.searchsorted(run.truth.index.to_numpy(), fix_t - 1e-9)]
    chi_a = np.arctan2(tr.ve - tr.wind_e, tr.vn - tr.wind_n)
    term = float(np.angle(np.mean(np.exp(1j * (tr.yaw - chi_a)))))
    return tr[["wind_n", "wind_e"]].to_numpy().mean(axis=0), term


def _errors(run, ref) -> dict[str, np.ndarray]:
    """Per accepted turn: centre - truth (n, 2), its z (n, 2), heading offset - 5 deg - truth
    term (n,), pitot scale (n,)."""
    err, z, head = [], [], []
    for turn in ref.turns:
        w, term = _truth(run, turn)
        e = np.array([turn.wind_n, turn.wind_e]) - w
        err.append(e)
        z.append(e / np.sqrt(np.diag(turn.wind_cov)))
        head.append(float(np.angle(np.exp(1j * (turn.heading_offset_rad - OFFSET_RAD - term)))))
    return {"err": np.array(err), "z": np.array(z), "head": np.array(head),
            "scale": np.array([t.pitot_scale for t in ref.turns]),
            "scale_std": np.array([t.pitot_scale_std for t in ref.turns])}


@pytest.fixture(scope="module")
def calm():
    run = simulate(_circles(0.0), seed=1)
    return run, turn_reference(_rotated(run.log), gps_latency_s=LATENCY_S)


@pytest.fixture(scope="module")
def light():
    out = []
    for seed in LIGHT_SEEDS:
        run = simulate(_circles(LIGHT_W20), seed=seed)
        out.append((run, turn_reference(_rotated(run.log), gps_latency_s=LATENCY_S)))
    return out


def _report(name: str, ref, e: dict) -> None:
    print(f"\n{name}: {ref.n_found} turns, {ref.n_accepted} accepted; |centre - truth| max "
          f"{np.abs(e['err']).max():.3f} m/s, |z| max {np.abs(e['z']).max():.2f}; pitot scale "
          f"{e['scale'].min():.4f}-{e['scale'].max():.4f} (true {TRUE_SCALE:.4f}); heading "
          f"- truth {np.degrees(e['head']).min():+.2f}..{np.degrees(e['head']).max():+.2f} "
          f"deg, balanced {np.degrees(ref.heading_offset_rad):.2f} deg")


@pytest.mark.timeout(SIM_TIMEOUT_S)
def test_calm_air_circles(calm):
    run, ref = calm
    e = _errors(run, ref)
    _report("calm", ref, e)
    assert ref.n_found == ref.n_accepted >= 9
    assert {t.direction for t in ref.turns} == {1, -1}
    assert np.abs(e["err"]).max() < 0.1 and np.abs(e["z"]).max() < 4.0
    # pitot scale: per turn within 0.5 % (the within-turn sigma is about 0.15 %), and the
    # turns' mean within 0.15 %
    assert np.abs(e["scale"] / TRUE_SCALE - 1).max() < 0.005
    assert abs(e["scale"].mean() / TRUE_SCALE - 1) < 0.0015
    assert np.abs((e["scale"] - TRUE_SCALE) / e["scale_std"]).max() < 4.0
    # heading: +5 deg on top of the truth's alpha sin(phi) term (+-2.4 deg) per turn
    assert np.abs(np.degrees(e["head"])).max() < 0.3
    assert np.degrees(ref.heading_offset_rad) == pytest.approx(5.0, abs=0.2)
    # the bank term is there and flips with the turn: the reason for the balanced mean
    f = ref.to_frame()
    right = np.degrees(f.heading_offset_rad[f.direction > 0]).median()
    left = np.degrees(f.heading_offset_rad[f.direction < 0]).median()
    assert 6.5 < right < 8.5 and 1.5 < left < 3.5


@pytest.mark.timeout(SIM_TIMEOUT_S)
def test_light_turbulence_centre_and_its_sigma(light):
    """Normalised centre errors pooled over the seeds' turns: RMS within [0.5, 2] (a sigma
    within a factor 2 of the scatter) and at least 80 % within 2 sigma (95 % if Gaussian and
    right; the turns of one flight circle in the same frozen air and are not independent)."""
    z, err = [], []
    for run, ref in light:
        e = _errors(run, ref)
        _report(f"light seed {run.seed}", ref, e)
        assert ref.n_accepted >= 0.8 * ref.n_found and ref.n_accepted >= 8
        z.append(e["z"].ravel())
        err.append(e["err"])
    z = np.concatenate(z)
    rms, inside = math.sqrt(np.mean(z ** 2)), np.mean(np.abs(z) < 2.0)
    print(f"light: {z.size // 2} turns, z RMS {rms:.2f}, {100 * inside:.0f} % within 2 sigma, "
          f"|error| RMS {math.sqrt(np.mean(np.sum(np.concatenate(err) ** 2, 1))):.3f} m/s")
    assert 0.5 < rms < 2.0 and inside >= 0.8
    assert np.abs(z).max() < 4.0
    # a usable reference: its error well below the gust sigma (about 1 m/s); measured 0.24
    assert math.sqrt(np.mean(np.sum(np.concatenate(err) ** 2, 1))) < 0.4


@pytest.mark.timeout(SIM_TIMEOUT_S)
def test_light_turbulence_pitot_scale_and_heading_offset(light):
    """Per turn the along-track gust averaged over the circle moves the radius (measured
    -2.3 % to +4.0 % of the scale over the 28 turns) and the cross-track one the air course
    (-1.8 to +1.3 deg). The circles of one flight are flown in the same drifting frozen air
    and share much of it: the flights' mean scales were +0.5, -0.5 and +2.1 % off, their
    balanced heading offsets -0.4 to +0.5 deg."""
    for run, ref in light:
        e = _errors(run, ref)
        assert abs(e["scale"].mean() / TRUE_SCALE - 1) < 0.03
        assert np.abs(e["scale"] / TRUE_SCALE - 1).max() < 0.05
        assert np.abs(np.degrees(e["head"])).max() < 3.0
        assert np.degrees(ref.heading_offset_rad) == pytest.approx(5.0, abs=1.0)
        s = ref.summary()
        assert s["pitot_scale"] == pytest.approx(e["scale"].mean())
        assert 0 < s["pitot_scale_sem"] < 0.01 and 0 < s["heading_offset_std_rad"] < 0.02


@pytest.mark.timeout(SIM_TIMEOUT_S)
def test_airspeed_changing_in_the_turns_is_rejected():
    """Circles alternating 10 and 16 m/s every 7 s (half a turn), then steady at 12 m/s:
    the alternating turns are all rejected for their airspeed (CV about 0.17) and were
    wrong by about 3 m/s; the steady ones are kept."""
    phases = [Phase("cruise", 5.0, airspeed_m_s=12.0, heading_deg=0.0)]
    phases += [Phase("circle", 7.0, airspeed_m_s=10.0 if i % 2 == 0 else 16.0, bank_deg=30.0,
                     throttle=0.7) for i in range(8)]
    phases += [Phase("circle", 30.0, airspeed_m_s=12.0, bank_deg=30.0, throttle=0.6),
               Phase("cruise", 20.0, airspeed_m_s=12.0, heading_deg=90.0)]
    run = simulate(Plan(phases=tuple(phases), wind=WindSpec(north_m_s=-2.0, east_m_s=3.0),
                        start_altitude_agl_m=150.0), seed=3)
    ref = turn_reference(run.log, gps_latency_s=LATENCY_S)
    alternating = [t for t in (*ref.turns, *ref.rejected) if t.t_end_s <= 61.0]
    steady = [t for t in (*ref.turns, *ref.rejected) if t.t_start_s >= 66.0]
    assert len(alternating) >= 3 and len(steady) >= 1
    assert all("airspeed_cv" in t.reasons for t in alternating)
    assert all(not t.reasons for t in steady)
    assert ref.rejection_counts == {"airspeed_cv": ref.n_rejected}
    assert all(math.hypot(t.wind_n + 2.0, t.wind_e - 3.0) > 1.0 for t in alternating)
    assert all(math.hypot(t.wind_n + 2.0, t.wind_e - 3.0) < 0.2 for t in steady)
    assert set(ref.to_frame(rejected=True).reasons) == {"airspeed_cv"}


@pytest.mark.timeout(SIM_TIMEOUT_S)
def test_straight_and_level_has_no_turn():
    run = simulate(Plan(phases=(Phase("cruise", 40.0, airspeed_m_s=12.0, heading_deg=0.0),),
                        wind=WindSpec(north_m_s=-2.0, east_m_s=3.0)), seed=1)
    ref = turn_reference(run.log, gps_latency_s=LATENCY_S)
    assert (ref.n_found, ref.n_accepted, ref.n_rejected) == (0, 0, 0)
    s = ref.summary()
    assert s["median_wind_n_m_s"] is None and np.isnan(s["heading_offset_rad"])
    assert list(ref.to_frame().columns[:6]) == ["t_start_s", "t_end_s", "duration_s",
                                                "n_fixes", "direction", "wind_n"]


def test_duration_and_fix_count_screening(calm):
    run, ref = calm
    log = _rotated(run.log)
    short = turn_reference(log, gps_latency_s=LATENCY_S, duration_range_s=(4.0, 10.0))
    assert short.n_accepted == 0 and short.rejection_counts == {"duration": ref.n_found}
    few = turn_reference(log, gps_latency_s=LATENCY_S, min_fixes=100)
    assert few.n_accepted == 0 and few.rejection_counts == {"few_fixes": ref.n_found}
    # the rejected turns keep their fits, so a user can see what was left out
    np.testing.assert_allclose(few.to_frame(rejected=True).wind_n, ref.to_frame().wind_n)


# --------------------------------------------------------------------------- the ENAC flight

def test_enac_flight(enac_dir):
    """The ENAC Paparazzi flight (about 347 s airborne, circuits and circles with 7-19 %
    airspeed variation in the turns): 9 full turns of 20-43 s, 2 steady enough by the
    defaults. Its airspeed varies with the course: for 6 of the 9 turns the pitot's first
    harmonic predicts the centre 1.1-1.5 m/s south, and the constant-airspeed centres' median
    is 1.1 m/s from the constant-wind fit. The centres' sigmas (0.5-1.5 m/s) carry that; the
    pitot-shape correction (``wind - airspeed_shift``) brings the median back to the fit."""
    path = enac_dir / ENAC
    if not path.is_file():
        pytest.skip(f"{path} is missing")
    log = logs.read(path)
    ref = turn_reference(log)
    every = turn_reference(log, max_airspeed_cv=1.0, max_fit_rms_m_s=10.0)
    cols = ["t_start_s", "duration_s", "n_fixes", "direction", "wind_n", "wind_e",
            "wind_n_std", "wind_e_std", "airspeed_shift_n", "airspeed_shift_e", "fit_rms_m_s",
            "airspeed_cv", "pitot_scale", "heading_offset_rad", "reasons"]
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print("\naccepted\n", ref.to_frame()[cols].round(2), "\nrejected\n",
              ref.to_frame(rejected=True)[cols].round(2))
    print(ref.summary())
    assert 7 <= ref.n_found <= 11 and 1 <= ref.n_accepted <= 4
    assert every.n_found == ref.n_found and every.n_accepted == ref.n_found
    assert all("airspeed_cv" in t.reasons for t in ref.rejected)
    assert sum(t.duration_s for t in every.turns) > 200.0  # most of the 347 s airborne
    tri = np.array(TRIANGLE_WIND)
    for turn in ref.turns:  # each centre's 95 % ellipse holds the constant-wind fit
        d = np.array([turn.wind_n, turn.wind_e]) - tri
        assert d @ np.linalg.solve(turn.wind_cov, d) < chi2.ppf(0.95, 2)
    corrected = np.array([[t.wind_n - t.airspeed_shift_n, t.wind_e - t.airspeed_shift_e]
                          for t in every.turns])
    med, med_corr = np.median(every.wind, axis=0), np.median(corrected, axis=0)
    print(f"median of all {every.n_found} centres N {med[0]:+.2f} E {med[1]:+.2f}; "
          f"pitot-shape corrected N {med_corr[0]:+.2f} E {med_corr[1]:+.2f} m/s")
    assert np.hypot(*(med_corr - tri)) < 0.7
    assert 0.7 < np.hypot(*(med - tri)) < 1.6  # the constant-airspeed circles' bias
    assert 1.15 < ref.summary()["pitot_scale"] < 1.35  # PROVENANCE: pitot reads ~1/1.27 low
    for name, r in (("accepted", ref), ("all", every)):
        cmp = compare(r, *onboard_paparazzi_wind(path))
        print(f"onboard Paparazzi - reference, {name} turns: {cmp.verdict}")
        assert cmp.n_turns == r.n_accepted and 2.0 < cmp.rms_difference_m_s < 4.5
