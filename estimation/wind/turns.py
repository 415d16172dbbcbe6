"""An airspeed-free wind reference from full turns: the GPS velocity circle of each 360.

In a turn flown at a constant true airspeed in a constant wind, the horizontal GPS ground
velocity is the wind plus the horizontal air velocity::

    v_g(t) = W + V_h [cos chi_a(t), sin chi_a(t)]          (N, E; chi_a the air course)

so over a full turn the points ``v_g`` lie on a circle whose centre is the horizontal wind
``W`` and whose radius is the horizontal true airspeed ``V_h``. The centre uses neither the
pitot nor the attitude: a reference for a wind filter, independent of its airspeed gain
(:func:`estimation.wind.turn_result.compare`).

1. Turns. The ground course ``chi_g = atan2(v_e, v_n)`` of the airborne GPS fixes (pitot
   above ``min_airspeed_m_s``; cut where fixes are over ``max_fix_gap_s`` apart) is unwrapped
   and split into one-way runs (ended where the course turns back by more than
   ``max_reversal_rad`` from its extreme), each cut into consecutive, non-overlapping windows
   from fix ``i`` to the first fix ``j`` with ``|chi_g[j] - chi_g[i]| >= 2 pi``.
2. Fit. The geometric least-squares circle, ``min sum r_i^2``, ``r_i = |v_i - c| - R``
   (scipy.optimize.least_squares, Levenberg-Marquardt), from the algebraic fit of [Kasa]_
   (linear least squares of ``|v|^2 = 2 c.v + (R^2 - |c|^2)``). Paparazzi's ground station
   estimates the wind from ground-speed vectors by the same cost,
   ``sum (|GS_i - W| - mean)^2`` (Nelder-Mead, no uncertainty) [PPRZ-WIND]_.
3. Covariance of ``(c_n, c_e, R)``: the Morelli-Klein residual-spectrum sandwich [KM]_
   (:func:`~estimation.regression.colored_residuals.equation_error_covariance`) with the
   fit's Jacobian ``J_i = dr_i/d(c, R)`` as regressors. Not of ``r`` alone: the centre's main
   error is the first harmonic of the airspeed around the circle, ``dc = -[(J^T J)^-1 J^T
   dV]_c``, which the fit absorbs, so ``r`` (orthogonal to ``J``) cannot show it. The
   residuals get back that part of the measured excursion, ``e = r + J (J^T J)^-1 J^T dV``,
   ``dV_i = k p_i cos gamma_i - mean`` (the pitot times the turn's own scale ``k``: its
   shape, not its gain); the result is floored at the white bound ``mean(r^2) (J^T J)^-1``
   (a lag sum below it is the sampling noise of a short series). In simulated light
   turbulence this took the normalised centre errors' RMS from 5.1 (``r`` alone) to 1.1.
   ``airspeed_shift_n/e`` is that ``dc``: ``wind - airspeed_shift`` is, to first order, the
   circle whose radius follows the pitot's shape (gain-free, but no longer pitot-free).
4. Pitot scale (true / pitot) ``k = R / mean(p_i cos gamma_i)``, ``p_i`` the pitot averaged
   over the fix interval, ``cos gamma_i = R / sqrt(R^2 + v_d,i^2)`` with the GPS vertical
   speed for the air-relative one (an updraft ``w`` moves ``k`` by ``(v_d^2 - (v_d -
   w)^2) / 2R^2``: 0.4 % in a 2 m/s thermal at 12 m/s). ``sigma_k / k = hypot(sigma_R / R,
   sigma_p / p)``, ``sigma_p`` the mean pitot's standard error with its effective sample size
   [BH]_.
5. Heading offset ``= circmean(psi_i - chi_a,i)`` in (-pi, pi], ``chi_a,i = atan2(v_e,i -
   c_e, v_n,i - c_n)``, ``psi`` the AHRS yaw: positive when the AHRS heading is clockwise of
   the air course. It holds the AHRS heading error, the mean sideslip and, banked, the angle
   of attack seen from above (zero sideslip puts the air velocity in the body x-z plane:
   ``psi - chi_a ~= alpha sin phi``, +2.4 deg at alpha 4.8 deg and 30 deg right bank, minus
   that turning left). Yaw and pitot are taken at ``t_fix - gps_latency_s`` (else ``turn
   rate x latency`` adds in, with the turn's sign too); :meth:`TurnReference.heading_offset`
   averages the right-turn and left-turn means, which cancels both. Sigma ``rms(dev) /
   sqrt(N_eff)``.

The per-turn sigmas of ``k`` and of the heading offset are the within-turn noise. Neither
holds the along-track (for ``R``) or cross-track (for ``chi_a``) gust averaged over the
circle, which no constant-wind fit can tell from airspeed or heading: -2.3 to +4.0 % and -1.8
to +1.3 deg over 28 turns in simulated light turbulence, partly shared by the circles of one
flight (flown in the same drifting air). :meth:`TurnReference.summary` gives their spread.

Screening (keywords of :func:`turn_reference`; a turn is left out with every reason that
applies): ``few_fixes`` (< ``min_fixes`` = 10: three parameters and a residual spectrum),
``duration`` (outside ``duration_range_s`` = (4, 120) s: a 360 at 60 deg bank and 12 m/s
takes 4.4 s, faster is course noise; over two minutes the wind is not one constant),
``course_gap`` (a gap between air courses over ``max_course_gap_rad`` = 45 deg: an arc does
not pin a circle), ``airspeed_cv`` (pitot std / mean over the window above
``max_airspeed_cv`` = 0.08, +-1 m/s at 12.5 m/s: no constant radius; simulated: 0.012 calm,
0.02-0.04 in light turbulence; the ENAC flight's turns 0.07-0.19), ``fit_rms`` (above
``max_fit_rms_m_s`` = 1.0 m/s, about the along-wind gust sigma of MIL-F-8785C light
turbulence at 150 m, 0.96 m/s; simulated light turbulence: 0.08-0.3) and ``fit_failed``.

References
----------
.. [Kasa] I. Kasa, "A circle fitting procedure and its error analysis", IEEE Transactions on
   Instrumentation and Measurement IM-25(1), 1976, pp. 8-14.
.. [PPRZ-WIND] N. Barnier, P. Brisset, A. Drouin (ENAC), "Wind estimation by analysing
   aircrafts trajectories", Paparazzi UAV ``sw/ground_segment/tmtc/wind.ml`` (2004),
   https://github.com/paparazzi/paparazzi (read at commit 20a0430b35e8).
.. [KM] V. Klein and E. A. Morelli, *Aircraft System Identification: Theory and Practice*,
   AIAA, 2006 (see :mod:`estimation.regression.colored_residuals`).
.. [BH] G. V. Bayley and J. M. Hammersley, "The effective number of independent observations
   in an autocorrelated time series", Suppl. J. R. Stat. Soc. 8(2), 1946, pp. 184-197.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import least_squares

from estimation.logs import require
from estimation.regression.colored_residuals import (
    effective_sample_size,
    equation_error_covariance,
)
from estimation.wind.turn_result import (
    FRAME_COLUMNS,
    REASONS,
    Turn,
    TurnReference,
    circular_mean,
    wrap_pi,
)
from models.types import Array

FULL_TURN_RAD = 2.0 * np.pi

__all__ = ["FRAME_COLUMNS", "REASONS", "Turn", "TurnReference", "centre_covariance",
           "find_turns", "fit_circle", "turn_reference"]


def _one_way_runs(chi: Array, max_reversal_rad: float) -> list[tuple[int, int, int]]:
    """``(start, end, direction)`` index runs of an unwrapped course that never turn back by
    more than ``max_reversal_rad`` from their extreme (step 1 of the module docstring)."""
    runs: list[tuple[int, int, int]] = []
    hi = lo = start = ext = 0
    direction = 0
    for k in range(1, chi.size):
        if direction == 0:  # not turning yet: wait for the course to move by the tolerance
            hi = k if chi[k] > chi[hi] else hi
            lo = k if chi[k] < chi[lo] else lo
            if chi[hi] - chi[lo] > max_reversal_rad:
                direction = 1 if hi > lo else -1
                start, ext = (lo, hi) if direction > 0 else (hi, lo)
        elif direction * (chi[k] - chi[ext]) >= 0.0:
            ext = k
        elif direction * (chi[ext] - chi[k]) > max_reversal_rad:
            runs.append((start, ext, direction))
            start, ext, direction = ext, k, -direction
    if direction != 0:
        runs.append((start, ext, direction))
    return runs


def find_turns(t_s: ArrayLike, chi_rad: ArrayLike, *, max_reversal_rad: float = np.pi / 6,
               max_fix_gap_s: float = 1.0) -> list[tuple[int, int, int]]:
    """Full-turn windows of a ground-course series (step 1 of the module docstring).

    Parameters
    ----------
    t_s : (N,) fix times, s, increasing.
    chi_rad : (N,) ground course, rad (wrapped or not).
    max_reversal_rad : the course may turn back this much inside a turn (corrections on a
        straight leg); more ends the turn. Default 30 deg.
    max_fix_gap_s : a longer interval between fixes cuts the series (the course cannot be
        unwrapped across it). Default 1 s (30 deg of a 30 deg/s turn).

    Returns
    -------
    list of ``(first, last, direction)``: fix indices (inclusive), +1 (right) / -1 (left).
    """
    t = np.asarray(t_s, dtype=float)
    chi = np.asarray(chi_rad, dtype=float)
    out: list[tuple[int, int, int]] = []
    for seg in np.split(np.arange(t.size), np.flatnonzero(np.diff(t) > max_fix_gap_s) + 1):
        if seg.size < 2:
            continue
        c = np.unwrap(chi[seg])
        for a, b, d in _one_way_runs(c, max_reversal_rad):
            i = a
            while i < b:
                ahead = np.flatnonzero(d * (c[i:b + 1] - c[i]) >= FULL_TURN_RAD)
                if ahead.size == 0:
                    break
                j = i + int(ahead[0])
                out.append((int(seg[i]), int(seg[j]), d))
                i = j + 1
    return out


def fit_circle(v: ArrayLike) -> tuple[Array, Array, Array]:
    """Geometric least-squares circle through 2-D points, from the Kasa start (step 2).

    Parameters
    ----------
    v : (N, 2) points (ground velocities N, E, m/s), N >= 3.

    Returns
    -------
    ``(x, residuals, jacobian)``: ``x = (c_n, c_e, R)``, ``r_i = |v_i - c| - R`` (N,),
    ``dr_i/dx`` (N, 3).

    Raises
    ------
    ValueError
        If the fit does not converge to finite values.
    """
    p = np.asarray(v, dtype=float)
    a = np.column_stack([2.0 * p, np.ones(len(p))])
    sol = np.linalg.lstsq(a, np.sum(p ** 2, axis=1), rcond=None)[0]
    x0 = np.array([sol[0], sol[1], np.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 1e-6))])

    def res(x: Array) -> Array:
        return np.hypot(p[:, 0] - x[0], p[:, 1] - x[1]) - x[2]

    def jac(x: Array) -> Array:
        d = p - x[:2]
        rho = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        return np.column_stack([-d[:, 0] / rho, -d[:, 1] / rho, -np.ones(len(p))])

    out = least_squares(res, x0, jac=jac, method="lm")
    if not out.success or not np.all(np.isfinite(out.x)):
        raise ValueError(f"circle fit did not converge: {out.message}")
    return out.x, out.fun, out.jac


def centre_covariance(jac: Array, residuals: Array,
                      airspeed_dev: Array | None = None) -> tuple[Array, float, Array]:
    """Covariance of ``(c_n, c_e, R)`` (step 3 of the module docstring).

    Parameters
    ----------
    jac : (N, 3) ``dr_i/d(c_n, c_e, R)`` at the fit.
    residuals : (N,) ``r_i``, in time order.
    airspeed_dev : (N,) measured horizontal airspeed minus its mean, m/s (NaN: 0). The part
        the fit absorbs is put back into the residuals; None: the residuals alone.

    Returns
    -------
    ``(covariance (3, 3), ratio, shift (2,))``: the Morelli-Klein covariance, or the white
    bound where that is larger on the centre's diagonal (or the lag sum is not finite);
    ``ratio`` standard error used / white one (mean over N, E); ``shift`` the centre shift
    the airspeed deviation predicts (zeros without one).
    """
    jtj = jac.T @ jac
    plain = float(np.mean(residuals ** 2)) * np.linalg.inv(jtj)
    e: np.ndarray = residuals
    shift: np.ndarray = np.zeros(2)
    if airspeed_dev is not None:
        theta = np.linalg.solve(jtj, jac.T @ np.nan_to_num(airspeed_dev))
        e, shift = residuals + jac @ theta, -theta[:2]
    cc = equation_error_covariance(jac, e)
    col = np.diag(cc.covariance)
    if not (np.all(np.isfinite(cc.std)) and np.all(col[:2] >= np.diag(plain)[:2])):
        return plain, 1.0, shift
    return cc.covariance, float(np.mean(np.sqrt(col[:2] / np.diag(plain)[:2]))), shift


def _column_at(log: pd.DataFrame, name: str, at: Array, angle: bool = False) -> Array:
    """Column ``name`` interpolated at ``at`` (an angle unwrapped first, wrapped after)."""
    s = log[name].dropna() if name in log.columns else pd.Series(dtype=float)
    if len(s) < 2:
        return np.full(at.shape, np.nan)
    y = s.to_numpy(dtype=float)
    out = np.interp(at, s.index.to_numpy(dtype=float), np.unwrap(y) if angle else y)
    return wrap_pi(out) if angle else out


def _interval_mean(log: pd.DataFrame, name: str, at: Array, half_s: float) -> Array:
    """Mean of column ``name`` over ``[at - half_s, at + half_s]`` (trapezoidal integral of
    its samples; at the ends of the record the value at ``at``)."""
    s = log[name].dropna()
    if len(s) < 2:
        return np.full(at.shape, np.nan)
    t, y = s.index.to_numpy(dtype=float), s.to_numpy(dtype=float)
    c = cumulative_trapezoid(y, t, initial=0.0)
    a, b = np.clip(at - half_s, t[0], t[-1]), np.clip(at + half_s, t[0], t[-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (np.interp(b, t, c) - np.interp(a, t, c)) / (b - a)
    return np.where(b > a, out, np.interp(at, t, y))


def _fixes(log: pd.DataFrame, min_airspeed_m_s: float, gps_latency_s: float) -> pd.DataFrame:
    """The airborne GPS fixes: time, velocity and, at ``t - gps_latency_s``, the pitot
    (averaged over one fix interval), yaw and roll."""
    g = log[["vn", "ve"]].dropna()
    t = g.index.to_numpy(dtype=float)
    at = t - gps_latency_s
    half = 0.5 * float(np.median(np.diff(t))) if t.size > 1 else 0.0
    vd = log["vd"].reindex(g.index).to_numpy() if "vd" in log else np.full(t.shape, np.nan)
    fx = pd.DataFrame({"t": t, "vn": g.vn.to_numpy(), "ve": g.ve.to_numpy(), "vd": vd,
                       "pitot": _interval_mean(log, "airspeed_m_s", at, half),
                       "yaw": _column_at(log, "yaw", at, angle=True),
                       "roll": _column_at(log, "roll", at)})
    return fx[fx.pitot > min_airspeed_m_s].reset_index(drop=True)


def _screen(n: int, duration: float, gap: float, cv: float, rms: float,
            cfg: dict[str, Any]) -> tuple[str, ...]:
    lo, hi = cfg["duration_range_s"]
    bad = {"few_fixes": n < cfg["min_fixes"], "duration": not lo <= duration <= hi,
           "course_gap": not gap <= cfg["max_course_gap_rad"],
           "airspeed_cv": not cv <= cfg["max_airspeed_cv"],
           "fit_rms": not rms <= cfg["max_fit_rms_m_s"]}
    return tuple(r for r in REASONS if bad.get(r, False))


def _analyse(w: pd.DataFrame, pitot_rows: Array, direction: int, cfg: dict[str, Any]) -> Turn:
    """Fit, covariance, pitot scale, heading offset and screening of one turn's fixes."""
    base: dict[str, Any] = {"t_start_s": float(w.t.iloc[0]), "t_end_s": float(w.t.iloc[-1]),
            "n_fixes": len(w), "direction": direction}
    if len(w) < 4:
        return Turn(**base, reasons=("few_fixes",))
    v = w[["vn", "ve"]].to_numpy()
    try:
        x, r, jac = fit_circle(v)
        vd = np.nan_to_num(w.vd.to_numpy(dtype=float), nan=0.0)
        ph = w.pitot.to_numpy(dtype=float) * x[2] / np.sqrt(x[2] ** 2 + vd ** 2)
        k = x[2] / np.mean(ph)
        cov, ratio, shift = centre_covariance(jac, r, k * (ph - np.mean(ph)))
    except (ValueError, np.linalg.LinAlgError):
        return Turn(**base, reasons=("fit_failed",))
    chi_a = np.arctan2(v[:, 1] - x[1], v[:, 0] - x[0])
    srt = np.sort(chi_a)
    cv = float(np.std(pitot_rows) / np.mean(pitot_rows)) if pitot_rows.size else np.nan
    fit: dict[str, Any] = {
           "wind_n": float(x[0]), "wind_e": float(x[1]), "wind_cov": cov[:2, :2],
           "radius_m_s": float(x[2]), "radius_std_m_s": float(np.sqrt(cov[2, 2])),
           "fit_rms_m_s": float(np.sqrt(np.mean(r ** 2))), "sigma_ratio": ratio,
           "airspeed_shift_n": float(shift[0]), "airspeed_shift_e": float(shift[1]),
           "airspeed_cv": cv, "bank_mean_rad": float(np.mean(w.roll)),
           "course_gap_rad": float(np.diff(srt, append=srt[0] + FULL_TURN_RAD).max()),
           **_scale(ph, x[2], float(np.sqrt(cov[2, 2]))),
           **_heading(w.yaw.to_numpy(dtype=float), chi_a)}
    reasons = _screen(len(w), base["t_end_s"] - base["t_start_s"], fit["course_gap_rad"],
                      cv, fit["fit_rms_m_s"], cfg)
    return Turn(**base, **fit, reasons=reasons)


