"""Fixed-interval smoothing: the Fraser-Potter two-filter combination and the RTS smoother.

Fraser-Potter (Fraser & Potter 1969): at each grid time ``k`` the forward *update*
``(x_f, P_f) = (x_{k|k}, P_{k|k})`` (data up to and including ``t_k``) is combined with the
backward *prediction* ``(x_b, P_b) = (x_{k|k+1}, P_{k|k+1})`` (data strictly after ``t_k``),
so each measurement counts once::

    P = (P_f^-1 + P_b^-1)^-1,    x = P (P_f^-1 x_f + P_b^-1 x_b)

computed in the algebraically equal form that needs no inverse of a diffuse ``P_b``::

    G = P_f (P_f + P_b)^-1,   x = x_f + G (x_b - x_f),   P = P_f - G P_f  (= G P_b)

Rauch-Tung-Striebel (Rauch, Tung & Striebel 1965), from the forward pass alone::

    C_k   = P_{k|k} F_{k+1}^T P_{k+1|k}^-1
    x^s_k = x_{k|k} + C_k (x^s_{k+1} - x_{k+1|k})
    P^s_k = P_{k|k} + C_k (P^s_{k+1} - P_{k+1|k}) C_k^T

where ``F_{k+1}`` is the Jacobian of the step ``k -> k+1`` (``FilterHistory.F[k+1]``). For a
linear-Gaussian model with an uninformative backward prior the two give the same estimate.

The backward pass must not carry the forward pass's information: the combination assumes
the two are independent, so a backward prior ``N(m, P_b0)`` centred on a forward estimate is
counted twice, with weight ``P_b0^-1`` -- negligible only if ``P_b0`` is much wider than
what the forward pass knows *in every direction* (including the ones no measurement
observes, where the forward pass knows only its own prior). See
:func:`estimation.reconstruction.reconstruct.backward_prior`.

References
----------
.. [FP] D. C. Fraser and J. E. Potter, "The optimum linear smoother as a combination of two
   optimum linear filters", *IEEE Trans. Autom. Control* 14(4), 387-390, 1969.
.. [RTS] H. E. Rauch, F. Tung and C. T. Striebel, "Maximum likelihood estimates of linear
   dynamic systems", *AIAA J.* 3(8), 1445-1450, 1965.
.. [Simon] D. Simon, *Optimal State Estimation*, Wiley, 2006, sec. 9.4.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimation.filters.ekf import FilterHistory

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SmoothedHistory:
    """Smoothed estimate ``x[k]`` with covariance ``P[k]`` at the grid times ``t``."""

    t: Array
    x: Array
    P: Array
    method: str

    @property
    def sigma(self) -> Array:
        """1-sigma of every state, shape (N, n)."""
        return np.sqrt(np.maximum(np.einsum("kii->ki", self.P), 0.0))


def fraser_potter(forward: FilterHistory, backward: FilterHistory,
                  difference: Callable[[Array, Array], Array] | None = None,
                  normalize: Callable[[Array], Array] | None = None) -> SmoothedHistory:
    """Combine a forward and a backward pass over one grid (module docstring).

    Parameters
    ----------
    forward, backward : FilterHistory
        From :func:`estimation.filters.ekf.run_ekf` with ``backward=False`` / ``True``.
    difference : callable, optional
        ``difference(x_b, x_f)`` in place of ``x_b - x_f`` (e.g. wrapped angles).
    normalize : callable, optional
        Applied to each combined state (e.g. quaternion renormalisation).

    Raises
    ------
    ValueError
        If the passes are not a forward and a backward pass over the same grid.
    """
    if forward.direction != "forward" or backward.direction != "backward":
        raise ValueError("fraser_potter: needs (forward, backward) passes, got "
                         f"({forward.direction}, {backward.direction})")
    if forward.t.shape != backward.t.shape or not np.allclose(forward.t, backward.t):
        raise ValueError("fraser_potter: the two passes are on different time grids")
    xf, Pf = forward.x_post, forward.P_post
    xb, Pb = backward.x_prior, backward.P_prior
    x, P = np.empty_like(xf), np.empty_like(Pf)
    for k in range(xf.shape[0]):
        # G = P_f (P_f + P_b)^-1, solved with symmetric diagonal scaling D (states of very
        # different units): G = P_f D (D (P_f + P_b) D)^-1 D
        dsc = 1.0 / np.sqrt(np.maximum(np.diag(Pf[k] + Pb[k]), np.finfo(float).tiny))
        S = (Pf[k] + Pb[k]) * np.outer(dsc, dsc)
        G = (np.linalg.solve(S, (Pf[k] * dsc).T) * dsc[:, None]).T
        d = difference(xb[k], xf[k]) if difference is not None else xb[k] - xf[k]
        xk = xf[k] + G @ d
        x[k] = normalize(xk) if normalize is not None else xk
        Pk = Pf[k] - G @ Pf[k]
        P[k] = 0.5 * (Pk + Pk.T)
    return SmoothedHistory(t=forward.t, x=x, P=P, method="fraser-potter")


def rts(forward: FilterHistory) -> SmoothedHistory:
    """Rauch-Tung-Striebel smoother over a forward pass (module docstring)."""
    if forward.direction != "forward":
        raise ValueError(f"rts: needs a forward pass, got {forward.direction}")
    N = forward.t.size
    x, P = forward.x_post.copy(), forward.P_post.copy()
    for k in range(N - 2, -1, -1):
        F = forward.F[k + 1]
        C = np.linalg.solve(forward.P_prior[k + 1], F @ forward.P_post[k]).T
        x[k] = forward.x_post[k] + C @ (x[k + 1] - forward.x_prior[k + 1])
        Pk = forward.P_post[k] + C @ (P[k + 1] - forward.P_prior[k + 1]) @ C.T
        P[k] = 0.5 * (Pk + Pk.T)
    return SmoothedHistory(t=forward.t, x=x, P=P, method="rts")
