"""Map the DAQ board's microsecond clock onto the host ``time.monotonic()`` clock.

Every sentence carries the board tick ``t_us`` (uint32, wraps at 2**32, arbitrary start,
crystal error up to +-100 ppm) and is stamped by the host on receipt. With board time
``x`` (seconds since a reference tick) and receive time ``h`` the model is

.. math:: h_i = \\theta + (1 + \\delta)\\,x_i + \\ell_i, \\qquad \\ell_i \\ge 0,

where ``theta`` is the offset, ``delta`` the relative drift and ``l_i`` the receive latency
(USB/driver/GIL jitter; lines of one read chunk share a stamp, an upper bound for each).
Because every latency is non-negative, the points ``d_i = h_i - x_i`` lie *on or above*
the line ``theta + delta * x``. The lower-envelope (minimum-delay) estimator of Moon,
Skelly & Towsley, "Estimation and removal of clock skew from network delay measurements",
IEEE INFOCOM 1999, takes the line that lies below all points and minimises the sum of the
vertical distances, a two-variable linear program:

.. math:: \\min_{\\alpha,\\beta} \\sum_i (d_i - \\alpha - \\beta x_i)
          \\quad \\text{s.t.} \\quad \\alpha + \\beta x_i \\le d_i \\;\\; \\forall i,

solved here with ``scipy.optimize.linprog(method="highs")``. Late points (stalls, chunking)
only lift points above the envelope and so do not move it; a point *earlier* than
physically possible cannot occur, so no outlier rejection is needed. Only the minimum
latency is measured: a constant latency floor is unobservable and ends up in the offset.
To keep the LP small the points are first reduced to the minimum-delay point of each
``bin_s`` of board time (O(1) per point); the online estimator fits the bin minima of a
sliding window.
"""

from __future__ import annotations

import math
import operator
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

__all__ = ["ClockFit", "ClockSync", "Unwrapper", "fit_clock"]


class Unwrapper:
    """Unwrap a wrapping unsigned counter (uint32 board microseconds, uint16 sequence numbers).

    Each raw value is interpreted as the unwrapped value closest to the running maximum
    ``m``: with ``k = (raw - m) mod 2**bits``, ``k < 2**(bits-1)`` is a forward step (so a
    backwards jump of more than half the range is a wrap) and advances ``m``; otherwise it
    is a small backwards step (reordering/glitch), returned as ``m + k - 2**bits`` (raw
    relative to the current epoch, or the previous one just after a wrap) with the state
    unchanged. The first value defines epoch 0.

    Parameters
    ----------
    bits : int
        Counter width in bits (32 for board microseconds, 16 for sequence numbers).
    """

    def __init__(self, bits: int = 32) -> None:
        if operator.index(bits) < 2:
            raise ValueError(f"bits must be >= 2, got {bits}")
        self._range = 1 << bits
        self._last: int | None = None

    def __call__(self, raw: int) -> int:
        raw = operator.index(raw)
        if not 0 <= raw < self._range:
            raise ValueError(f"raw value {raw} outside [0, {self._range})")
        if self._last is None:
            self._last = raw
            return raw
        step = (raw - self._last) % self._range
        if 2 * step >= self._range:  # small backwards step: report it, keep the epoch
            return self._last + step - self._range
        self._last += step
        return self._last

    def reset(self) -> None:
        """Forget the state; the next value starts epoch 0 again."""
        self._last = None


@dataclass(frozen=True)
class ClockFit:
    """Fitted clock mapping ``host = offset_s + (1 + drift) * board_s``.

    With ``board_s = (board_us - board_ref_us) * 1e-6`` and ``drift = drift_ppm * 1e-6``.

    Attributes
    ----------
    offset_s : float
        Host time at ``board_us == board_ref_us``.
    drift_ppm : float
        ``(host rate / board rate - 1) * 1e6``.
    board_ref_us : int
        Reference board tick (first unwrapped tick), keeps the numbers small.
    residual_s : float
        Robust alignment-uncertainty figure: median height of the bin minima above the
        fitted envelope.
    n_points : int
        Number of points (bin minima) used.
    span_s : float
        Board-time span covered by those points.
    """

    offset_s: float
    drift_ppm: float
    board_ref_us: int
    residual_s: float
    n_points: int
    span_s: float

    def to_host(self, board_us: int | np.ndarray) -> float | np.ndarray:
        """Host monotonic time (s) of UNWRAPPED board tick(s) ``board_us``."""
        if isinstance(board_us, np.ndarray):
            xa = (board_us.astype(np.int64) - self.board_ref_us) * 1e-6
            return self.offset_s + xa + self.drift_ppm * 1e-6 * xa
        x = (operator.index(board_us) - self.board_ref_us) * 1e-6
        return self.offset_s + x + self.drift_ppm * 1e-6 * x


