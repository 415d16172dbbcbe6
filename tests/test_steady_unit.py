"""The steady-state detector on simulated time (window coverage, drift tolerance, NaN,
settle minimum and timeout) and the averager's SteadyPoint. No sleeps, no threads: sample
times are multiples of 1/256 s, exact in binary floating point."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from benchctl import samples as bs
from benchctl.bench.steady import SteadyDetector, average_point
from benchctl.plan.spec import SettleSpec

DT = 1 / 256


class SimClock:
    """Simulated host time: a value the test moves."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def lc(t: float, thrust: float) -> bs.LoadCellSample:
    return bs.LoadCellSample(t, "daq", thrust, 0.1, 0, 0, int(t * 1e6), t)


def tach(t: float, rpm: float) -> bs.RpmSample:
    return bs.RpmSample(t, "daq", rpm, int(6e7 / rpm) if rpm else 0, int(t * 1e6), t)


def first_steady(det: SteadyDetector, clock: SimClock, thrust, rpm, n: int,
                 stop: bool = True) -> float | None:
    """Feed one lc and one tach sample per tick of DT (the clock at the sample time) for
    ``n`` ticks; the first time the detector says steady (``stop``: return then)."""
    first = None
    for k in range(n):
        clock.t = t = k * DT
        det.add([lc(t, thrust(t)), tach(t, rpm(t))])
        if first is None and det.status() == "steady":
            first = t
            if stop:
                break
    return first


#: a full window at 1/256 s holds 129 samples, 64 before the middle and 65 from it on: the
#: half means of a ramp of slope a are a (W / 2 + DT / 2) apart
HALF_GAP_S = 0.25 + DT / 2


def detector(clock: SimClock, **kw: float) -> SteadyDetector:
    args = {"window_s": 0.5, "rpm_tol": 0.005, "thrust_tol_n": 0.02} | kw
    return SteadyDetector(args.pop("window_s"), args.pop("rpm_tol"), args.pop("thrust_tol_n"),
                          clock=clock, **args)


def test_constant_signals_are_steady_once_the_window_is_90_percent_covered() -> None:
    """W = 0.5 s: the first sample with t - t_first >= 0.45 s is t = 116/256 s (0.453);
    at 115/256 s (0.449) the window is not yet covered."""
    clock = SimClock()
    det = detector(clock)
    assert first_steady(det, clock, lambda t: 5.0, lambda t: 7000.0, 400) == 116 * DT


def test_a_thrust_ramp_is_steady_below_the_tolerance_and_not_above() -> None:
    """A ramp of slope a moves the half-window means by a (W / 2 + DT / 2), 0.252 a for
    W = 0.5 s: 0.07 N/s (0.0176 N) passes the 0.02 N tolerance, 0.1 N/s (0.0252 N) never."""
    for slope, expect in ((0.07, True), (0.1, False)):
        clock = SimClock()
        det = detector(clock)
        got = first_steady(det, clock, lambda t, a=slope: 5.0 + a * t, lambda t: 7000.0, 1024,
                           stop=False)
        assert (got is not None) is expect, slope
        assert det.state().thrust_change_n == pytest.approx(slope * HALF_GAP_S, rel=1e-9)
        assert det.state().steady is expect


def test_the_rpm_tolerance_is_relative() -> None:
    """0.5 % of the second half's mean: a ramp of 120 rpm/s from 7000 rpm moves the half
    means 30 rpm (0.42 % of ~7170 rpm), steady; 160 rpm/s moves 40 rpm (0.55 %), never."""
    results = {}
    end = 399 * DT
    for slope in (120.0, 160.0):
        clock = SimClock()
        det = detector(clock)
        results[slope] = first_steady(det, clock, lambda t: 5.0,
                                      lambda t, a=slope: 7000.0 + a * t, 400, stop=False)
        second_half_mean = 7000.0 + slope * (end - 0.125)
        assert det.state().rpm_change_rel == pytest.approx(
            slope * HALF_GAP_S / second_half_mean, rel=1e-9)
    assert results[120.0] == 116 * DT and results[160.0] is None


def test_a_nan_sample_keeps_the_window_unsteady_until_it_leaves() -> None:
    """One NaN thrust at t = 1 s: not steady from then until the NaN is older than the
    window (t > 1.5 s), steady again at the first sample after."""
    clock = SimClock()
    det = detector(clock)
    states = {}
    for k in range(600):
        clock.t = t = k * DT
        det.add([lc(t, math.nan if k == 256 else 5.0), tach(t, 7000.0)])
        states[k] = det.status()
    assert states[255] == "steady" and states[256] == "settling"
    assert all(states[k] == "settling" for k in range(256, 385))
    assert states[385] == "steady"  # 385/256 s - 0.5 s > 1 s: the NaN has left


