"""Tests for benchctl.bench.timesync on synthetic, seeded board/host streams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchctl.bench.timesync import ClockSync, Unwrapper, fit_clock

WRAP = 2**32


def simulate(
    rng: np.random.Generator,
    seconds: float = 60.0,
    rate_hz: float = 1000.0,
    drift_ppm: float = 100.0,
    latency_ms: float = 2.0,
    stall_frac: float = 0.01,
    stall_ms: float = 20.0,
    start_raw: int = WRAP - 5_000_000,
    host0: float = 1234.5,
    chunk: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw uint32 ticks, host receive stamps and true host emission times of a stream.

    Latency is uniform(0, latency_ms) plus ``stall_ms`` on a fraction ``stall_frac`` of lines;
    lines are read in FIFO order (a stall delays the lines queued behind it), and with
    ``chunk`` groups of 1-8 consecutive lines share the receive stamp of the group's last one.
    """
    n = int(seconds * rate_hz)
    board = start_raw + np.arange(n, dtype=np.int64) * round(1e6 / rate_hz)
    truth = host0 + (1.0 + drift_ppm * 1e-6) * (board - board[0]) * 1e-6
    lat = rng.uniform(0.0, latency_ms * 1e-3, n)
    lat[rng.random(n) < stall_frac] += stall_ms * 1e-3
    if not chunk:
        return board % WRAP, truth + lat, truth
    arrival = np.maximum.accumulate(truth + lat)
    ends = np.cumsum(rng.integers(1, 9, n))
    ends = ends[ends < n]
    host = np.repeat(arrival[np.r_[ends - 1, n - 1]], np.diff(np.r_[0, ends, n]))
    return board % WRAP, host, truth


def unwrap(raw: np.ndarray, unwrapper: Unwrapper | None = None) -> np.ndarray:
    u = unwrapper or Unwrapper()
    return np.array([u(int(r)) for r in raw], dtype=np.int64)


def run_online(sync: ClockSync, board: np.ndarray, host: np.ndarray) -> np.ndarray:
    """Causal predictions: to_host() of each line right after add()-ing it."""
    pred = np.empty(len(board))
    for i, (b, h) in enumerate(zip(board.tolist(), host.tolist(), strict=True)):
        sync.add(b, h)
        pred[i] = sync.to_host(b)
    return pred


@pytest.fixture(scope="module")
def stream() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    raw, host, truth = simulate(np.random.default_rng(20240601))
    return unwrap(raw), host, truth


# (1) Unwrapper ------------------------------------------------------------------------------


def test_unwrapper_uint32_wrap() -> None:
    u = Unwrapper(32)
    out = [u(r) for r in (WRAP - 3000, WRAP - 1000, 500, 2500)]
    assert out == [WRAP - 3000, WRAP - 1000, WRAP + 500, WRAP + 2500]


def test_unwrapper_uint16_wrap_twice() -> None:
    u = Unwrapper(16)
    seq = [(65530 + 3 * k) % 65536 for k in range(30000)]  # ~1.4 wraps
    out = np.array([u(s) for s in seq])
    np.testing.assert_array_equal(out, 65530 + 3 * np.arange(30000))


def test_unwrapper_small_backwards_step_is_not_a_wrap() -> None:
    u = Unwrapper(16)
    assert [u(r) for r in (1000, 1010, 1005, 1020)] == [1000, 1010, 1005, 1020]
    u = Unwrapper(16)  # glitch straddling the wrap: previous epoch, epoch kept
    assert [u(r) for r in (65530, 4, 65533, 9)] == [65530, 65540, 65533, 65545]
    u.reset()
    assert u(7) == 7


# (2) offline ------------------------------------------------------------------------------


def test_fit_clock_offline_accuracy(stream: tuple[np.ndarray, ...]) -> None:
    board, host, truth = stream
    assert board[-1] > WRAP  # the stream wrapped after 5 s
    fit = fit_clock(board, host)
    err = fit.to_host(board) - truth
    assert np.abs(err).max() < 0.2e-3
    assert abs(fit.drift_ppm - 100.0) < 2.0
    assert fit.board_ref_us == board[0]
    assert fit.n_points == 1200 and abs(fit.span_s - 60.0) < 0.1
    assert 0.0 < fit.residual_s < 1e-3


# (3) online -------------------------------------------------------------------------------


def test_clocksync_online_accuracy(stream: tuple[np.ndarray, ...]) -> None:
    board, host, truth = stream
    sync = ClockSync(window_s=30.0, bin_s=0.05, refit_interval_s=0.5)
    err = run_online(sync, board, host) - truth
    warm = (board - board[0]) >= 5_000_000
    assert np.abs(err[warm]).max() < 0.5e-3
    assert sync.n_auto_resets == 0
    assert sync.fit is not None and abs(sync.fit.drift_ppm - 100.0) < 2.0
    assert sync.fit.n_points == 601  # 30 s window of 50 ms bins (+ open bin)


def test_clocksync_before_first_fit_uses_min_delay() -> None:
    sync = ClockSync()
    with pytest.raises(RuntimeError):
        sync.to_host(0)
    sync.add(1000, 10.0)
    sync.add(2000, 10.0005)  # delay 9.9995 s: the minimum
    assert sync.fit is None
    assert math.isclose(sync.to_host(3000), 0.002 + 9.9995, abs_tol=1e-12)
    sync.reset()
    assert sync.fit is None and sync.n_auto_resets == 0


