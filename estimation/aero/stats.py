"""A phase's means and slopes with autocorrelation-robust standard errors, and the fits.

Samples inside a phase are correlated (gusts, the autopilot's loops, sensor filters), so the
textbook ``s / sqrt(n)`` would overstate what a phase knows. The standard errors here are
Newey-West heteroskedasticity-and-autocorrelation-consistent (HAC) ones (W. K. Newey and
K. D. West, "A simple, positive semi-definite, heteroskedasticity and autocorrelation
consistent covariance matrix", Econometrica 55(3), 703-708, 1987) with a Bartlett kernel over
``lags`` samples, computed by :mod:`statsmodels` (``OLS(...).fit(cov_type="HAC")``).

The polar and lift-line fits are weighted least squares (``statsmodels.WLS``, weights
``1 / sigma_i^2``). Their covariance is ``(X' W X)^-1`` times the Birge ratio squared
``max(1, chi^2 / dof)`` (the scale-factor convention of the Particle Data Group, e.g.
R. L. Workman et al., *Review of Particle Physics*, PTEP 2022, 083C01, "Introduction", sec.
5.2): point uncertainties that explain the scatter are kept, and scatter that they do not
explain (model error, unmodelled gusts) widens the intervals instead of being ignored.
Where the abscissae are uncertain too (alpha; CL^2), each point's variance is the effective
variance ``sigma_y^2 + (b sigma_x)^2`` with the slope b of a first fit, then refitted (J. Orear,
"Least squares when both variables have uncertainties", Am. J. Phys. 50(10), 912-916, 1982).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import statsmodels.api as sm
from numpy.typing import ArrayLike

from models.types import Array


def _hac(y: Array, x: Array, lags: int) -> tuple[Array, Array]:
    res = sm.OLS(y, x).fit(cov_type="HAC", cov_kwds={"maxlags": int(lags),
                                                      "use_correction": True})
    return np.asarray(res.params), np.asarray(res.bse)


def mean_se(x: ArrayLike, lags: int) -> tuple[float, float]:
    """Mean of the finite values of ``x`` and its HAC standard error (NaN, NaN if none)."""
    v = np.asarray(x, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    if v.size < 3 or np.ptp(v) == 0.0:
        return float(v.mean()), 0.0 if v.size >= 3 else math.nan
    p, se = _hac(v, np.ones((v.size, 1)), min(lags, v.size - 2))
    return float(p[0]), float(se[0])


def slope_se(t: ArrayLike, x: ArrayLike, lags: int) -> tuple[float, float]:
    """Least-squares slope ``dx/dt`` of the finite samples and its HAC standard error."""
    tt, v = np.asarray(t, dtype=np.float64), np.asarray(x, dtype=np.float64)
    ok = np.isfinite(tt) & np.isfinite(v)
    if ok.sum() < 3:
        return math.nan, math.nan
    tt = tt[ok] - tt[ok].mean()
    p, se = _hac(v[ok], np.column_stack([np.ones(tt.size), tt]), min(lags, int(ok.sum()) - 3))
    return float(p[1]), float(se[1])


@dataclass(frozen=True)
class LineFit:
    """``y = a + b x`` by weighted least squares.

    Attributes
    ----------
    params : (a, b)
    cov : 2x2 covariance of (a, b), Birge-scaled (module docstring)
    n, dof : number of points and residual degrees of freedom
    chi2_per_dof : weighted residual sum of squares / dof (NaN when dof = 0)
    birge : the scale factor applied to the standard errors, ``sqrt(max(1, chi2/dof))``
    x_range : smallest and largest x fitted
    """

    params: tuple[float, float]
    cov: tuple[tuple[float, float], tuple[float, float]]
    n: int
    dof: int
    chi2_per_dof: float
    birge: float
    x_range: tuple[float, float]

    @property
    def std(self) -> tuple[float, float]:
        return (math.sqrt(self.cov[0][0]), math.sqrt(self.cov[1][1]))


def fit_line(x: ArrayLike, y: ArrayLike, sigma: ArrayLike,
             sigma_x: ArrayLike | None = None) -> LineFit:
    """Weighted straight-line fit (see the module docstring).

    Points with a non-finite value or a sigma that is not > 0 are dropped before fitting;
    ``sigma_x`` (optional, NaN taken as 0) adds the effective variance of uncertain abscissae.

    Raises
    ------
    ValueError
        Fewer than 2 usable points, or all at one x.
    """
    xv, yv, sv = (np.asarray(a, dtype=np.float64) for a in (x, y, sigma))
    sx = np.zeros_like(xv) if sigma_x is None else np.nan_to_num(
        np.broadcast_to(np.asarray(sigma_x, dtype=np.float64), xv.shape))
    ok = np.isfinite(xv) & np.isfinite(yv) & np.isfinite(sv) & (sv > 0)
    xv, yv, sv, sx = xv[ok], yv[ok], sv[ok], sx[ok]
    if xv.size < 2:
        raise ValueError(f"{xv.size} usable point(s): a line needs at least 2")
    if np.ptp(xv) == 0.0:
        raise ValueError("every point has the same abscissa: no slope can be fitted")
    design = np.column_stack([np.ones(xv.size), xv])
    res = sm.WLS(yv, design, weights=1.0 / sv**2).fit()
    if np.any(sx > 0):
        for _ in range(2):
            sv = np.sqrt(sv**2 + (res.params[1] * sx) ** 2)
            res = sm.WLS(yv, design, weights=1.0 / sv**2).fit()
    dof = xv.size - 2
    chi2 = float(np.sum((res.resid / sv) ** 2)) / dof if dof > 0 else math.nan
    factor = max(1.0, chi2) if dof > 0 else 1.0
    cov = np.asarray(res.normalized_cov_params) * factor
    return LineFit(params=(float(res.params[0]), float(res.params[1])),
                   cov=((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]),
                                                               float(cov[1, 1]))),
                   n=int(xv.size), dof=dof, chi2_per_dof=chi2, birge=math.sqrt(factor),
                   x_range=(float(xv.min()), float(xv.max())))