def _envelope(x_us: np.ndarray, d_s: np.ndarray, ref_us: int) -> ClockFit:
    """Solve the Moon et al. (1999) LP for points ``(x_us, d_s)``, ``d = host - board_s``.

    The LP is posed on centred, scaled data (``u = x - mean(x)`` in s, ``v = d - min(d)`` in
    ms) so that both unknowns are O(1) for HiGHS. For ``alpha + beta * u <= v`` the objective
    ``sum(v - alpha - beta * u)`` equals ``N * (mean(v) - alpha) - beta * sum(u)``.
    """
    x = x_us.astype(np.float64) * 1e-6
    xc, dc = float(x.mean()), float(d_s.min())
    u, v = x - xc, (d_s - dc) * 1e3
    a_ub = np.column_stack([np.ones_like(u), u])
    res = linprog(
        c=[-float(len(u)), -float(u.sum())],
        A_ub=a_ub,
        b_ub=v,
        bounds=[(None, None), (None, None)],
        method="highs",
    )
    if res.status != 0:
        raise RuntimeError(f"lower-envelope LP failed: {res.message}")
    alpha, beta = (float(p) for p in res.x)  # ms, ms/s
    height = v - (alpha + beta * u)
    return ClockFit(
        offset_s=dc + 1e-3 * (alpha - beta * xc),
        drift_ppm=beta * 1e3,
        board_ref_us=int(ref_us),
        residual_s=float(np.median(height)) * 1e-3,
        n_points=len(u),
        span_s=float(x.max() - x.min()),
    )


def fit_clock(board_us: np.ndarray, host_s: np.ndarray, bin_s: float = 0.05) -> ClockFit:
    """Offline lower-envelope fit on recorded data.

    Parameters
    ----------
    board_us : numpy.ndarray
        Unwrapped board ticks (integers, any order); ``board_us[0]`` becomes the reference.
    host_s : numpy.ndarray
        Host receive times (s), same shape.
    bin_s : float
        Bin width of board time; each bin keeps its minimum-delay point (if that leaves
        fewer than two points, the raw points are used).

    Returns
    -------
    ClockFit
        One straight line over the whole recording (constant drift is assumed; for long
        recordings with temperature-dependent drift use :class:`ClockSync`).

    Raises
    ------
    ValueError
        Fewer than 2 points, non-finite input, shape mismatch, no board-time spread or
        ``bin_s <= 0``.
    """
    b = np.asarray(board_us)
    h = np.asarray(host_s, dtype=np.float64)
    if b.ndim != 1 or b.shape != h.shape:
        raise ValueError(f"board_us and host_s must be 1-D of equal length: {b.shape}, {h.shape}")
    if len(b) < 2:
        raise ValueError(f"need at least 2 points, got {len(b)}")
    if not (np.isfinite(h).all() and np.isfinite(b.astype(np.float64)).all()):
        raise ValueError("non-finite values in board_us or host_s")
    if not bin_s > 0:
        raise ValueError(f"bin_s must be > 0, got {bin_s}")
    bins = np.rint(b).astype(np.int64) if b.dtype.kind == "f" else b.astype(np.int64)
    ref = int(bins[0])
    x_us = bins - ref
    if x_us.min() == x_us.max():
        raise ValueError("board_us has no spread; cannot estimate drift")
    d = h - x_us * 1e-6
    idx = x_us // max(1, round(bin_s * 1e6))
    order = np.lexsort((d, idx))  # by bin, then by delay: first of each bin is its minimum
    first = np.r_[True, idx[order][1:] != idx[order][:-1]]
    keep = order[first] if first.sum() >= 2 else np.arange(len(d))
    return _envelope(x_us[keep], d[keep], ref)


