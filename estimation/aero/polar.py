"""The lift line and the drag polars fitted to the per-phase table.

* lift: ``CL = CL0 + CLalpha alpha`` over the lift points (glides, cruise legs with a thrust,
  steady turns);
* drag, per method m: ``CD = CD0 + k <CL^2>`` over the points with ``cd_m`` (``<CL^2>``, the
  phase mean of the per-sample CL^2, is what the mean drag of a quasi-steady phase follows
  when CL varies within it);
* combined: the glide points of one method and the cruise points in one weighted fit.

Weights, in two steps (:func:`estimation.aero.stats.fit_line`: WLS, Birge-scaled covariance):

1. each point's standard error from the table (``cl_std``, ``cd_m_std``: HAC errors of the
   phase means), with the effective variance of the abscissa's error (``alpha_std_rad``;
   ``2 |CL| cl_std`` for CL^2);
2. with the slope b of that fit, each point's standard error about the line: the HAC error of
   the mean of its per-sample residual ``y_i - b x_i`` (``CL_i - b alpha_i``; ``CD_i - b
   CL_i^2``), combined with the error of the phase-level terms (the along-path acceleration,
   the thrust), and the fit repeated. Within a phase, CL and alpha (or CD and CL^2) move
   together along the line as the autopilot works; their separate errors would count that
   motion as noise, the residual's does not. Method 2, which has no per-sample drag, keeps
   the first step's weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from estimation.aero.stats import LineFit, fit_line, mean_se

DRAG_METHODS = {
    "1": "glides: flight-path angle gamma = theta - alpha (vane and attitude)",
    "2": "glides: glide ratio, GPS horizontal distance over altitude lost (still air)",
    "3": "glides: air-relative flight path, GPS velocity minus the wind, energy-corrected",
    "cruise": "cruise: drag = thrust of the propulsion model (energy-corrected)",
}


@dataclass(frozen=True, eq=False)
class Samples:
    """Per-sample series of one table row (``cl``, ``alpha``, ``cd_<m>``) and the standard
    error of the phase-level part of each ``cd_<m>`` (``extra``)."""

    series: dict[str, np.ndarray] = field(default_factory=dict)
    extra: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Fit:
    """One fitted line, or why there is none.

    ``names``: the parameter names (``("cd0", "k")`` or ``("cl0", "cla_per_rad")``);
    ``line``: the :class:`~estimation.aero.stats.LineFit` (None when unavailable);
    ``cov``: its covariance, plus the airspeed-scale term where propagated.
    """

    names: tuple[str, str]
    description: str
    line: LineFit | None = None
    reason: str = ""
    cov: tuple[tuple[float, float], tuple[float, float]] | None = None

    @property
    def available(self) -> bool:
        return self.line is not None

    @property
    def params(self) -> tuple[float, float]:
        return self.line.params if self.line is not None else (math.nan, math.nan)

    @property
    def std(self) -> tuple[float, float]:
        if self.cov is None:
            return (math.nan, math.nan)
        return (math.sqrt(self.cov[0][0]), math.sqrt(self.cov[1][1]))

    def with_extra_cov(self, extra: np.ndarray) -> Fit:
        if self.line is None:
            return self
        c = np.asarray(self.line.cov) + extra
        return Fit(self.names, self.description, self.line, self.reason,
                   ((float(c[0, 0]), float(c[0, 1])), (float(c[1, 0]), float(c[1, 1]))))

    def to_dict(self) -> dict[str, Any]:
        a, b = self.names
        out: dict[str, Any] = {"description": self.description, "available": self.available}
        if self.line is None:
            out["reason"] = self.reason
            out.update({a: None, f"{a}_std": None, b: None, f"{b}_std": None})
            return out
        (pa, pb), (sa, sb) = self.params, self.std
        x = "alpha_range_rad" if a == "cl0" else "cl2_range"
        out.update({a: pa, f"{a}_std": sa, b: pb, f"{b}_std": sb,
                    "covariance": [list(r) for r in self.cov or self.line.cov],
                    "n_points": self.line.n, "dof": self.line.dof,
                    "chi2_per_dof": self.line.chi2_per_dof, "birge_ratio": self.line.birge,
                    x: list(self.line.x_range)})
        if self.reason:
            out["note"] = self.reason
        return out


@dataclass(frozen=True)
class _Points:
    """Points of one fit: abscissa, ordinate, first-step sigmas, and for the second step
    the names of the per-sample series and the rows' samples."""

    x: np.ndarray
    y: np.ndarray
    sigma: np.ndarray
    sigma_x: np.ndarray
    ycol: list[str]
    samples: list[Samples | None]
    xname: str


