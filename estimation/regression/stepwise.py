"""Stepwise multiple linear regression with partial F statistics (Efroymson's method).

References
----------
.. [Draper] N. R. Draper and H. Smith, *Applied Regression Analysis*, 3rd ed., Wiley, 1998,
   ch. 15 (the stepwise procedure, partial F-to-enter and F-to-remove).
.. [Klein] V. Klein and E. A. Morelli, *Aircraft System Identification*, AIAA, 2006, sec. 5.4
   (stepwise regression for aerodynamic model structure determination).
.. [Girija] Girija et al., Defence Science Journal 51(1), 2001, Table 1 (the step table).
.. [BH] G. V. Bayley and J. M. Hammersley, Supplement to the Journal of the Royal Statistical
   Society 8(2), 1946, pp. 184-197 (the effective number of independent observations).

With ``colored=True`` the partial F statistics are Wald statistics with the coloured-residual
(Morelli-Klein residual spectrum) variance of
:func:`estimation.regression.colored_residuals.equation_error_covariance`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
import statsmodels.api as sm
from numpy.typing import ArrayLike
from statsmodels.regression.linear_model import RegressionResultsWrapper as Fit

from estimation.regression.colored_residuals import equation_error_covariance


@dataclass(frozen=True)
class StepRecord:
    """One step: a term entered or removed, with the fit statistics after the step."""

    step: int
    action: str  # "enter" | "remove"
    term: str
    partial_f: float
    overall_f: float
    r2: float
    rss: float
    residual_variance: float
    n_effective: float = float("nan")  # N / variance inflation of the step's term
    lag: int = 0  # truncation lag of the coloured-residual variance (0: classical)


@dataclass(frozen=True)
class StepwiseResult:
    """Selected terms (in entry order), their coefficients (``const`` first) and the steps."""

    terms: tuple[str, ...]
    params: dict[str, float]
    std_errors: dict[str, float]
    steps: tuple[StepRecord, ...]

    def table(self) -> pd.DataFrame:
        """The step table (columns of :class:`StepRecord`)."""
        return pd.DataFrame([s.__dict__ for s in self.steps])

    def predict(self, candidates: Mapping[str, ArrayLike]) -> np.ndarray:
        """The fitted model evaluated on ``candidates`` (a mapping term -> values)."""
        y = self.params["const"]
        for t in self.terms:
            y = y + self.params[t] * np.asarray(candidates[t], dtype=float)
        return np.asarray(y, dtype=float)


def _fit(y: np.ndarray, frame: pd.DataFrame, terms: list[str]) -> Fit:
    return sm.OLS(y, sm.add_constant(frame[terms], has_constant="add")).fit()


Tests = dict[str, tuple[float, float, int]]


def _colored_variance(fit: Fit, max_lag: int | None) -> tuple[np.ndarray, np.ndarray, int]:
    """Coloured-residual coefficient variances (``const`` first), ``ratio``, lag.

    The Morelli-Klein covariance (ML noise ``RSS / N``) is scaled by ``N / (N - p)``, so at
    lag 0 it is statsmodels' classical covariance and the Wald statistic the partial F.
    """
    x = np.asarray(fit.model.exog)
    n, p = x.shape
    cov = equation_error_covariance(x, np.asarray(fit.resid), max_lag=max_lag)
    return np.diag(cov.covariance) * n / (n - p), cov.ratio, cov.lag


def _wald(yv: np.ndarray, frame: pd.DataFrame, terms: list[str],
          max_lag: int | None) -> tuple[Fit, Tests]:
    """The OLS fit and, per term, ``(theta^2 / var_colored, n_effective, lag)``."""
    fit = _fit(yv, frame, terms)
    var, ratio, lag = _colored_variance(fit, max_lag)
    names = list(fit.params.index)
    out = {}
    for t in terms:
        j = names.index(t)
        # a non-positive coloured variance (truncated sum, not PSD) is no evidence: F = 0
        f = float(fit.params.iloc[j] ** 2 / var[j]) if var[j] > 0 else 0.0
        out[t] = (f, float(yv.size / ratio[j] ** 2), lag)
    return fit, out


def _best_entry(yv: np.ndarray, frame: pd.DataFrame, selected: list[str], rss_cur: float,
                colored: bool, max_lag: int | None) -> tuple[str | None, float, Fit, float, int]:
    """The candidate with the largest partial F: ``(term, F, fit, n_effective, lag)``."""
    n = yv.size
    best: tuple = (None, -np.inf, None, float(n), 0)
    for c in frame.columns:
        if c in selected:
            continue
        if colored:
            fit, tests = _wald(yv, frame, selected + [c], max_lag)
            f, n_eff, lag = tests[c]
        else:
            fit = _fit(yv, frame, selected + [c])
            dof = n - len(selected) - 2
            f = (rss_cur - fit.ssr) / (fit.ssr / dof) if fit.ssr > 0 else np.inf
            n_eff, lag = float(n), 0
        if f > best[1]:
            best = (c, f, fit, n_eff, lag)
    return best


def _worst_term(yv: np.ndarray, frame: pd.DataFrame, selected: list[str], colored: bool,
                max_lag: int | None) -> tuple[str, float, float, int]:
    """The selected term with the smallest F-to-remove: ``(term, F, n_effective, lag)``."""
    if colored:
        _, tests = _wald(yv, frame, selected, max_lag)
    else:
        fit = _fit(yv, frame, selected)
        tests = {t: (float(fit.tvalues[t] ** 2), float(yv.size), 0) for t in selected}
    worst = min(tests, key=lambda t: tests[t][0])
    return (worst, *tests[worst])


def _checked(y: ArrayLike,
             candidates: Mapping[str, ArrayLike] | pd.DataFrame) -> tuple[np.ndarray, pd.DataFrame]:
    yv = np.asarray(y, dtype=float).ravel()
    frame = pd.DataFrame({k: np.asarray(v, dtype=float).ravel() for k, v in candidates.items()}
                         if not isinstance(candidates, pd.DataFrame) else candidates)
    if frame.shape[1] == 0:
        raise ValueError("candidates: no candidate terms given")
    if len(frame) != yv.size:
        raise ValueError(f"candidates: {len(frame)} rows but y has {yv.size}")
    bad = [c for c in frame.columns if not np.all(np.isfinite(frame[c]))]
    if bad or not np.all(np.isfinite(yv)):
        raise ValueError(f"candidates: non-finite values in {bad or ['y']}")
    return yv, frame


def stepwise(
    y: ArrayLike,
    candidates: Mapping[str, ArrayLike] | pd.DataFrame,
    f_enter: float = 4.0,
    f_remove: float = 3.9,
    max_steps: int = 50,
    colored: bool = False,
    max_lag: int | None = None,
) -> StepwiseResult:
    """Forward-stepwise regression with backward removal [Draper]_ 15.2, [Klein]_ 5.4.

    At each step the candidate with the largest partial F enters if
    ``F_p = (RSS_q - RSS_{q+1}) / (RSS_{q+1} / (N - q - 2)) >= f_enter`` (``q`` terms before,
    intercept always in); then any term whose partial F to remove (the same statistic for
    dropping it, equal to its t^2) is below ``f_remove`` leaves. After each step the table
    records the overall ``F = (R^2 / q) / ((1 - R^2) / (N - q - 1))``, ``R^2``, RSS and the
    residual variance ``RSS / (N - q - 1)`` (the fits are statsmodels OLS).

    Coloured residuals (``colored=True``). The partial F is ``t^2 = theta_j^2 / s_j^2``, and
    the classical ``s_j^2`` assumes ``N`` independent samples. Flight data sampled at tens of
    Hz have residuals correlated over hundreds of samples; a slowly drifting candidate (Mach,
    altitude, a temperature) then fits part of the slow residual wander, and its classical F
    grows with ``N`` although the term is pure noise: with AR(1) residuals and a regressor
    with autocorrelations ``rho_e(k)``, ``rho_x(k)`` the true variance of its coefficient is
    larger by ``1 + 2 sum_k rho_e(k) rho_x(k)`` (``(1 + phi) / (1 - phi) = 39`` for
    ``phi = 0.95`` against a near-constant drift), so an F of 40 is chance. With
    ``colored=True`` each partial F (to enter and to remove) is the Wald statistic with the
    Morelli-Klein variance of that coefficient (the residual autocovariance of the fit with
    the term in, truncated at ``max_lag`` or by the white-noise band rule), i.e. the classical
    F deflated by the variance inflation: ``F = (n_effective / N) F_classical`` with
    ``n_effective = N s_j^2 / s_j,colored^2``, the number of independent samples the
    coefficient is worth [BH]_. The step table records ``n_effective`` and the lag; at lag 0
    the Wald statistic equals the classical F exactly. Without ``colored`` the step table
    gives ``n_effective = N`` and ``lag = 0`` (what the classical test assumes). With
    ``colored=True`` the result's ``std_errors`` are the coloured-residual ones too.

    Raises
    ------
    ValueError
        If ``f_remove > f_enter`` (the procedure could cycle), a candidate's length differs
        from ``y``, or a value is not finite.
    """
    if f_remove > f_enter:
        raise ValueError(f"f_remove ({f_remove}) must not exceed f_enter ({f_enter})")
    yv, frame = _checked(y, candidates)
    n = yv.size
    selected: list[str] = []
    steps: list[StepRecord] = []
    rss_cur = float(np.sum((yv - yv.mean()) ** 2))
    for _ in range(max_steps):
        best, best_f, best_fit, n_eff, lag = _best_entry(yv, frame, selected, rss_cur,
                                                         colored, max_lag)
        if best is None or best_f < f_enter:
            break
        selected.append(best)
        rss_cur = float(best_fit.ssr)
        steps.append(_record(len(steps) + 1, "enter", best, best_f, best_fit, n, len(selected),
                             n_eff, lag))
        while len(selected) > 1:
            worst, f_out, n_eff, lag = _worst_term(yv, frame, selected, colored, max_lag)
            if f_out >= f_remove:
                break
            selected.remove(worst)
            fit = _fit(yv, frame, selected)
            rss_cur = float(fit.ssr)
            steps.append(_record(len(steps) + 1, "remove", worst, f_out, fit, n,
                                 len(selected), n_eff, lag))
    final = _fit(yv, frame, selected)
    if colored:
        var = _colored_variance(final, max_lag)[0]
        se = np.sqrt(np.where(var > 0, var, np.nan))
    else:
        se = final.bse
    return StepwiseResult(
        terms=tuple(selected),
        params={k: float(v) for k, v in final.params.items()},
        std_errors={k: float(v) for k, v in zip(final.params.index, se, strict=True)},
        steps=tuple(steps),
    )


def _record(step: int, action: str, term: str, f: float, fit: Fit, n: int, q: int,
            n_eff: float, lag: int) -> StepRecord:
    dof = n - q - 1
    r2 = float(fit.rsquared)
    overall = (r2 / q) / ((1.0 - r2) / dof) if r2 < 1.0 else np.inf
    return StepRecord(step=step, action=action, term=term, partial_f=float(f),
                      overall_f=float(overall), r2=r2, rss=float(fit.ssr),
                      residual_variance=float(fit.ssr / dof), n_effective=float(n_eff),
                      lag=int(lag))
