"""The whole simulated bench: physics plus every device emulator, running in real time.

>>> with SimBench(SimConfig(seed=1)) as sim:          # doctest: +SKIP
...     print(sim.ports.daq, sim.ports.can_channel)
...     sim.set_airspeed(10.0)

One background thread advances the physics at ``BenchConfig.dt_s`` (1 kHz) to follow the
host's monotonic clock, lets each emulator emit what is due, and services the ports. Host
code in the same process reaches the CAN bus as python-can ``virtual`` channel
``ports.can_channel``; a host in another process uses the SLCAN adapter on ``ports.slcan``.
"""

from __future__ import annotations

import shutil
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import can
import numpy as np
import pandas as pd

from hw_sim.clock import BoardClock
from hw_sim.daq_board import DaqBoardEmulator, DaqConfig
from hw_sim.dronecan_esc import DroneCanEscEmulator
from hw_sim.faults import Fault, FaultSet
from hw_sim.firmware_daq import FirmwareDaq
from hw_sim.kiss_esc import KissEscEmulator
from hw_sim.physics import BenchConfig, BenchPhysics
from hw_sim.ptyport import PtyPort
from hw_sim.slcan import SlcanGateway
from hw_sim.vfd import DriveMap, SimulatedVfd, VfdFault

TRUTH_PERIOD_S = 0.01


@dataclass
class SimConfig:
    """Everything about a simulated bench run. Defaults: a 10x7 APC prop on a 1000 Kv motor."""

    bench: BenchConfig = field(default_factory=BenchConfig)
    daq: DaqConfig = field(default_factory=DaqConfig)
    seed: int = 0
    latency_max_s: float = 0.0
    kiss: bool = True
    kiss_rate_hz: float = 50.0
    dronecan: bool = True
    esc_rate_hz: float = 50.0
    esc_node_id: int = 20
    slcan: bool = True
    throttle_source: Literal["pwm", "dronecan"] = "pwm"
    can_channel: str | None = None
    directory: str | None = None
    faults: list[Fault] = field(default_factory=list)
    #: the DAQ board's firmware ELF: run it on simavr (:mod:`hw_sim.firmware_daq`) instead
    #: of the Python board emulator
    firmware: str | None = None
    #: the tunnel fan's drive: a register map (:class:`hw_sim.vfd.DriveMap`, e.g. benchctl's
    #: ``DriveProfile``) runs a :class:`~hw_sim.vfd.SimulatedVfd` on a pty (``ports.vfd``)
    #: that sets the physics' tunnel set point; None: no drive (``set_airspeed`` does)
    vfd_map: DriveMap | None = None
    vfd_slave: int = 1
    vfd_faults: list[VfdFault] = field(default_factory=list)
    #: the drive's comms watchdog, s (None: off), :class:`~hw_sim.vfd.SimulatedVfd`
    vfd_telegram_off_s: float | None = 1.0

    @classmethod
    def with_clock(cls, drift_ppm: float, start_us: int, **kw: Any) -> SimConfig:
        """A config whose DAQ board clock has the given drift and start."""
        return cls(daq=DaqConfig(clock=BoardClock(start_us, drift_ppm)), **kw)


@dataclass(frozen=True)
class SimPorts:
    """Where the host finds the simulated devices."""

    daq: str
    kiss: str | None
    slcan: str | None
    can_interface: str
    can_channel: str | None
    vfd: str | None = None

    def as_dict(self) -> dict[str, str | None]:
        return dict(self.__dict__)


