"""A bench on simulated time for the controller's unit tests: a clock, a rig, an acquisition.

After PyMeasure's ``expected_protocol`` (the instrument is tested against an injected
transport), the controller is run against injected parts that hold no thread and never
sleep:

- :class:`SimClock`, the host's time, moved only by :meth:`SimAcquisition.drain`, which
  advances it by its ``timeout`` (as if one batch came in at the end of each tick) and
  returns what the rig measured up to then;
- :class:`SimRig`, a real :class:`~benchctl.bench.devices.base.Device` and
  :class:`~benchctl.bench.devices.throttle.ThrottleOutput`: a first-order rotor driven by
  the last throttle it was commanded, a first-order tunnel, seeded noise, and a record of
  every command (:class:`Command`) with its simulated time. Faults are scheduled on its
  attributes (a current excursion, a silent stream, a failing command).

Every time is a multiple of :data:`GRID_S` = 1/512 s (the tick :data:`TICK_S` = 1/128 s is 4
grid steps), so the controller's arithmetic on them is exact in binary floating point and
each boundary the tests assert falls where it is computed to fall.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable
from dataclasses import dataclass

from benchctl.bench.devices.base import Device
from benchctl.bench.devices.throttle import ThrottleOutput, check_throttle
from benchctl.samples import AirSample, LoadCellSample, PowerSample, RpmSample, Sample

GRID_S = 2.0**-9  #: the rig's sample grid, s (512 Hz)
TICK_S = 2.0**-7  #: the control tick of the tests (7.8 ms, near the default 10 ms)
#: the period of each stream, in grid steps: lc and pwr 256 Hz, rpm 128 Hz, air 64 Hz
EVERY = {"lc": 2, "pwr": 2, "rpm": 4, "air": 8}
RHO = 1.2  #: air density, kg/m^3


class SimClock:
    """Simulated host monotonic time, s: a value that only :meth:`advance` moves."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t

    def advance(self, dt: float) -> None:
        self.t += dt


@dataclass(frozen=True)
class Command:
    """One call on the rig's throttle output: when (simulated s), which, with what."""

    t: float
    name: str  # arm | set_throttle | keep_alive | disarm
    value: float | None = None


@dataclass
class RotorModel:
    """rpm' = (rpm_full * throttle - rpm) / tau; thrust kt rpm^2 (+ a drift while turning),
    torque kq rpm^2, bus current i0 + ki rpm^3; the tunnel: v' = (setpoint - v) / air_tau."""

    tau_s: float = 0.08
    rpm_full: float = 12000.0
    kt: float = 1e-7
    kq: float = 1.2e-9
    i0: float = 0.4
    ki: float = 5e-11
    voltage_v: float = 16.0
    thrust_drift_n_per_s: float = 0.0
    air_tau_s: float = 0.15

    def thrust_n(self, rpm: float) -> float:
        return self.kt * rpm * rpm

    def current_a(self, rpm: float) -> float:
        return self.i0 + self.ki * rpm**3


