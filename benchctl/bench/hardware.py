"""Open the devices a bench has, from their transports (ARCHITECTURE.md, "Devices").

A bench is any subset of the device kinds in the registry
(:data:`~benchctl.bench.devices.registry.DEVICE_KINDS`): today the DAQ board (serial port),
an ESC with KISS telemetry (serial port) and a DroneCAN ESC (python-can interface +
channel). :func:`open_devices` opens them all or none: if one fails, those already open are
closed and the one clear :class:`~benchctl.errors.DeviceError` is raised. Every open device
reads (:class:`Device`); one of those that command the motor (:class:`ThrottleOutput`) is
the bench's throttle (:func:`choose_throttle`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from benchctl.bench.calibration import BenchCalibration, tare
from benchctl.bench.devices.base import Device
from benchctl.bench.devices.daq import DaqBoard
from benchctl.bench.devices.registry import DEVICE_KINDS, create, device_class, kind_order
from benchctl.bench.devices.throttle import ThrottleOutput
from benchctl.errors import BenchctlError, DeviceError
from benchctl.samples import LoadCellSample


@dataclass(frozen=True)
class DeviceSpec:
    """One device: its registry ``kind`` and the options of that kind's constructor."""

    kind: str
    options: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        device_class(self.kind)  # an unknown kind fails here, before anything is opened


@dataclass(frozen=True)
class BenchSpec:
    """Where the devices are, and the ``[esc] command`` that picks the throttle output."""

    devices: tuple[DeviceSpec, ...]
    throttle_command: str | None = None

    def __post_init__(self) -> None:
        if not self.devices:
            raise BenchctlError("no device given: use --sim, --port, --kiss-port or --can-*")


def command_names() -> dict[str, tuple[str, str]]:
    """``[esc] command`` value -> (registry kind, output label) of the driver it selects."""
    out: dict[str, tuple[str, str]] = {}
    for kind in DEVICE_KINDS:
        cls = device_class(kind)
        if issubclass(cls, ThrottleOutput) and cls.command_name:
            out[cls.command_name] = (kind, cls.output_label)
    return out


def choose_throttle(
    outputs: Sequence[ThrottleOutput], command: str | None
) -> ThrottleOutput | None:
    """The output that takes the motor command.

    A ``command`` that names an output (``"dronecan"``: the DroneCAN ESC, ``"pwm"``: the DAQ
    board's PWM output) selects it, and it is an error if the bench has none; any other
    value, or none, selects the first output in registry order: the DAQ board, else the
    DroneCAN ESC. ``None`` when the bench has no output at all."""
    named = command_names()
    if command in named:
        for out in outputs:
            if out.command_name == command:
                return out
        kind, label = named[command]
        raise BenchctlError(
            f'[esc] command = "{command}" selects the {label} output, but the bench has no '
            f"{kind} device")
    return outputs[0] if outputs else None


@dataclass
class Devices:
    """The open devices of one bench: all of them read; ``throttle`` commands the motor."""

    readers: list[Device]
    throttle: ThrottleOutput | None = None

    @property
    def outputs(self) -> list[ThrottleOutput]:
        """Every open device that takes motor commands, in opening order."""
        return [d for d in self.readers if isinstance(d, ThrottleOutput)]

    def select_throttle(self, command: str | None) -> ThrottleOutput | None:
        """Choose (and keep) the throttle output for ``command`` (:func:`choose_throttle`)."""
        self.throttle = choose_throttle(self.outputs, command)
        return self.throttle

    def find(self, kind: str) -> Device | None:
        """The first open device of registry ``kind``, if any."""
        device_class(kind)
        return next((d for d in self.readers if d.kind == kind), None)

    def metadata(self) -> dict:
        """What every device says about itself for the run record, merged."""
        meta: dict = {}
        for d in self.readers:
            meta.update(d.metadata())
        return meta

    def close(self) -> None:
        for d in self.readers:
            d.close()

    def safe_idle(self) -> list[str]:
        """Throttle 0 and disarm on every output, the throttle first.

        Each step of each output is tried even if an earlier one failed (a lost device must
        not stop the others from being idled); returns the failures, one line each. Call it
        in a ``finally``."""
        outputs = self.outputs
        if self.throttle is not None and self.throttle in outputs:
            outputs.remove(self.throttle)
            outputs.insert(0, self.throttle)
        failures: list[str] = []
        for out in outputs:
            failures.extend(out.safe_idle())
        return failures


def open_devices(spec: BenchSpec) -> Devices:
    """Open every device of ``spec`` in registry order, all or nothing, and choose the
    throttle output for ``spec.throttle_command``."""
    opened: list[Device] = []
    try:
        for d in sorted(spec.devices, key=lambda d: kind_order(d.kind)):
            dev = create(d.kind, **d.options)
            dev.open()
            opened.append(dev)
        devices = Devices(opened)
        devices.select_throttle(spec.throttle_command)
    except BaseException:
        for dev in opened:
            dev.close()
        raise
    return devices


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
