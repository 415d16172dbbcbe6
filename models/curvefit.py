"""Coefficient curves c(J) and c(J, rpm) with their uncertainty: evaluation (no fitting).

Curve forms (``r = (rpm - rpm_ref) / 1000``)::

    "poly_j":      c(J)      = sum_{k=0..d} a_k J^k
    "poly_j_rpm":  c(J, rpm) = sum_{k=0..d} (a_k + b_k r) J^k

The second form is a first-order Reynolds-number correction: for one propeller in one air the
blade-section Reynolds number Re = omega r c / nu is proportional to rpm, and the UIUC data
[UIUC]_ [BS11]_ show the stall knee of CT(J) moving in J with RPM (max eta rises with RPM on
small props). A J polynomial plus a constant RPM offset cannot move the knee: on the UIUC
vol-1 apce_11x7 it leaves RMSE(eta) = 0.019; letting every coefficient vary linearly with
rpm brings it to 0.006. With every point at J = 0 (a static thrust stand) the form is
``poly_j_rpm`` of degree 0, ``c = a_0 + b_0 r``.

The curves are fitted by :func:`estimation.propulsion.curvefit.fit_coefficient`, which
documents the fit: degree selection, least squares and covariance (summarised here). Degree
selection: the degree d in [2, 7] with the lowest Bayesian information criterion
BIC = -2 ln L + p ln n [Sch78]_ (Gaussian errors), among degrees whose parameter count p
satisfies n >= 4 p. Coefficients come from ordinary (or weighted) least squares in
statsmodels [SP10]_ with the classical covariance. On the simulator this covariance covers
the true curve at 2 sigma in 95 % or more of the seeds (tests/test_propulsion_sim.py; it is
on the conservative side there because the low-rpm points scatter most, CT = T /
(rho n^2 D^4)). Heteroscedasticity-consistent covariances (HC3, MacKinnon & White 1985)
were tried and rejected: on 200-point polynomial fits they under-estimated the intercept's
error by 40 %.

References
----------
.. [UIUC] J. B. Brandt, R. W. Deters, G. K. Ananda, O. D. Dantsker, M. S. Selig,
   "UIUC Propeller Database, Vols 1-4", University of Illinois at Urbana-Champaign.
.. [BS11] J. B. Brandt, M. S. Selig, "Propeller Performance Data at Low Reynolds Numbers",
   AIAA 2011-1255, 2011.
.. [Sch78] G. Schwarz, "Estimating the dimension of a model", Ann. Statist. 6(2), 1978.
.. [SP10] S. Seabold, J. Perktold, "statsmodels: Econometric and statistical modeling with
   python", Proc. 9th Python in Science Conference, 2010.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from models._validate import FloatOrArray, out
from models.types import Array

RPM_SCALE = 1000.0



def same_shape(values: dict[str, ArrayLike]) -> dict[str, Array]:
    """Arrays of one common shape (scalars broadcast); ValueError naming a mismatching one."""
    arrs = {k: np.asarray(v, dtype=np.float64) for k, v in values.items()}
    shape: tuple[int, ...] | None = None
    first = ""
    for name, a in arrs.items():
        if a.ndim == 0:
            continue
        if shape is None:
            shape, first = a.shape, name
        elif a.shape != shape:
            raise ValueError(f"{name} has shape {a.shape}, expected {shape} (as {first})")
    shape = shape or ()
    return {k: np.broadcast_to(a, shape).astype(np.float64) for k, a in arrs.items()}


@dataclass(frozen=True)
class CurveFit:
    """A fitted coefficient curve c(J[, rpm]) with its uncertainty (forms: module docstring).

    Attributes
    ----------
    form, degree : str, int
        ``"poly_j"`` or ``"poly_j_rpm"``; the polynomial degree d in J.
    coefficients, stderr, covariance : tuple
        ``(a_0..a_d)`` then, for ``poly_j_rpm``, ``(b_0..b_d)``; standard errors; covariance.
    r2, rmse, bic, n, dof : float, float, float, int, int
        R^2, root-mean-square residual, BIC, number of points, residual dof n - p.
    j_range, rpm_range : tuple of float
        [min, max] of the fitted J (predictions outside are refused) and rpm (or None).
    rpm_ref : float or None
        Reference rpm of the RPM term (median of the fitted rpm).
    """

    form: str
    degree: int
    coefficients: tuple[float, ...]
    stderr: tuple[float, ...]
    covariance: tuple[tuple[float, ...], ...]
    r2: float
    rmse: float
    bic: float
    n: int
    dof: int
    j_range: tuple[float, float]
    rpm_range: tuple[float, float] | None = None
    rpm_ref: float | None = None

    def _design(self, j: ArrayLike, rpm: ArrayLike | None, extrapolate: bool) -> Array:
        jj = np.asarray(j, dtype=np.float64)
        _check_range("j", jj, self.j_range, extrapolate)
        if self.form == "poly_j":
            return design_matrix(jj, None, self.degree)
        r = np.asarray(self.rpm_ref if rpm is None else rpm, dtype=np.float64)
        if rpm is not None and self.rpm_range is not None:
            _check_range("rpm", r, self.rpm_range, extrapolate)
        jj, r = np.broadcast_arrays(jj, r)
        return design_matrix(jj, (r - float(self.rpm_ref or 0.0)) / RPM_SCALE, self.degree)

    def predict(
        self, j: ArrayLike, rpm: ArrayLike | None = None, *, extrapolate: bool = False
    ) -> FloatOrArray:
        """Value c(J, rpm); rpm None means ``rpm_ref``. ValueError for a J (or rpm) outside
        the fitted range unless ``extrapolate=True``."""
        return out(self._design(j, rpm, extrapolate) @ np.asarray(self.coefficients))

    def predict_se(
        self, j: ArrayLike, rpm: ArrayLike | None = None, *, extrapolate: bool = False
    ) -> FloatOrArray:
        """Standard error of the fitted mean curve, ``sqrt(x' C x)`` (x: the design row)."""
        x = self._design(j, rpm, extrapolate)
        return out(np.sqrt(np.einsum("...i,ij,...j->...", x, np.asarray(self.covariance), x)))

    def predict_band(
        self, j: ArrayLike, rpm: ArrayLike | None = None, *, level: float = 0.95,
        extrapolate: bool = False,
    ) -> tuple[FloatOrArray, FloatOrArray]:
        """Confidence band of the mean curve: ``x.beta -/+ t_{dof,(1+level)/2} sqrt(x' C x)``
        with x the design row and C the parameter covariance. Returns (lower, upper)."""
        mean = np.asarray(self.predict(j, rpm, extrapolate=extrapolate))
        half = stats.t.ppf(0.5 + level / 2.0, self.dof) * np.asarray(
            self.predict_se(j, rpm, extrapolate=extrapolate))
        return out(mean - half), out(mean + half)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (keys = attribute names, statistics under ``statistics``)."""
        return {
            "form": self.form, "degree": self.degree,
            "rpm_ref": self.rpm_ref, "rpm_scale": RPM_SCALE if self.rpm_ref is not None else None,
            "coefficients": list(self.coefficients), "stderr": list(self.stderr),
            "covariance": [list(r) for r in self.covariance],
            "j_range": list(self.j_range),
            "rpm_range": None if self.rpm_range is None else list(self.rpm_range),
            "statistics": {"r2": self.r2, "rmse": self.rmse, "bic": self.bic,
                           "n": self.n, "dof": self.dof},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "curve") -> CurveFit:
        """Inverse of :meth:`to_dict`; ValueError naming ``where`` and the missing key."""
        d = {k: get_key(data, k, where) for k in ("form", "degree", "coefficients", "stderr",
                                               "covariance", "j_range", "statistics")}
        st = {k: get_key(d["statistics"], k, where + ".statistics")
              for k in ("r2", "rmse", "bic", "n", "dof")}
        rr, ref = data.get("rpm_range"), data.get("rpm_ref")
        fit = cls(
            form=str(d["form"]), degree=int(d["degree"]), coefficients=as_floats(d["coefficients"]),
            stderr=as_floats(d["stderr"]), covariance=tuple(as_floats(r) for r in d["covariance"]),
            r2=float(st["r2"]), rmse=float(st["rmse"]), bic=float(st["bic"]), n=int(st["n"]),
            dof=int(st["dof"]), j_range=pair(d["j_range"]), rpm_range=pair(rr) if rr else None,
            rpm_ref=None if ref is None else float(ref))
        if fit.form not in ("poly_j", "poly_j_rpm"):
            raise ValueError(f"{where}.form: unknown form {fit.form!r}")
        p = (fit.degree + 1) * (2 if fit.form == "poly_j_rpm" else 1)
        if len(fit.coefficients) != p or len(fit.stderr) != p or len(fit.covariance) != p:
            raise ValueError(f"{where}.coefficients: {p} values expected for {fit.form}")
        if fit.form == "poly_j_rpm" and fit.rpm_ref is None:
            raise ValueError(f"{where}.rpm_ref: required for poly_j_rpm")
        return fit


def as_floats(v: Any) -> tuple[float, ...]:
    return tuple(float(x) for x in v)


def pair(v: Any) -> tuple[float, float]:
    lo, hi = (float(x) for x in v)
    return lo, hi


def get_key(data: dict[str, Any], key: str, where: str) -> Any:
    if not isinstance(data, dict) or key not in data:
        raise ValueError(f"{where}: missing key {key!r}")
    return data[key]


def _check_range(name: str, v: Array, rng: tuple[float, float], extrapolate: bool) -> None:
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite")
    if extrapolate or v.size == 0:
        return
    lo, hi = rng
    tol = 1e-9 * (1.0 + abs(hi))
    if np.any(v < lo - tol) or np.any(v > hi + tol):
        raise ValueError(
            f"{name} outside the fitted range [{lo:g}, {hi:g}] (got {v.min():g}..{v.max():g});"
            " pass extrapolate=True to evaluate anyway")


def design_matrix(j: Array, r: Array | None, degree: int) -> Array:
    """Columns J^0..J^d, then r J^0..r J^d when r is given."""
    cols = np.stack([j**k for k in range(degree + 1)], axis=-1)
    return cols if r is None else np.concatenate([cols, cols * r[..., None]], axis=-1)
