"""hw_sim.fighter: the manoeuvres, the physics identities and the sensor models."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from estimation.logs import read
from hw_sim.fighter import FighterConfig, simulate
from hw_sim.fighter.manoeuvres import G0
from hw_sim.fighter.output import write


@pytest.fixture(scope="module")
def rc():
    return simulate(FighterConfig(manoeuvre="rc", mach=0.7, rate_hz=25.0,
                                  dynamics="point"))


@pytest.fixture(scope="module")
def wut():
    return simulate(FighterConfig(manoeuvre="wut", mach=0.8, rate_hz=25.0,
                                  dynamics="point"))


def test_rc_cycles_load_factor_at_0p1_g_per_s_wings_level(rc):
    tr = rc.truth
    rate = np.diff(tr["load_factor"]) / np.diff(tr["time_s"])
    assert np.max(np.abs(rate)) == pytest.approx(0.1, rel=1e-6)
    assert tr["load_factor"].max() > 1.5 and tr["load_factor"].min() < 0.5
    assert np.all(tr["mu"] == 0.0)
    assert abs(tr["alt_m"].iloc[-1] - 8000.0) < 300.0  # the four lobes bring it back
    assert tr["alt_m"].max() - 8000.0 < 1000.0
    np.testing.assert_allclose(tr["mach"], 0.7, atol=2e-3)  # the autothrottle holds Mach
    # wings level: body pitch = flight path + alpha
    np.testing.assert_allclose(tr["pitch"], tr["gamma"] + tr["alpha"], atol=1e-9)


def test_wut_winds_up_to_the_alpha_or_g_limit_in_a_level_turn(wut):
    tr = wut.truth
    assert tr["load_factor"].max() == pytest.approx(7.0, rel=1e-6)  # n limit at Mach 0.8
    assert np.rad2deg(tr["alpha"].max()) < 20.0
    assert np.abs(tr["gamma"]).max() < 1e-3
    assert np.rad2deg(tr["roll"].abs().max()) > 80.0


def test_truth_is_physically_consistent(wut):
    tr = wut.truth
    aero = wut.config.aero
    np.testing.assert_allclose(tr["cd"], aero.cd(tr["alpha"], tr["mach"]), rtol=1e-9)
    np.testing.assert_allclose(tr["cl"], aero.cl(tr["alpha"], tr["mach"]), rtol=1e-9)
    a = tr["alpha"]
    np.testing.assert_allclose(-tr["cz"] * np.cos(a) + tr["cx"] * np.sin(a), tr["cl"], atol=1e-12)
    np.testing.assert_allclose(-tr["cx"] * np.cos(a) - tr["cz"] * np.sin(a), tr["cd"], atol=1e-12)
    # the accelerometer truth equals dv/dt - g rotated into body axes (central differences)
    dt = tr["time_s"].iloc[1] - tr["time_s"].iloc[0]
    v = tr[["vn", "ve", "vd"]].to_numpy()
    f = np.gradient(v, dt, axis=0) - np.array([0, 0, G0])
    spec = np.linalg.norm(f, axis=1)[5:-5]
    body = np.linalg.norm(tr[["accel_x", "accel_y", "accel_z"]].to_numpy(), axis=1)[5:-5]
    np.testing.assert_allclose(spec, body, rtol=2e-3)


def test_sensor_scale_factors_and_biases_are_applied(rc):
    s = rc.config.sensors
    lg, tr = rc.log, rc.truth
    resid = lg["accel_x"].to_numpy() - s.accel_scale[0] * tr["accel_x"].to_numpy()
    assert np.mean(resid) == pytest.approx(s.accel_bias_m_s2[0], abs=1e-3)
    assert np.std(resid) == pytest.approx(s.accel_sigma_m_s2, rel=0.1)
    assert np.mean(lg["aoa"].to_numpy() - tr["alpha"].to_numpy()) == pytest.approx(
        s.aoa_bias_rad, abs=1e-4)


def test_written_log_is_canonical_and_reads_back(rc, tmp_path):
    write(rc, tmp_path / "rc.csv", tmp_path / "thrust.csv", tmp_path / "truth.csv",
          tmp_path / "aircraft.toml")
    log = read(tmp_path / "rc.csv")
    assert {"accel_x", "accel_z", "aoa", "vn", "airspeed_m_s"} <= set(log.columns)
    np.testing.assert_allclose(log["accel_x"].to_numpy(), rc.log["accel_x"].to_numpy(),
                               rtol=1e-9)
    thrust = pd.read_csv(tmp_path / "thrust.csv")
    assert list(thrust.columns) == ["time_s", "thrust_n"]
    assert "mass_kg = 8500.0" in (tmp_path / "aircraft.toml").read_text()


@pytest.mark.parametrize(("field", "value"), [("manoeuvre", "loop"), ("mach", 2.0),
                                              ("altitude_m", -5.0), ("rate_hz", 1.0)])
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}: "):
        FighterConfig(**{field: value})


# --- rigid-body dynamics with the FBW laws (FighterConfig(dynamics="rigid")) -----------------

def _rigid(manoeuvre: str, mach: float):
    return simulate(FighterConfig(manoeuvre=manoeuvre, mach=mach, rate_hz=25.0,
                                  dynamics="rigid"))


@pytest.fixture(scope="module")
def rigid_rc():
    return _rigid("rc", 0.7)


@pytest.fixture(scope="module")
def rigid_wut():
    return _rigid("wut", 0.8)  # the 7 g limit binds


@pytest.fixture(scope="module")
def rigid_wut_alpha():
    return _rigid("wut", 0.6)  # the alpha limit binds


def _d5(y: np.ndarray, dt: float) -> np.ndarray:
    """Five-point central derivative (Abramowitz & Stegun 25.3.6), NaN at the 2 end samples."""
    out = np.full_like(y, np.nan)
    out[2:-2] = (y[:-4] - 8 * y[1:-3] + 8 * y[3:-1] - y[4:]) / (12 * dt)
    return out


def _away_from_corners(tr: pd.DataFrame, margin_s: float) -> np.ndarray:
    """Samples more than ``margin_s`` from a slope change of the load-factor schedule."""
    t, n = tr["time_s"].to_numpy(), tr["load_factor_cmd"].to_numpy()
    kink = np.flatnonzero(np.abs(np.diff(np.diff(n))) > 1e-9) + 1
    ok = np.ones(t.size, dtype=bool)
    for k in kink:
        ok &= np.abs(t - t[k]) > margin_s
    return ok


def test_default_dynamics_is_rigid_and_bad_dynamics_is_named():
    assert FighterConfig().dynamics == "rigid"
    with pytest.raises(ValueError, match="^dynamics: "):
        FighterConfig(dynamics="6dof")


@pytest.mark.parametrize("name", ["rigid_rc", "rigid_wut"])
def test_rigid_run_starts_in_steady_trim(name, request):
    run = request.getfixturevalue(name)
    tr = run.truth
    lead = tr["time_s"] < 2.0  # both schedules hold n = 1 for 2 s
    assert lead.sum() == 50
    assert np.abs(tr.loc[lead, "gyro_y"]).max() < 1e-9
    assert np.abs(tr.loc[lead, "load_factor"] - 1.0).max() < 1e-9
    assert np.abs(tr.loc[lead, "cm"]).max() < 1e-9
    assert np.ptp(tr.loc[lead, "alpha"]) < 1e-9 and np.ptp(tr.loc[lead, "elevator_rad"]) < 1e-9
    assert np.ptp(tr.loc[lead, "alt_m"]) < 1e-6
    np.testing.assert_allclose(tr.loc[lead, "mach"], run.config.mach, atol=1e-9)


@pytest.mark.parametrize("name", ["rigid_rc", "rigid_wut", "rigid_wut_alpha"])
def test_fbw_tracks_the_load_factor_schedule(name, request):
    """Tolerance: at the schedule's corners the airframe lags by about the short-period time
    (~0.3 s) times the change of slope (0.2-0.4 g/s), so 0.08 g; on the ramps and holds
    (more than 2 s from a corner) the PI + feedforward law holds it under 0.02 g (measured
    0.001-0.013 g; 2-3 % of the smallest RC swing, 0.69 g at Mach 0.6)."""
    run = request.getfixturevalue(name)
    tr = run.truth
    err = (tr["load_factor"] - tr["load_factor_cmd"]).to_numpy()
    assert np.abs(err).max() < 0.08
    assert np.abs(err[_away_from_corners(tr, 2.0)]).max() < 0.02
    assert tr["load_factor"].max() < run.config.n_limit + 0.05  # overshoot at the hold
    np.testing.assert_allclose(tr["mach"], run.config.mach, atol=1e-4)  # autothrottle
    de = tr["elevator_rad"].to_numpy()
    assert np.abs(de).max() < np.radians(25.0)
    assert np.abs(np.diff(de)).max() * 25.0 <= np.radians(60.0) + 1e-9  # rate limit


def test_rigid_rc_is_wings_level_and_returns(rigid_rc):
    tr = rigid_rc.truth
    assert tr["load_factor"].max() > 1.5 and tr["load_factor"].min() < 0.5
    assert np.all(tr["roll"] == 0.0) and np.all(tr["gyro_x"] == 0.0)
    assert np.all(tr["gyro_z"] == 0.0)
    assert abs(tr["alt_m"].iloc[-1] - 8000.0) < 300.0
    assert tr["alt_m"].max() - 8000.0 < 1000.0


def test_rigid_wut_alpha_stays_within_5_to_20_deg(rigid_wut, rigid_wut_alpha):
    for run in (rigid_wut, rigid_wut_alpha):
        tr = run.truth
        alpha = np.rad2deg(tr["alpha"])
        hold = tr["load_factor_cmd"] >= tr["load_factor_cmd"].max() - 1e-9
        assert alpha.max() < 20.0 and alpha[hold].min() > 5.0
        assert np.rad2deg(tr["roll"].abs().max()) > 75.0
        assert np.abs(tr["gamma"]).max() < 0.02  # the turn stays level
        # a coordinated level turn: heading rate g sqrt(n^2 - 1) / V (in the hold)
        chi_dot = _d5(np.unwrap(tr["chi"].to_numpy()), 1.0 / 25.0)
        n, v = tr["load_factor"].to_numpy(), tr["airspeed_m_s"].to_numpy()
        turn = G0 * np.sqrt(np.clip(n**2 - 1.0, 0.0, None)) / v
        held = hold.to_numpy() & np.isfinite(chi_dot)
        np.testing.assert_allclose(chi_dot[held], turn[held], rtol=0.01)
    assert np.rad2deg(rigid_wut_alpha.truth["alpha"].max()) > 17.0  # wound up to near the limit
    assert rigid_wut.truth["load_factor"].max() > 6.95  # the g limit at Mach 0.8


@pytest.mark.parametrize("name", ["rigid_rc", "rigid_wut_alpha"])
def test_specific_force_and_rates_are_the_truth_kinematics(name, request):
    """``d v_ned/dt = R_nb f_b + g`` (Simpson over two steps; its error here is ~1e-4 m/s
    against changes of 0.6-5 m/s: a 1 % error in f_b would give ~1e-2) and the Euler-angle
    kinematics driven by the logged gyros (five-point derivative, truncation ~1e-4 rad/s)."""
    run = request.getfixturevalue(name)
    tr = run.truth
    dt = 1.0 / run.config.rate_hz
    r_nb = Rotation.from_euler("ZYX", tr[["yaw", "pitch", "roll"]].to_numpy().copy())
    acc = r_nb.apply(tr[["accel_x", "accel_y", "accel_z"]].to_numpy().copy()) + [0, 0, G0]
    v = tr[["vn", "ve", "vd"]].to_numpy()
    simpson = dt / 3 * (acc[:-2] + 4 * acc[1:-1] + acc[2:])
    assert np.abs(v[2:] - v[:-2] - simpson).max() < 3e-4
    phi, th = tr["roll"].to_numpy(), tr["pitch"].to_numpy()
    p, q, r = (tr[c].to_numpy() for c in ("gyro_x", "gyro_y", "gyro_z"))
    e_th = _d5(th, dt) - (q * np.cos(phi) - r * np.sin(phi))
    e_ph = _d5(phi, dt) - (p + np.tan(th) * (q * np.sin(phi) + r * np.cos(phi)))
    assert np.nanmax(np.abs(e_th)) < 2e-4 and np.nanmax(np.abs(e_ph)) < 2e-3
    # the specific force is (aero + thrust) / m in body axes
    qs = tr["qbar_pa"] * run.config.wing_area_m2
    m = run.config.mass_kg
    np.testing.assert_allclose(tr["accel_x"], (tr["cx"] * qs + tr["thrust_n"]) / m, atol=1e-9)
    np.testing.assert_allclose(tr["accel_z"], tr["cz"] * qs / m, atol=1e-9)


def test_rigid_wings_level_gyro_q_is_the_pitch_rate(rigid_rc):
    tr = rigid_rc.truth
    dth = _d5(tr["pitch"].to_numpy(), 1.0 / 25.0)
    np.testing.assert_allclose(tr["gyro_y"][2:-2], dth[2:-2], atol=2e-4)
    assert np.abs(tr["gyro_y"]).max() > 0.03  # the pull-ups do pitch


@pytest.mark.parametrize("name", ["rigid_rc", "rigid_wut"])
def test_rigid_drag_is_the_polar_truth(name, request):
    """Energy: ``D = T cos(alpha) - m (dV/dt + g sin(gamma))`` from the truth trajectory
    equals ``qbar S CD(CL, alpha, M)`` with the polar ``CD0 + k CL^2 + e alpha^2``."""
    run = request.getfixturevalue(name)
    tr, aero, af = run.truth, run.config.aero, run.config.airframe
    m, s = run.config.mass_kg, run.config.wing_area_m2
    a, mach = tr["alpha"].to_numpy(), tr["mach"].to_numpy()
    vdot = _d5(tr["airspeed_m_s"].to_numpy(), 1.0 / 25.0)
    implied = tr["thrust_n"] * np.cos(a) - m * (vdot + G0 * np.sin(tr["gamma"]))
    model = tr["qbar_pa"] * s * aero.cd_at_cl(tr["cl"], a, mach)
    np.testing.assert_allclose(implied[2:-2], model[2:-2], rtol=1e-6)
    np.testing.assert_allclose(tr["cd"], aero.cd_at_cl(tr["cl"], a, mach), rtol=1e-12)
    qhat = tr["gyro_y"] * af.chord_m / (2 * tr["airspeed_m_s"])
    np.testing.assert_allclose(
        tr["cl"], aero.cl(a, mach) + af.cl_q * qhat + af.cl_de * tr["elevator_rad"], atol=1e-12)
    np.testing.assert_allclose(-tr["cz"] * np.cos(a) + tr["cx"] * np.sin(a), tr["cl"], atol=1e-12)
    np.testing.assert_allclose(-tr["cx"] * np.cos(a) - tr["cz"] * np.sin(a), tr["cd"], atol=1e-12)
    nominal = aero.coefficients(run.config.mach)  # polar_truth keeps its meaning
    assert run.polar_truth()["cd0"] == float(nominal["cd0"])
    assert run.polar_truth()["k"] == float(nominal["k"])


def test_rigid_log_has_the_point_mass_columns(rigid_rc, rc, tmp_path):
    assert list(rigid_rc.log.columns) == list(rc.log.columns)
    write(rigid_rc, tmp_path / "rc.csv", tmp_path / "thrust.csv", tmp_path / "truth.csv")
    np.testing.assert_allclose(read(tmp_path / "rc.csv")["gyro_y"].to_numpy(),
                               rigid_rc.log["gyro_y"].to_numpy(), rtol=1e-9, atol=1e-12)
    assert "elevator_rad" in pd.read_csv(tmp_path / "truth.csv").columns
    assert set(rc.truth.columns) <= set(rigid_rc.truth.columns)
    assert {"elevator_rad", "load_factor_cmd"} <= set(rigid_rc.truth.columns)
    assert rigid_rc.thrust.index.equals(rigid_rc.log.index)


# --- push-over, sensor mismatch, wind, elevator column, the mismatch preset (issue 13) -------

@pytest.fixture(scope="module")
def rigid_po():
    return _rigid("po", 0.7)


def test_push_over_reaches_minus_half_g_and_tracks(rigid_po):
    """1 g -> 2 g -> -0.5 g -> 1 g at 0.3 g/s, wings level: the rigid body follows the
    schedule as in the RC (corner lag ~0.3 s x 0.3 g/s; measured 0.061 g at Mach 0.7, 0.003 g
    away from the corners), the flight path returns to level, the height and Mach stay sane."""
    tr = rigid_po.truth
    n, cmd = tr["load_factor"].to_numpy(), tr["load_factor_cmd"].to_numpy()
    assert cmd.min() == pytest.approx(-0.5) and cmd.max() == pytest.approx(2.0)
    assert n.min() <= -0.45 and n.max() >= 1.95
    err = n - cmd
    assert np.abs(err).max() < 0.1
    assert np.abs(err[_away_from_corners(tr, 2.0)]).max() < 0.02
    rate = np.abs(np.diff(cmd)) * 25.0
    assert rate.max() == pytest.approx(0.3, rel=1e-6)
    assert np.all(tr["roll"] == 0.0) and np.all(tr["gyro_z"] == 0.0)
    assert abs(np.rad2deg(tr["gamma"].iloc[-1])) < 1.0  # back to level
    assert 7900.0 < tr["alt_m"].min() and tr["alt_m"].max() < 9500.0
    np.testing.assert_allclose(tr["mach"], 0.7, atol=1e-4)
    assert np.rad2deg(tr["alpha"].min()) < -1.0  # negative lift in the push


def test_push_over_is_a_config_and_cli_choice(tmp_path):
    from hw_sim.fighter.__main__ import main
    from hw_sim.fighter.config import MANOEUVRES

    assert "po" in MANOEUVRES
    assert FighterConfig(manoeuvre="po").manoeuvre == "po"
    assert main([str(tmp_path), "--manoeuvres", "po", "--mach", "0.8", "--rate-hz", "10",
                 "--mismatch", "4"]) == 0
    log = read(tmp_path / "po_m0.8.csv")
    assert "elevator" in log.columns
    import json
    secrets = json.loads((tmp_path / "po_m0.8.secrets.json").read_text())
    assert 4.0 <= secrets["hidden_truth"]["x_vane_m"] <= 8.0
    assert secrets["terms_present"]["alpha^2"] is True


def _quiet_sensors(**kw):
    from hw_sim.fighter import FighterSensors

    zero = {f: 0.0 for f in ("accel_sigma_m_s2", "gyro_sigma_rad_s", "aoa_sigma_rad",
                             "euler_sigma_rad", "gps_vel_sigma_m_s", "gps_alt_sigma_m",
                             "airspeed_sigma_m_s", "baro_alt_sigma_m", "pressure_sigma_pa",
                             "temp_sigma_k", "elevator_sigma_rad")}
    return FighterSensors(**{**zero, **kw})


def test_vane_on_a_boom_reads_the_local_flow_angle():
    s = _quiet_sensors(x_vane_m=6.0, aoa_scale=1.03, aoa_bias_rad=0.004)
    run = simulate(FighterConfig(manoeuvre="rc", mach=0.7, rate_hz=25.0, sensors=s))
    tr = run.truth
    u, w, q = tr["u_m_s"].to_numpy(), tr["w_m_s"].to_numpy(), tr["gyro_y"].to_numpy()
    local = np.arctan2(w - q * 6.0, u)
    np.testing.assert_allclose(run.log["aoa"].to_numpy(), 1.03 * local + 0.004, atol=1e-12)
    # the boom matters where the aircraft pitches: q x / V up to ~1e-3 rad here
    assert np.abs(local - tr["alpha"].to_numpy()).max() > 5e-4


def test_wind_adds_to_the_ground_velocity_and_keeps_the_kinematics():
    wind = (6.0, -8.0, 0.0)
    calm = simulate(FighterConfig(manoeuvre="rc", mach=0.7, rate_hz=25.0))
    run = simulate(FighterConfig(manoeuvre="rc", mach=0.7, rate_hz=25.0, wind_ned_m_s=wind))
    tr = run.truth
    for ax, c, w in zip("ned", ("vn", "ve", "vd"), wind, strict=True):
        np.testing.assert_allclose(tr[c], tr[f"{c}_air"] + w, atol=1e-12)
        assert np.all(tr[f"wind_{ax}_m_s"] == w)
        np.testing.assert_allclose(tr[f"{c}_air"], calm.truth[c], atol=1e-9)  # air frame same
    t = tr["time_s"].to_numpy()
    np.testing.assert_allclose(tr["pos_n_m"], calm.truth["pos_n_m"] + 6.0 * t, atol=1e-6)
    np.testing.assert_allclose(tr["pos_e_m"], calm.truth["pos_e_m"] - 8.0 * t, atol=1e-6)
    np.testing.assert_allclose(tr["airspeed_m_s"], calm.truth["airspeed_m_s"], atol=1e-9)
    # d v_ned/dt = R_nb f_b + g with the ground velocity (Simpson over two steps)
    r_nb = Rotation.from_euler("ZYX", tr[["yaw", "pitch", "roll"]].to_numpy().copy())
    acc = r_nb.apply(tr[["accel_x", "accel_y", "accel_z"]].to_numpy().copy()) + [0, 0, G0]
    v = tr[["vn", "ve", "vd"]].to_numpy()
    simpson = (1 / 25.0) / 3 * (acc[:-2] + 4 * acc[1:-1] + acc[2:])
    assert np.abs(v[2:] - v[:-2] - simpson).max() < 3e-4
    assert run.hidden_truth()["wind_e_m_s"] == -8.0
    with pytest.raises(ValueError, match="^wind_ned_m_s: "):
        FighterConfig(wind_ned_m_s=(1.0, 2.0))


def test_point_mass_wind_moves_the_track():
    run = simulate(FighterConfig(manoeuvre="wut", mach=0.8, rate_hz=25.0, dynamics="point",
                                 wind_ned_m_s=(0.0, 10.0, 0.0)))
    tr = run.truth
    np.testing.assert_allclose(tr["ve"], tr["ve_air"] + 10.0, atol=1e-12)
    dt = 1 / 25.0
    np.testing.assert_allclose(np.gradient(tr["pos_e_m"], dt)[2:-2], tr["ve"][2:-2], rtol=2e-3,
                               atol=0.05)


def test_thrust_bias_scales_the_written_thrust():
    from hw_sim.fighter import FighterSensors

    cfg = FighterConfig(manoeuvre="wut", mach=0.8, rate_hz=25.0)
    biased = simulate(FighterConfig(manoeuvre="wut", mach=0.8, rate_hz=25.0,
                                    sensors=FighterSensors(thrust_bias_frac=0.03)))
    plain = simulate(cfg)
    np.testing.assert_allclose(biased.thrust, 1.03 * biased.truth["thrust_n"], rtol=1e-12)
    np.testing.assert_allclose(biased.truth["thrust_n"], plain.truth["thrust_n"], rtol=1e-12)
    pd.testing.assert_frame_equal(biased.log, plain.log)  # the other channels are untouched


def test_mismatch_preset_is_reproducible_per_seed_and_differs_between_seeds():
    from hw_sim.fighter import draw_mismatch, mismatch_config

    a, b, c = mismatch_config("rc", 0.7, 5), mismatch_config("rc", 0.7, 5), \
        mismatch_config("rc", 0.7, 6)
    assert a == b and a != c
    assert draw_mismatch(5) == draw_mismatch(5) != draw_mismatch(6)
    for seed in range(20):
        d = draw_mismatch(seed)
        assert all(abs(s - 1.0) <= 0.02 for s in d["accel_scale"])
        assert abs(d["aoa_scale"] - 1.0) <= 0.03 and abs(d["aoa_bias_rad"]) <= np.radians(0.5)
        assert 4.0 <= d["x_vane_m"] <= 8.0 and abs(d["thrust_bias_frac"]) <= 0.03
        assert np.hypot(*d["wind_ned_m_s"][:2]) <= 10.0 and d["wind_ned_m_s"][2] == 0.0
        assert 0.05 <= d["e_alpha2"] <= 0.1 and 5.0 <= d["cl_q"] <= 8.0
        assert 0.35 <= d["cl_de"] <= 0.45
    assert mismatch_config("wut", 0.9, 5).sensors == a.sensors  # one aircraft per seed


def test_mismatch_run_carries_its_secrets_and_flies():
    from hw_sim.fighter import mismatch_config

    run = simulate(mismatch_config("po", 0.8, 3, rate_hz=25.0))
    h, cfg = run.hidden_truth(), run.config
    assert h["x_vane_m"] == cfg.sensors.x_vane_m and h["cl_q"] == cfg.airframe.cl_q
    assert h["cl_de"] == cfg.airframe.cl_de and h["e_alpha2"] == cfg.aero.e_alpha2
    assert (h["wind_n_m_s"], h["wind_e_m_s"], h["wind_d_m_s"]) == cfg.wind_ned_m_s
    assert h["thrust_bias_frac"] == cfg.sensors.thrust_bias_frac
    assert h["k_apparent"] == pytest.approx(h["k"] + h["e_alpha2"] / h["cl_alpha"] ** 2)
    # a CD0 + k CL^2 fit to the truth sees k_apparent, not k (3-5 % above it)
    tr = run.truth
    basis = np.column_stack([np.ones(len(tr)), tr["cl"] ** 2])
    k_fit = np.linalg.lstsq(basis, tr["cd"], rcond=None)[0][1]
    assert k_fit == pytest.approx(h["k_apparent"], rel=0.015)  # 0.8 % here
    assert k_fit / h["k"] - 1.0 > 0.02
    present = run.terms_present()
    assert present == {"CL^2": True, "alpha^2": True, "Mach": False, "CL_alpha": True,
                       "CL_q": True, "CL_de": True, "CL_Mach": False}
    err = (tr["load_factor"] - tr["load_factor_cmd"]).to_numpy()
    assert np.abs(err).max() < 0.1 and tr["load_factor"].min() <= -0.45
    assert np.abs(tr.loc[tr["time_s"] < 2.0, "gyro_y"]).max() < 1e-9  # trimmed start
    qhat = tr["gyro_y"] * cfg.airframe.chord_m / (2 * tr["airspeed_m_s"])
    np.testing.assert_allclose(tr["cl"], cfg.aero.cl(tr["alpha"], tr["mach"])
                               + cfg.airframe.cl_q * qhat
                               + cfg.airframe.cl_de * tr["elevator_rad"], atol=1e-12)
    calm = simulate(FighterConfig(manoeuvre="po", mach=0.8, rate_hz=25.0, dynamics="point"))
    assert calm.terms_present()["CL_q"] is False
    assert calm.terms_present(rel_tol=0.0)["Mach"] is True  # the tables do vary with Mach


def test_elevator_column_round_trips_through_the_canonical_csv(rigid_rc, tmp_path):
    from estimation.logs import CANONICAL_COLUMNS

    assert CANONICAL_COLUMNS["elevator"].unit == "rad"
    lg, tr = rigid_rc.log, rigid_rc.truth
    resid = lg["elevator"].to_numpy() - tr["elevator_rad"].to_numpy()
    assert np.std(resid) == pytest.approx(np.radians(0.05), rel=0.1)
    write(rigid_rc, tmp_path / "rc.csv", tmp_path / "thrust.csv")
    back = read(tmp_path / "rc.csv")
    np.testing.assert_allclose(back["elevator"].to_numpy(), lg["elevator"].to_numpy(),
                               rtol=1e-9, atol=1e-15)
