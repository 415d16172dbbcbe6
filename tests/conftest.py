"""Shared fixtures: a simulated bench on real transports and drivers opened on it; the
reference data sets (``benchctl.reference_data``); the ``realtime`` and ``refdata`` markers
given by what a test uses (:func:`pytest_collection_modifyitems`)."""

from __future__ import annotations

import functools
import inspect
import os
import re
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import settings

from benchctl import reference_data
from benchctl.bench.devices.base import Device
from benchctl.bench.devices.daq import DaqBoard
from benchctl.samples import Sample
from hw_sim.bench import SimBench, SimConfig

# Property tests draw the same examples on every run (CI must not pass or fail by chance);
# the examples change when a strategy changes. HYPOTHESIS_PROFILE=explore draws new ones.
settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None, max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


#: a test whose code (or a fixture's, or a module helper's it calls) holds one of these
#: reads reference data kept outside the project / starts the simulator in real time
REFDATA_SIGNS = ("BENCHCTL_REFDATA",)
#: fixtures giving a reference set kept outside the project (the carried sets' fixtures,
#: ``uiuc_dir`` and ``rcbenchmark_dir``, read the packaged copy: no marker)
REFDATA_FIXTURES = frozenset({"refdata", "tyto_dir", "enac_dir"})
REALTIME_SIGNS = ("SimBench(", "make_sim(", '"--sim"', 'bc("demo"', '"sim", "bench"')
#: fixtures that are real time by themselves (they start the simulator)
REALTIME_FIXTURES = frozenset({"sim", "make_sim", "daq"})


@functools.cache
def _source(func: object) -> str:
    """The function's code without its decorators (a parametrize list is data, not code)."""
    try:
        src = inspect.getsource(func)  # type: ignore[arg-type]
    except (OSError, TypeError):
        return ""
    m = re.search(r"^\s*(async\s+)?def ", src, re.M)
    return src[m.start():] if m else src


def _code_of(item: pytest.Item) -> list[str]:
    """The sources of the test function, its fixtures (not conftest's own) and the module
    functions it calls by name."""
    func = getattr(item, "function", None)
    if func is None:
        return []
    sources = [_source(func)]
    module = inspect.getmodule(func)
    for name in func.__code__.co_names:
        helper = getattr(module, name, None)
        if inspect.isfunction(helper) and helper.__module__ == func.__module__:
            sources.append(_source(helper))
    info = getattr(item, "_fixtureinfo", None)
    for defs in (info.name2fixturedefs.values() if info is not None else ()):
        for d in defs:
            if d.func.__module__ != __name__:
                sources.append(_source(d.func))
    return sources


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark ``refdata`` every test that reads reference data kept outside the project: it
    uses the ``refdata``, ``tyto_dir`` or ``enac_dir`` fixture or reads ``BENCHCTL_REFDATA``
    itself (or through a fixture or helper of its module); and
    ``realtime`` every test that starts the simulator (the ``sim``, ``make_sim``, ``daq``
    fixtures, ``SimBench(...)``, ``benchctl ... --sim``, ``benchctl demo``); modules that run
    sweeps also say ``pytestmark = pytest.mark.realtime``. Nothing is deselected."""
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        code = _code_of(item)
        if names & REFDATA_FIXTURES or any(s in c for c in code for s in REFDATA_SIGNS):
            item.add_marker(pytest.mark.refdata)
        if names & REALTIME_FIXTURES or any(s in c for c in code for s in REALTIME_SIGNS):
            item.add_marker(pytest.mark.realtime)


@pytest.fixture
def refdata() -> Path:
    """The folder ``BENCHCTL_REFDATA`` names (e.g. ../shared/data, which ``make test`` sets),
    holding the sets kept outside the project; the test is skipped with a reason if unset.
    A test of one set uses that set's fixture below instead."""
    root = os.environ.get(reference_data.ENV)
    if not root:
        pytest.skip(f"{reference_data.ENV} is not set (make test sets it to ../shared/data)")
    p = Path(root)
    if not p.is_dir():
        pytest.skip(f"{reference_data.ENV}={root} is not a directory")
    return p


def _refset(name: str) -> Path:
    """``reference_data.path(name)``; a set kept outside the project and not under
    ``BENCHCTL_REFDATA`` skips the test with the reason (the set, its licence, the fix)."""
    try:
        return reference_data.path(name)
    except reference_data.ReferenceDataMissing as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="session")
def uiuc_dir() -> Path:
    """UIUC Propeller Data Site vol. 1 subset: the copy carried in the package."""
    return _refset("uiuc-vol1")


@pytest.fixture(scope="session")
def rcbenchmark_dir() -> Path:
    """The RCbenchmark 1585 PhotoFoil export (MIT): the copy carried in the package."""
    return _refset("rcbenchmark-1585-photofoil")


@pytest.fixture(scope="session")
def tyto_dir() -> Path:
    """The Tyto 16x5.4 step tests, kept outside the project: ``$BENCHCTL_REFDATA``."""
    return _refset("tyto-16x5.4")


@pytest.fixture(scope="session")
def enac_dir() -> Path:
    """The ENAC Paparazzi flight, kept outside the project: ``$BENCHCTL_REFDATA``."""
    return _refset("enac-flight-a")


FIRMWARE_DIR = Path(__file__).resolve().parent.parent / "firmware"


def skip_or_fail(msg: str) -> None:
    """Skip the test for a missing tool, except in CI (``CI`` set), which installs every
    tool (.ci/run) and must run it: there it fails."""
    if os.environ.get("CI"):
        pytest.fail(msg)
    pytest.skip(msg)


@pytest.fixture(scope="session")
def firmware_elf() -> Path:
    """The AVR firmware image, built once by ``make -C firmware`` together with the simavr
    harness (``firmware/build/libbdaqfil.so``). Skipped where the AVR toolchain or simavr is
    missing, except in CI (``CI`` set), which installs them and must run these tests."""
    missing = [t for t in ("make", "avr-gcc", "gcc") if shutil.which(t) is None]
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        missing.append("libsimavr-dev")
    if missing:
        skip_or_fail(f"firmware in the loop needs {', '.join(missing)} (see .ci/run)")
    r = subprocess.run(["make", "-C", str(FIRMWARE_DIR)], capture_output=True, text=True,
                       check=False)
    if r.returncode != 0:
        pytest.fail(f"make -C firmware failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    elf = FIRMWARE_DIR / "build" / "bdaq.elf"
    assert elf.is_file() and (FIRMWARE_DIR / "build" / "libbdaqfil.so").is_file(), r.stdout
    return elf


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
    except Exception:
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
