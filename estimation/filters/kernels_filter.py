"""The square-root UKF's filter step compiled with numba (cached): sigma points, prediction,
gated measurement update.

Van der Merwe & Wan, "The square-root unscented Kalman filter for state and
parameter-estimation", ICASSP 2001, Algorithm 3.1 (additive noise), the algorithm of
:mod:`estimation.filters.srukf` (its docstring has the gating and the mean-state option);
``S`` lower triangular, ``P = S S^T``, ``c = Wc_i`` (i >= 1)::

    sigma points   X_0 = x,  X_i = x + gamma S_i,  X_n+i = x - gamma S_i      (:func:`sigma_nb`)
    predict        x- = sum_i Wm_i Y_i   (mean_state: Y_0),   Y_i = f(X_i)   (:func:`predict_nb`)
                   S- = tria([sqrt(c) (Y_1..2n - x-), sqrt(Q)]),
                   S- = cholupdate(S-, Y_0 - x-, Wc_0)
    update         z- = sum_i Wm_i Z_i   (mean_state: Z_0),   Z_i = h(X_i)   (:func:`update_nb`)
                   Sz = tria([sqrt(c) (Z_1..2n - z-), sqrt(R)]),
                   Sz = cholupdate(Sz, Z_0 - z-, Wc_0)
                   Pxz = sum_i Wc_i (X_i - x-)(Z_i - z-)^T,   K = (Pxz / Sz^T) / Sz
                   x = x- + K (z - z-),   S = cholupdate(S-, K Sz, -1)

The model's process and measurement functions run between these steps in the model's own
compiled loop (:mod:`estimation.wind.kernel`). Parameters travel in named tuples:
:class:`Unscented` (weights, gamma, mean-state option), :class:`Gates` (gate configuration),
:class:`GateState` (the gates' running state and record) and :class:`Workspace` (scratch
space from :func:`~estimation.filters.kernels_workspace.workspace`). Tuples of scalars
cost nothing in numba; a tuple holding arrays costs a reference count per array each time
it is bound, so the arrays of the scratch space are stacked (``mats``, ``vecs``) and the
tuples are passed to inlined functions only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from estimation.filters.kernels_gate import Gates, GateState, gate_nb
from estimation.filters.kernels_linalg import (
    FASTMATH,
    axpy_rows,
    chol_nb,
    cholupdate_nb,
    downdate_nb,
    njit,
    repair_nb,
    solve_llt_rows,
    tria_inplace_nb,
    tria_nb,
)
from estimation.filters.kernels_workspace import (
    M_A,
    M_DX,
    M_DY,
    M_DZ,
    M_E,
    M_KT,
    M_LR,
    M_RSUB,
    M_S0,
    M_SZ,
    M_UM,
    M_VT,
    M_W,
    V_DEV,
    V_KEEP,
    V_RSC,
    V_V,
    V_ZM,
    Workspace,
    workspace,
)

__all__ = ["GateState", "Gates", "Unscented", "Workspace", "mean_nb", "predict_dev_nb",
           "predict_nb", "sigma_nb", "sqrt_w0_nb", "update_nb", "workspace"]
"""(``Gates``, ``GateState``, ``Workspace`` and ``workspace`` re-exported from
:mod:`~estimation.filters.kernels_gate` and :mod:`~estimation.filters.kernels_workspace`.)"""


class Unscented(NamedTuple):
    """The unscented transform of a filter (:class:`estimation.filters.sigma.SigmaWeights`)."""

    wm: NDArray[np.float64]
    """(2n+1,) mean weights ``Wm_i``."""
    wc: NDArray[np.float64]
    """(2n+1,) covariance weights ``Wc_i``."""
    gamma: float
    """The sigma-point spread ``sqrt(n + lambda)``."""
    mean_state: bool
    """Predict the mean from the mean state (``Y_0``, ``Z_0``) rather than the weighted mean."""


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def sigma_nb(x, s, gamma, out):
    """``out[:2n+1, :n]`` = the sigma points ``X_0 = x``, ``X_i = x + gamma S_i``,
    ``X_n+i = x - gamma S_i`` of the mean ``x`` (n,) and lower square root ``s`` (columns
    ``S_i``)."""
    n = x.shape[0]
    for j in range(n):
        out[0, j] = x[j]
    for i in range(n):
        for j in range(n):
            d = gamma * s[j, i]
            out[1 + i, j] = x[j] + d
            out[1 + n + i, j] = x[j] - d


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def sqrt_w0_nb(a, n, m, dev0, wc0, low, ws):
    """``low = tria(a[:n, :m])``, then ``low = cholupdate(low, sqrt|Wc_0| dev0, sign Wc_0)``;
    True if the covariance had to be repaired (from ``a a^T + Wc_0 dev0 dev0^T``). ``a`` is
    overwritten unless ``wc0`` != 0 (when a failed update needs it for the repair)."""
    if wc0 == 0.0:
        tria_inplace_nb(a, n, m, low)
        return False
    tria_nb(a, n, m, low, ws.mats[M_W])
    nonzero = False
    for i in range(n):
        if dev0[i] != 0.0:
            nonzero = True
    if not nonzero:
        return False
    v = ws.vecs[V_V]
    r = math.sqrt(abs(wc0))
    for i in range(n):
        v[i] = r * dev0[i]
    if cholupdate_nb(low, n, v, wc0):
        return False
    p = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = wc0 * dev0[i] * dev0[j]
            for k in range(m):
                acc += a[i, k] * a[j, k]
            p[i, j] = acc
    repair_nb(p, n, low)
    return True


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def mean_nb(y, ut, x_out):
    """The predicted mean ``x- = sum_i Wm_i Y_i`` of the sigma points ``y`` (2n+1, n), or
    ``Y_0`` with the mean-state option, into ``x_out[:n]``."""
    n = y.shape[1]
    m = 2 * n + 1
    for j in range(n):
        x_out[j] = y[0, j] if ut.mean_state else 0.0
    if not ut.mean_state:
        for i in range(m):
            for j in range(n):
                x_out[j] += ut.wm[i] * y[i, j]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def predict_dev_nb(y, sq, q, ut, x_out, s_out, dyt, ws):
    """:func:`predict_nb`, keeping the deviations of the sigma points from the predicted
    mean, ``dyt[j, i] = Y_i[j] - x-[j]`` (the smoother needs them)."""
    n = y.shape[1]
    m = 2 * n + 1
    mean_nb(y, ut, x_out)
    for j in range(n):
        for i in range(m):
            dyt[j, i] = y[i, j] - x_out[j]
    a = ws.mats[M_A]
    c = math.sqrt(ut.wc[1])
    dev0 = ws.vecs[V_DEV]
    for j in range(n):
        for i in range(1, m):
            a[j, i - 1] = c * dyt[j, i]
        for k in range(q):
            a[j, 2 * n + k] = sq[j, k]
        dev0[j] = dyt[j, 0]
    return sqrt_w0_nb(a, n, 2 * n + q, dev0, 0.0 if ut.mean_state else ut.wc[0], s_out, ws)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def predict_nb(y, sq, q, ut, x_out, s_out, ws):
    """The prediction from the propagated sigma points ``y`` (2n+1, n) and the
    process-noise square root ``sq[:n, :q]``::

        x- = sum_i Wm_i Y_i,   S- = tria([sqrt(c) (Y_1..2n - x-), sqrt(Q)]),
        S- = cholupdate(S-, Y_0 - x-, Wc_0)

    into ``x_out[:n]``, ``s_out[:n, :n]``; True if the covariance was repaired."""
    return predict_dev_nb(y, sq, q, ut, x_out, s_out, ws.mats[M_DY], ws)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _finite_components(z, k, comps):
    """The indices of row ``k``'s finite measurements into ``comps``; returns their number."""
    p = 0
    for j in range(z.shape[1]):
        if math.isfinite(z[k, j]):
            comps[p] = j
            p += 1
    return p


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _predicted_measurement(zs, comps, p, ut, zm, dz):
    """``z- = sum_i Wm_i Z_i`` (mean_state: ``Z_0``) into ``zm[comps[:p]]`` and the deviations
    ``dz[j, i] = Z_i[j] - z-[j]`` (a row per component, a column per sigma point)."""
    m = zs.shape[0]
    for jj in range(p):
        j = comps[jj]
        if ut.mean_state:
            zm[j] = zs[0, j]
        else:
            acc = 0.0
            for i in range(m):
                acc += ut.wm[i] * zs[i, j]
            zm[j] = acc
        for i in range(m):
            dz[j, i] = zs[i, j] - zm[j]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _innovation_sqrt(dz, m, comps, p, r, rsc, ut, sz, ws):
    """``Sz = tria([sqrt(c) (Z_1..2n - z-), sqrt(R)])``, ``Sz = cholupdate(Sz, Z_0 - z-,
    Wc_0)`` into ``sz[:p, :p]`` for the deviations ``dz[comps[:p], :m]`` and ``R``, component
    i's noise scaled by ``rsc[i]`` (the inflating gate); True if repaired."""
    n2 = m - 1
    a = ws.mats[M_A]
    rsub = ws.mats[M_RSUB]
    lr = ws.mats[M_LR]
    for i in range(p):
        for j in range(p):
            rsub[i, j] = r[comps[i], comps[j]] * math.sqrt(rsc[i] * rsc[j])
    chol_nb(rsub, p, lr)
    c = math.sqrt(ut.wc[1])
    dev0 = ws.vecs[V_DEV]
    for i in range(p):
        ci = comps[i]
        for k in range(1, m):
            a[i, k - 1] = c * dz[ci, k]
        for j in range(p):
            a[i, n2 + j] = lr[i, j] if j <= i else 0.0
        dev0[i] = dz[ci, 0]
    return sqrt_w0_nb(a, p, n2 + p, dev0, 0.0 if ut.mean_state else ut.wc[0], sz, ws)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _cross_cov_t(xs, x, dz, comps, p, ut, ct, dxt):
    """``ct[:p, :n] = Pxz^T = sum_{i>=1} Wc_i (Z_i - z-)[comps] (X_i - x-)^T``, the transposed
    cross covariance: inner products over the sigma points of the rows of ``dz`` and of the
    state deviations, kept in ``dxt[:n, :2n+1]``. (``Wc_0`` multiplies ``X_0 - x- = 0``.)"""
    n = x.shape[0]
    m = 2 * n + 1
    for a in range(n):
        for i in range(m):
            dxt[a, i] = xs[i, a] - x[a]
    for jj in range(p):
        cj = comps[jj]
        for a in range(n):
            acc = 0.0
            for i in range(1, m):
                acc += ut.wc[i] * dz[cj, i] * dxt[a, i]
            ct[jj, a] = acc


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _apply_gain(x, s, z, k, zm, comps, p, kt, sz, ws):
    """The state and square-root covariance updates in place of ``x``, ``s`` from the
    transposed cross covariance ``kt[:p, :n]`` (turned into the gain's transpose ``K^T``)
    and the innovation square root ``sz[:p, :p]``::

        K = (Pxz / Sz^T) / Sz,   x += K (z - z-),   U = K Sz,   S = cholupdate(S, U, -1)

    (one downdate per column of ``U``, repaired from ``S S^T - U U^T`` if one fails);
    returns the number of repairs."""
    n = x.shape[0]
    mats = ws.mats
    solve_llt_rows(sz, p, kt, n)  # K^T = Sz^-T Sz^-1 Pxz^T
    work = mats[M_E]
    for a in range(n):
        work[0, a] = 0.0
    for jj in range(p):
        axpy_rows(work, 0, kt, jj, z[k, comps[jj]] - zm[comps[jj]], 0, n)
    for a in range(n):
        x[a] += work[0, a]
    umt = mats[M_UM]  # U^T = (K Sz)^T, a row per downdate
    for jj in range(p):
        for a in range(n):
            umt[jj, a] = 0.0
        for kk in range(jj, p):
            axpy_rows(umt, jj, kt, kk, sz[kk, jj], 0, n)
    s0 = mats[M_S0]
    for i in range(n):
        for j in range(i + 1):
            s0[i, j] = s[i, j]
    if downdate_nb(s, n, umt, p, mats[M_VT]):
        return 0
    pm = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for kk in range(min(i, j) + 1):
                acc += s0[i, kk] * s0[j, kk]
            for kk in range(p):
                acc -= umt[kk, i] * umt[kk, j]
            pm[i, j] = acc
    repair_nb(pm, n, s)
    return 1


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _keep_gated(comps, rsc, keep, p):
    """Drop the components whose group the gate rejected (``keep`` 0) from ``comps`` and
    ``rsc``; returns how many are left."""
    q = 0
    for jj in range(p):
        if keep[jj] > 0.5:
            comps[q] = comps[jj]
            rsc[q] = rsc[jj]
            q += 1
    return q


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def update_nb(t, k, x, s, xs, zs, z, r, ut, gates, state, ws):
    """Gated measurement update in place of ``x`` (n,), ``s`` (n, n) at time ``t`` from the
    sigma points ``xs`` (2n+1, n) and their measurements ``zs`` (2n+1, nz), with the finite
    entries of row ``k`` of ``z`` and the noise covariance ``r`` (nz, nz).

    The innovation square root ``Sz`` of all the finite components gives each group's NIS
    for its gate (:func:`~estimation.filters.kernels_gate.gate_nb`, ``gates``; the record
    goes into ``state``, ``state.nis[k]`` each group's NIS, see
    :func:`estimation.filters.srukf.update`); if a gate inflated or rejected a group, ``Sz``
    is rebuilt for what is left; then the gain and the state and covariance updates. Returns
    the number of covariance repairs.
    """
    m = xs.shape[0]
    for g in range(state.since.shape[0]):
        state.nis[k, g] = np.nan
    comps = ws.comps
    p = _finite_components(z, k, comps)
    if p == 0:
        return 0
    zm = ws.vecs[V_ZM]
    dz = ws.mats[M_DZ]
    _predicted_measurement(zs, comps, p, ut, zm, dz)
    rsc = ws.vecs[V_RSC]
    keep = ws.vecs[V_KEEP]
    for jj in range(p):
        rsc[jj] = 1.0
        keep[jj] = 1.0
    sz = ws.mats[M_SZ]
    repairs = int(_innovation_sqrt(dz, m, comps, p, r, rsc, ut, sz, ws))
    keep_any, changed = gate_nb(t, k, z, zm, p, sz, gates, state, ws)
    if not keep_any:
        return repairs
    if changed:
        p = _keep_gated(comps, rsc, keep, p)
        repairs += int(_innovation_sqrt(dz, m, comps, p, r, rsc, ut, sz, ws))
    kt = ws.mats[M_KT]
    _cross_cov_t(xs, x, dz, comps, p, ut, kt, ws.mats[M_DX])
    return repairs + _apply_gain(x, s, z, k, zm, comps, p, kt, sz, ws)
