"""Time alignment of DAQ samples on the simulated bench against the simulator's truth.

Requirement under test: with a 100 ppm board drift and 0-2 ms random receive latency,
aligned timestamps are within 0.5 ms of the simulator's truth.

How it is measured
------------------
A :class:`hw_sim.bench.SimBench` runs in this process with
``SimConfig.with_clock(drift_ppm=--drift-ppm, start_us=2**32 - --wrap-after-s * 1e6,
latency_max_s=--latency-ms * 1e-3, seed=--seed)`` (the board's uint32 microsecond clock
wraps ``--wrap-after-s`` after start). The real driver,
:class:`benchctl.bench.devices.daq.DaqBoard`, opens the DAQ pty and an
:class:`benchctl.bench.acquisition.Acquisition` runs for ``--seconds``.
For every LoadCellSample the error ``e = t - truth`` is taken, with
``truth = sim.board_ticks_to_host(t_board_us)``, the host monotonic time at which the board
sampled (the inverse of the simulator's board clock). Samples of the first ``--warmup-s``
of the acquisition are discarded. Four estimates of the sample time are compared:

* online: ``s.t``, the driver's causal ClockSync mapping at the moment the line arrived
  (lower envelope of a sliding window, Moon et al. 1999);
* offline: ``benchctl.bench.timesync.fit_clock`` refitted on every (t_board_us, t_rx) pair of the
  recording (LC, PWR, AIR and RPM samples);
* naive reference: receive-time stamping, ``s.t_rx``;
* OLS: ``numpy.polyfit`` of t_rx on t_board_us (degree 1) over the same pairs.

Reported: max, p99 and p50 of ``|e|`` in ms (and the signed mean), ratios naive / online
and OLS / online, the fitted drift against the true one, and the driver's loss counters.
Exit code 1 if the online max ``|e|`` >= ``--limit-ms`` (0.5 ms).

Run: ``python benchmarks/alignment_sim.py --seconds 60``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchctl.bench.acquisition import Acquisition
from benchctl.bench.devices.daq import DaqBoard
from benchctl.bench.timesync import fit_clock
from benchctl.samples import AirSample, LoadCellSample, PowerSample, RpmSample
from hw_sim.bench import SimBench, SimConfig
from hw_sim.clock import WRAP


def stats_ms(err_s: np.ndarray) -> tuple[float, float, float, float]:
    """Max, p99, p50 of ``|err|`` and the signed mean, in ms."""
    a = np.abs(err_s) * 1e3
    return (float(a.max()), float(np.percentile(a, 99)), float(np.percentile(a, 50)),
            float(err_s.mean() * 1e3))


def _args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="acquisition length (s)")
    ap.add_argument("--warmup-s", type=float, default=5.0, help="excluded from the errors (s)")
    ap.add_argument("--drift-ppm", type=float, default=100.0, help="DAQ board crystal error")
    ap.add_argument("--latency-ms", type=float, default=2.0,
                    help="simulated receive latency, uniform 0..X ms")
    ap.add_argument("--wrap-after-s", type=float, default=5.0,
                    help="board clock starts this long before its uint32 wrap")
    ap.add_argument("--seed", type=int, default=0, help="simulator seed")
    ap.add_argument("--daq-only", action="store_true",
                    help="do not run the KISS and DroneCAN emulators in the simulator")
    ap.add_argument("--limit-ms", type=float, default=0.5, help="pass limit on online max |e|")
    args = ap.parse_args(argv)
    if args.warmup_s >= args.seconds:
        ap.error("--warmup-s must be shorter than --seconds")
    return args


@dataclass
class _Recording:
    """What one acquisition gave (arrays per LoadCellSample) and the driver's counters."""

    t_on: np.ndarray
    board: np.ndarray
    t_rx: np.ndarray
    truth: np.ndarray
    wrap_at: float
    pairs: list[tuple[int, float]]
    fit_online: Any
    resets: int
    stats: Any
    overflow: int
    errors: dict[str, Any]


def _record(args: argparse.Namespace) -> _Recording | None:
    """Run the in-process simulator and the real driver for ``args.seconds``; the load-cell
    samples' online times, board ticks and receive times, and the truth (None: no sample)."""
    start_us = WRAP - round(args.wrap_after_s * 1e6)
    cfg = SimConfig.with_clock(
        drift_ppm=args.drift_ppm, start_us=start_us, latency_max_s=args.latency_ms * 1e-3,
        seed=args.seed, kiss=not args.daq_only, dronecan=not args.daq_only,
    )
    lc: list[tuple[float, int, float]] = []  # (t online, t_board_us, t_rx)
    pairs: list[tuple[int, float]] = []  # every (t_board_us, t_rx) of the recording
    stamped = (LoadCellSample, PowerSample, AirSample, RpmSample)
    with SimBench(cfg) as sim:
        daq = DaqBoard(sim.ports.daq)
        daq.open()
        try:
            with Acquisition([daq]) as acq:
                t_end = time.monotonic() + args.seconds
                while time.monotonic() < t_end:
                    for s in acq.drain(timeout=0.1):
                        if isinstance(s, stamped):
                            pairs.append((s.t_board_us, s.t_rx))
                            if isinstance(s, LoadCellSample):
                                lc.append((s.t, s.t_board_us, s.t_rx))
                errors = dict(acq.errors)
        finally:
            daq.close()
        if sim.error is not None:
            raise RuntimeError(f"simulator failed: {sim.error!r}")
        if not lc:
            return None
        t_on = np.array([r[0] for r in lc])
        board = np.array([r[1] for r in lc], dtype=np.int64)
        t_rx = np.array([r[2] for r in lc])
        # the driver unwraps from its first tick: put that epoch on the simulator's
        k = round((cfg.daq.clock.ticks(t_rx[0] - sim.t0_monotonic) - int(board[0])) / WRAP)
        truth = np.asarray(sim.board_ticks_to_host(board + k * WRAP), dtype=np.float64)
        wrap_at = float(sim.board_ticks_to_host(WRAP)) - t_rx[0]
        fit_online = daq.sync.fit
        resets = daq.sync.n_auto_resets
        stats = daq.stats
        overflow = sim.daq_port.overflow_drops
    return _Recording(t_on, board, t_rx, truth, wrap_at, pairs, fit_online, resets, stats,
                      overflow, errors)