class ClockSync:
    """Online estimator: add() every received sentence, to_host() for each.

    Refits every ``refit_interval_s`` of board time.

    ``add`` keeps the minimum-delay point per ``bin_s`` of board time (O(1)); every
    ``refit_interval_s`` of board time the lower envelope (Moon et al. 1999) is refitted on
    the bin minima of the last ``window_s``. Before the first fit, ``to_host`` uses drift 0
    and the minimum delay seen so far as offset.

    Reboot detection: the board may restart its clock at any value. ``add`` resets the
    estimator automatically (counted in :attr:`n_auto_resets`) when

    * the board time goes backwards after unwrapping by more than ``jump_s`` (sentences
      of different types may be stamped slightly out of order: a tach edge is stamped at
      the mark pass, before the load-cell sample sent just ahead of it), or
    * the receive time is earlier than the prediction by more than ``jump_s`` (physically
      impossible for the same clock: the board jumped forward), or
    * it is later than the prediction by more than ``jump_s`` for more than ``jump_s`` of
      board time in a row (a host stall makes only the lines queued during the stall late,
      so stalls up to ``2 * jump_s`` do not reset).

    The point that triggered the reset starts the new estimate. Callers that learn of a
    reconnect or reboot otherwise should call :meth:`reset` (and reset their
    :class:`Unwrapper`).

    Parameters
    ----------
    window_s, bin_s, refit_interval_s : float
        Sliding-window length, bin width and refit period, in seconds of board time.
    jump_s : float
        Inconsistency threshold for the reboot detection (s).
    """

    #: The slowest rate (host s per board s) at which :meth:`to_host` advances while it
    #: slews a backward correction in.
    MIN_RATE = 0.5

    def __init__(
        self,
        window_s: float = 30.0,
        bin_s: float = 0.05,
        refit_interval_s: float = 0.5,
        *,
        jump_s: float = 1.0,
    ) -> None:
        if not (window_s > 0 and bin_s > 0 and refit_interval_s > 0 and jump_s > 0):
            raise ValueError("window_s, bin_s, refit_interval_s and jump_s must be > 0")
        if bin_s >= window_s:
            raise ValueError("bin_s must be smaller than window_s")
        self._window_us = round(window_s * 1e6)
        self._bin_us = max(1, round(bin_s * 1e6))
        self._refit_us = round(refit_interval_s * 1e6)
        self._jump_s = float(jump_s)
        self._jump_us = round(jump_s * 1e6)
        self.n_auto_resets = 0
        self.reset()

    def reset(self) -> None:
        """Forget all state (after a reconnect / board reboot); ``n_auto_resets`` is kept."""
        self._ref_us: int | None = None
        self._last_us = 0
        self._last_fit_us = 0
        self._min_d = math.inf
        self._late_since_us: int | None = None
        self._bins: deque[tuple[int, float]] = deque()  # closed bins: (x_us, delay)
        self._bin_idx: int | None = None
        self._bin: tuple[int, float] = (0, math.inf)  # open bin
        self._fit: ClockFit | None = None
        self._out: tuple[int, float] | None = None  # last (board_us, host_s) output

    @property
    def fit(self) -> ClockFit | None:
        """Latest fit, or ``None`` before the first refit."""
        return self._fit

    def _predict(self, board_us: int) -> float:
        if self._fit is not None:
            return float(self._fit.to_host(board_us))
        if self._ref_us is None:
            raise RuntimeError("ClockSync.to_host() called before any add()")
        return (operator.index(board_us) - self._ref_us) * 1e-6 + self._min_d

    def to_host(self, board_us: int) -> float:
        """Host monotonic time (s) of UNWRAPPED board tick ``board_us``.

        Successive calls never go back in time: when a better estimate (a lower minimum
        delay, a refit) would map a later tick before an earlier output, the output is
        slewed instead of stepped, advancing at :attr:`MIN_RATE` of board time until it
        meets the estimate again (the way ``adjtime`` slews a clock rather than stepping
        it). A tick earlier than the last output's is mapped no later than that output.
        """
        h = self._predict(board_us)
        last = self._out
        if last is not None:
            last_us, last_h = last
            if board_us <= last_us:
                return min(h, last_h)
            h = max(h, last_h + self.MIN_RATE * (board_us - last_us) * 1e-6)
        self._out = (operator.index(board_us), h)
        return h

    def _rebooted(self, board_us: int, host_s: float) -> bool:
        if board_us < self._last_us - self._jump_us:
            return True
        late = host_s - self._predict(board_us)
        if late < -self._jump_s:
            return True
        if late <= self._jump_s:
            self._late_since_us = None
            return False
        if self._late_since_us is None:
            self._late_since_us = board_us
        return board_us - self._late_since_us > self._jump_us

    def add(self, board_us: int, host_s: float) -> None:
        """Add one sentence: UNWRAPPED board tick and host receive time (s)."""
        board_us, host_s = operator.index(board_us), float(host_s)
        if not math.isfinite(host_s):
            raise ValueError(f"host_s must be finite, got {host_s}")
        if self._ref_us is not None and self._rebooted(board_us, host_s):
            self.n_auto_resets += 1
            self.reset()
        if self._ref_us is None:
            self._ref_us = self._last_fit_us = board_us
        self._last_us = max(self._last_us, board_us)
        x_us = board_us - self._ref_us
        d = host_s - x_us * 1e-6
        self._min_d = min(self._min_d, d)
        idx = x_us // self._bin_us
        if self._bin_idx is not None and idx < self._bin_idx:
            return  # a sentence stamped a little earlier than the last (e.g. a tach edge)
        if idx != self._bin_idx:
            if self._bin_idx is not None:
                self._bins.append(self._bin)
                while self._bins and self._bins[0][0] < x_us - self._window_us:
                    self._bins.popleft()
            self._bin_idx, self._bin = idx, (x_us, d)
        elif d < self._bin[1]:
            self._bin = (x_us, d)
        if board_us - self._last_fit_us >= self._refit_us and self._bins:
            self._last_fit_us = board_us
            pts = [*self._bins, self._bin]
            x = np.fromiter((p[0] for p in pts), dtype=np.int64, count=len(pts))
            dd = np.fromiter((p[1] for p in pts), dtype=np.float64, count=len(pts))
            self._fit = _envelope(x, dd, self._ref_us)
