"""The results of the full-turn wind reference (:mod:`estimation.wind.turns`) and a wind
estimate compared with it.

:class:`Turn` / :class:`TurnReference` hold the turns (accepted, and rejected with their
reasons). :func:`compare` averages a wind estimate over each accepted turn ``[t_start,
t_end]``, ``w_est = mean_i w_i``, with the covariance

    C_est = mean_i C_i                   (the mean of the per-sample covariances)

the covariance of the mean if the estimate's errors were fully correlated over the window
(the conservative end: a filter's errors are correlated over seconds, a turn lasts 10-60 s;
independent errors would give ``mean_i C_i / n``). With ``d = w_est - w_ref``::

    D^2 = d^T (C_ref + C_est)^-1 d,      pass  <=>  D^2 <= chi2.ppf(confidence, 2)

(``D^2`` the squared Mahalanobis distance, chi-square with 2 degrees of freedom when both
covariances are right and the errors independent: the reference uses neither the pitot's
gain nor the attitude). Overall: the turns compared, how many pass, the RMS and the median of
``|d|``, and a one-line verdict.

:func:`onboard_paparazzi_wind` reads the onboard estimate of a Paparazzi export
(``WIND_INFO_RET``), which the FlightLog reader leaves out (``attrs["unused"]``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.stats import chi2, circmean, circstd

from estimation.logs.errors import log_error
from models.types import Array

REASONS = ("few_fixes", "duration", "course_gap", "airspeed_cv", "fit_rms", "fit_failed")
"""Why a turn is left out (see :mod:`estimation.wind.turns`)."""
FRAME_COLUMNS = ("t_start_s", "t_end_s", "duration_s", "n_fixes", "direction", "wind_n",
                 "wind_e", "wind_n_std", "wind_e_std", "cov_ne", "radius_m_s",
                 "radius_std_m_s", "fit_rms_m_s", "sigma_ratio", "airspeed_shift_n",
                 "airspeed_shift_e", "airspeed_cv", "course_gap_rad", "bank_mean_rad",
                 "pitot_scale", "pitot_scale_std", "heading_offset_rad",
                 "heading_offset_std_rad")
"""The columns of :meth:`TurnReference.to_frame` (then ``reasons``)."""
ONBOARD_FIELDS = ("WIND_INFO_RET:north", "WIND_INFO_RET:east", "WIND_INFO_RET:up")
"""The Paparazzi export's onboard wind (m/s, N, E and up)."""


