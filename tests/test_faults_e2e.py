"""Injected faults seen through the drivers: every loss accounted for, reconnects, stuck and
drifting sensors."""

from __future__ import annotations

import numpy as np
import pytest

from benchctl.bench.devices.daq import DaqBoard
from benchctl.bench.devices.kiss import KissTelemetry
from benchctl.bench.hardware import tare_daq
from benchctl.samples import LinkEvent
from hw_sim.bench import SimBench
from hw_sim.faults import Fault
from tests.conftest import collect, of

pytestmark = pytest.mark.realtime  # the simulator in real time: timing depends on load

SEQ_KINDS = ("daq.lc", "daq.pwr", "daq.rpm", "daq.air")


def _on_purpose(sim: SimBench, table: dict[str, int]) -> int:
    return sum(table.get(k, 0) for k in SEQ_KINDS)


@pytest.mark.parametrize("kind", ["garble", "drop"])
def test_every_lost_sentence_was_lost_on_purpose(sim: SimBench, daq: DaqBoard, kind: str) -> None:
    collect([daq], 0.2)
    sim.inject(Fault(kind, "daq", rate=0.02, duration_s=1.5))
    collect([daq], 1.8)
    dropped = _on_purpose(sim, sim.faults.dropped)
    garbled = _on_purpose(sim, sim.faults.garbled)
    assert dropped + garbled > 20  # the fault did act (2 % of ~3100 sentences)
    assert daq.stats.lost == dropped + garbled
    if kind == "garble":
        # every garbled line is caught (XOR catches any single-byte change); a byte turned
        # into a newline splits one line into two bad ones
        all_garbled = sum(sim.faults.garbled.values())
        assert all_garbled <= daq.stats.frames_bad <= all_garbled + 3
    else:
        assert daq.stats.frames_bad == 0


def test_stalled_stream_then_resumes(sim: SimBench, daq: DaqBoard) -> None:
    collect([daq], 0.2)
    f = sim.inject(Fault("stall", "daq", duration_s=0.5))
    s = collect([daq], 1.0)
    lc = of(s, "lc")
    t = np.array([x.t for x in lc])
    gap = np.diff(t).max()
    assert 0.45 <= gap <= 0.55
    t_stall = sim.t0_monotonic + f.start_s
    assert not np.any((t > t_stall + 0.01) & (t < t_stall + 0.49))
    assert daq.stats.lost == _on_purpose(sim, sim.faults.dropped)
    assert daq.connected


def test_disconnect_then_reconnect(sim: SimBench, daq: DaqBoard) -> None:
    collect([daq], 0.2)
    sim.inject(Fault("disconnect", "daq", duration_s=0.8))
    s = collect([daq], 2.5)
    links = [x for x in s if isinstance(x, LinkEvent)]
    assert [x.connected for x in links] == [False, True]
    assert daq.stats.reconnects == 1
    after = [x for x in of(s, "lc") if x.t > links[1].t]
    assert len(after) > 500  # streaming again
    t = np.array([x.t for x in after])
    assert np.all(np.diff(t) > 0)


def test_stuck_and_drifting_load_cell(sim: SimBench, daq: DaqBoard) -> None:
    tare_daq(daq, 0.3)
    stuck = sim.inject(Fault("stuck", "daq", sensor="torque", duration_s=0.5))
    drift = sim.inject(Fault("drift", "daq", sensor="thrust", drift_per_s=0.5, duration_s=1.0))
    lc = of(collect([daq], 1.1), "lc")
    t_stuck = sim.t0_monotonic + stuck.start_s
    during = [x for x in lc if t_stuck + 0.005 < x.t < t_stuck + 0.495]
    after = [x for x in lc if x.t > t_stuck + 0.505]
    assert len(during) > 450 and len({x.torque_counts for x in during}) == 1  # frozen code
    assert len({x.torque_counts for x in after}) > 100  # noise again after the fault
    t_drift = sim.t0_monotonic + drift.start_s
    d = [x for x in lc if t_drift + 0.005 < x.t < t_drift + 0.995]
    t = np.array([x.t for x in d])
    thrust = np.array([x.thrust_n for x in d])
    slope = np.polyfit(t, thrust, 1)[0]
    assert slope == pytest.approx(0.5, rel=0.05)


def test_kiss_garbage_is_resynchronised(sim: SimBench) -> None:
    k = KissTelemetry(sim.ports.kiss, expected_rate_hz=50)
    k.open()
    try:
        collect([k], 0.2)
        sent_before = sim.kiss.sent["frame"]
        sim.inject(Fault("garble", "kiss", rate=0.2, duration_s=1.0))
        s = collect([k], 1.6)
        garbled = sim.faults.garbled.get("kiss.frame", 0)
        sent = sim.kiss.sent["frame"] - sent_before
        assert garbled >= 3
        # each garbled frame is lost: no corrupted value gets through...
        v = [x.voltage_v for x in of(s, "esc")]
        assert max(v) - min(v) < 0.05
        assert k.stats.frames_bad >= 1
        # ...and every other frame is decoded (give or take 2 in flight at either end);
        # re-locking needs two good frames in a row, so a good frame between two garbled
        # ones is lost too: at most (garbled - resyncs) of them
        relock = garbled - k.stats.frames_bad
        assert sent - garbled - relock - 2 <= len(of(s, "esc")) <= sent - garbled + 2
        # the period-based loss estimate counts a frame still in flight as lost until it
        # arrives: allow 4 frames (80 ms) of scheduling delay on a loaded machine
        assert 1 <= k.stats.lost <= garbled + 4, (k.stats, garbled)
    finally:
        k.close()


def test_kiss_disconnect_reconnects(sim: SimBench) -> None:
    k = KissTelemetry(sim.ports.kiss)
    k.open()
    try:
        sim.inject(Fault("disconnect", "kiss", duration_s=0.5))
        s = collect([k], 1.5)
        assert [x.connected for x in s if isinstance(x, LinkEvent)] == [False, True]
        t_up = [x.t for x in s if isinstance(x, LinkEvent)][1]
        assert len([x for x in of(s, "esc") if x.t > t_up]) >= 10
    finally:
        k.close()


def test_sim_rejects_bad_faults() -> None:
    with pytest.raises(ValueError, match="fault kind"):
        Fault("melt")
    with pytest.raises(ValueError, match="needs sensor"):
        Fault("stuck", "daq")
    with pytest.raises(ValueError, match="rate"):
        Fault("drop", rate=2.0)
