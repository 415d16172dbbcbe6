"""The polar fit of the sensor-corrected CL, CD series and its bounds.

For the non-model-based methods the aerodynamic parameters are least-squares fits of the
selected structure (:mod:`estimation.dragpolar.structure`) to the corrected CL and CD. Their
covariance has three parts::

    Cov(beta) = Cov_MK(beta)  +  J_s Cov(theta_s) J_s^T  +  sum_c sigma_c^2 b_c b_c^T

- ``Cov_MK``: the least-squares covariance corrected for coloured residuals (Morelli & Klein,
  :func:`estimation.regression.colored_residuals.equation_error_covariance`);
- the sensor parameters' covariance (itself Morelli-Klein corrected) carried through the
  correction and the fit, ``J_s = d beta / d theta_s`` by central differences;
- the candidates left out as collinear (:data:`~estimation.dragpolar.structure.CONSIDER_SD`)
  as consider parameters (Schmidt 1966: not estimated, their uncertainty carried).

The thrust model's relative error ``b`` is a regressor of the drag (:func:`thrust_regressor`)
with the prior ``b ~ N(0, sigma_T^2)`` (:func:`prior_update`): where the thrust varies apart
from the drag (climbs and dives) the data estimate it, where it does not (a level turn) the
prior carries its uncertainty into CD0 and k. The model-based methods estimate ``b`` in their
state equations with the same prior (:mod:`estimation.dragpolar.mba`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from estimation.dragpolar.data import PolarData
from estimation.dragpolar.kinematics import coefficients
from estimation.dragpolar.structure import (
    CONSIDER_SD,
    Structure,
    design,
    drag_candidates,
    lift_candidates,
)
from estimation.filters.eudf import jacobian
from estimation.regression.colored_residuals import (
    equation_error_covariance,
    output_error_covariance,
)
from models.types import Array

CORRECTION = "Morelli-Klein residual spectrum (NASA CR-194893, 1994)"


@dataclass(frozen=True)
class AeroFit:
    """Lift and drag coefficients by name, their covariance and how it was made."""

    names: tuple[str, ...]
    values: Array
    covariance: Array
    bounds: dict[str, Any]
    cl: Array
    cd: Array
    alpha: Array
    cl_hat: Array
    cd_hat: Array

    @property
    def std(self) -> Array:
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))


def _fit(data: PolarData, theta: Array, st: Structure):
    cl, cd, al = coefficients(data, theta)
    xl = design(lift_candidates(data, al), st.cl_terms)
    xd = np.column_stack([design(drag_candidates(data, cl, al), st.cd_terms),
                          thrust_regressor(data, al)])
    bl = np.linalg.lstsq(xl, cl, rcond=None)[0]
    bd = np.linalg.lstsq(xd, cd, rcond=None)[0]
    return np.concatenate([bl, bd]), (xl, xd, cl, cd, al, bl, bd)


def thrust_regressor(data: PolarData, alpha: Array) -> Array:
    """``T cos(alpha) / (qbar S)``: with the true thrust ``T / (1 + b)`` the drag computed
    from the modelled ``T`` is ``CD + b T cos(alpha) / (qbar S)`` (to first order in ``b``), so
    this column's coefficient is the thrust model's relative error ``b``."""
    return data.thrust * np.cos(alpha) / data.qs


def prior_update(beta: Array, cov: Array, j: int, sigma: float) -> tuple[Array, Array]:
    """Condition ``(beta, cov)`` on the prior ``beta_j ~ N(0, sigma^2)`` (a Kalman update
    with the pseudo-measurement ``0 = beta_j + v``, ``var(v) = sigma^2``)::

        K = C e_j / (C_jj + sigma^2),  beta' = beta - K beta_j,  C' = C - K e_j^T C
    """
    gain = cov[:, j] / (cov[j, j] + sigma**2)
    beta = beta - gain * beta[j]
    cov = cov - np.outer(gain, cov[j, :])
    return beta, 0.5 * (cov + cov.T)


def polar_fit(data: PolarData, theta: Array, theta_cov: Array | None,
              st: Structure) -> AeroFit:
    """Fit ``st`` to the CL, CD corrected with ``theta`` (module doc for the covariance)."""
    beta, (xl, xd, cl, cd, al, bl, bd) = _fit(data, theta, st)
    el, ed = cl - xl @ bl, cd - xd @ bd
    mk_l, mk_d = equation_error_covariance(xl, el), equation_error_covariance(xd, ed)
    p = beta.size
    cov = np.zeros((p, p))
    cov[:bl.size, :bl.size] = psd(mk_l)
    cov[bl.size:, bl.size:] = psd(mk_d)
    fit_part = cov.copy()
    sens_part = np.zeros_like(cov)
    if theta_cov is not None:
        t7 = theta[:7]
        js = jacobian(lambda t: _fit(data, np.concatenate([t, theta[7:]]), st)[0], t7,
                      rel_step=1e-5)
        sens_part = js @ theta_cov[:7, :7] @ js.T
    struct_part = _structure_consider(data, st, xl, xd, cl, al)
    prior_cov = fit_part + sens_part + struct_part
    beta, cov = prior_update(beta, prior_cov, p - 1, data.thrust_sigma_frac)
    # what the thrust prior took out of each variance (negative: the update narrows)
    thrust_part = cov - prior_cov
    names = (*st.cl_names, *st.cd_names, "thrust_bias_frac")
    bounds = {
        "correction": CORRECTION,
        "lag": {"cl": mk_l.lag, "cd": mk_d.lag},
        "plain_std": dict(zip(names, map(float, np.concatenate([mk_l.plain_std,
                                                                mk_d.plain_std])),
                              strict=True)),
        "colored_ratio": dict(zip(names, map(float, np.concatenate([mk_l.ratio, mk_d.ratio])),
                                  strict=True)),
        "std_parts": {n: {"fit": float(np.sqrt(fit_part[i, i])),
                          "sensor": float(np.sqrt(max(sens_part[i, i], 0.0))),
                          "thrust_update": float(thrust_part[i, i]),
                          "structure": float(np.sqrt(struct_part[i, i]))}
                      for i, n in enumerate(names)},
        "thrust_sigma_frac": data.thrust_sigma_frac,
    }
    return AeroFit(names=names, values=beta, covariance=cov, bounds=bounds, cl=cl, cd=cd,
                   alpha=al, cl_hat=xl @ beta[:bl.size], cd_hat=xd @ beta[bl.size:])


def _structure_consider(data: PolarData, st: Structure, xl: Array, xd: Array, cl: Array,
                        al: Array) -> Array:
    """Consider covariance of the excluded collinear terms (:data:`CONSIDER_SD`): a term
    ``gamma x_c`` left out of a least-squares fit moves the estimate by
    ``(X^T X)^-1 X^T x_c gamma``."""
    lc, dc = lift_candidates(data, al), drag_candidates(data, cl, al)
    nl = xl.shape[1]
    out = np.zeros((nl + xd.shape[1],) * 2)
    for key, _ in st.excluded:
        kind, term = key.split(":", 1)
        sd = CONSIDER_SD.get(key, 0.0)
        if sd == 0.0:
            continue
        x, xc = (xl, lc[term]) if kind == "cl" else (xd, dc[term])
        b = np.linalg.lstsq(x, xc, rcond=None)[0]
        full = np.zeros(out.shape[0])
        if kind == "cl":
            full[:nl] = b
        else:
            full[nl:] = b
        out += sd**2 * np.outer(full, full)
    return out


def psd(mk) -> Array:
    """The Morelli-Klein covariance made positive semi-definite: the truncated lag sum can
    give small negative eigenvalues (negative autocorrelation at some lags); they are set to
    zero, and a variance that comes out zero takes the plain (white) bound instead."""
    w, v = np.linalg.eigh(0.5 * (mk.covariance + mk.covariance.T))
    cov = (v * np.maximum(w, 0.0)) @ v.T
    d = np.diag(cov).copy()
    small = ~(d > 0.0)
    if np.any(small):
        cov[np.diag_indices_from(cov)] = np.where(small, mk.plain_std**2, d)
    return cov


def sensor_covariance(sens: Array, resid: Array, r_var: Array) -> tuple[Array, Array, int]:
    """Morelli-Klein covariance of the consistency model's parameters (output-error form):
    ``(covariance, std, lag)``, the covariance made positive semi-definite (:func:`psd`)."""
    mk = output_error_covariance(sens, resid, r_var)
    cov = psd(mk)
    return cov, np.sqrt(np.diag(cov)), mk.lag