def wrap_pi(a: ArrayLike) -> Array:
    """Angles wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(a, dtype=float)))


def circular_mean(a: ArrayLike) -> float:
    """Circular mean (scipy.stats.circmean), wrapped to (-pi, pi]."""
    return float(wrap_pi(circmean(np.asarray(a, dtype=float), high=np.pi, low=-np.pi)))


@dataclass(frozen=True)
class Turn:
    """One full turn: its window, circle fit and screening (``reasons`` empty = accepted).

    Attributes
    ----------
    t_start_s, t_end_s : first and last GPS fix (log time), s.
    n_fixes : GPS fixes in the window.
    direction : +1 course increasing (right turn, clockwise seen from above), -1 left.
    wind_n, wind_e : the circle's centre, m/s (NaN if not fitted).
    wind_cov : (2, 2) its covariance (:mod:`estimation.wind.turns`, step 3), (m/s)^2.
    radius_m_s, radius_std_m_s : the radius (horizontal true airspeed) and its sigma.
    fit_rms_m_s : RMS of the radial residuals.
    sigma_ratio : standard error used / white one, mean over N and E (>= 1).
    airspeed_shift_n, airspeed_shift_e : the centre shift the pitot's variation predicts.
    airspeed_cv : pitot standard deviation / mean over the window's rows.
    course_gap_rad : widest gap between the sorted air courses.
    bank_mean_rad : mean roll (NaN without a roll column).
    pitot_scale, pitot_scale_std : true / pitot airspeed and its within-turn sigma.
    heading_offset_rad, heading_offset_std_rad : circmean(yaw - air course), its sigma.
    reasons : why the turn is left out (names of :data:`REASONS`).
    """

    t_start_s: float
    t_end_s: float
    n_fixes: int
    direction: int
    wind_n: float = np.nan
    wind_e: float = np.nan
    wind_cov: Array = field(default_factory=lambda: np.full((2, 2), np.nan))
    radius_m_s: float = np.nan
    radius_std_m_s: float = np.nan
    fit_rms_m_s: float = np.nan
    sigma_ratio: float = np.nan
    airspeed_shift_n: float = np.nan
    airspeed_shift_e: float = np.nan
    airspeed_cv: float = np.nan
    course_gap_rad: float = np.nan
    bank_mean_rad: float = np.nan
    pitot_scale: float = np.nan
    pitot_scale_std: float = np.nan
    heading_offset_rad: float = np.nan
    heading_offset_std_rad: float = np.nan
    reasons: tuple[str, ...] = ()

    @property
    def duration_s(self) -> float:
        return self.t_end_s - self.t_start_s

    def row(self) -> dict[str, Any]:
        """The turn as a :data:`FRAME_COLUMNS` row plus ``reasons`` (comma-separated)."""
        d = asdict(self)
        cov = d.pop("wind_cov")
        d.update(duration_s=self.duration_s, wind_n_std=np.sqrt(cov[0, 0]),
                 wind_e_std=np.sqrt(cov[1, 1]), cov_ne=cov[0, 1],
                 reasons=",".join(self.reasons))
        return {k: d[k] for k in (*FRAME_COLUMNS, "reasons")}


@dataclass(frozen=True)
class TurnReference:
    """The accepted and the rejected full turns of a log
    (:func:`estimation.wind.turns.turn_reference`).

    Attributes
    ----------
    turns : the accepted turns, in time order.
    rejected : the turns left out, each with its reasons.
    settings : the keyword arguments of ``turn_reference`` used.
    """

    turns: tuple[Turn, ...]
    rejected: tuple[Turn, ...]
    settings: dict[str, Any]

    @property
    def n_found(self) -> int:
        return len(self.turns) + len(self.rejected)

    @property
    def n_accepted(self) -> int:
        return len(self.turns)

    @property
    def n_rejected(self) -> int:
        return len(self.rejected)

    @property
    def rejection_counts(self) -> dict[str, int]:
        """Rejected turns per reason (a turn with two reasons counts under both)."""
        counts = {r: sum(r in t.reasons for t in self.rejected) for r in REASONS}
        return {r: n for r, n in counts.items() if n}

    @property
    def wind(self) -> Array:
        """(n, 2) reference winds (N, E) of the accepted turns, m/s."""
        return np.array([[t.wind_n, t.wind_e] for t in self.turns]).reshape(-1, 2)

    @property
    def wind_cov(self) -> Array:
        """(n, 2, 2) their covariances, (m/s)^2."""
        return np.array([t.wind_cov for t in self.turns]).reshape(-1, 2, 2)

    def heading_offset(self) -> tuple[float, float]:
        """``(offset, sigma)``, rad, over the accepted turns: the mean of the right-turn and
        the left-turn circular means when both exist (cancels the bank and latency terms),
        else the one direction's; sigma from the spread over the turns (circstd /
        sqrt(n) per direction); NaN sigma with a single turn."""
        means, var = [], []
        for d in (1, -1):
            a = np.array([t.heading_offset_rad for t in self.turns if t.direction == d])
            a = a[np.isfinite(a)]
            if a.size:
                means.append(circular_mean(a))
                var.append(circstd(a, high=np.pi, low=-np.pi) ** 2 / a.size
                           if a.size > 1 else np.nan)
        if not means:
            return float("nan"), float("nan")
        return circular_mean(np.asarray(means)), float(np.sqrt(np.sum(var)) / len(means))

    @property
    def heading_offset_rad(self) -> float:
        """The balanced heading offset of :meth:`heading_offset`, rad."""
        return self.heading_offset()[0]

    def to_frame(self, rejected: bool = False) -> pd.DataFrame:
        """The accepted turns (``rejected=True``: the rejected ones), columns
        :data:`FRAME_COLUMNS` and ``reasons``."""
        rows = [t.row() for t in (self.rejected if rejected else self.turns)]
        return pd.DataFrame(rows, columns=[*FRAME_COLUMNS, "reasons"])

    def summary(self) -> dict[str, Any]:
        """Counts, median reference wind, the pitot scale (mean and standard error over the
        turns) and the heading offset with its sigma (NaN/None where there is no turn). The
        spreads take the turns as independent; circles flown in the same drifting air share
        part of their gust error, so they can be optimistic."""
        w = self.wind
        k = np.array([t.pitot_scale for t in self.turns])
        k = k[np.isfinite(k)]
        off, off_std = self.heading_offset()
        return {"n_found": self.n_found, "n_accepted": self.n_accepted,
                "n_rejected": self.n_rejected, "rejected": self.rejection_counts,
                "median_wind_n_m_s": float(np.median(w[:, 0])) if len(w) else None,
                "median_wind_e_m_s": float(np.median(w[:, 1])) if len(w) else None,
                "pitot_scale": float(np.mean(k)) if k.size else None,
                "pitot_scale_sem": float(np.std(k, ddof=1) / np.sqrt(k.size))
                if k.size > 1 else None,
                "heading_offset_rad": off, "heading_offset_std_rad": off_std}


@dataclass(frozen=True)
class TurnComparison:
    """A wind estimate against the accepted turns of a :class:`TurnReference`.

    Per-turn arrays (one row per accepted turn, in time order; NaN / not passed where the
    estimate has no finite sample in the window):

    Attributes
    ----------
    t_start_s, t_end_s : (n,) the turns' windows.
    n_samples : (n,) estimate samples averaged.
    reference, reference_cov : (n, 2), (n, 2, 2) the turns' centres (N, E) and covariances.
    estimate, estimate_cov : (n, 2), (n, 2, 2) the window means and mean covariances.
    difference : (n, 2) estimate - reference, m/s.
    mahalanobis2 : (n,) ``d^T (C_ref + C_est)^-1 d``.
    passed : (n,) ``mahalanobis2 <= threshold``.
    confidence, threshold : the ellipse's probability and ``chi2.ppf(confidence, 2)``.
    """

    t_start_s: Array
    t_end_s: Array
    n_samples: NDArray[np.int64]
    reference: Array
    reference_cov: Array
    estimate: Array
    estimate_cov: Array
    difference: Array
    mahalanobis2: Array
    passed: NDArray[np.bool_]
    confidence: float
    threshold: float

    @property
    def compared(self) -> NDArray[np.bool_]:
        """(n,) turns with an estimate."""
        return self.n_samples > 0

    @property
    def n_turns(self) -> int:
        """Turns compared (with an estimate in their window)."""
        return int(np.sum(self.compared))

    @property
    def n_passed(self) -> int:
        return int(np.sum(self.passed))

    @property
    def distance_m_s(self) -> Array:
        """(n,) ``|difference|``, m/s."""
        return np.hypot(self.difference[:, 0], self.difference[:, 1])

    @property
    def rms_difference_m_s(self) -> float:
        d = self.distance_m_s[self.compared]
        return float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")

    @property
    def median_difference_m_s(self) -> float:
        d = self.distance_m_s[self.compared]
        return float(np.median(d)) if d.size else float("nan")

    @property
    def verdict(self) -> str:
        """One line: passes, the ellipse, RMS and median difference."""
        missing = len(self.passed) - self.n_turns
        if self.n_turns == 0:
            return f"no turn to compare ({len(self.passed)} accepted turns, none estimated)"
        line = (f"wind agrees with the turn reference on {self.n_passed} of {self.n_turns} "
                f"turns ({100 * self.confidence:g} % ellipse); RMS difference "
                f"{self.rms_difference_m_s:.2f} m/s, median {self.median_difference_m_s:.2f} m/s")
        return line + (f"; no estimate in {missing} turn(s)" if missing else "")

    def to_frame(self) -> pd.DataFrame:
        """One row per turn: window, reference, estimate, sigmas, difference, D^2, pass."""
        return pd.DataFrame({
            "t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "n_samples": self.n_samples,
            "ref_n": self.reference[:, 0], "ref_e": self.reference[:, 1],
            "est_n": self.estimate[:, 0], "est_e": self.estimate[:, 1],
            "est_n_std": np.sqrt(self.estimate_cov[:, 0, 0]),
            "est_e_std": np.sqrt(self.estimate_cov[:, 1, 1]),
            "diff_n": self.difference[:, 0], "diff_e": self.difference[:, 1],
            "diff_m_s": self.distance_m_s, "mahalanobis2": self.mahalanobis2,
            "passed": self.passed})


def _inputs(t: ArrayLike, wind: ArrayLike,
            wind_cov: ArrayLike | None) -> tuple[Array, Array, Array]:
    """``t`` (N,), the horizontal wind (N, 2) and covariance (N, 2, 2), shapes checked."""
    tv = np.asarray(t, dtype=float)
    w = np.asarray(wind, dtype=float)
    if tv.ndim != 1 or w.ndim != 2 or w.shape[0] != tv.size or w.shape[1] not in (2, 3):
        raise ValueError(f"wind: expected shape (N, 2) or (N, 3) with N = len(t) = "
                         f"{tv.size}, got {w.shape}")
    if wind_cov is None:
        return tv, w[:, :2], np.zeros((tv.size, 2, 2))
    c = np.asarray(wind_cov, dtype=float)
    if c.ndim != 3 or c.shape[0] != tv.size or c.shape[1:] not in ((2, 2), (3, 3)):
        raise ValueError(f"wind_cov: expected shape (N, 2, 2) or (N, 3, 3) with N = "
                         f"{tv.size}, got {c.shape}")
    return tv, w[:, :2], c[:, :2, :2]


def compare(reference: TurnReference, t: ArrayLike, wind: ArrayLike,
            wind_cov: ArrayLike | None = None, *, confidence: float = 0.95) -> TurnComparison:
    """Average a wind estimate over each accepted turn and test it against the reference.

    Parameters
    ----------
    reference : the turns (:func:`estimation.wind.turns.turn_reference`).
    t : (N,) sample times, s, on the log's time base.
    wind : (N, 3) NED (or (N, 2) N, E) estimated wind, m/s; NaN where not estimated.
    wind_cov : (N, 3, 3) (or (N, 2, 2)) its covariance; None: taken as zero (an estimate
        without a covariance, e.g. an onboard one; ``D^2`` then uses the reference's alone).
    confidence : probability of the pass ellipse.

    Returns
    -------
    TurnComparison
        See the module docstring for the averaging and the test.

    Raises
    ------
    ValueError
        On shapes that do not match ``t`` (naming the argument) or a confidence outside
        (0, 1).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: must be within (0, 1), got {confidence!r}")
    tv, w, c = _inputs(t, wind, wind_cov)
    ok = np.all(np.isfinite(w), axis=1) & np.all(np.isfinite(c), axis=(1, 2))
    n = reference.n_accepted
    est, est_cov = np.full((n, 2), np.nan), np.full((n, 2, 2), np.nan)
    count = np.zeros(n, dtype=np.int64)
    for k, turn in enumerate(reference.turns):
        m = ok & (tv >= turn.t_start_s) & (tv <= turn.t_end_s)
        count[k] = int(m.sum())
        if count[k]:
            est[k], est_cov[k] = w[m].mean(axis=0), c[m].mean(axis=0)
    ref, ref_cov = reference.wind, reference.wind_cov
    d = est - ref
    m2 = np.full(n, np.nan)
    for j in np.flatnonzero(count):
        m2[j] = float(d[j] @ np.linalg.solve(ref_cov[j] + est_cov[j], d[j]))
    threshold = float(chi2.ppf(confidence, 2))
    return TurnComparison(
        t_start_s=np.array([x.t_start_s for x in reference.turns], dtype=float),
        t_end_s=np.array([x.t_end_s for x in reference.turns], dtype=float),
        n_samples=count, reference=ref, reference_cov=ref_cov, estimate=est,
        estimate_cov=est_cov, difference=d, mahalanobis2=m2,
        passed=np.where(count > 0, m2 <= threshold, False), confidence=confidence,
        threshold=threshold)


def onboard_paparazzi_wind(path: str | Path) -> tuple[Array, Array]:
    """The onboard wind estimate of a Paparazzi export (``WIND_INFO_RET:north/east/up``).

    Parameters
    ----------
    path : the tab-separated export (``Time`` in s, the FlightLog's time base).

    Returns
    -------
    ``(t, wind)``: (N,) times, s, and (N, 3) NED wind, m/s (down = -up; NaN where the
    export has no value). The export repeats the last message on every row
    (sample-and-hold), which a window mean weights by time.

    Raises
    ------
    LogError
        If the file cannot be read or lacks ``Time``, ``WIND_INFO_RET:north`` or ``:east``.
    """
    p = Path(path)
    try:
        head = pd.read_csv(p, sep="\t", nrows=0).columns.str.strip()
    except (OSError, ValueError) as exc:
        raise log_error(p, f"cannot be read as a Paparazzi export: {exc}") from None
    for name in ("Time", *ONBOARD_FIELDS[:2]):
        if name not in head:
            raise log_error(p, f"no column {name} (the onboard wind estimate)")
    cols = ["Time", *(f for f in ONBOARD_FIELDS if f in head)]
    raw = pd.read_csv(p, sep="\t", usecols=lambda c: c.strip() in cols)
    raw.columns = raw.columns.str.strip()
    raw = raw.apply(pd.to_numeric, errors="coerce")
    up = raw[ONBOARD_FIELDS[2]] if ONBOARD_FIELDS[2] in raw else np.nan
    wind = np.column_stack([raw[ONBOARD_FIELDS[0]], raw[ONBOARD_FIELDS[1]],
                            -np.broadcast_to(up, len(raw))])
    return raw["Time"].to_numpy(dtype=float), wind.astype(float)