def _scale(ph: Array, radius: float, radius_std: float) -> dict[str, float]:
    """Pitot scale ``R / mean(p cos gamma)`` and its sigma (step 4 of the module docstring)."""
    mean = float(np.mean(ph))
    if not mean > 0:
        return {"pitot_scale": np.nan, "pitot_scale_std": np.nan}
    sem = float(np.std(ph)) / np.sqrt(effective_sample_size(ph - mean))
    k = radius / mean
    return {"pitot_scale": k,
            "pitot_scale_std": k * float(np.hypot(radius_std / radius, sem / mean))}


def _heading(yaw: Array, chi_a: Array) -> dict[str, float]:
    """Circular mean of ``yaw - chi_a`` and its sigma (step 5 of the module docstring)."""
    delta = wrap_pi(yaw - chi_a)
    delta = delta[np.isfinite(delta)]
    if delta.size < 3:
        return {"heading_offset_rad": np.nan, "heading_offset_std_rad": np.nan}
    off = circular_mean(delta)
    dev = wrap_pi(delta - off)
    std = float(np.sqrt(np.mean(dev ** 2) / effective_sample_size(dev)))
    return {"heading_offset_rad": off, "heading_offset_std_rad": std}


def turn_reference(
    log: pd.DataFrame,
    *,
    min_airspeed_m_s: float = 5.0,
    gps_latency_s: float = 0.0,
    min_fixes: int = 10,
    duration_range_s: tuple[float, float] = (4.0, 120.0),
    max_course_gap_rad: float = np.pi / 4,
    max_airspeed_cv: float = 0.08,
    max_fit_rms_m_s: float = 1.0,
    max_reversal_rad: float = np.pi / 6,
    max_fix_gap_s: float = 1.0,
) -> TurnReference:
    """The wind reference of every full turn of a flight log (see the module docstring).

    Parameters
    ----------
    log : FlightLog with ``vn``, ``ve``, ``airspeed_m_s`` (required); ``vd``, ``yaw``,
        ``roll`` where present (projection, heading offset, mean bank; else NaN/level).
    min_airspeed_m_s : fixes with a lower pitot reading are not airborne.
    gps_latency_s : a row's GPS velocity is that of this much earlier (yaw and pitot are
        taken at that time).
    min_fixes, duration_range_s, max_course_gap_rad, max_airspeed_cv, max_fit_rms_m_s :
        the screening thresholds (module docstring).
    max_reversal_rad, max_fix_gap_s : the turn finding (:func:`find_turns`).

    Returns
    -------
    TurnReference
        Zero turns (not an error) for a log without a full turn.

    Raises
    ------
    LogError
        If ``vn``, ``ve`` or ``airspeed_m_s`` is missing or empty (one line naming it).
    """
    require(log, ["vn", "ve", "airspeed_m_s"])
    cfg = {k: v for k, v in locals().items() if k != "log"}
    fx = _fixes(log, min_airspeed_m_s, gps_latency_s)
    windows = find_turns(fx.t.to_numpy(), np.arctan2(fx.ve, fx.vn).to_numpy(),
                         max_reversal_rad=max_reversal_rad, max_fix_gap_s=max_fix_gap_s)
    pitot = log["airspeed_m_s"].dropna()
    tp = pitot.index.to_numpy(dtype=float) + gps_latency_s  # the fix time of each row
    turns = []
    for i, j, d in windows:
        rows = pitot.to_numpy()[(tp >= fx.t.iloc[i]) & (tp <= fx.t.iloc[j])]
        turns.append(_analyse(fx.iloc[i:j + 1], rows, d, cfg))
    return TurnReference(turns=tuple(t for t in turns if not t.reasons),
                         rejected=tuple(t for t in turns if t.reasons), settings=cfg)
