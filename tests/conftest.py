"""Shared fixtures: a simulated bench on real transports and drivers opened on it."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import settings

from benchctl.bench.devices.base import Device
from benchctl.bench.devices.daq import DaqBoard
from benchctl.samples import Sample
from hw_sim.bench import SimBench, SimConfig

# Property tests draw the same examples on every run (CI must not pass or fail by chance);
# the examples change when a strategy changes. HYPOTHESIS_PROFILE=explore draws new ones.
settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None, max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture
def refdata() -> Path:
    """``BENCHCTL_REFDATA`` (shared/data); the test is skipped with a reason if unset."""
    root = os.environ.get("BENCHCTL_REFDATA")
    if not root:
        pytest.skip("BENCHCTL_REFDATA is not set (make test sets it to ../shared/data)")
    p = Path(root)
    if not p.is_dir():
        pytest.skip(f"BENCHCTL_REFDATA={root} is not a directory")
    return p


@pytest.fixture
def make_sim() -> Iterator[Callable[..., SimBench]]:
    """Factory: ``make_sim(config)`` starts a bench that is stopped after the test."""
    started: list[SimBench] = []

    def make(config: SimConfig | None = None) -> SimBench:
        sim = SimBench(config or SimConfig(seed=7)).start()
        started.append(sim)
        return sim

    yield make
    for sim in started:
        sim.stop()
        assert sim.error is None, f"simulator thread failed: {sim.error!r}"


@pytest.fixture
def sim(make_sim: Callable[..., SimBench]) -> SimBench:
    return make_sim()


@pytest.fixture
def daq(sim: SimBench) -> Iterator[DaqBoard]:
    d = DaqBoard(sim.ports.daq)
    d.open()
    yield d
    try:
        d.disarm()
    except Exception:  # noqa: BLE001 - the test may have disconnected it on purpose
        pass
    d.close()


def collect(
    devices: list[Device], seconds: float, on_poll: Callable[[], None] | None = None
) -> list[Sample]:
    """Poll ``devices`` round-robin for ``seconds``; ``on_poll`` runs between polls."""
    out: list[Sample] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for d in devices:
            out.extend(d.poll(0.01))
        if on_poll is not None:
            on_poll()
    return out


def of(samples: list[Sample], kind: str) -> list:
    return [s for s in samples if s.kind == kind]