class SimBench:
    """Start with :meth:`start` (or ``with``), stop with :meth:`stop`."""

    def __init__(self, config: SimConfig | None = None) -> None:
        self.config = cfg = config or SimConfig()
        self.rng = np.random.default_rng(cfg.seed)
        self.faults = FaultSet(list(cfg.faults))
        self.physics = BenchPhysics(cfg.bench)
        self._own_dir = cfg.directory is None
        self.directory = Path(cfg.directory or tempfile.mkdtemp(prefix="benchctl-sim-"))
        self.directory.mkdir(parents=True, exist_ok=True)
        self.daq_port = PtyPort(self.directory / "daq", cfg.daq.tx_fifo_bytes,
                                cfg.daq.link_bytes_per_s)
        self.daq: DaqBoardEmulator | FirmwareDaq
        if cfg.firmware is not None:
            self.daq = FirmwareDaq(cfg.daq, self.physics, self.daq_port, self.faults, self.rng,
                                   cfg.latency_max_s, elf=cfg.firmware)
        else:
            self.daq = DaqBoardEmulator(
                cfg.daq, self.physics, self.daq_port, self.faults, self.rng, cfg.latency_max_s
            )
        self.kiss_port = PtyPort(self.directory / "kiss") if cfg.kiss else None
        self.kiss = (
            KissEscEmulator(
                self.physics, self.kiss_port, self.faults, self.rng, cfg.kiss_rate_hz,
                cfg.latency_max_s,
            )
            if self.kiss_port
            else None
        )
        for emu in (self.daq, self.kiss):  # host bytes dated when read: read_clock
            if isinstance(emu, (DaqBoardEmulator, KissEscEmulator)):
                emu.read_clock = self.now
        self.can_channel = cfg.can_channel or f"benchctl-sim-{uuid.uuid4().hex[:8]}"
        self._buses: list[can.BusABC] = []
        self.esc: DroneCanEscEmulator | None = None
        self.slcan: SlcanGateway | None = None
        self.slcan_port: PtyPort | None = None
        if cfg.dronecan:
            bus = self._bus()
            self.esc = DroneCanEscEmulator(
                self.physics, bus, self.faults, self.rng, cfg.esc_node_id, 0, cfg.esc_rate_hz
            )
            if cfg.slcan:
                self.slcan_port = PtyPort(self.directory / "slcan")
                self.slcan = SlcanGateway(self.slcan_port, self._bus())
        self.vfd = (SimulatedVfd(cfg.vfd_map, str(self.directory / "vfd"), cfg.vfd_slave,
                                 physics=self.physics, faults=cfg.vfd_faults, seed=cfg.seed,
                                 telegram_off_s=cfg.vfd_telegram_off_s)
                    if cfg.vfd_map is not None else None)
        self.t0_monotonic = 0.0
        self._truth: list[tuple[float, ...]] = []
        self._next_truth = 0.0
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.error: BaseException | None = None

    def _bus(self) -> can.BusABC:
        bus = can.Bus(interface="virtual", channel=self.can_channel, receive_own_messages=False)
        self._buses.append(bus)
        return bus

    # ---- life cycle ---------------------------------------------------------------------
    @property
    def ports(self) -> SimPorts:
        return SimPorts(
            daq=str(self.daq_port.path),
            kiss=str(self.kiss_port.path) if self.kiss_port else None,
            slcan=str(self.slcan_port.path) if self.slcan_port else None,
            can_interface="virtual",
            can_channel=self.can_channel if self.esc else None,
            vfd=self.vfd.path if self.vfd else None,
        )

    def start(self) -> SimBench:
        for p in (self.daq_port, self.kiss_port, self.slcan_port):
            if p is not None:
                p.open()
        self.t0_monotonic = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="hw_sim-bench", daemon=True)
        self._thread.start()
        if self.vfd is not None:
            self.vfd.start()
        return self

    def stop(self) -> None:
        if self.vfd is not None:
            self.vfd.stop()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for p in (self.daq_port, self.kiss_port, self.slcan_port):
            if p is not None:
                p.close()
        for b in self._buses:
            b.shutdown()
        if isinstance(self.daq, FirmwareDaq) and (self._thread is None
                                                  or not self._thread.is_alive()):
            self.daq.close()
        if self._own_dir:
            shutil.rmtree(self.directory, ignore_errors=True)

    def __enter__(self) -> SimBench:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def now(self) -> float:
        """Current simulation time (s): host monotonic time since start."""
        return time.monotonic() - self.t0_monotonic

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # keep it for the test / CLI that owns the bench
            self.error = exc
            raise

    def _loop(self) -> None:
        phys, daq, kiss, esc = self.physics, self.daq, self.kiss, self.esc
        dt = phys.config.dt_s
        esc_model = phys.config.esc
        use_can = self.config.throttle_source == "dronecan"
        while not self._stop.is_set():
            now = self.now()
            # what is due leaves first, before the physics work of this round (which would
            # otherwise delay it by a step's computing time, in step with the 1 ms grid)
            daq.write_due(now)
            if kiss is not None:
                kiss.write_due(now)
            # run the physics up to one step ahead: a sample due before the next step is
            # made now and queued for its own instant, so it leaves "the board" on time
            while phys.t_s <= now + dt:
                if use_can and esc is not None:
                    phys.set_duty_command(esc.throttle)
                else:
                    phys.set_duty_command(float(esc_model.duty_of_pulse(daq.driven_pulse_us)))
                phys.step()
                t = phys.t_s
                daq.tick(t)
                if kiss is not None:
                    kiss.tick(t)
                if esc is not None:
                    esc.tick(t)
                if t >= self._next_truth:
                    self._next_truth += TRUTH_PERIOD_S
                    self._record_truth()
            now = self.now()
            daq.service(now)
            if kiss is not None:
                kiss.service(now)
            if esc is not None:
                esc.service(now)
            if self.slcan is not None:
                self.slcan.service()
            # and what fell due during that work leaves now, just before this thread lets go
            # of the GIL, so the host stamps it at once; without this its receive stamp waited
            # out the next round's physics and the latency floor wandered with the computing
            # time (0.1-0.4 ms), tilting the host's clock-drift fit
            now = self.now()
            daq.write_due(now)
            if kiss is not None:
                kiss.write_due(now)
            # two wake-ups per physics step: polling every 0.1 ms made this thread the main
            # user of the GIL it shares with the host threads under test, and starved them
            # (stream-watchdog trips on a loaded 2-core machine)
            time.sleep(0.5 * dt)

    def _record_truth(self) -> None:
        s = self.physics.state
        self._truth.append((
            self.t0_monotonic + s.t_s, s.airspeed_m_s, s.density_kg_m3, s.rpm, s.thrust_n,
            s.torque_nm, s.bus_voltage_v, s.bus_current_a, s.esc_temperature_k, s.duty,
            float(self.daq.driven_pulse_us), float(self.daq.armed),
        ))

    # ---- control and truth --------------------------------------------------------------
    def set_airspeed(self, airspeed_m_s: float) -> None:
        """Tunnel set point (the simulator's tunnel obeys the controller directly)."""
        self.physics.set_airspeed(airspeed_m_s)

    def inject_vfd(self, fault: VfdFault, delay_s: float = 0.0) -> VfdFault:
        """Start a drive fault ``delay_s`` from now (needs ``SimConfig.vfd_map``)."""
        if self.vfd is None:
            raise RuntimeError("this simulated bench has no drive (SimConfig.vfd_map)")
        f = replace(fault, start_s=self.vfd.now_s() + delay_s)
        self.vfd.inject(f)
        return f

    def apply_calibration_load(self, thrust_n: float = 0.0, torque_nm: float = 0.0) -> None:
        """Hang a known load on the cells (for tare / calibration tests)."""
        self.physics.apply_calibration_load(thrust_n, torque_nm)

    def inject(self, fault: Fault, delay_s: float = 0.0) -> Fault:
        """Start ``fault`` ``delay_s`` from now (its ``start_s`` is replaced)."""
        f = replace(fault, start_s=self.now() + delay_s)
        self.faults.add(f)
        return f

    def truth(self) -> pd.DataFrame:
        """The simulator's truth at 100 Hz, indexed by host monotonic time ``t_host_s``."""
        cols = ["t_host_s", "airspeed_m_s", "rho_kg_m3", "rpm", "thrust_n", "torque_nm",
                "voltage_v", "current_a", "esc_temperature_k", "duty", "pulse_us", "armed"]
        return pd.DataFrame(list(self._truth), columns=cols).set_index("t_host_s")

    def board_ticks_to_host(self, ticks: np.ndarray | int) -> np.ndarray | float:
        """True host monotonic time of unwrapped DAQ board ticks (the firmware's clock when
        the board is the firmware)."""
        return self.t0_monotonic + self.daq.clock.sim_time(ticks)
