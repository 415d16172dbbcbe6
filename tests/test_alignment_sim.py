"""Time alignment over the real pty: 100 ppm board drift, 0-2 ms random USB latency, and a
board clock that wraps (uint32) during the test. The benchmark (benchmarks/alignment_sim.py)
measures the 0.5 ms figure over 60 s; this test holds a looser 1 ms bound over a 12 s run.

The drift bound follows the envelope's measured spread: with this latency model the per-second
latency floor wanders by 0.1-0.2 ms, so over 7 s the fitted drift was off by 15 ppm rms and up
to 42 ppm (84 windows from 6 recorded 20 s runs), over 12 s by 7 ppm rms and up to 21 ppm. A
7 s run with a 35 ppm bound therefore failed now and then; 12 s holds it at about 5 sigma."""

from __future__ import annotations

import numpy as np

from benchctl.bench.devices.daq import DaqBoard
from hw_sim.bench import SimConfig
from tests.conftest import collect, of


def test_aligned_timestamps_follow_the_board_truth(make_sim) -> None:
    cfg = SimConfig.with_clock(drift_ppm=100.0, start_us=2**32 - 3_000_000,
                               latency_max_s=0.002, seed=5)
    sim = make_sim(cfg)
    daq = DaqBoard(sim.ports.daq)
    daq.open()
    try:
        s = of(collect([daq], 12.0), "lc")
    finally:
        daq.close()
    ticks = np.array([x.t_board_us for x in s])
    assert np.all(np.diff(ticks) > 0)  # unwrapped through the uint32 wrap
    assert ticks[-1] > 2**32  # ...which did happen
    t = np.array([x.t for x in s])
    t_rx = np.array([x.t_rx for x in s])
    truth = sim.board_ticks_to_host(ticks)
    keep = t > t[0] + 3.0  # after the first fits
    err = np.abs(t - truth)[keep]
    naive = np.abs(t_rx - truth)[keep]
    assert err.max() < 1e-3
    assert np.median(naive) > 0.5e-3  # receive stamps carry the latency...
    assert np.median(err) < np.median(naive) / 5  # ...which the alignment removes
    fit = daq.sync.fit
    # host = offset + (1 + drift) * board: a board 100 ppm fast is drift -100 ppm (see the
    # module docstring for the spread over 12 s: 7 ppm rms)
    assert fit is not None and abs(fit.drift_ppm + 100.0) < 35.0
