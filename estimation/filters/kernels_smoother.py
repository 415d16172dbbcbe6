"""The square-root unscented RTS smoother's backward step compiled with numba (cached).

Sarkka, "Unscented Rauch-Tung-Striebel smoother", IEEE Trans. Automatic Control 53(3), 2008,
Algorithm 3.2 (additive noise), in the square-root form of :mod:`estimation.filters.urts`
(its docstring derives the factor)::

    X = sigma(x_k, S_k),  Y_i = f(X_i)                  (the filter's prediction k -> k+1)
    x-, S-  as in the filter's predict                  (:func:`~.kernels_filter.predict_dev_nb`)
    D  = sum_{i>=1} Wc_i (X_i - x_k)(Y_i - x-)^T,   G = D (S- S-^T)^-1
    xs_k = x_k + G (xs_{k+1} - x-)
    Ss_k = tria([sqrt(c) (dX_i - G dY_i)_{i>=1}, G sqrt(Q), G Ss_{k+1}])
           then cholupdate with dX_0 - G dY_0 and weight Wc_0

The model's process function runs before the step in the model's compiled loop
(:func:`estimation.wind.kernel.smooth_loop`).
"""

from __future__ import annotations

import math

from estimation.filters.kernels_filter import predict_dev_nb, sqrt_w0_nb
from estimation.filters.kernels_linalg import FASTMATH, njit, solve_llt_rows
from estimation.filters.kernels_workspace import M_A, M_DX, M_DY, M_GT, M_SP, M_Z, V_DEV, V_XM

__all__ = ["smooth_nb"]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _smoother_gain(xs, xf, dyt, ut, sp, dxt, gt):
    """``gt = G^T`` with ``D^T = sum_{i>=1} Wc_i dY_i dX_i^T``, ``G^T = S-^-T S-^-1 D^T``
    (``sp`` = S-), and the state deviations ``dxt[a, i] = X_i[a] - x_k[a]``."""
    n = xf.shape[0]
    m = 2 * n + 1
    for a in range(n):
        for i in range(m):
            dxt[a, i] = xs[i, a] - xf[a]
    for b in range(n):
        for a in range(n):
            acc = 0.0
            for i in range(1, m):
                acc += ut.wc[i] * dyt[b, i] * dxt[a, i]
            gt[b, a] = acc
    solve_llt_rows(sp, n, gt, n)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _smoothed_factor(dxt, dyt, gt, sq, q, ss_next, n, c, bm, e0, z):
    """The compound matrix of the smoothed square root into ``bm[:n, :3n+q]``:
    ``[c (dX_i - G dY_i)_{i>=1}, G sqrt(Q), G Ss_{k+1}]``, and ``e0 = dX_0 - G dY_0``
    (``gt`` = G^T, the deviations a row per state; ``z`` (n, q + n) work)."""
    m = 2 * n + 1
    for b in range(n):
        for kk in range(q):
            z[b, kk] = sq[b, kk]
        for kk in range(n):
            z[b, q + kk] = ss_next[b, kk] if kk <= b else 0.0
    w = q + n
    for a in range(n):
        for i in range(1, m):
            bm[a, i - 1] = dxt[a, i]
        for kk in range(w):
            bm[a, 2 * n + kk] = 0.0
        e0[a] = dxt[a, 0]
        for b in range(n):
            f = gt[b, a]
            for i in range(1, m):
                bm[a, i - 1] -= f * dyt[b, i]
            e0[a] -= f * dyt[b, 0]
            for kk in range(w):
                bm[a, 2 * n + kk] += f * z[b, kk]
        for i in range(2 * n):
            bm[a, i] *= c


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def smooth_nb(xf, sf, xs, y, x_next, s_next, sq, q, ut, x_out, s_out, ws):
    """One backward step of the square-root unscented RTS smoother
    (:func:`estimation.filters.urts.smooth_step`).

    Parameters
    ----------
    xf, sf : (n,), (n, n)
        The filtered mean and lower square root at k.
    xs, y : (2n+1, n)
        Their sigma points and the sigma points' propagation to k + 1.
    x_next, s_next : (n,), (n, n)
        The smoothed mean and square root at k + 1.
    sq : (n, >= q)
        The step's process-noise square root (its first ``q`` columns).
    ut : :class:`~estimation.filters.kernels_filter.Unscented`
    x_out, s_out : (n,), (n, n)
        The smoothed mean and square root at k (written).
    ws : :class:`~estimation.filters.kernels_filter.Workspace`

    Returns True if a covariance was repaired.
    """
    n = xf.shape[0]
    mats = ws.mats
    xm = ws.vecs[V_XM]
    sp = mats[M_SP]
    dyt = mats[M_DY]
    bad = predict_dev_nb(y, sq, q, ut, xm, sp, dyt, ws)
    dxt = mats[M_DX]
    gt = mats[M_GT]
    _smoother_gain(xs, xf, dyt, ut, sp, dxt, gt)
    for a in range(n):
        acc = 0.0
        for b in range(n):
            acc += gt[b, a] * (x_next[b] - xm[b])
        x_out[a] = xf[a] + acc
    bm = mats[M_A]
    e0 = ws.vecs[V_DEV]
    _smoothed_factor(dxt, dyt, gt, sq, q, s_next, n, math.sqrt(ut.wc[1]), bm, e0, mats[M_Z])
    return sqrt_w0_nb(bm, n, 3 * n + q, e0, 0.0 if ut.mean_state else ut.wc[0], s_out,
                      ws) or bad