def test_clocksync_output_never_goes_back_when_the_estimate_improves() -> None:
    """A late first chunk (5 ms) then prompt lines: the minimum delay drops by 5 ms, which
    would step the mapped times back; they are slewed in instead and meet the estimate."""
    sync = ClockSync()
    board = np.arange(0, 400_000, 1000)  # 1 kHz for 0.4 s: before the first refit
    host = 100.0 + board * 1e-6 + 0.0002
    host[:8] = host[7] + 0.005  # the first 8 lines arrive together, 5 ms late
    out = run_online(sync, board, host)
    assert np.all(np.diff(out) > 0)
    assert np.diff(out).min() >= ClockSync.MIN_RATE * 1e-3 - 1e-12
    # caught up with the estimate (the prompt lines' delay) after ~2 x 5 ms of slewing
    assert out[50:] == pytest.approx(100.0 + board[50:] * 1e-6 + 0.0002, abs=1e-9)


# (4) the point of the method: OLS is biased by the mean latency ---------------------------


def test_envelope_beats_ordinary_least_squares(stream: tuple[np.ndarray, ...]) -> None:
    board, host, truth = stream
    x = (board - board[0]) * 1e-6
    ols = np.polyval(np.polyfit(x, host, 1), x) - truth
    env = fit_clock(board, host).to_host(board) - truth
    assert ols.mean() > 0.5e-3  # biased late (latency + chunk waits + queued stalls)
    assert np.sqrt(np.mean(ols**2)) > 5 * np.sqrt(np.mean(env**2))
    assert np.abs(ols).max() > 5 * np.abs(env).max()
    # latency only (no chunks, no stalls): the OLS bias is the mean latency, 1 ms
    raw, h1, t1 = simulate(np.random.default_rng(7), seconds=20, stall_frac=0, chunk=False)
    b1 = unwrap(raw)
    x1 = (b1 - b1[0]) * 1e-6
    bias = np.mean(np.polyval(np.polyfit(x1, h1, 1), x1) - t1)
    assert 0.9e-3 < bias < 1.1e-3
    assert np.abs(fit_clock(b1, h1).to_host(b1) - t1).max() < 0.1 * bias


# (5) board reboot -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("start_a", "start_b", "immediate"),
    [
        (1_000_000_000, 12_345, True),  # clock restarts lower: unwrapped time goes backwards
        (1_000_000_000, 3_000_000_000, True),  # jumps forward 1990 s: lines 'early'
        (3_000_000_000, 1_000, True),  # looks like a wrap to the Unwrapper: forward jump
        (1_000_000_000, 1_008_100_000, False),  # 0.1 s ahead after a 3 s boot: late
    ],
    ids=["backwards", "forward", "wrap", "late"],
)
def test_auto_reset_on_board_reboot(start_a: int, start_b: int, immediate: bool) -> None:
    rng = np.random.default_rng(start_b)
    raw_a, host_a, truth_a = simulate(rng, seconds=8, drift_ppm=80, start_raw=start_a, host0=100)
    raw_b, host_b, truth_b = simulate(
        rng, seconds=10, drift_ppm=-60, start_raw=start_b, host0=truth_a[-1] + 3.0
    )
    unwrapper = Unwrapper()  # deliberately not reset by the "caller"
    board = unwrap(np.r_[raw_a, raw_b], unwrapper)
    host, truth = np.r_[host_a, host_b], np.r_[truth_a, truth_b]
    sync = ClockSync()
    err = run_online(sync, board, host) - truth
    assert sync.n_auto_resets == 1
    na = len(raw_a)
    assert np.abs(err[1000:na]).max() < 0.5e-3  # before the reboot
    assert np.abs(err[na + 5000 :]).max() < 0.5e-3  # re-converged 5 s after it
    assert sync.fit is not None and abs(sync.fit.drift_ppm + 60.0) < 5.0
    if immediate:  # reset by the first line after the reboot
        assert sync.fit.board_ref_us == board[na]
    else:  # persistently late lines reset only after jump_s (1 s) of board time
        assert board[na] + 1_000_000 < sync.fit.board_ref_us < board[na] + 1_100_000


def test_long_host_stall_does_not_reset() -> None:
    rng = np.random.default_rng(3)
    raw, host, truth = simulate(rng, seconds=12, chunk=False)
    host[6000] += 1.5  # the process sleeps 1.5 s; the FIFO holds the following lines
    host = np.maximum.accumulate(host)
    board = unwrap(raw)
    sync = ClockSync()
    err = run_online(sync, board, host) - truth
    assert sync.n_auto_resets == 0
    assert np.abs(err[5000:]).max() < 0.5e-3


# (6) bad input ----------------------------------------------------------------------------


def test_value_errors() -> None:
    with pytest.raises(ValueError):
        fit_clock(np.array([1]), np.array([1.0]))
    with pytest.raises(ValueError):
        fit_clock(np.array([1, 2, 3]), np.array([1.0, np.nan, 3.0]))
    with pytest.raises(ValueError):
        fit_clock(np.array([1.0, np.inf, 3.0]), np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError):
        fit_clock(np.array([1, 2, 3]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError):
        fit_clock(np.array([5, 5, 5]), np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError):
        fit_clock(np.array([1, 2, 3]), np.array([1.0, 2.0, 3.0]), bin_s=0.0)
    with pytest.raises(ValueError):
        Unwrapper(16)(65536)
    with pytest.raises(ValueError):
        Unwrapper()(-1)
    with pytest.raises(TypeError):
        Unwrapper()(1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        ClockSync().add(0, math.nan)
    with pytest.raises(ValueError):
        ClockSync(bin_s=0.0)
