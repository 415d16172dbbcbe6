"""Output-error method with Levenberg-Marquardt and Cramer-Rao bounds (the SOEM core).

The stabilised output-error method (SOEM) of Girija et al. (Defence Science Journal 51(1),
2001) feeds measured states into the model's equations instead of integrating them (the
"artificial stabilisation" that keeps an unstable or long record from diverging); the
``predict`` function passed here does that, so this module only solves the estimation.

Cost (Maine & Iliff, *Identification of Dynamic Systems*, NASA RP-1138, 1985, ch. 5)::

    J(theta) = 1/2 sum_k e_k^T R^-1 e_k,    e_k = z_k - y_k(theta)

minimised by Levenberg-Marquardt (:func:`scipy.optimize.least_squares`, MINPACK) on the
whitened residuals ``R^{-1/2} e``, alternating with the noise estimate
``R = diag(1/N sum_k e_k e_k^T)`` ("relaxation") until the cost settles. The Cramer-Rao
bounds are ``sqrt(diag(M^-1))`` with the Fisher information ``M = sum_k S_k^T R^-1 S_k``,
``S_k = dy_k / dtheta`` (Maine & Iliff sec. 4.3).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from models.types import Array


@dataclass(frozen=True)
class OutputErrorResult:
    """Estimate, Cramer-Rao standard deviations, noise covariance (diagonal), cost."""

    theta: Array
    crb_std: Array
    r_diag: Array
    cost: float
    iterations: int
    residuals: Array


def output_error(
    predict: Callable[[Array], Array],
    z: ArrayLike,
    theta0: ArrayLike,
    max_relaxations: int = 5,
    tol: float = 1e-6,
) -> OutputErrorResult:
    """Fit ``predict(theta)`` (shape (N, m)) to the measurements ``z`` (N, m).

    Raises
    ------
    ValueError
        If ``z`` has non-finite values or ``predict(theta0)`` has another shape.
    """
    zm = np.asarray(z, dtype=float)
    if zm.ndim == 1:
        zm = zm[:, None]
    if not np.all(np.isfinite(zm)):
        raise ValueError("z: measurements contain NaN or inf (trim them first)")
    th = np.asarray(theta0, dtype=float).ravel()
    if max_relaxations < 1:
        raise ValueError(f"max_relaxations: must be >= 1, got {max_relaxations!r}")
    y0 = np.asarray(predict(th), dtype=float)
    if y0.shape != zm.shape and y0.size != zm.size:
        raise ValueError(f"predict: returned shape {y0.shape}, measurements are {zm.shape}")
    r = np.maximum(np.mean((zm - y0.reshape(zm.shape)) ** 2, axis=0), 1e-300)
    cost_old = np.inf
    n_iter = 0
    for _ in range(max_relaxations):
        w = 1.0 / np.sqrt(r)

        def resid(t: Array, w: Array = w) -> Array:
            return ((zm - np.asarray(predict(t)).reshape(zm.shape)) * w).ravel()

        sol = least_squares(resid, th, method="lm", x_scale="jac")
        th = sol.x
        n_iter += int(sol.nfev)
        e = zm - np.asarray(predict(th)).reshape(zm.shape)
        r = np.maximum(np.mean(e**2, axis=0), 1e-300)
        cost = 0.5 * float(np.sum(e**2 / r))
        if abs(cost_old - cost) <= tol * max(cost, 1.0):
            break
        cost_old = cost
    info = sol.jac.T @ sol.jac  # whitened with the R of the last solve (J^T R^-1 J)
    crb = np.sqrt(np.diag(np.linalg.pinv(info)))
    e = zm - np.asarray(predict(th)).reshape(zm.shape)
    return OutputErrorResult(theta=th, crb_std=crb, r_diag=r, cost=0.5 * float(np.sum(e**2 / r)),
                             iterations=n_iter, residuals=e)
