"""Phase segmentation (estimation.phases) on synthetic flights whose phases are known.

The synthetic flight is built here: a 50 Hz IMU/attitude base, airspeed and throttle at 10 Hz,
GPS at 5 Hz, NaN between samples, 1 s linear transitions between scheduled phases, sensor
noise of a small UAV (pitot 0.3 m/s, GPS vertical speed 0.15 m/s, roll 0.02 rad).

Boundary tolerance: the steadiness gates use a centred ``window_s`` (4 s) window, so a gate
sees a 1 s transition while its centre is within ``window_s / 2 + 0.5 s`` of the nominal
boundary; a found edge may move by that much (2.5 s), never more.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation import logs
from estimation.phases import Phase, Segmentation, SegmentOptions, segment

G = 9.80665
R_EARTH = 6_371_008.8
# (label, t0, t1, airspeed m/s, throttle, bank rad, climb rate m/s)
SCHEDULE = (
    ("ground", 0.0, 20.0, 0.0, 0.0, 0.0, 0.0),
    ("climb", 20.0, 40.0, 14.0, 0.8, 0.0, 3.5),
    ("cruise", 40.0, 80.0, 14.0, 0.5, 0.0, 0.0),
    ("glide", 80.0, 120.0, 12.0, 0.0, 0.0, -1.0),
    ("turn", 120.0, 150.0, 14.0, 0.5, 0.45, 0.0),
    ("glide", 150.0, 172.0, 12.0, 0.0, 0.0, -1.0),
    ("flare", 172.0, 176.0, 9.0, 0.0, 0.0, -2.0),
    ("ground", 176.0, 200.0, 0.0, 0.0, 0.0, 0.0),
)
TRUTH = [(k, a, b) for k, a, b, *_ in SCHEDULE if k in ("glide", "cruise", "turn")]
EDGE_TOL_S = SegmentOptions().window_s / 2 + 0.5
AIRBORNE_TOL_S = 0.6  # the speed crosses its threshold inside the 1 s ramp, +- one 0.1 s bin
ALPHA_RAD = 0.08


def truth(imu_hz: float = 50.0) -> dict[str, np.ndarray]:
    """The scheduled flight's true time histories at ``imu_hz`` (no wind, no noise)."""
    dt = 1.0 / imu_hz
    t = np.arange(0.0, SCHEDULE[-1][2], dt)
    row = np.searchsorted([s[2] for s in SCHEDULE], t, side="right").clip(0, len(SCHEDULE) - 1)
    table = np.array([s[3:] for s in SCHEDULE])[row]
    k = int(imu_hz)  # a 1 s moving average makes 1 s linear transitions

    def ramp(x: np.ndarray) -> np.ndarray:
        return np.convolve(np.pad(x, (k // 2, k - 1 - k // 2), mode="edge"), np.ones(k) / k,
                           "valid")

    v, phi, climb = ramp(table[:, 0]), ramp(table[:, 2]), ramp(table[:, 3])
    r = np.where(v > 1, G * np.tan(phi) / np.maximum(v, 1), 0.0)  # coordinated turn
    return {"t": t, "v": v, "phi": phi, "climb": climb, "throttle": table[:, 1], "r": r,
            "psi": np.cumsum(r) * dt}


def flight(seed: int = 1, imu_hz: float = 50.0, wind_e_m_s: float = 2.0) -> pd.DataFrame:
    """A canonical FlightLog of ``SCHEDULE`` (NaN-padded slower sensors)."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / imu_hz
    tr = truth(imu_hz)
    t, v, phi, climb, thr, r, psi = (tr[k] for k in ("t", "v", "phi", "climb", "throttle",
                                                      "r", "psi"))
    vn, ve = v * np.cos(psi), v * np.sin(psi) + np.where(v > 1, wind_e_m_s, 0.0)
    n = t.size

    def every(x: np.ndarray, hz: float, noise: float) -> np.ndarray:
        out = np.full(n, np.nan)
        step = int(round(imu_hz / hz))
        out[::step] = x[::step] + rng.normal(0.0, noise, out[::step].size) if noise else \
            x[::step]
        return out

    lat = 43.46 + np.degrees(np.cumsum(vn) * dt / R_EARTH)
    lon = 1.27 + np.degrees(np.cumsum(ve) * dt / R_EARTH / math.cos(math.radians(43.46)))
    return pd.DataFrame({
        "roll": phi + rng.normal(0, 0.02, n), "pitch": 0.05 + rng.normal(0, 0.01, n),
        "yaw": np.angle(np.exp(1j * psi)),
        "gyro_y": rng.normal(0, 0.01, n),
        "gyro_z": r * np.cos(phi) + rng.normal(0, 0.01, n),
        "airspeed_m_s": every(v, 10, 0.3), "throttle": every(thr, 10, 0.0),
        "aoa": every(np.full(n, ALPHA_RAD), 10, 0.01),
        "vn": every(vn, 5, 0.1), "ve": every(ve, 5, 0.1), "vd": every(-climb, 5, 0.15),
        "alt_m": every(100 + np.cumsum(climb) * dt, 5, 0.5),
        "lat_deg": every(lat, 5, 0.0), "lon_deg": every(lon, 5, 0.0),
    }, index=pd.Index(t, name="time_s"))


@pytest.fixture(scope="module")
def log() -> pd.DataFrame:
    return flight()


@pytest.fixture(scope="module")
def seg(log: pd.DataFrame) -> Segmentation:
    return segment(log)


def flying(seg: Segmentation) -> list[Phase]:
    return [p for p in seg.phases if p.kind != "airborne"]


def assert_matches_truth(seg: Segmentation, truth=TRUTH, tol: float = EDGE_TOL_S) -> None:
    found = flying(seg)
    assert [p.kind for p in found] == [k for k, _, _ in truth], seg.to_frame()
    for p, (_, t0, t1) in zip(found, truth, strict=True):
        assert abs(p.t_start_s - t0) <= tol and abs(p.t_end_s - t1) <= tol, (p, t0, t1)


def test_synthetic_phases_found_with_boundaries(seg: Segmentation) -> None:
    assert_matches_truth(seg)
    (air,) = seg.airborne
    assert abs(air.t_start_s - 20.0) <= AIRBORNE_TOL_S
    assert abs(air.t_end_s - 176.0) <= AIRBORNE_TOL_S
    assert seg.unavailable == {}
    assert seg.ground_level_m == pytest.approx(100.0, abs=0.5)


def test_phase_figures(seg: Segmentation) -> None:
    cruise, glide1, turn, glide2 = flying(seg)
    # means of ~300 pitot samples with 0.3 m/s noise: standard error 0.02 m/s
    assert glide1.mean_airspeed_m_s == pytest.approx(12.0, abs=0.1)
    assert cruise.mean_airspeed_m_s == pytest.approx(14.0, abs=0.1)
    assert glide1.airspeed_std_m_s == pytest.approx(0.3, abs=0.08)
    assert glide1.mean_climb_rate_m_s == pytest.approx(-1.0, abs=0.05)
    assert glide1.altitude_change_m == pytest.approx(-glide1.duration_s, abs=2.0)
    assert cruise.mean_throttle == pytest.approx(0.5, abs=1e-9)
    assert glide1.mean_throttle == 0.0
    assert glide2.mean_alpha_rad == pytest.approx(ALPHA_RAD, abs=0.005)
    # the std is of 0.1 s bin means: 5 roll samples of 0.02 rad noise per bin
    assert abs(glide1.mean_bank_rad) < 0.01
    assert glide1.bank_std_rad == pytest.approx(0.02 / math.sqrt(5), rel=0.2)
    # a 0.45 rad banked turn at 14 m/s, psi_dot = g tan(phi) / V, over the phase found
    tr = truth()
    inside = (tr["t"] >= turn.t_start_s) & (tr["t"] < turn.t_end_s)
    assert turn.mean_bank_rad == pytest.approx(tr["phi"][inside].mean(), abs=0.01)
    assert turn.mean_turn_rate_rad_s == pytest.approx(tr["r"][inside].mean(), rel=0.02)
    psi = np.interp([turn.t_start_s, turn.t_end_s], tr["t"], tr["psi"])
    assert turn.heading_change_rad == pytest.approx(psi[1] - psi[0], rel=0.02)
    assert turn.n_samples == pytest.approx(turn.duration_s * 50, abs=2)


def test_to_frame_to_dict_and_labels(seg: Segmentation) -> None:
    frame = seg.to_frame()
    assert list(frame["kind"]) == ["airborne", "cruise", "glide", "turn", "glide"]
    assert {f.name for f in dataclasses.fields(Phase)} == set(frame.columns)
    d = json.loads(json.dumps(seg.to_dict(), allow_nan=False))
    assert d["schema"] == "benchctl.phases/1"
    assert d["options"]["bank_limit_rad"] == 0.2
    assert d["phases"][2]["kind"] == "glide"
    assert d["sources"]["climb_rate_m_s"] == "-vd"
    assert list(seg.label_at([10.0, 60.0, 100.0, 135.0, 160.0, 190.0])) == \
        ["", "cruise", "glide", "turn", "glide", ""]
    track_glide = seg.track["phase"] == "glide"
    assert track_glide.sum() * 0.1 == pytest.approx(sum(p.duration_s for p in
                                                        seg.of_kind("glide")), abs=0.3)
    with pytest.raises(ValueError, match="phase kind must be one of"):
        seg.of_kind("climb")


def test_options_change_the_result(log: pd.DataFrame) -> None:
    no_turns = segment(log, SegmentOptions(turn_rate_min_rad_s=0.5))  # the turn is 0.34 rad/s
    assert not no_turns.of_kind("turn")
    assert len(no_turns.of_kind("glide")) == 2
    long_only = segment(log, SegmentOptions(min_duration_s=33.0))
    assert [p.kind for p in flying(long_only)] == ["cruise", "glide"]
    # 0.5 throttle counts as idle: the level powered cruise becomes a "glide"
    idle = segment(log, SegmentOptions(idle_throttle=0.6))
    assert [p.kind for p in flying(idle)] == ["glide", "glide", "turn", "glide"]
    assert not idle.of_kind("cruise")
    # a 0.1 rad bank limit is 5 sigma of the 0.02 rad roll noise: same phases
    assert_matches_truth(segment(log, SegmentOptions(bank_limit_rad=0.1)))
    # a 0.03 m/s airspeed-std gate is far below the 0.3 m/s pitot noise: no steady phases
    strict = segment(log, SegmentOptions(airspeed_std_max_m_s=0.03))
    assert [p.kind for p in flying(strict)] == ["turn"]


def test_current_replaces_a_missing_throttle(log: pd.DataFrame) -> None:
    powered = log.drop(columns="throttle").assign(current_a=0.4 + 20.0 * log["throttle"])
    seg = segment(powered)
    assert_matches_truth(seg)
    assert seg.sources["current_a"] == "current_a"
    assert any("used current_a" in n for n in seg.notes)
    assert seg.of_kind("cruise")[0].mean_current_a == pytest.approx(10.4, abs=1e-6)


def test_no_throttle_nor_current_makes_glides_impossible(log: pd.DataFrame) -> None:
    seg = segment(log.drop(columns="throttle"))
    assert not seg.of_kind("glide")
    assert "throttle or current_a" in seg.unavailable["glide"]
    note = next(n for n in seg.notes if n.startswith("glide: not detected"))
    assert "airspeed_m_s" in note and "throttle" not in note.split("the log has:")[1]
    with pytest.raises(ValueError, match="glide detection impossible: needs throttle or "
                       "current_a"):
        seg.require("glide")
    seg.require("turn", "cruise")  # still possible
    # cruise is then judged on altitude and airspeed only: the level cruise and turn remain
    assert seg.of_kind("cruise") and seg.of_kind("turn")
    assert any("throttle steadiness not checked" in n for n in seg.notes)


def test_no_speed_at_all_is_a_clear_error(log: pd.DataFrame) -> None:
    with pytest.raises(ValueError, match=r"needs airspeed_m_s or vn and ve \(it has: roll"):
        segment(log.drop(columns=["airspeed_m_s", "vn", "ve"]))


def test_turn_rate_fallbacks(log: pd.DataFrame) -> None:
    gyro = segment(log.drop(columns="yaw"))
    assert gyro.sources["turn_rate_rad_s"].startswith("(gyro_y sin(roll)")
    assert_matches_truth(gyro)
    # GPS course rate: the 2 m/s wind makes it differ from the heading rate inside a circle
    # (ground speed 12-16 m/s), yet the turn is found and level phases stay level
    course = segment(log.drop(columns=["yaw", "gyro_y", "gyro_z"]))
    assert course.sources["turn_rate_rad_s"] == "d(atan2(ve, vn))/dt"
    assert_matches_truth(course)


def test_ground_speed_stands_in_for_airspeed(log: pd.DataFrame) -> None:
    seg = segment(log.drop(columns="airspeed_m_s"))
    assert all(math.isnan(p.mean_airspeed_m_s) for p in seg.phases)
    assert any("ground speed" in n for n in seg.notes)
    (air,) = seg.airborne  # ground speed >= 5 m/s, with a 2 m/s wind
    assert abs(air.t_start_s - 20.0) <= 1.0 and abs(air.t_end_s - 176.0) <= 1.0
    assert [p.kind for p in flying(seg)] == ["cruise", "glide", "turn", "glide"]


def test_altitude_integrated_from_vd(log: pd.DataFrame) -> None:
    seg = segment(log.drop(columns="alt_m"))
    assert seg.sources["altitude_m"] == "integral(-vd) dt"
    glide = seg.of_kind("glide")[0]
    assert glide.altitude_change_m == pytest.approx(-glide.duration_s, abs=1.5)


def test_nan_runs_split_or_are_bridged(log: pd.DataFrame) -> None:
    hole = log.copy()
    hole.loc[(hole.index >= 95.0) & (hole.index < 100.0), "airspeed_m_s"] = np.nan
    seg = segment(hole)  # 5 s without airspeed > max_gap_s (2 s): the glide is cut there
    g = seg.of_kind("glide")
    assert len(g) == 3
    assert g[0].t_end_s <= 95.0 + EDGE_TOL_S and g[1].t_start_s >= 100.0 - EDGE_TOL_S
    assert all(not (p.t_start_s < 97.5 < p.t_end_s) for p in g)
    short = log.copy()
    short.loc[(short.index >= 95.0) & (short.index < 96.5), "airspeed_m_s"] = np.nan
    assert_matches_truth(segment(short))  # 1.5 s is interpolated across


def test_throttle_held_between_slow_samples(log: pd.DataFrame) -> None:
    slow = log.copy()
    keep = np.isclose(np.mod(slow.index.to_numpy(), 1.0), 0.0, atol=1e-9)  # throttle at 1 Hz
    slow.loc[~keep, "throttle"] = np.nan
    assert_matches_truth(segment(slow))


def test_fast_log_gives_the_same_phases() -> None:
    fast = segment(flight(seed=3, imu_hz=200.0))
    assert_matches_truth(fast)
    assert fast.of_kind("glide")[0].n_samples == pytest.approx(
        fast.of_kind("glide")[0].duration_s * 200, abs=2)


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="must be a pandas DataFrame"):
        segment(np.zeros((5, 2)))  # type: ignore[arg-type]
    back = pd.DataFrame({"airspeed_m_s": [10.0, 11.0, 12.0]}, index=[0.0, 2.0, 1.0])
    with pytest.raises(ValueError, match=r"time_s must be strictly increasing: t\[2\] = 1.0"):
        segment(back)
    with pytest.raises(ValueError, match="has 1 rows"):
        segment(pd.DataFrame({"airspeed_m_s": [10.0]}, index=[0.0]))
    with pytest.raises(ValueError, match="SegmentOptions.bank_limit_rad must be >= 0"):
        SegmentOptions(bank_limit_rad=-0.1)
    with pytest.raises(ValueError, match="SegmentOptions.window_s = 0.1 s holds fewer"):
        SegmentOptions(window_s=0.1)
    with pytest.raises(ValueError, match="SegmentOptions.rate_hz must be finite"):
        SegmentOptions(rate_hz=math.nan)
    with pytest.raises(ValueError, match="airspeed_min_m_s must be below"):
        SegmentOptions(airspeed_min_m_s=30.0)


def test_ground_only_log_has_no_phases() -> None:
    t = np.arange(0.0, 60.0, 0.1)
    still = pd.DataFrame({"airspeed_m_s": np.full(t.size, 1.0), "vn": 0.2, "ve": 0.0,
                          "vd": 0.0, "throttle": 0.0}, index=pd.Index(t, name="time_s"))
    seg = segment(still)
    assert seg.phases == ()
    assert any(n.startswith("airborne: no flight found") for n in seg.notes)


def test_fast_car_ride_is_not_a_flight(log: pd.DataFrame) -> None:
    car = log.assign(alt_m=log["alt_m"] * 0 + 100.0, vd=log["vd"] * 0)
    assert segment(car).airborne == ()
    assert len(segment(car, SegmentOptions(airborne_min_height_m=0.0)).airborne) == 1


def test_enac_flight_airborne(enac_dir) -> None:
    """The real ENAC Paparazzi flight (cite: ENAC UAV lab, enacuavlab/UKF_Wind_Estimation):
    PROVENANCE.md gives airspeed > 8 m/s for t = 287-636 s."""
    seg = segment(logs.read(enac_dir / "export_wind_est.csv"))
    (air,) = seg.airborne
    assert air.t_start_s == pytest.approx(287.0, abs=3.0)
    assert air.t_end_s == pytest.approx(636.0, abs=3.0)
    assert air.mean_airspeed_m_s == pytest.approx(13.0, abs=1.0)  # median 13.1 m/s
    turns = seg.of_kind("turn")
    assert sum(p.duration_s for p in turns) > 0.4 * air.duration_s  # it flew circles
    assert "glide" in seg.unavailable  # no throttle or current in this log


def test_simulator_phases_match_truth() -> None:
    """The motor-glider simulator (hw_sim.flight) flies a card of cruise, glide, circle,
    glide, cruise in a steady 3 m/s wind; its truth names each sample's plan phase.

    Reference labels: the plan's kind, except where the true heading rate (its 4 s centred
    mean, as the segmentation uses) is at least ``turn_rate_min_rad_s``: the autopilot's
    heading reversals at the start of a glide or cruise are turns, by definition. Each found
    edge may move by ``EDGE_TOL_S`` (see the module docstring), so a kind's IoU is at least
    ``1 - (number of edges) * EDGE_TOL_S / (its reference duration)``; precision (the share
    of samples labelled a kind that are that kind) must be near 1.
    """
    from hw_sim.flight.plan import Phase as PlanPhase
    from hw_sim.flight.plan import Plan, WindSpec
    from hw_sim.flight.sim import simulate

    plan = Plan(name="segmentation test card", start_altitude_agl_m=300.0,
                start_airspeed_m_s=13.0, wind=WindSpec(north_m_s=-1.5, east_m_s=2.6),
                phases=(PlanPhase("cruise", 30.0, airspeed_m_s=13.0, heading_deg=0.0),
                        PlanPhase("glide", 40.0, airspeed_m_s=12.0, heading_deg=180.0),
                        PlanPhase("circle", 30.0, airspeed_m_s=12.0, bank_deg=-25.0),
                        PlanPhase("glide", 30.0, airspeed_m_s=14.0),
                        PlanPhase("cruise", 30.0, throttle=0.6, heading_deg=0.0)))
    run = simulate(plan, seed=2)
    seg = segment(run.log)
    (air,) = seg.airborne  # the simulator starts and ends in the air
    assert air.duration_s == pytest.approx(plan.duration_s, abs=0.1)

    truth = run.truth
    t = truth.index.to_numpy()
    dt = float(t[1] - t[0])
    opts = SegmentOptions()
    plan_kind = np.array([p.kind for p in plan.phases])[truth["phase_index"].to_numpy()]
    plan_kind = np.where(plan_kind == "circle", "turn", plan_kind)
    rate = pd.Series(np.gradient(np.unwrap(truth["yaw"].to_numpy()), dt)).rolling(
        int(round(opts.window_s / dt)), center=True, min_periods=1).mean().to_numpy()
    ref = np.where(np.abs(rate) >= opts.turn_rate_min_rad_s, "turn", plan_kind)
    found = seg.label_at(t)
    for kind in ("glide", "cruise", "turn"):
        r, f = ref == kind, found == kind
        edges = 2 * int(np.sum(np.diff(r.astype(int)) == 1) + r[0])
        iou = (r & f).sum() / (r | f).sum()
        assert iou >= 1 - edges * EDGE_TOL_S / (r.sum() * dt), (kind, iou)
        assert (r & f).sum() / f.sum() >= 0.97, kind


def _phase_table(seg: Segmentation, shift_s: float = 0.0) -> list[tuple]:
    return [(p.kind, round(p.t_start_s - shift_s, 6), round(p.t_end_s - shift_s, 6),
             p.n_samples) for p in seg.phases]


def test_an_absurd_last_time_stamp_costs_a_few_bins_and_changes_no_phase(
        log: pd.DataFrame, seg: Segmentation) -> None:
    """Issue 16: a last time_s of 1e7 s made the grid 1e8 bins (MemoryError under 4 GB)."""
    from estimation.phases.signals import hole_bins

    absurd = pd.concat([log, log.iloc[[-1]].set_axis(pd.Index([1e7], name="time_s"))])
    got = segment(absurd)
    grid = got.track.index.to_numpy()
    assert grid.size <= seg.track.index.size + hole_bins(SegmentOptions()) + 1
    assert np.all(np.diff(grid) > 0) and grid[-1] == pytest.approx(1e7, abs=0.1)
    phases = _phase_table(got)
    assert phases == _phase_table(seg)  # the lone row at 1e7 s is on the ground: no phase
    (note,) = [n for n in got.notes if n.startswith("time base:")]
    assert "longest 9.9998e+06 s" in note


def test_two_flights_far_apart_segment_as_each_alone(log: pd.DataFrame,
                                                     seg: Segmentation) -> None:
    """A 10^5 s hole between two copies of the flight: the grid skips it and each copy
    gets exactly the phases the flight gets alone (same times, shifted)."""
    shift = 1e5 + 0.02  # a whole number of 50 Hz rows, not of 0.1 s bins
    second = log.set_axis(pd.Index(log.index.to_numpy() + shift, name="time_s"))
    both = segment(pd.concat([log, second]))
    alone = _phase_table(seg)
    first_half = [p for p in both.phases if p.t_end_s < shift]
    second_half = [p for p in both.phases if p.t_start_s >= shift]
    assert len(first_half) + len(second_half) == len(both.phases)
    assert _phase_table(dataclasses.replace(both, phases=tuple(first_half))) == alone
    shifted = _phase_table(dataclasses.replace(both, phases=tuple(second_half)), shift)
    assert [p[0] for p in shifted] == [p[0] for p in alone]
    for (_, a0, a1, n0), (_, b0, b1, n1) in zip(alone, shifted, strict=True):
        assert abs(a0 - b0) <= 0.1 + 1e-6 and abs(a1 - b1) <= 0.1 + 1e-6  # one bin
        assert abs(n0 - n1) <= 5 + 1  # one bin of 50 Hz rows
    assert both.track.index.size < 2 * seg.track.index.size + 100


def test_a_log_too_long_for_the_grid_is_refused_before_allocating() -> None:
    from estimation.phases.signals import MAX_GRID_BINS, hole_bins

    per_row = hole_bins(SegmentOptions()) + 1  # rows 1000 s apart: each a shortened hole
    n = MAX_GRID_BINS // per_row + 2
    t = np.arange(n) * 1000.0
    sparse = pd.DataFrame({"airspeed_m_s": np.full(n, 15.0)}, index=pd.Index(t, name="time_s"))
    with pytest.raises(ValueError, match=r"needs [\d,]+ bins of 1/10 s, more than the "
                                         r"segmentation's 2,000,000"):
        segment(sparse)


@settings(max_examples=60, deadline=None, database=None)
@given(st.lists(st.one_of(st.floats(0.001, 0.5), st.floats(0.5, 1e9)), min_size=1,
                max_size=60))
def test_bin_layout_keeps_every_row_in_its_true_bin(steps: list[float]) -> None:
    """For any increasing times: each row lands in a bin whose centre is its own bin's
    (t0 + (floor((t - t0) rate) + 0.5) / rate), the centres increase, and the grid holds at
    most rows x (hole_bins + 1) bins whatever the span."""
    from estimation.phases.signals import bin_layout, hole_bins

    t = 100.0 + np.concatenate(([0.0], np.cumsum(steps)))
    rate, hole = 10.0, hole_bins(SegmentOptions())
    k, centre, holes = bin_layout(t, rate, hole)
    assert centre.size <= t.size * (hole + 1)
    assert np.all(np.diff(centre) > 0) and np.all(np.diff(k) >= 0)
    true_bin = np.floor((t - t[0]) * rate)  # the bin of the uncut grid
    np.testing.assert_array_equal(np.round((centre[k] - t[0]) * rate - 0.5), true_bin)
    gaps = np.diff(np.floor((t - t[0]) * rate))
    assert len(holes) == int(np.count_nonzero(gaps > hole + 1))
