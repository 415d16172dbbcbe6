"""What every serial device emulator shares: the port, output latency and transport faults.

Each sentence/frame the device produces at simulation time t is written to the port at
w = max(w_prev, t + U(0, latency_max_s)): the USB link adds a random delay but keeps the
byte order. Faults of kind ``drop``, ``stall``, ``garble`` and ``disconnect`` act here, and
are counted in the bench's :class:`~hw_sim.faults.FaultSet`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np

from hw_sim.faults import FaultSet
from hw_sim.ptyport import PtyPort


class SerialEmulator:
    """Base of the device emulators that talk over a :class:`PtyPort`."""

    device = "daq"

    def __init__(
        self,
        port: PtyPort,
        faults: FaultSet,
        rng: np.random.Generator,
        latency_max_s: float = 0.0,
    ) -> None:
        self.port = port
        self.faults = faults
        self.rng = rng
        self.latency_max_s = latency_max_s
        self.sent: dict[str, int] = {}
        #: Opt-in record for benchmarks (None: nothing kept): ``(why, data)`` of every
        #: sentence not delivered intact on purpose or by the link: ``withheld`` (stall,
        #: disconnect, drop), ``garbled``, ``cleared`` (queued when the port closed),
        #: ``overflow`` (no room in the pty's transmit FIFO). Read-only for the emulator.
        self.undelivered: list[tuple[str, bytes]] | None = None
        #: The simulation clock, read when host bytes have been read (None: they carry the
        #: ``t_s`` given to :meth:`service`). That ``t_s`` is taken before the port is
        #: written and read; both calls let go of the GIL, and a host thread that runs then
        #: can write a command the read still gets, which ``t_s`` would date before it was
        #: sent (an idle command seen 1-2 ms before the trip that sent it, on a busy machine).
        self.read_clock: Callable[[], float] | None = None
        self._outq: deque[tuple[float, bytes]] = deque()
        self._last_write_t = 0.0

    # ---- output -------------------------------------------------------------------------
    def send(self, kind: str, data: bytes, t_s: float) -> None:
        """Emit one sentence/frame of type ``kind`` sampled at ``t_s``: it is written when
        the simulation clock reaches ``t_s`` plus the random latency, in order."""
        f = self.faults
        dev = self.device
        log = self.undelivered
        if f.find("stall", dev, t_s) or f.find("disconnect", dev, t_s):
            f.count(f.dropped, f"{dev}.{kind}")
            if log is not None:
                log.append(("withheld", data))
            return
        drop = f.find("drop", dev, t_s)
        if drop is not None and self.rng.random() < drop.rate:
            f.count(f.dropped, f"{dev}.{kind}")
            if log is not None:
                log.append(("withheld", data))
            return
        garble = f.find("garble", dev, t_s)
        if garble is not None and self.rng.random() < garble.rate:
            if log is not None:
                log.append(("garbled", data))
            data = self._garble(data)
            f.count(f.garbled, f"{dev}.{kind}")
        self.sent[kind] = self.sent.get(kind, 0) + 1
        w = t_s + (self.rng.uniform(0.0, self.latency_max_s) if self.latency_max_s else 0.0)
        w = max(w, self._last_write_t)
        self._last_write_t = w
        self._outq.append((w, data))

    def _garble(self, data: bytes) -> bytes:
        b = bytearray(data)
        i = int(self.rng.integers(0, max(len(b) - 2, 1)))
        b[i] = (b[i] + int(self.rng.integers(1, 256))) % 256
        return bytes(b)

    # ---- servicing ----------------------------------------------------------------------
    def service(self, t_s: float) -> None:
        """Write what is due by ``t_s``, handle connect/disconnect and host input."""
        disc = self.faults.find("disconnect", self.device, t_s) is not None
        if disc and self.port.connected:
            self.port.close()
            if self.undelivered is not None:
                self.undelivered.extend(("cleared", d) for _, d in self._outq)
            self._outq.clear()
        elif not disc and not self.port.connected:
            self.port.open()
            self.on_reconnect(t_s)
        if not self.port.connected:
            return
        self.write_due(t_s)
        data = self.port.read()
        if data:
            self.on_input(data, t_s if self.read_clock is None else max(t_s, self.read_clock()))

    def write_due(self, t_s: float) -> None:
        """Hand the pty every queued sentence whose write time has come."""
        if not self.port.connected:
            return
        q = self._outq
        log = self.undelivered
        while q and q[0][0] <= t_s:
            data = q.popleft()[1]
            if not self.port.write(data) and log is not None:
                log.append(("overflow", data))
        self.port.flush()

    def on_input(self, data: bytes, t_s: float) -> None:
        """Bytes from the host (default: ignored, for transmit-only devices)."""

    def on_reconnect(self, t_s: float) -> None:
        """Called when the port comes back after a disconnect."""
