"""Live readings for the monitor: short moving averages of every quantity and stream rates.

Values are the mean over the last ``window_s`` (0.25 s: a 1 kHz load cell averages 250
samples, which hides the vibration noise but follows a throttle step); rates are the
sample counts over the last ``rate_window_s`` divided by that window.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable

from benchctl.samples import (
    AirSample,
    BoardStatusSample,
    EscTelemetrySample,
    LinkEvent,
    LoadCellSample,
    OutputSample,
    PowerSample,
    RpmSample,
    Sample,
)

TWO_PI = 2.0 * math.pi


class _Window:
    __slots__ = ("items", "total")

    def __init__(self) -> None:
        self.items: deque[tuple[float, float]] = deque()
        self.total = 0.0

    def add(self, t: float, v: float) -> None:
        self.items.append((t, v))
        self.total += v

    def trim(self, t_min: float) -> None:
        items = self.items
        while items and items[0][0] < t_min:
            self.total -= items.popleft()[1]

    def mean(self) -> float | None:
        return self.total / len(self.items) if self.items else None


class LiveReadings:
    """Feed samples with :meth:`update`; read :meth:`value`, :meth:`rate`, :meth:`snapshot`."""

    def __init__(self, window_s: float = 0.25, rate_window_s: float = 1.0) -> None:
        self.window_s = window_s
        self.rate_window_s = rate_window_s
        self._values: dict[str, _Window] = {}
        self._arrivals: dict[str, deque[float]] = {}
        self.state: dict[str, object] = {}
        self.links: dict[str, bool] = {}
        self.t_last = 0.0

    def _put(self, name: str, t: float, v: float) -> None:
        w = self._values.get(name)
        if w is None:
            w = self._values[name] = _Window()
        w.add(t, v)

    def update(self, samples: Iterable[Sample]) -> None:
        for s in samples:
            t = s.t
            self.t_last = max(self.t_last, t)
            key = f"{s.source}.{s.kind}"
            self._arrivals.setdefault(key, deque()).append(t)
            if isinstance(s, LoadCellSample):
                self._put("thrust_n", t, s.thrust_n)
                self._put("torque_nm", t, s.torque_nm)
            elif isinstance(s, PowerSample):
                self._put("voltage_v", t, s.voltage_v)
                self._put("current_a", t, s.current_a)
                self._put("power_elec_w", t, s.power_w)
            elif isinstance(s, RpmSample):
                self._put("rpm", t, s.rpm)
            elif isinstance(s, AirSample):
                self._put("airspeed_m_s", t, s.airspeed_m_s)
                self._put("rho_kg_m3", t, s.density_kg_m3)
                self._put("air_temperature_k", t, s.air_temperature_k)
            elif isinstance(s, EscTelemetrySample):
                p = f"{s.source}."
                self._put(p + "voltage_v", t, s.voltage_v)
                self._put(p + "current_a", t, s.current_a)
                self._put(p + "rpm", t, s.rpm)
                self._put(p + "temperature_k", t, s.temperature_k)
            elif isinstance(s, OutputSample):
                self.state["pulse_us"] = s.pulse_us
                self.state["armed"] = s.armed
            elif isinstance(s, BoardStatusSample):
                self.state["failsafe"] = s.failsafe
                self.state["board_rx_bad"] = s.rx_bad
            elif isinstance(s, LinkEvent):
                self.links[s.source] = s.connected
        t_min = self.t_last - self.window_s
        for w in self._values.values():
            w.trim(t_min)
        r_min = self.t_last - self.rate_window_s
        for arr in self._arrivals.values():
            while arr and arr[0] < r_min:
                arr.popleft()

    def value(self, name: str) -> float | None:
        """Window mean of ``name`` (None if no recent sample)."""
        w = self._values.get(name)
        return w.mean() if w is not None else None

    def mechanical_power_w(self) -> float | None:
        """P_mech = Q omega = torque * 2 pi rpm / 60."""
        q, rpm = self.value("torque_nm"), self.value("rpm")
        return None if q is None or rpm is None else q * rpm * TWO_PI / 60.0

    def rate(self, stream: str) -> float:
        """Samples per second of ``stream`` (``"<source>.<kind>"``) over the rate window."""
        arr = self._arrivals.get(stream)
        return len(arr) / self.rate_window_s if arr else 0.0

    def streams(self) -> list[str]:
        return sorted(self._arrivals)

    def snapshot(self) -> dict[str, object]:
        """Every current value, rate and state as plain data (for ``--json``)."""
        values = {k: w.mean() for k, w in sorted(self._values.items()) if w.items}
        values["power_mech_w"] = self.mechanical_power_w()
        return {
            "values": values,
            "rates_hz": {k: self.rate(k) for k in self.streams()},
            "state": dict(self.state),
            "links": dict(self.links),
        }
