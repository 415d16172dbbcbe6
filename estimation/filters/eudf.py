"""Extended U-D filter (EUDF): the U-D filter on a nonlinear model with augmented parameters.

The state may be augmented with constant parameters (sensor scale factors and biases,
aerodynamic derivatives), modelled as random walks; the filter then estimates them with the
states [Girija]_. The propagation and measurement functions are linearised about the current
estimate by central differences; the U-D recursions are those of :mod:`estimation.filters.ud`.

References
----------
.. [Girija] G. Girija, Basappa, J. R. Raol and Padma Madhuranath, "Estimation methods for
   determination of drag characteristics of fly-by-wire aircraft", *Defence Science
   Journal* 51(1), 83-92, 2001 (EUDF-NMBA / EUDF-MBA).
.. [Bierman] G. J. Bierman, *Factorization Methods for Discrete Sequential Estimation*, 1977.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation.filters.ud import measurement_update, thornton_predict, ud_init

Array = NDArray[np.float64]
StepFn = Callable[[Array, int], Array]


def jacobian(fun: Callable[[Array], Array], x: Array, rel_step: float = 1e-6) -> Array:
    """Central-difference Jacobian ``d fun / d x`` at ``x``: the derivative along the last
    axis, so a function of shape ``(m,)`` gives ``(m, n)`` and one of ``(N, m)`` gives
    ``(N, m, n)`` (step ``rel_step * max(1, |x_i|)``)."""
    cols = []
    for i in range(x.size):
        h = rel_step * max(1.0, abs(x[i]))
        e = np.zeros_like(x)
        e[i] = h
        cols.append((fun(x + e) - fun(x - e)) / (2.0 * h))
    return np.stack(cols, axis=-1)


@dataclass(frozen=True)
class EUDFResult:
    """Estimates ``x[k]`` after each measurement, their standard deviations, innovations."""

    x: Array
    std: Array
    innovations: Array


def eudf(
    zs: ArrayLike,
    hx: StepFn,
    R: ArrayLike,
    x0: ArrayLike,
    P0: ArrayLike,
    Q: ArrayLike | None = None,
    fx: StepFn | None = None,
    fx_jacobian: Callable[[Array, int], Array] | None = None,
    hx_jacobian: Callable[[Array, int], Array] | None = None,
) -> EUDFResult:
    """Run the extended U-D filter.

    Model: ``x_k = f(x_{k-1}, k) + w``, ``cov(w) = Q``; ``z_k = h(x_k, k) + v``,
    ``cov(v) = R``. Each step: ``x^- = f(x, k)``, ``Phi = df/dx``, Thornton time update of
    ``U, d``; then the linearised measurement ``H = dh/dx (x^-)`` and the Bierman update with
    the innovation ``z_k - h(x^-, k)`` (the extended Kalman filter in U-D form).

    ``fx=None`` means constant states (parameter estimation); ``Q=None`` means ``Q = 0``.
    NaN elements of a row of ``zs`` are left out of that step's update (a slower sensor).
    ``fx_jacobian(x, k)`` and ``hx_jacobian(x, k)`` replace the central differences where
    given (e.g. compiled ones).
    """
    z = np.asarray(zs, dtype=float)
    if z.ndim == 1:
        z = z[:, None]
    state = ud_init(x0, P0)
    n = state.x.size
    q = np.zeros((n, n)) if Q is None else np.asarray(Q, dtype=float)
    r = np.atleast_2d(np.asarray(R, dtype=float))
    if r.shape != (z.shape[1], z.shape[1]):
        raise ValueError(f"R: expected shape ({z.shape[1]}, {z.shape[1]}), got {r.shape}")
    xs = np.empty((z.shape[0], n))
    sd = np.empty_like(xs)
    innov = np.full(z.shape, np.nan)
    for k in range(z.shape[0]):
        if fx is not None or Q is not None:
            if fx is None:
                state = thornton_predict(state, np.eye(n), q)
            else:
                xp = fx(state.x, k)
                phi = (fx_jacobian(state.x, k) if fx_jacobian is not None
                       else jacobian(functools.partial(_at_step, fx, k), state.x))
                state = thornton_predict(state, phi, q, x_pred=xp)
        ok = np.isfinite(z[k])
        if ok.any():
            pred = hx(state.x, k)
            hj = (hx_jacobian(state.x, k) if hx_jacobian is not None
                  else jacobian(functools.partial(_at_step, hx, k), state.x))[ok]
            innov[k, ok] = z[k, ok] - pred[ok]
            # linearised: z - h(x^-) = H (x - x^-)  ->  pseudo-measurement H x = z - h + H x^-
            state = measurement_update(state, hj, r[np.ix_(ok, ok)],
                                       innov[k, ok] + hj @ state.x)
        xs[k] = state.x
        sd[k] = np.sqrt(np.einsum("ij,j,ij->i", state.U, state.d, state.U))
    return EUDFResult(x=xs, std=sd, innovations=innov)


def _at_step(f: StepFn, k: int, x: Array) -> Array:
    """``f(x, k)`` with the step bound first (for the finite-difference Jacobian)."""
    return f(x, k)
