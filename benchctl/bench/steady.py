"""Steady-state detection for a held set point, and the steady-point averages.

A point is steady when, over the last window W, the mean of the second half differs from the
mean of the first half by no more than the tolerance, for RPM (relative) and thrust
(absolute):

    |mean(x[t-W/2, t]) - mean(x[t-W, t-W/2])| <= tol

The half-window means average out the sample noise (a 1 kHz load cell with 0.02 N noise has
a half-window mean uncertain by about 0.02 / sqrt(500) N), so the test sees drift (the rotor
and the tunnel still moving) rather than noise. A window less than 90 % covered by samples
is not steady.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


class Window:
    """Samples (t, x) of the last ``span_s`` seconds."""

    def __init__(self, span_s: float) -> None:
        self.span_s = span_s
        self.t: deque[float] = deque()
        self.x: deque[float] = deque()

    def add(self, t: float, x: float) -> None:
        self.t.append(t)
        self.x.append(x)
        while self.t and self.t[0] < t - self.span_s:
            self.t.popleft()
            self.x.popleft()

    def clear(self) -> None:
        self.t.clear()
        self.x.clear()

    def half_means(self, now: float) -> tuple[float, float, float] | None:
        """(first-half mean, second-half mean, coverage) or None if a half is empty."""
        if not self.t:
            return None
        t = np.fromiter(self.t, float, len(self.t))
        x = np.fromiter(self.x, float, len(self.x))
        mid = now - self.span_s / 2
        a, b = x[t < mid], x[t >= mid]
        if a.size == 0 or b.size == 0:
            return None
        return float(a.mean()), float(b.mean()), (t[-1] - t[0]) / self.span_s


@dataclass(frozen=True)
class SteadyState:
    steady: bool
    rpm_change_rel: float
    thrust_change_n: float


def steady_state(
    rpm: Window, thrust: Window, now: float, rpm_tol: float, thrust_tol_n: float
) -> SteadyState:
    """Apply the two-half-window drift test to RPM and thrust."""
    r, f = rpm.half_means(now), thrust.half_means(now)
    if r is None or f is None:
        return SteadyState(False, float("inf"), float("inf"))
    d_rpm = abs(r[1] - r[0]) / max(abs(r[1]), 1.0)
    d_thrust = abs(f[1] - f[0])
    covered = min(r[2], f[2]) >= 0.9
    return SteadyState(covered and d_rpm <= rpm_tol and d_thrust <= thrust_tol_n, d_rpm, d_thrust)


def average_point(samples: list, pulse_us: int, prop_diameter_m: float) -> dict[str, float]:
    """The steady point of ARCHITECTURE.md from the samples of one dwell window.

    Means (and standard deviations ``*_std``, ddof 1) of airspeed and density (pitot),
    rpm (optical tach; the ESC's telemetry rpm where the board has no tach data), thrust and
    torque (load cells), voltage and current (power monitor); ``n_samples`` is the number of
    load-cell samples averaged. The airspeed is V = sqrt(2 mean(dp) / mean(rho)), from the
    mean dynamic pressure: the mean of per-sample sqrt(2 dp / rho) is biased upwards at low
    speed, where the pressure noise is comparable to dp (at 0 m/s by about 0.2 m/s for a
    0.3 Pa sensor noise)."""
    cols: dict[str, list[float]] = {k: [] for k in (
        "airspeed_m_s", "rho_kg_m3", "rpm", "thrust_n", "torque_nm", "voltage_v", "current_a",
        "esc_rpm", "esc_temperature_k", "dp")}
    for s in samples:
        k = s.kind
        if k == "lc":
            cols["thrust_n"].append(s.thrust_n)
            cols["torque_nm"].append(s.torque_nm)
        elif k == "pwr":
            cols["voltage_v"].append(s.voltage_v)
            cols["current_a"].append(s.current_a)
        elif k == "rpm" and s.period_us > 0:
            cols["rpm"].append(s.rpm)
        elif k == "air":
            cols["airspeed_m_s"].append(s.airspeed_m_s)
            cols["rho_kg_m3"].append(s.density_kg_m3)
            cols["dp"].append(s.dynamic_pressure_pa)
        elif k == "esc":
            cols["esc_rpm"].append(s.rpm)
            cols["esc_temperature_k"].append(s.temperature_k)
    if not cols["rpm"] and cols["esc_rpm"]:
        cols["rpm"] = cols["esc_rpm"]
    point: dict[str, float] = {"pwm_us": float(pulse_us), "prop_diameter_m": prop_diameter_m}
    for k, v in cols.items():
        if k in ("esc_rpm", "dp"):
            continue
        a = np.asarray(v, dtype=float)
        point[k] = float(a.mean()) if a.size else (0.0 if k == "rpm" else float("nan"))
        point[f"{k}_std"] = float(a.std(ddof=1)) if a.size > 1 else float("nan")
    if cols["dp"]:
        dp = float(np.mean(cols["dp"]))
        point["dynamic_pressure_pa"] = dp
        point["dynamic_pressure_pa_std"] = float(np.std(cols["dp"], ddof=1)) if len(
            cols["dp"]) > 1 else float("nan")
        point["n_air_samples"] = float(len(cols["dp"]))
        point["airspeed_m_s"] = float(np.sqrt(2.0 * max(dp, 0.0) / point["rho_kg_m3"]))
    point["n_samples"] = float(len(cols["thrust_n"]))
    return point
