"""Typed, timestamped samples in SI units: what every driver yields.

Every sample carries ``t``, the host monotonic time (s) of the measurement on the one time
axis of the bench (board clocks mapped by :mod:`benchctl.bench.timesync`; devices without a
clock are stamped on receipt), and ``source``, the device name. Board samples also keep
the raw board tick ``t_board_us`` (unwrapped) and the receive time ``t_rx`` so that a
recorded run can be re-aligned offline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar


@dataclass(frozen=True, slots=True)
class LoadCellSample:
    kind: ClassVar[str] = "lc"
    t: float
    source: str
    thrust_n: float
    torque_nm: float
    thrust_counts: int
    torque_counts: int
    t_board_us: int
    t_rx: float


@dataclass(frozen=True, slots=True)
class RpmSample:
    kind: ClassVar[str] = "rpm"
    t: float
    source: str
    rpm: float
    period_us: int
    t_board_us: int
    t_rx: float


@dataclass(frozen=True, slots=True)
class PowerSample:
    kind: ClassVar[str] = "pwr"
    t: float
    source: str
    voltage_v: float
    current_a: float
    t_board_us: int
    t_rx: float

    @property
    def power_w(self) -> float:
        return self.voltage_v * self.current_a


@dataclass(frozen=True, slots=True)
class AirSample:
    kind: ClassVar[str] = "air"
    t: float
    source: str
    dynamic_pressure_pa: float
    air_temperature_k: float
    static_pressure_pa: float
    density_kg_m3: float
    airspeed_m_s: float
    t_board_us: int
    t_rx: float


@dataclass(frozen=True, slots=True)
class OutputSample:
    kind: ClassVar[str] = "out"
    t: float
    source: str
    pulse_us: int
    armed: bool


@dataclass(frozen=True, slots=True)
class BoardStatusSample:
    kind: ClassVar[str] = "stat"
    t: float
    source: str
    armed: bool
    failsafe: bool
    rx_bad: int


@dataclass(frozen=True, slots=True)
class BoardMessage:
    """An ``ERR`` sentence (code 0 is the ``ok`` answer to TARE)."""

    kind: ClassVar[str] = "err"
    t: float
    source: str
    code: int
    text: str


@dataclass(frozen=True, slots=True)
class EscTelemetrySample:
    """ESC telemetry (KISS or DroneCAN). ``rpm`` is mechanical; NaN where not reported."""

    kind: ClassVar[str] = "esc"
    t: float
    source: str
    voltage_v: float
    current_a: float
    rpm: float
    temperature_k: float
    consumption_mah: float
    error_count: int


@dataclass(frozen=True, slots=True)
class LinkEvent:
    """A device's transport went away (``connected`` False) or came back (True)."""

    kind: ClassVar[str] = "link"
    t: float
    source: str
    connected: bool
    detail: str


Sample = (
    LoadCellSample
    | RpmSample
    | PowerSample
    | AirSample
    | OutputSample
    | BoardStatusSample
    | BoardMessage
    | EscTelemetrySample
    | LinkEvent
)
