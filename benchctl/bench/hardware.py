"""Open the devices a bench has, from their transports (ARCHITECTURE.md, "Devices").

A bench is any subset of: the DAQ board (serial port), an ESC with KISS telemetry (serial
port) and a DroneCAN ESC (python-can interface + channel). :func:`open_devices` opens them
all or none: if one fails, those already open are closed and the one clear
:class:`~benchctl.errors.DeviceError` is raised.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from benchctl.bench.calibration import BenchCalibration, tare
from benchctl.bench.devices.base import Device
from benchctl.bench.devices.daq import DaqBoard
from benchctl.bench.devices.dronecan import DroneCanEsc
from benchctl.bench.devices.kiss import KissTelemetry
from benchctl.errors import BenchctlError, DeviceError
from benchctl.samples import LoadCellSample


@dataclass(frozen=True)
class BenchSpec:
    """Where the devices are. ``None`` means the bench does not have that device."""

    daq_port: str | None = None
    kiss_port: str | None = None
    can_interface: str | None = None
    can_channel: str | None = None
    can_bitrate: int | None = 1_000_000
    calibration: BenchCalibration | None = None
    motor_poles: int = 14
    can_options: tuple[tuple[str, object], ...] = ()

    def __post_init__(self) -> None:
        if (self.can_interface is None) != (self.can_channel is None):
            raise BenchctlError("--can-interface and --can-channel go together")
        if not (self.daq_port or self.kiss_port or self.can_interface):
            raise BenchctlError("no device given: use --sim, --port, --kiss-port or --can-*")


@dataclass
class Devices:
    """The open devices of one bench."""

    daq: DaqBoard | None
    kiss: KissTelemetry | None
    can: DroneCanEsc | None

    @property
    def all(self) -> list[Device]:
        return [d for d in (self.daq, self.kiss, self.can) if d is not None]

    def close(self) -> None:
        for d in self.all:
            d.close()

    def safe_idle(self) -> list[str]:
        """Throttle to idle and disarm on every device that takes commands.

        Each step is tried even if an earlier one failed (a lost device must not stop the
        others from being idled); returns the failures, one line each. Call it in a
        ``finally``."""
        failures: list[str] = []
        steps = []
        if self.can is not None:
            steps.append(("DroneCAN throttle 0", lambda: self.can.send_throttle(0.0)))
        if self.daq is not None:
            steps.append(("DAQ pulse 1000 us", lambda: self.daq.set_pulse(1000)))
            steps.append(("DAQ disarm", self.daq.disarm))
        for what, step in steps:
            try:
                step()
            except (DeviceError, OSError, ValueError) as exc:
                failures.append(f"{what} failed: {exc}")
        return failures


def open_devices(spec: BenchSpec) -> Devices:
    """Open every device of ``spec``; all or nothing."""
    opened: list[Device] = []
    try:
        daq = kiss = can = None
        if spec.daq_port:
            daq = DaqBoard(spec.daq_port, spec.calibration)
            daq.open()
            opened.append(daq)
        if spec.kiss_port:
            kiss = KissTelemetry(spec.kiss_port, spec.motor_poles)
            kiss.open()
            opened.append(kiss)
        if spec.can_interface and spec.can_channel:
            can = DroneCanEsc(
                spec.can_interface, spec.can_channel, spec.can_bitrate, **dict(spec.can_options)
            )
            can.open()
            opened.append(can)
    except BaseException:
        for d in opened:
            d.close()
        raise
    return Devices(daq, kiss, can)


def tare_daq(daq: DaqBoard, seconds: float = 0.5) -> BenchCalibration:
    """Tare both cells from ``seconds`` of load-cell samples (motor stopped, no load).

    Reads the board directly, so call it before an :class:`Acquisition` starts."""
    thrust: list[int] = []
    torque: list[int] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for s in daq.poll(0.05):
            if isinstance(s, LoadCellSample):
                thrust.append(s.thrust_counts)
                torque.append(s.torque_counts)
    if len(thrust) < 10:
        raise DeviceError(f"{daq.port}: only {len(thrust)} load-cell samples in {seconds} s")
    cal = daq.calibration
    new = BenchCalibration(
        tare(cal.thrust, np.asarray(thrust)), tare(cal.torque, np.asarray(torque)),
        cal.provenance,
    )
    daq.calibration = new
    return new