def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    rec = _record(args)
    if rec is None:
        print("no LoadCellSample received", file=sys.stderr)
        return 1
    t_on, board, t_rx, truth, wrap_at = rec.t_on, rec.board, rec.t_rx, rec.truth, rec.wrap_at
    pairs, fit_online, resets, stats = rec.pairs, rec.fit_online, rec.resets, rec.stats
    overflow, errors = rec.overflow, rec.errors
    pb = np.array([p[0] for p in pairs], dtype=np.int64)
    ph = np.array([p[1] for p in pairs])
    off_fit = fit_clock(pb, ph)
    t_off = np.asarray(off_fit.to_host(board), dtype=np.float64)
    ref, h0 = int(pb[0]), float(ph[0])
    slope, icept = np.polyfit((pb - ref) * 1e-6, ph - h0, 1)
    t_ols = h0 + icept + slope * (board - ref) * 1e-6

    keep = (t_rx - t_rx[0]) >= args.warmup_s
    rows = {
        "online ClockSync (s.t)": t_on,
        "offline fit_clock": t_off,
        "naive receive time (t_rx)": t_rx,
        "OLS numpy.polyfit": t_ols,
    }
    table = {name: stats_ms(v[keep] - truth[keep]) for name, v in rows.items()}

    true_drift = (1.0 / (1.0 + args.drift_ppm * 1e-6) - 1.0) * 1e6
    print(f"alignment_sim: in-process SimBench, DAQ drift {args.drift_ppm:g} ppm, receive "
          f"latency U(0,{args.latency_ms:g}) ms, seed {args.seed}, "
          f"{'DAQ only' if args.daq_only else 'full bench (DAQ, KISS, DroneCAN emulators)'}; "
          f"{os.cpu_count()} CPUs, load avg {os.getloadavg()[0]:.2f}")
    if wrap_at < 0:
        where = "before the acquisition"
    elif wrap_at < args.warmup_s:
        where = "inside the warm-up"
    elif wrap_at <= args.seconds:
        where = "inside the evaluated window"
    else:
        where = "after the acquisition"
    print(f"{args.seconds:g} s acquisition: {len(board)} LoadCellSamples "
          f"({len(pairs)} board-stamped samples in all), {int(keep.sum())} after the "
          f"{args.warmup_s:g} s warm-up; the board clock wraps at t = {wrap_at:.2f} s of the "
          f"acquisition ({where})")
    print(f"driver: lost {stats.lost}, bad {stats.frames_bad}, ClockSync auto-resets {resets}, "
          f"reader errors {errors or 'none'}; simulator pty overflow drops {overflow}")
    print(f"\n|error| vs simulator truth, ms ({int(keep.sum())} LC samples)")
    print(f"{'estimate':28s} {'max':>9s} {'p99':>9s} {'p50':>9s} {'mean(signed)':>13s}")
    for name, (mx, p99, p50, mean) in table.items():
        print(f"{name:28s} {mx:9.4f} {p99:9.4f} {p50:9.4f} {mean:13.4f}")
    on = np.array(table["online ClockSync (s.t)"][:3])
    for ref_name in ("naive receive time (t_rx)", "OLS numpy.polyfit"):
        r = np.array(table[ref_name][:3]) / on
        print(f"ratio {ref_name} / online: max {r[0]:.1f}x, p99 {r[1]:.1f}x, p50 {r[2]:.1f}x")
    if fit_online is not None:
        print(f"\nonline fit at the end: drift {fit_online.drift_ppm:.3f} ppm, residual "
              f"{fit_online.residual_s * 1e3:.4f} ms over {fit_online.span_s:.1f} s "
              f"({fit_online.n_points} bin minima)")
    print(f"offline fit: drift {off_fit.drift_ppm:.3f} ppm, residual "
          f"{off_fit.residual_s * 1e3:.4f} ms; OLS drift {(slope - 1) * 1e6:.3f} ppm; "
          f"true host/board drift {true_drift:.3f} ppm")

    online_max = table["online ClockSync (s.t)"][0]
    if online_max >= args.limit_ms:
        print(f"\nFAIL: online max |error| {online_max:.4f} ms >= {args.limit_ms:g} ms")
        return 1
    print(f"\nPASS: online max |error| {online_max:.4f} ms < {args.limit_ms:g} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
