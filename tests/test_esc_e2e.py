"""ESC drivers against the simulated ESCs: KISS over a pty, DroneCAN over python-can (the
virtual bus in-process, and python-can's slcan interface through the simulated adapter)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from benchctl.bench.devices.dronecan import DroneCanEsc
from benchctl.bench.devices.kiss import KissTelemetry
from benchctl.errors import DeviceError
from hw_sim.bench import SimBench, SimConfig
from tests.conftest import collect, of

pytestmark = pytest.mark.realtime  # the simulator in real time: timing depends on load


@pytest.fixture
def can_sim(make_sim) -> SimBench:
    return make_sim(SimConfig(seed=11, throttle_source="dronecan"))


def _truth_at(sim: SimBench, col: str, t: float) -> float:
    tr = sim.truth()
    return float(tr[col].iloc[tr.index.get_indexer([t], method="nearest")[0]])


def test_dronecan_throttle_and_status_match_truth(can_sim: SimBench) -> None:
    esc = DroneCanEsc("virtual", can_sim.ports.can_channel)
    esc.open()
    try:
        s = collect([esc], 2.5, lambda: esc.set_throttle(0.45))
        st = of(s, "esc")
        assert 2.5 * 50 * 0.9 <= len(st) <= 2.5 * 50 * 1.1 + 5  # 50 Hz
        assert esc.stats.lost == 0 and esc.stats.frames_bad == 0
        assert can_sim.esc.throttle == pytest.approx(0.45, abs=1 / 8191)
        last = st[-1]
        # float16 on the wire: 11 significant bits -> relative error <= 2^-11
        assert last.voltage_v == pytest.approx(_truth_at(can_sim, "voltage_v", last.t), rel=2e-3)
        assert last.current_a == pytest.approx(_truth_at(can_sim, "current_a", last.t), rel=3e-3)
        assert last.rpm == pytest.approx(_truth_at(can_sim, "rpm", last.t), abs=15)
        assert last.rpm > 5000
        # commands stop: the ESC stops the motor 0.5 s later by itself
        t_stop = time.monotonic()
        collect([esc], 0.8)
        assert can_sim.esc.throttle == 0.0
        assert 0.45 <= can_sim.esc.last_command_t + can_sim.t0_monotonic - t_stop + 0.5 <= 0.55
        assert can_sim.physics.duty < 0.45
    finally:
        esc.close()


def test_dronecan_through_the_slcan_adapter(can_sim: SimBench) -> None:
    """python-can's own slcan interface over the pty: what a CANable user has."""
    esc = DroneCanEsc("slcan", can_sim.ports.slcan, sleep_after_open=0.0)
    esc.open()
    try:
        s = collect([esc], 1.5, lambda: esc.set_throttle(0.3))
        assert len(of(s, "esc")) >= 60
        assert can_sim.esc.throttle == pytest.approx(0.3, abs=1 / 8191)
        assert esc.stats.lost == 0
    finally:
        esc.close()


def test_kiss_telemetry_matches_truth(sim: SimBench, daq) -> None:
    k = KissTelemetry(sim.ports.kiss, poles=14, expected_rate_hz=50)
    k.open()
    try:
        daq.arm()
        s = collect([k, daq], 3.0, lambda: (daq.keep_alive(), daq.set_throttle(0.45)))
        esc = of(s, "esc")
        assert 140 <= len(esc) <= 160
        assert k.stats.lost == 0 and k.stats.frames_bad == 0
        tail = esc[-10:]
        for x in tail:  # the wire resolution: 0.01 V, 0.01 A, 100 eRPM = 14.3 rpm
            assert x.voltage_v == pytest.approx(_truth_at(sim, "voltage_v", x.t), abs=0.011)
            assert x.current_a == pytest.approx(_truth_at(sim, "current_a", x.t), abs=0.05)
            assert x.rpm == pytest.approx(_truth_at(sim, "rpm", x.t), abs=30)
        temps = np.array([x.temperature_k for x in esc])
        assert 292.0 <= temps.min() and temps.max() < 320.0
        assert esc[-1].consumption_mah >= 1.0
    finally:
        k.close()


def test_can_interface_that_cannot_be_opened() -> None:
    with pytest.raises(DeviceError, match="cannot open CAN interface 'socketcan'"):
        DroneCanEsc("socketcan", "vcan-benchctl-missing").open()
    with pytest.raises(DeviceError, match="cannot open CAN interface 'nosuchbus'"):
        DroneCanEsc("nosuchbus", "x").open()


def test_no_esc_on_the_bus() -> None:
    with pytest.raises(DeviceError, match="no DroneCAN esc.Status"):
        DroneCanEsc("virtual", "benchctl-empty-bus", open_timeout_s=0.3).open()


def test_kiss_port_that_speaks_something_else(sim: SimBench) -> None:
    with pytest.raises(DeviceError, match="no KISS telemetry frame"):
        KissTelemetry(sim.ports.daq, open_timeout_s=0.4).open()
