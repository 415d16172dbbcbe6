"""Synthetic benchmark of benchctl.bench.timesync against ordinary least squares.

A board clock with ``--drift-ppm`` drift (starting 5 s before a uint32 wrap) sends
``--rate-hz`` lines; each gets a uniform(0, ``--latency-ms``) latency, a fraction
``--stall-frac`` gets ``--stall-ms`` more (GIL/scheduler stalls, which also delay the lines
queued behind them), and groups of 1-``--chunk-max`` consecutive lines share one receive
stamp (the latest). Alignment
errors ``to_host(board) - true emission time`` are reported after a 5 s warm-up for the
online lower envelope (ClockSync, causal: each line mapped right after add()), the offline
envelope (fit_clock), and OLS of receive time on board time (numpy.polyfit, statsmodels).

Run: ``python benchmarks/timesync_synthetic.py --seconds 60 --drift-ppm 100 --seed 0``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import statsmodels.api as sm

from benchctl.bench.timesync import ClockSync, Unwrapper, fit_clock

WRAP = 2**32


def simulate(
    rng: np.random.Generator,
    seconds: float,
    rate_hz: float,
    drift_ppm: float,
    latency_ms: float,
    stall_frac: float,
    stall_ms: float,
    chunk_max: int = 8,
    start_raw: int = WRAP - 5_000_000,
    host0: float = 12345.678,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return raw uint32 ticks, host receive stamps (s) and true emission times (s)."""
    n = int(seconds * rate_hz)
    board = start_raw + np.arange(n, dtype=np.int64) * round(1e6 / rate_hz)
    truth = host0 + (1.0 + drift_ppm * 1e-6) * (board - board[0]) * 1e-6
    lat = rng.uniform(0.0, latency_ms * 1e-3, n)
    lat[rng.random(n) < stall_frac] += stall_ms * 1e-3
    arrival = np.maximum.accumulate(truth + lat)  # FIFO: a stall delays the queue behind it
    ends = np.cumsum(rng.integers(1, chunk_max + 1, n))  # read chunks of 1-chunk_max lines
    ends = ends[ends < n]
    host = np.repeat(arrival[np.r_[ends - 1, n - 1]], np.diff(np.r_[0, ends, n]))
    return board % WRAP, host, truth


def stats_ms(err: np.ndarray) -> tuple[float, float, float]:
    """Max, p99 and RMS of ``|err|`` in ms."""
    a = np.abs(err) * 1e3
    return float(a.max()), float(np.percentile(a, 99)), float(np.sqrt(np.mean(a**2)))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="stream length (s)")
    ap.add_argument("--drift-ppm", type=float, default=100.0, help="host/board rate error")
    ap.add_argument("--latency-ms", type=float, default=2.0, help="uniform latency bound")
    ap.add_argument("--seed", type=int, default=0, help="numpy RNG seed")
    ap.add_argument("--rate-hz", type=float, default=1000.0, help="lines per second")
    ap.add_argument("--stall-frac", type=float, default=0.01, help="fraction of stalled lines")
    ap.add_argument("--stall-ms", type=float, default=20.0, help="extra latency of a stall")
    ap.add_argument("--chunk-max", type=int, default=8, help="max lines per read chunk")
    ap.add_argument("--warmup-s", type=float, default=5.0, help="excluded from the errors")
    args = ap.parse_args(argv)

    raw, host, truth = simulate(
        np.random.default_rng(args.seed),
        args.seconds,
        args.rate_hz,
        args.drift_ppm,
        args.latency_ms,
        args.stall_frac,
        args.stall_ms,
        args.chunk_max,
    )
    unwrap = Unwrapper(32)
    board = np.array([unwrap(int(r)) for r in raw], dtype=np.int64)
    b_list, h_list = board.tolist(), host.tolist()
    warm = (board - board[0]) >= args.warmup_s * 1e6
    x = (board - board[0]) * 1e-6

    sync = ClockSync()  # throughput of add() alone (including its periodic LP refits)
    t0 = time.perf_counter()
    for b, h in zip(b_list, h_list, strict=True):
        sync.add(b, h)
    add_rate = len(b_list) / (time.perf_counter() - t0)

    sync = ClockSync()  # causal accuracy: map each line right after adding it
    online = np.empty(len(b_list))
    for i, (b, h) in enumerate(zip(b_list, h_list, strict=True)):
        sync.add(b, h)
        online[i] = sync.to_host(b)
    offline = fit_clock(board, host).to_host(board)
    poly = np.polyval(np.polyfit(x, host - host[0], 1), x) + host[0]
    sm_fit = sm.OLS(host - host[0], sm.add_constant(x)).fit()
    sm_pred = sm_fit.predict(sm.add_constant(x)) + host[0]

    rows = {
        "ClockSync (online envelope)": online,
        "fit_clock (offline envelope)": offline,
        "numpy.polyfit OLS": poly,
        "statsmodels OLS": sm_pred,
    }
    print(
        f"{len(board)} lines, {args.seconds:g} s at {args.rate_hz:g} Hz, drift "
        f"{args.drift_ppm:g} ppm, latency U(0,{args.latency_ms:g}) ms + {args.stall_frac:.1%} "
        f"x {args.stall_ms:g} ms stalls, chunks of 1-{args.chunk_max}, seed {args.seed}; "
        f"errors after {args.warmup_s:g} s warm-up"
    )
    print(f"{'method':30s} {'max ms':>9s} {'p99 ms':>9s} {'RMS ms':>9s} {'mean ms':>9s}")
    table = {}
    for name, pred in rows.items():
        err = pred[warm] - truth[warm]
        table[name] = stats_ms(err)
        cells = " ".join(f"{v:9.4f}" for v in (*table[name], err.mean() * 1e3))
        print(f"{name:30s} {cells}")
    fit = sync.fit
    assert fit is not None
    print(
        f"ClockSync final fit: drift {fit.drift_ppm:.3f} ppm (true {args.drift_ppm:g}), "
        f"residual {fit.residual_s * 1e3:.4f} ms, {fit.n_points} bin minima over {fit.span_s:.1f} s"
    )
    print(f"ClockSync.add() throughput: {add_rate:,.0f} points/s")
    for env in ("ClockSync (online envelope)", "fit_clock (offline envelope)"):
        ratio = np.divide(table["numpy.polyfit OLS"], table[env])
        print(
            f"error ratio OLS / {env}: max {ratio[0]:.0f}x, p99 {ratio[1]:.0f}x, "
            f"RMS {ratio[2]:.0f}x"
        )


if __name__ == "__main__":
    main()