def test_a_stream_that_stops_is_not_steady() -> None:
    """Steady signals that stop at t = 1 s: once the clock is W / 2 past the last sample,
    the second half is empty and the point is not steady, however long one waits."""
    clock = SimClock()
    det = detector(clock)
    assert first_steady(det, clock, lambda t: 5.0, lambda t: 7000.0, 257) is not None
    clock.t = 1.0 + 0.25 + DT
    assert det.status() == "settling" and det.state().thrust_change_n == math.inf


def test_settle_minimum_timeout_fixed_and_restart() -> None:
    """min_s 1 s: steady signals wait until e = 1 s; a drift times out at max_s = 2 s;
    fixed: steady at min_s whatever the drift; restart counts from the clock's now."""
    clock = SimClock()
    det = detector(clock, min_s=1.0, max_s=2.0)
    assert first_steady(det, clock, lambda t: 5.0, lambda t: 7000.0, 400) == 1.0
    clock = SimClock()
    det = detector(clock, min_s=1.0, max_s=2.0)
    statuses = []
    for k in range(600):
        clock.t = t = k * DT
        det.add([lc(t, 5.0 + 0.5 * t), tach(t, 7000.0)])
        statuses.append(det.status())
    assert statuses.index("timeout") == 512 and "steady" not in statuses
    clock.t = 10.0
    det.restart()
    assert det.started == 10.0 and det.status(10.5) == "settling" and not det.thrust.t
    spec = SettleSpec(mode="fixed", fixed_s=0.75, max_s=5.0)
    fixed = SteadyDetector.from_spec(spec, clock)
    assert (fixed.status(10.5), fixed.status(10.75)) == ("settling", "steady")
    auto = SteadyDetector.from_spec(SettleSpec(), clock)
    assert (auto.min_s, auto.max_s, auto.thrust.span_s, auto.fixed) == (0.5, 5.0, 0.5, False)


def window_samples() -> list[bs.Sample]:
    out: list[bs.Sample] = []
    for k in range(8):
        t = k / 8
        out.append(lc(t, 4.0 + 0.1 * k))  # mean 4.35, std 0.2449
        out.append(bs.PowerSample(t, "daq", 12.0, 8.0 + (k % 2), 0, t))
        out.append(bs.AirSample(t, "daq", 0.3 * (-1) ** k, 293.15, 101325.0, 1.2,
                                math.sqrt(0.6 / 1.2) if k % 2 == 0 else 0.0, 0, t))
        out.append(bs.EscTelemetrySample(t, "esc", 12.0, 8.0, 6100.0, 310.0 + k, 1.0, 0))
    out.append(tach(0.5, 0.0))  # the board's "stopped" (period 0): left out
    return out


def test_average_point_means_stds_and_the_airspeed_of_the_mean_pressure() -> None:
    """Pitot dp alternating +-0.3 Pa around 0: the airspeed of the mean dp is 0, where the
    mean of per-sample airspeeds would be 0.35 m/s; no tach reading: the ESC's rpm."""
    p = average_point(window_samples(), 1300, 0.254)
    assert isinstance(p, bs.SteadyPoint)
    assert p.thrust_n == pytest.approx(4.35) and p.thrust_n_std == pytest.approx(
        float(np.std([4.0 + 0.1 * k for k in range(8)], ddof=1)))
    assert (p.current_a, p.voltage_v, p.voltage_v_std) == (8.5, 12.0, 0.0)
    assert p.airspeed_m_s == 0.0 and p.dynamic_pressure_pa == pytest.approx(0.0, abs=1e-15)
    assert p.rpm == 6100.0 and p.esc_temperature_k == 313.5
    assert (p.n_samples, p.n_air_samples, p.pwm_us, p.prop_diameter_m) == (8, 8, 1300.0, 0.254)
    assert p.step is None and p["thrust_n"] == p.thrust_n
    with pytest.raises(KeyError):
        p["j"]
    with pytest.raises(AttributeError):
        p.thrust_n = 1.0  # type: ignore[misc]
    q = dataclasses.replace(p, step=4, steady=True)
    assert (q.step, q.steady, q.thrust_n, p.step) == (4, True, p.thrust_n, None)


def test_average_point_of_an_empty_window() -> None:
    p = average_point([], 1000, 0.254)
    assert p.rpm == 0.0 and math.isnan(p.thrust_n) and math.isnan(p.rpm_std)
    assert p.n_samples == 0 and p.dynamic_pressure_pa is None
    rec = p.to_record()
    assert "dynamic_pressure_pa" not in rec and "step" not in rec and rec["n_samples"] == 0.0
