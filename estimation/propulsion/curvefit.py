"""Least-squares fit of the coefficient curves c(J) and c(J, rpm) (statsmodels).

The curve forms and their evaluation are :class:`models.curvefit.CurveFit` (forms, degree
selection by BIC, covariance: that module's docstring)::

    "poly_j":      c(J)      = sum_{k=0..d} a_k J^k
    "poly_j_rpm":  c(J, rpm) = sum_{k=0..d} (a_k + b_k r),  r = (rpm - rpm_ref) / 1000

Moved here from ``models.curvefit`` (issue 15): ``models`` evaluates, ``estimation`` fits.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from models.curvefit import RPM_SCALE, CurveFit, as_floats, design_matrix, same_shape

MIN_DEGREE = 2
MAX_DEGREE = 7
POINTS_PER_PARAMETER = 4


def fit_coefficient(
    j: ArrayLike, c: ArrayLike, degree: int | None = None, rpm: ArrayLike | None = None,
    weights: ArrayLike | None = None,
) -> CurveFit:
    """Least-squares fit of c(J) (``poly_j``) or c(J, rpm) (``poly_j_rpm``).

    Parameters
    ----------
    j, c : array_like
        Advance ratio and coefficient values (finite, one shape).
    degree : int, optional
        Polynomial degree in J; None selects it by BIC over [2, 7] with n >= 4 p.
    rpm : array_like, optional
        Per-point rpm; with two or more distinct values the RPM term ``(a_k + b_k r)`` is
        fitted, with one value it is dropped (form ``poly_j``).
    weights : array_like, optional
        WLS weights (proportional to 1/variance); ordinary least squares if None.

    Returns
    -------
    CurveFit
        RMSE is of the unweighted residuals. Raises ValueError for bad shapes, non-finite
        values or too few points for the requested model.
    """
    arrs = same_shape({"j": j, "c": c, "rpm": np.nan if rpm is None else rpm,
                        "weights": 1.0 if weights is None else weights})
    jj, cc = arrs["j"].ravel(), arrs["c"].ravel()
    for name in ("j", "c", "weights") + (() if rpm is None else ("rpm",)):
        if not np.all(np.isfinite(arrs[name])):
            raise ValueError(f"{name} must be finite")
    if weights is not None and not np.all(arrs["weights"] > 0.0):
        raise ValueError("weights must be > 0")
    use_rpm = rpm is not None and np.unique(arrs["rpm"]).size >= 2
    rr = arrs["rpm"].ravel()
    rpm_ref: float | None = None
    r: np.ndarray | None = None
    if use_rpm:
        rpm_ref = float(np.median(rr))
        r = (rr - rpm_ref) / RPM_SCALE
    per = 2 if use_rpm else 1
    n, w = jj.size, arrs["weights"].ravel()
    if degree is not None:
        if degree < 0 or (degree + 1) * per >= n:
            raise ValueError(f"degree={degree}: needs more than {(degree + 1) * per} points")
        candidates = [int(degree)]
    else:
        candidates = [d for d in range(MIN_DEGREE, MAX_DEGREE + 1)
                      if n >= POINTS_PER_PARAMETER * (d + 1) * per]
        if not candidates:
            if (MIN_DEGREE + 1) * per >= n:
                raise ValueError(f"{n} points are too few for a degree-{MIN_DEGREE} fit")
            candidates = [MIN_DEGREE]
    # Rank the candidates with a plain least-squares solve (BIC = n ln(RSS_w / n) + p ln n
    # has the argmin of statsmodels' -2 ln L + p ln n), then fit the chosen one in statsmodels.
    sw = np.sqrt(w)
    bic = []
    for d in candidates:
        xw = design_matrix(jj, r, d) * sw[:, None]
        beta = np.linalg.lstsq(xw, cc * sw, rcond=None)[0]
        rss = max(float(np.sum((cc * sw - xw @ beta) ** 2)), 1e-300)
        bic.append(n * math.log(rss / n) + xw.shape[1] * math.log(n))
    d = candidates[int(np.argmin(bic))]
    x = design_matrix(jj, r, d)
    import statsmodels.api as sm  # here: its 0.7 s import is not the command line's start-up

    res = (sm.OLS(cc, x) if weights is None else sm.WLS(cc, x, weights=w)).fit()
    resid, cov = cc - res.fittedvalues, np.asarray(res.cov_params())
    return CurveFit(
        form="poly_j_rpm" if use_rpm else "poly_j", degree=d,
        coefficients=as_floats(res.params), stderr=as_floats(res.bse),
        covariance=tuple(as_floats(row) for row in cov),
        r2=float(res.rsquared), rmse=float(np.sqrt(np.mean(resid**2))), bic=float(res.bic),
        n=int(n), dof=int(round(res.df_resid)),
        j_range=(float(jj.min()), float(jj.max())),
        rpm_range=(float(rr.min()), float(rr.max())) if use_rpm else None,
        rpm_ref=rpm_ref,
    )