class SimRig(Device, ThrottleOutput):
    """The rotor, its sensors and its throttle output, on ``clock``.

    Faults (attributes, all off by default): ``current_fault`` = (t_from, t_to, amps): the
    power monitor reads ``amps`` for sample times in [t_from, t_to); ``silent`` = {kind:
    (t_from, t_to)}: that stream sends nothing for sample times in (t_from, t_to];
    :meth:`fail` makes a command raise.
    """

    name = "rig"
    kind = "rig"
    sample_kinds = ("lc", "pwr", "rpm", "air")
    output_label = "rig"

    def __init__(self, clock: SimClock, model: RotorModel | None = None, seed: int = 1) -> None:
        super().__init__()
        self.clock = clock
        self.model = model or RotorModel()
        self.origin = clock()
        self.commands: list[Command] = []
        self.emitted: dict[str, int] = dict.fromkeys(EVERY, 0)
        self.current_fault: tuple[float, float, float] | None = None
        self.silent: dict[str, tuple[float, float]] = {}
        self._fail: tuple[str, float, Exception, float] | None = None
        self._rng = random.Random(seed)
        self._k = 0  # the last grid point measured
        self._rpm = 0.0
        self._air = 0.0
        self._air_setpoint = 0.0
        self._drift = 0.0
        self._throttle = 0.0
        self._armed = False
        self._pending: list[Sample] = []

    # ---- Device ---------------------------------------------------------------------------
    def _connect(self) -> None:
        pass

    def _disconnect(self) -> None:
        pass

    def _read(self, timeout: float) -> list[Sample]:
        self._catch_up()
        out, self._pending = self._pending, []
        return out

    # ---- ThrottleOutput -------------------------------------------------------------------
    def fail(self, name: str, after_t: float, exc: Exception, times: float = 1) -> None:
        """Make command ``name`` raise ``exc`` from simulated time ``after_t`` on, ``times``
        times (``math.inf``: every time)."""
        self._fail = (name, after_t, exc, times)

    def _call(self, name: str, value: float | None = None) -> None:
        self._catch_up()  # the rotor obeys the old command up to now, the new one after
        f = self._fail
        if f is not None and f[0] == name and self.clock() >= f[1] and f[3] > 0:
            self._fail = (f[0], f[1], f[2], f[3] - 1)
            raise f[2]
        self.commands.append(Command(self.clock(), name, value))

    def arm(self) -> None:
        self._call("arm")
        self._armed = True

    def set_throttle(self, fraction: float) -> None:
        f = check_throttle(fraction)
        self._call("set_throttle", f)
        self._throttle = f if self._armed else 0.0

    def keep_alive(self) -> None:
        self._call("keep_alive")

    def disarm(self) -> None:
        self._call("disarm")
        self._armed, self._throttle = False, 0.0

    # ---- the tunnel (SimTunnel's set_airspeed) --------------------------------------------
    def set_airspeed(self, airspeed_m_s: float) -> None:
        self._catch_up()
        self._air_setpoint = airspeed_m_s

    # ---- the model ------------------------------------------------------------------------
    def calls(self, name: str) -> list[Command]:
        return [c for c in self.commands if c.name == name]

    def _catch_up(self) -> None:
        """Measure every grid point up to the clock into the pending batch."""
        m, rng = self.model, self._rng
        a_rot = 1.0 - math.exp(-GRID_S / m.tau_s)
        a_air = 1.0 - math.exp(-GRID_S / m.air_tau_s)
        while self.origin + (self._k + 1) * GRID_S <= self.clock():
            self._k += 1
            t = self.origin + self._k * GRID_S
            self._rpm += (m.rpm_full * self._throttle - self._rpm) * a_rot
            self._air += (self._air_setpoint - self._air) * a_air
            if self._rpm > 100.0:
                self._drift += m.thrust_drift_n_per_s * GRID_S
            for kind, every in EVERY.items():
                off = self.silent.get(kind)
                if self._k % every or (off is not None and off[0] < t <= off[1]):
                    continue
                self._pending.append(self._measure(kind, t, rng))
                self.emitted[kind] += 1

    def _measure(self, kind: str, t: float, rng: random.Random) -> Sample:
        m, us = self.model, int(round((t - self.origin) * 1e6))
        if kind == "lc":
            thrust = m.thrust_n(self._rpm) + self._drift + rng.gauss(0.0, 0.002)
            torque = m.kq * self._rpm**2 + rng.gauss(0.0, 0.0002)
            return LoadCellSample(t, self.name, thrust, torque, int(round(thrust * 5e4)),
                                  int(round(torque * 5e5)), us, t)
        if kind == "pwr":
            amps = m.current_a(self._rpm) + rng.gauss(0.0, 0.01)
            fault = self.current_fault
            if fault is not None and fault[0] <= t < fault[1]:
                amps = fault[2] + rng.gauss(0.0, 0.01)
            return PowerSample(t, self.name, m.voltage_v + rng.gauss(0.0, 0.005), amps, us, t)
        if kind == "rpm":
            if self._rpm < 60.0:  # the tach's "stopped"
                return RpmSample(t, self.name, 0.0, 0, us, t)
            rpm = self._rpm + rng.gauss(0.0, 2.0)
            return RpmSample(t, self.name, rpm, int(6e7 / rpm), us, t)
        dp = 0.5 * RHO * self._air**2 + rng.gauss(0.0, 0.01)
        return AirSample(t, self.name, dp, 293.15, 101325.0, RHO,
                         math.sqrt(2.0 * max(dp, 0.0) / RHO), us, t)


class SimAcquisition:
    """What the controller drains: each :meth:`drain` advances ``clock`` by ``timeout``
    (as if a batch came in at the end of the wait) and returns what ``devices`` measured.

    ``interrupt_at``: the drain that would pass this time stops the clock there and raises
    ``KeyboardInterrupt`` (once; what was measured stays queued for the next drain, as in
    :class:`~benchctl.bench.acquisition.Acquisition`). ``error_at`` = (t, name, exc): from
    t on, reader ``name`` has failed with ``exc`` (:attr:`errors`)."""

    def __init__(self, clock: SimClock, devices: Iterable[Device]) -> None:
        self.clock = clock
        self.devices = list(devices)
        self.errors: dict[str, BaseException] = {}
        self.drained: list[Sample] = []  # every sample handed out, in order
        self.interrupt_at: float | None = None
        self.error_at: tuple[float, str, BaseException] | None = None

    def drain(self, timeout: float = 0.0) -> list[Sample]:
        stop = self.interrupt_at
        if stop is not None and self.clock() + timeout >= stop:
            self.interrupt_at = None
            self.clock.t = max(self.clock(), stop)
            raise KeyboardInterrupt
        self.clock.advance(timeout)
        out = [s for d in self.devices for s in d.poll(0.0)]
        err = self.error_at
        if err is not None and self.clock() >= err[0]:
            self.errors[err[1]] = err[2]
        self.drained.extend(out)
        return out

    def count(self, kind: str) -> int:
        return sum(1 for s in self.drained if s.kind == kind)
