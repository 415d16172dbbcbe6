"""Steady-state detection for a held set point, and the steady-point averages.

A point is steady when, over the last window W, the mean of the second half differs from the
mean of the first half by no more than the tolerance, for RPM (relative) and thrust
(absolute):

    |mean(x[t-W/2, t]) - mean(x[t-W, t-W/2])| <= tol      (RPM: divided by max(|mean|, 1))

The half-window means average out the sample noise (a 1 kHz load cell with 0.02 N noise has
a half-window mean uncertain by about 0.02 / sqrt(500) N), so the test sees drift (the rotor
and the tunnel still moving) rather than noise: a ramp of slope a gives a difference of
a W / 2. A window less than 90 % covered by samples (last minus first sample time < 0.9 W)
is not steady, nor is a window holding a NaN (the half mean is NaN).

Times: the samples carry their own time stamps (host monotonic, :mod:`benchctl.samples`);
"now", where the window is split, is read from the injected ``clock`` of
:class:`SteadyDetector` (``time.monotonic`` by default; a simulated clock in tests).
:func:`average_point` makes the :class:`~benchctl.samples.SteadyPoint` of a dwell window.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from benchctl.samples import Sample, SteadyPoint

if TYPE_CHECKING:
    from benchctl.plan import SettleSpec

__all__ = ["SteadyDetector", "SteadyPoint", "SteadyState", "Window", "average_point",
           "steady_state"]


class Window:
    """Samples (t, x) of the last ``span_s`` seconds: adding one at t drops those before
    t - ``span_s`` (the samples' own time stamps, not the clock)."""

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
    """The drift test's verdict and its two measures (relative RPM change, thrust change N)."""

    steady: bool
    rpm_change_rel: float
    thrust_change_n: float


def steady_state(
    rpm: Window, thrust: Window, now: float, rpm_tol: float, thrust_tol_n: float
) -> SteadyState:
    """Apply the two-half-window drift test to RPM and thrust at time ``now``.

    Returns
    -------
    SteadyState
        ``steady``: both windows at least 90 % covered and
        |dRPM| / max(|RPM|, 1) <= ``rpm_tol`` and |dT| <= ``thrust_tol_n`` (dX: second-half
        mean minus first-half mean); the two changes (inf where a half is empty).
    """
    r, f = rpm.half_means(now), thrust.half_means(now)
    if r is None or f is None:
        return SteadyState(False, float("inf"), float("inf"))
    d_rpm = abs(r[1] - r[0]) / max(abs(r[1]), 1.0)
    d_thrust = abs(f[1] - f[0])
    covered = min(r[2], f[2]) >= 0.9
    return SteadyState(covered and d_rpm <= rpm_tol and d_thrust <= thrust_tol_n, d_rpm, d_thrust)


class SteadyDetector:
    """The settle phase of one set point: wait at least ``min_s``, then until steady, at most
    ``max_s`` (times from :meth:`restart`, read on ``clock``).

    Rules, with e = clock() - the restart time:

    - e < ``min_s``: ``"settling"`` (the fixed part of the settle);
    - ``fixed`` (no detection): ``"steady"`` from e = ``min_s`` on;
    - :func:`steady_state` holds: ``"steady"``;
    - e >= ``max_s``: ``"timeout"`` (not steady);
    - else ``"settling"``.

    Parameters
    ----------
    window_s, rpm_tol, thrust_tol_n
        The window W and the tolerances of :func:`steady_state`.
    min_s, max_s
        The shortest and the longest settle, s.
    fixed
        True: a fixed settle of ``min_s``, no drift test.
    clock
        Host time, s (``time.monotonic``); the samples' stamps must be on the same axis.
    """

    def __init__(self, window_s: float, rpm_tol: float, thrust_tol_n: float, *,
                 min_s: float = 0.0, max_s: float = math.inf, fixed: bool = False,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.rpm = Window(window_s)
        self.thrust = Window(window_s)
        self.rpm_tol = rpm_tol
        self.thrust_tol_n = thrust_tol_n
        self.min_s, self.max_s, self.fixed = min_s, max_s, fixed
        self.clock = clock
        self.started = clock()

    @classmethod
    def from_spec(cls, spec: SettleSpec, clock: Callable[[], float] = time.monotonic
                  ) -> SteadyDetector:
        """From a plan's :class:`~benchctl.plan.SettleSpec` (``fixed_s`` is ``min_s``)."""
        return cls(spec.window_s, spec.rpm_tol, spec.thrust_tol_n, min_s=spec.fixed_s,
                   max_s=spec.max_s, fixed=spec.mode == "fixed", clock=clock)

    def restart(self) -> None:
        """A new set point: empty windows, the settle time counts from now."""
        self.rpm.clear()
        self.thrust.clear()
        self.started = self.clock()

    def add(self, samples: Iterable[Sample]) -> None:
        """Take the tach's rpm and the thrust cell's thrust of ``samples`` into the windows."""
        for s in samples:
            if s.kind == "lc":
                self.thrust.add(s.t, s.thrust_n)
            elif s.kind == "rpm":
                self.rpm.add(s.t, s.rpm)

    def state(self, now: float | None = None) -> SteadyState:
        """:func:`steady_state` at ``now`` (default: the clock)."""
        now = self.clock() if now is None else now
        return steady_state(self.rpm, self.thrust, now, self.rpm_tol, self.thrust_tol_n)

    def status(self, now: float | None = None) -> str:
        """``"settling"``, ``"steady"`` or ``"timeout"`` at ``now`` (default: the clock)."""
        now = self.clock() if now is None else now
        elapsed = now - self.started
        if elapsed < self.min_s:
            return "settling"
        if self.fixed or self.state(now).steady:
            return "steady"
        return "timeout" if elapsed >= self.max_s else "settling"



def average_point(samples: Iterable[Sample], pulse_us: int,
                  prop_diameter_m: float) -> SteadyPoint:
    """The steady point of ARCHITECTURE.md from the samples of one dwell window.

    Means (and standard deviations ``*_std``, ddof 1) of airspeed and density (pitot),
    rpm (optical tach; the ESC's telemetry rpm where the board has no tach data), thrust and
    torque (load cells), voltage and current (power monitor); ``n_samples`` is the number of
    load-cell samples averaged. The airspeed is V = sqrt(2 mean(dp) / mean(rho)), from the
    mean dynamic pressure: the mean of per-sample sqrt(2 dp / rho) is biased upwards at low
    speed, where the pressure noise is comparable to dp (at 0 m/s by about 0.2 m/s for a
    0.3 Pa sensor noise). Tach samples with period 0 (the board's "stopped") are left out.

    Returns
    -------
    SteadyPoint
        Without the sweep's bookkeeping (``step``, ``t_start``, ... are None: the controller
        adds them with :func:`dataclasses.replace`).
    """
    cols: dict[str, list[float]] = {k: [] for k in (
        "airspeed_m_s", "rho_kg_m3", "rpm", "thrust_n", "torque_nm", "voltage_v", "current_a",
        "esc_rpm", "esc_temperature_k", "dp")}
    for s in samples:
        if s.kind == "lc":
            cols["thrust_n"].append(s.thrust_n)
            cols["torque_nm"].append(s.torque_nm)
        elif s.kind == "pwr":
            cols["voltage_v"].append(s.voltage_v)
            cols["current_a"].append(s.current_a)
        elif s.kind == "rpm" and s.period_us > 0:
            cols["rpm"].append(s.rpm)
        elif s.kind == "air":
            cols["airspeed_m_s"].append(s.airspeed_m_s)
            cols["rho_kg_m3"].append(s.density_kg_m3)
            cols["dp"].append(s.dynamic_pressure_pa)
        elif s.kind == "esc":
            cols["esc_rpm"].append(s.rpm)
            cols["esc_temperature_k"].append(s.temperature_k)
    if not cols["rpm"] and cols["esc_rpm"]:
        cols["rpm"] = cols["esc_rpm"]
    point: dict[str, float | int] = {"pwm_us": float(pulse_us),
                                     "prop_diameter_m": prop_diameter_m}
    for k, v in cols.items():
        if k in ("esc_rpm", "dp"):
            continue
        point[k], point[f"{k}_std"] = _mean_std(v, 0.0 if k == "rpm" else math.nan)
    if cols["dp"]:
        dp, point["dynamic_pressure_pa_std"] = _mean_std(cols["dp"], math.nan)
        point["dynamic_pressure_pa"] = dp
        point["n_air_samples"] = len(cols["dp"])
        point["airspeed_m_s"] = float(np.sqrt(2.0 * max(dp, 0.0) / point["rho_kg_m3"]))
    point["n_samples"] = len(cols["thrust_n"])
    return SteadyPoint(**point)  # type: ignore[arg-type]


def _mean_std(values: list[float], empty: float) -> tuple[float, float]:
    """(mean, sample standard deviation with ddof 1): ``empty`` and NaN without samples, the
    standard deviation NaN with one."""
    a = np.asarray(values, dtype=float)
    return (float(a.mean()) if a.size else empty,
            float(a.std(ddof=1)) if a.size > 1 else math.nan)
