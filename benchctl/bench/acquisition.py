"""Acquisition: every device polled in its own thread, samples merged into one queue.

Each reader thread calls :meth:`Device.poll` in a loop and puts the batches it gets on a
:class:`queue.SimpleQueue`; the consumer drains it with :meth:`Acquisition.drain`. An
exception in a reader ends that reader and is kept in :attr:`Acquisition.errors` (a
controller treats it like a lost device). Per-thread CPU time is measured with the
threads' own POSIX CPU clocks, so a benchmark can tell the host's share from anything
else running in the process (such as an in-process simulator).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Iterable

from benchctl.bench.devices.base import Device
from benchctl.samples import Sample


class Acquisition:
    """Run ``devices`` (already open) in reader threads until :meth:`stop`."""

    def __init__(self, devices: Iterable[Device], poll_timeout_s: float = 0.05) -> None:
        self.devices = list(devices)
        self.poll_timeout_s = poll_timeout_s
        self.errors: dict[str, BaseException] = {}
        self._q: queue.SimpleQueue[list[Sample]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._clocks: dict[str, int] = {}

    def start(self) -> Acquisition:
        for dev in self.devices:
            th = threading.Thread(
                target=self._reader, args=(dev,), name=f"benchctl-{dev.name}", daemon=True
            )
            self._threads.append(th)
            th.start()
        return self

    def _reader(self, dev: Device) -> None:
        try:
            self._clocks[dev.name] = time.pthread_getcpuclockid(threading.get_ident())
        except (AttributeError, OSError):  # not on every platform
            pass
        put = self._q.put
        try:
            while not self._stop.is_set():
                batch = dev.poll(self.poll_timeout_s)
                if batch:
                    put(batch)
        except BaseException as exc:
            self.errors[dev.name] = exc

    def drain(self, timeout: float = 0.0) -> list[Sample]:
        """Every sample queued so far; waits up to ``timeout`` s for the first batch."""
        out: list[Sample] = []
        try:
            out.extend(self._q.get(timeout=timeout) if timeout > 0 else self._q.get_nowait())
        except queue.Empty:
            return out
        while True:
            try:
                out.extend(self._q.get_nowait())
            except queue.Empty:
                return out

    def reader_cpu_s(self) -> float:
        """CPU seconds used so far by the reader threads (0 where unsupported)."""
        total = 0.0
        for cid in self._clocks.values():
            try:
                total += time.clock_gettime(cid)
            except OSError:  # the thread has ended
                pass
        return total

    @property
    def alive(self) -> bool:
        return all(th.is_alive() for th in self._threads)

    def stop(self) -> None:
        self._stop.set()
        for th in self._threads:
            th.join(timeout=2.0)

    def __enter__(self) -> Acquisition:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
