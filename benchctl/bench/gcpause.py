"""Garbage-collector pauses during a run: keep them short, and measure them.

CPython's cyclic collector stops every thread while it runs (it holds the GIL), and a full
(generation 2) collection scans every tracked object: on a long-lived process with a large
heap that takes tens to hundreds of milliseconds, longer than a stream watchdog allows.
:func:`quiet_gc` calls :func:`gc.freeze`, which moves every object that exists before the
run into the permanent generation (the technique of CPython's gc documentation,
"gc.freeze ... to avoid ... collections"), so the collections during the run only scan what
the run itself allocates; the longest pause is measured with :data:`gc.callbacks`. It does
not collect first: that full collection is itself the pause to avoid (on a large heap it
stopped the readers for 50-100 ms at the start of a run, and a trip judged on their
backlog came that much late); garbage frozen with the rest only holds its memory until the
run ends and :func:`gc.unfreeze` hands it back to the collector.

The other pause is the GIL's hand-off: a thread that wants the interpreter waits until the
running one releases it, at the latest after :func:`sys.getswitchinterval` (5 ms by
default). A trip goes reader thread -> controller -> serial write, and with the store writer
and (on the simulator) the board's threads also runnable, each hop can wait a whole interval.
:func:`responsive_threads` sets 1 ms for the run (restored after): the hops then wait at
most 1 ms each, for a few per cent more interpreter switching.
"""

from __future__ import annotations

import gc
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager


class PauseMeter:
    """The longest collector pause (s) and the number of collections while active."""

    def __init__(self) -> None:
        self.longest_s = 0.0
        self.collections = 0
        self._t0 = 0.0

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t0 = time.perf_counter()
        else:
            self.collections += 1
            self.longest_s = max(self.longest_s, time.perf_counter() - self._t0)


@contextmanager
def quiet_gc() -> Iterator[PauseMeter]:
    """Freeze the heap for the duration of the block; yields the meter."""
    meter = PauseMeter()
    gc.freeze()
    gc.callbacks.append(meter)
    try:
        yield meter
    finally:
        gc.callbacks.remove(meter)
        gc.unfreeze()


@contextmanager
def responsive_threads(interval_s: float = 0.001) -> Iterator[None]:
    """Set the interpreter's thread switch interval to ``interval_s`` for the block."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(interval_s)
    try:
        yield
    finally:
        sys.setswitchinterval(old)