def _residual_sigma(p: _Points, slope: float, lags: int) -> np.ndarray:
    """Second-step sigmas (module docstring); the first step's where there is no series."""
    out = p.sigma.copy()
    for i, (s, ycol) in enumerate(zip(p.samples, p.ycol, strict=True)):
        if s is None or ycol not in s.series or "cl" not in s.series:
            continue
        x = s.series["alpha"] if p.xname == "alpha" else s.series["cl"] ** 2
        se = mean_se(s.series[ycol] - slope * x, lags)[1]
        se = math.hypot(se, s.extra.get(ycol, 0.0))
        if math.isfinite(se) and se > 0:
            out[i] = se
    return out


def _line(names: tuple[str, str], description: str, p: _Points, what: str, lags: int) -> Fit:
    ok = np.isfinite(p.x) & np.isfinite(p.y) & np.isfinite(p.sigma) & (p.sigma > 0)
    if int(ok.sum()) < 2:
        return Fit(names, description, reason=f"{int(ok.sum())} {what} point(s): at least 2 "
                   "are needed")
    p = _Points(p.x[ok], p.y[ok], p.sigma[ok], p.sigma_x[ok],
                [c for c, k in zip(p.ycol, ok, strict=True) if k],
                [s for s, k in zip(p.samples, ok, strict=True) if k], p.xname)
    try:
        first = fit_line(p.x, p.y, p.sigma, p.sigma_x)
        line = fit_line(p.x, p.y, _residual_sigma(p, first.params[1], lags))
    except ValueError as exc:
        return Fit(names, description, reason=f"{what}: {exc}")
    note = "" if line.dof > 0 else "2 points: no residual degrees of freedom, the standard " \
        "errors come from the points' own uncertainties only"
    return Fit(names, description, line, note, line.cov)


def _col(table: pd.DataFrame, name: str) -> np.ndarray:
    if name in table.columns:
        return pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=np.float64)
    return np.full(len(table), np.nan)


def _drag_points(table: pd.DataFrame, ycol: str, samples: list[Samples] | None) -> _Points:
    cl = _col(table, "cl")
    return _Points(_col(table, "cl_sq"), _col(table, ycol), _col(table, f"{ycol}_std"),
                   2.0 * np.abs(cl) * _col(table, "cl_std"), [ycol] * len(table),
                   list(samples) if samples is not None else [None] * len(table), "cl_sq")


def fit_lift(table: pd.DataFrame, samples: list[Samples] | None = None, lags: int = 50) -> Fit:
    """The lift line over the rows with ``lift_point`` True."""
    names, desc = ("cl0", "cla_per_rad"), "CL = CL0 + CLalpha alpha over the steady phases " \
        "with an AoA"
    if table.empty or not np.isfinite(_col(table, "alpha_rad")).any():
        return Fit(names, desc, reason="no steady phase with an aoa (vane) reading and a lift "
                   "coefficient")
    sel = table["lift_point"].fillna(False).astype(bool).to_numpy()
    t = table[sel]
    smp: list[Samples | None] = ([s for s, k in zip(samples, sel, strict=True) if k]
                                 if samples is not None else [None] * len(t))
    p = _Points(_col(t, "alpha_rad"), _col(t, "cl"), _col(t, "cl_std"),
                _col(t, "alpha_std_rad"), ["cl"] * len(t), smp, "alpha")
    return _line(names, desc, p, "lift", lags)


def fit_drag(table: pd.DataFrame, method: str, samples: list[Samples] | None = None,
             lags: int = 50) -> Fit:
    """``CD = CD0 + k <CL^2>`` over the rows with ``cd_<method>``."""
    desc = DRAG_METHODS[method]
    if table.empty or not np.isfinite(_col(table, f"cd_{method}")).any():
        return Fit(("cd0", "k"), desc, reason="no phase gave this method's drag")
    return _line(("cd0", "k"), desc, _drag_points(table, f"cd_{method}", samples),
                 f"method {method}", lags)


def fit_combined(table: pd.DataFrame, glide_method: str, samples: list[Samples] | None = None,
                 lags: int = 50) -> Fit:
    """Glide points of ``glide_method`` and the cruise points in one weighted fit."""
    desc = f"method {glide_method} glides and cruise legs, weighted by their uncertainty"
    if table.empty:
        return Fit(("cd0", "k"), desc, reason="no steady phase")
    parts = [_drag_points(table, c, samples) for c in (f"cd_{glide_method}", "cd_cruise")]
    x, y, sigma, sigma_x = (np.concatenate([getattr(q, f) for q in parts])
                            for f in ("x", "y", "sigma", "sigma_x"))
    p = _Points(x, y, sigma, sigma_x, parts[0].ycol + parts[1].ycol,
                parts[0].samples + parts[1].samples, "cl_sq")
    return _line(("cd0", "k"), desc, p, "drag", lags)
