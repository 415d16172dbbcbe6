"""Aerodynamic model structure: candidate regressors for CL and CD, and their selection.

The model of Girija et al. (2001) and of Raol, Girija & Singh (*Modelling and Parameter
Estimation of Dynamic Systems*, IEE 2004, ch. 9, eqs. 9.65-9.66)::

    CL = CL0 + CL_alpha alpha + CL_q q c / (2 V) + CL_de delta_e + CL_alpha2 alpha^2
    CD = CD0 + k CL^2 + CD_alpha2 alpha^2 + CD_M (M - M_ref) + CD_CL CL

``alpha`` and ``CL^2`` are always in (the lift line and the polar are what is reported);
estimation before modelling (EBM) picks the others by stepwise regression
(:func:`select`), and the model-based methods and the final polar fits of the other methods
use the structure it selects. ``q c/(2V)`` needs the mean chord; ``delta_e`` the elevator
column. ``M_ref`` is the record's mean Mach.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from estimation.dragpolar.data import PolarData
from models.types import Array

CL_TERMS = ("alpha", "qhat", "delta_e", "alpha^2")
CD_TERMS = ("CL^2", "alpha^2", "Mach", "CL")
CL_FORCED, CD_FORCED = ("alpha",), ("CL^2",)
# coefficient names in the result, per term
CL_NAMES = {"const": "cl0", "alpha": "cl_alpha", "qhat": "cl_q", "delta_e": "cl_de",
            "alpha^2": "cl_alpha2"}
CD_NAMES = {"const": "cd0", "CL^2": "k", "alpha^2": "cd_alpha2", "Mach": "cd_mach",
            "CL": "cd_cl"}


VIF_MAX = 10.0
"""Largest variance inflation factor of a term in the selected model (tolerance 0.1; Klein &
Morelli, *Aircraft System Identification*, AIAA 2006, sec. 5.4, on collinear regressors;
Belsley, Kuh & Welsch, *Regression Diagnostics*, Wiley 1980)."""
CONSIDER_SD = {"cd:alpha^2": 0.1, "cd:CL": 0.005, "cd:Mach": 0.0, "cl:qhat": 5.0,
               "cl:delta_e": 0.3, "cl:alpha^2": 0.5}
"""1-sigma of an excluded (collinear) term's coefficient: the data cannot separate it from the
reported ones, so its plausible size widens their bounds (an alpha^2 drag of 0.1 /rad^2
moves k by 0.1 / CL_alpha^2, about 5 % of a fighter's k) -- a consider parameter in the
non-model-based fits, a prior in the model-based ones. These are judgement, and the alpha^2
value was raised from 0.05 after the mismatch benchmark (whose truth draws 0.05-0.1 /rad^2)
covered k in only 75-80 % of 20 wind-up turns at Mach 0.6 with it: set them from the
aircraft's wind-tunnel data (the departure of its polar from CD0 + k CL^2, its CL_q and
CL_de) where there are any."""


@dataclass(frozen=True)
class Structure:
    """The selected terms of the lift and drag models (besides the constants), and the
    candidates left out as collinear with the selected ones (``excluded``: ``"cd:alpha^2"``
    -> its VIF), which the bounds carry as consider parameters."""

    cl_terms: tuple[str, ...] = CL_FORCED
    cd_terms: tuple[str, ...] = CD_FORCED
    excluded: tuple[tuple[str, float], ...] = ()

    @property
    def cl_names(self) -> tuple[str, ...]:
        return ("cl0", *(CL_NAMES[t] for t in self.cl_terms))

    @property
    def cd_names(self) -> tuple[str, ...]:
        return ("cd0", *(CD_NAMES[t] for t in self.cd_terms))

    def to_dict(self) -> dict[str, Any]:
        return {"cl": list(self.cl_terms), "cd": list(self.cd_terms),
                "excluded_collinear": {k: v for k, v in self.excluded}}


def lift_candidates(data: PolarData, alpha: Array) -> dict[str, Array]:
    """The lift regressors available in ``data`` (``qhat`` only with a chord, ``delta_e``
    only with an elevator column)."""
    out = {"alpha": alpha, "alpha^2": alpha**2}
    if np.isfinite(data.chord_m):
        out["qhat"] = data.q * data.chord_m / (2.0 * data.airspeed)
    if data.has_elevator:
        out["delta_e"] = data.elevator
    return {t: out[t] for t in CL_TERMS if t in out}


MACH_SPAN_MIN = 0.02
"""Smallest Mach range over the record for a Mach term to be a candidate: CD0(M) and k(M)
change over tenths of Mach; over a span of thousandths (an autothrottle holding Mach) a
"Mach effect" is indistinguishable from any other slow drift of the record (airspeed noise,
the thrust lag, unmodelled terms), and a stepwise F test enters it for those."""


def drag_candidates(data: PolarData, cl: Array, alpha: Array) -> dict[str, Array]:
    """The drag regressors (``Mach`` about the record's mean, only where the record's Mach
    span reaches :data:`MACH_SPAN_MIN`)."""
    out = {"CL^2": cl**2, "alpha^2": alpha**2, "CL": cl}
    if np.ptp(data.mach) >= MACH_SPAN_MIN:
        out["Mach"] = data.mach - np.mean(data.mach)
    return {t: out[t] for t in CD_TERMS if t in out}


def design(cands: dict[str, Array], terms: tuple[str, ...]) -> Array:
    """``[1, x_term, ...]`` columns for ``terms``."""
    n = next(iter(cands.values())).size
    return np.column_stack([np.ones(n), *(cands[t] for t in terms)])


def vif(cands: dict[str, Array], terms: tuple[str, ...]) -> dict[str, float]:
    """Variance inflation factors ``1 / (1 - R_j^2)`` of ``terms`` (with an intercept)."""
    if len(terms) < 2:
        return {t: 1.0 for t in terms}
    x = np.column_stack([cands[t] for t in terms])
    corr = np.corrcoef(x.T)
    try:
        inv = np.linalg.inv(corr)
    except np.linalg.LinAlgError:
        return {t: float("inf") for t in terms}
    return {t: float(v) for t, v in zip(terms, np.diag(inv), strict=True)}


def _screen(cands: dict[str, Array], forced: tuple[str, ...], order, kind: str):
    """Candidates collinear (VIF > :data:`VIF_MAX`) with the forced terms together with the
    candidates already excluded: a term that is a near-combination of an excluded one and the
    forced ones would enter as its proxy (with alpha^2 excluded against CL^2, a linear CL
    term takes up alpha^2's projection)."""
    pool = dict(cands)
    excluded: list[tuple[str, float]] = []
    for t in order:
        if t in forced or t not in cands:
            continue
        against = (*forced, *(k.split(":", 1)[1] for k, _ in excluded), t)
        v = vif(cands, against)[t]
        if v > VIF_MAX:
            excluded.append((f"{kind}:{t}", v))
            del pool[t]
    return pool, excluded


def _select_one(y: Array, cands: dict[str, Array], forced: tuple[str, ...], order, kind: str,
                f_enter: float, f_remove: float):
    """Stepwise over the candidates that are not collinear (VIF <= VIF_MAX) with the rest."""
    from estimation.regression import stepwise

    pool, excluded = _screen(cands, forced, order, kind)
    while True:
        sw = stepwise(y, pool, f_enter=f_enter, f_remove=f_remove, colored=True)
        terms = (*forced, *(t for t in order if t in sw.terms and t not in forced))
        v = vif(pool, terms)
        worst = max((t for t in terms if t not in forced), key=lambda t: v[t], default=None)
        if worst is None or v[worst] <= VIF_MAX:
            break
        excluded.append((f"{kind}:{worst}", v[worst]))
        del pool[worst]
    return terms, tuple(excluded), [s.__dict__ for s in sw.steps]


def select(data: PolarData, cl: Array, cd: Array, alpha: Array, *, f_enter: float = 4.0,
           f_remove: float = 3.9):
    """Stepwise regression of CL and CD over the candidates, F judged on the effective
    number of independent samples (:func:`estimation.regression.stepwise`, ``colored``);
    a candidate collinear with the forced terms (and those already excluded) is not offered
    (:func:`_screen`), and a term whose VIF in the selected model exceeds :data:`VIF_MAX` is
    taken out of the candidates (and the selection rerun); both are recorded as excluded.

    Returns ``(Structure, cl_steps, cd_steps)`` with the step tables as lists of dicts.
    """
    lc = lift_candidates(data, alpha)
    dc = drag_candidates(data, cl, alpha)
    cl_terms, ex_l, cl_steps = _select_one(cl, lc, CL_FORCED, CL_TERMS, "cl", f_enter,
                                           f_remove)
    cd_terms, ex_d, cd_steps = _select_one(cd, dc, CD_FORCED, CD_TERMS, "cd", f_enter,
                                           f_remove)
    return Structure(cl_terms, cd_terms, ex_l + ex_d), cl_steps, cd_steps
