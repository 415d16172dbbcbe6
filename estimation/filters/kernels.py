"""The square-root UKF and its RTS smoother compiled with numba (cached on disk).

The same algorithm as :mod:`estimation.filters.srukf` and :mod:`estimation.filters.urts`
(see their docstrings for the equations and sources), written as loops over small arrays with
explicit sizes so that numba compiles them without allocations or array views inside a step.
The square-root algebra (triangularisation by Householder LQ, rank-1 updates, the gain's
triangular solves) is in :mod:`estimation.filters.kernels_linalg` and re-exported here.
numba compiles with LLVM's loop vectoriser only (no SLP), so the inner loops run along long
contiguous rows: the sigma-point deviations are stored a row per state (or measurement), a
column per sigma point, so that sums over the sigma points are inner products of rows.

These are building blocks for a model's own compiled loop, which calls its process and
measurement functions on the sigma points between them (numba caches a function on disk only
when the functions it calls are module globals, so the loop lives next to the model: see
:mod:`estimation.wind.kernel`). Scratch space comes from :func:`workspace`: ``mats``, a stack
of float64 matrices, and ``vecs``, a stack of vectors.

numba's cache is keyed on the source file of each compiled function only: after editing this
file or :mod:`~estimation.filters.kernels_linalg`, delete the ``*.nbi``/``*.nbc`` files of
the modules that call them (or touch them) so that they are compiled again.

If numba cannot be imported, :data:`HAVE_NUMBA` is False and the functions run as plain
Python (slowly; the numpy implementation is then the one to use).
"""

from __future__ import annotations

import math

import numpy as np

from estimation.filters.kernels_linalg import (
    EIG_FLOOR,
    FASTMATH,
    HAVE_NUMBA,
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

__all__ = ["EIG_FLOOR", "FASTMATH", "HAVE_NUMBA", "axpy_rows", "chol_nb", "cholupdate_nb",
           "downdate_nb", "gate_nb", "mean_nb", "njit", "predict_nb", "repair_nb", "sigma_nb",
           "smooth_nb", "solve_llt_rows", "sqrt_w0_nb", "tria_inplace_nb", "tria_nb",
           "update_nb", "workspace"]

# indices of the workspace matrices and vectors
M_A, M_W, M_SP, M_E, M_GT, M_RSUB, M_LR, M_SZ, M_DZ, M_KT, M_UM, M_S0, M_ROWS, M_PG, M_LG, \
    M_DX, M_DY, M_VT, M_Z = range(19)
N_MATS = 19
V_ZM, V_RSC, V_KEEP, V_YV, V_DEV, V_V, V_XM = range(7)
N_VECS = 7


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def workspace(n, nz, q):
    """``(mats, vecs)``: the scratch matrices ``mats[M_*]`` (one float64 array of shape
    (N_MATS, rows, cols), each matrix using its leading block) and vectors ``vecs[V_*]``
    (N_VECS, side) of the kernels for n states, nz measurements and q process-noise columns.

    One array each rather than tuples of arrays: numba counts references to every member of
    a tuple each time it is passed on, and those atomic operations cost a fifth of a step.
    The compound matrices have room for the zero padding of
    :func:`~estimation.filters.kernels_linalg.tria_inplace_nb`; deviations from a mean are
    stored a row per state (or measurement), a column per sigma point."""
    rows = max(n, nz, 2)
    cols = (max(3 * n + q, 2 * n + nz) + 15) & -16  # the widest compound matrix, padded
    side = max(n, nz)
    return np.zeros((N_MATS, rows, cols)), np.zeros((N_VECS, side))


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def sigma_nb(x, s, n, gamma, out):
    """``out[:2n+1, :n]`` = the sigma points of ``x`` and lower square root ``s``."""
    for j in range(n):
        out[0, j] = x[j]
    for i in range(n):
        for j in range(n):
            d = gamma * s[j, i]
            out[1 + i, j] = x[j] + d
            out[1 + n + i, j] = x[j] - d


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def sqrt_w0_nb(a, n, m, dev0, wc0, low, mats, vecs):
    """``low`` = tria(a[:n, :m]) then the signed rank-1 update by ``sqrt|wc0| dev0``;
    True if the covariance had to be repaired. ``a`` is overwritten unless ``wc0`` != 0
    (when a failed update needs it for the repair)."""
    if wc0 == 0.0:
        tria_inplace_nb(a, n, m, low)
        return False
    tria_nb(a, n, m, low, mats[M_W])
    nonzero = False
    for i in range(n):
        if dev0[i] != 0.0:
            nonzero = True
    if not nonzero:
        return False
    v = vecs[V_V]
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
def mean_nb(y, n, wm, mean_state, x_out):
    """The predicted mean of the sigma points ``y[:2n+1, :n]``: the propagated mean state
    ``y[0]`` (the mean-state option) or the weighted mean ``sum_i Wm_i y_i``."""
    m = 2 * n + 1
    for j in range(n):
        x_out[j] = y[0, j] if mean_state else 0.0
    if not mean_state:
        for i in range(m):
            for j in range(n):
                x_out[j] += wm[i] * y[i, j]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _predict_dev(y, n, wm, wc, sq, q, mean_state, x_out, s_out, dyt, mats, vecs):
    """:func:`predict_nb`, keeping the deviations of the sigma points from the predicted
    mean, ``dyt[j, i] = y[i, j] - x_out[j]``."""
    m = 2 * n + 1
    mean_nb(y, n, wm, mean_state, x_out)
    for j in range(n):
        for i in range(m):
            dyt[j, i] = y[i, j] - x_out[j]
    a = mats[M_A]
    c = math.sqrt(wc[1])
    dev0 = vecs[V_DEV]
    for j in range(n):
        for i in range(1, m):
            a[j, i - 1] = c * dyt[j, i]
        for k in range(q):
            a[j, 2 * n + k] = sq[j, k]
        dev0[j] = dyt[j, 0]
    return sqrt_w0_nb(a, n, 2 * n + q, dev0, 0.0 if mean_state else wc[0], s_out, mats, vecs)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def predict_nb(y, n, wm, wc, sq, q, mean_state, x_out, s_out, mats, vecs):
    """Prediction from the propagated sigma points ``y[:2n+1, :n]`` and the process-noise
    square root ``sq[:n, :q]``: writes ``x_out``, ``s_out``; True if repaired."""
    return _predict_dev(y, n, wm, wc, sq, q, mean_state, x_out, s_out, mats[M_DY], mats,
                        vecs)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _innovation_sqrt(dz, m, comps, p, r, rsc, wc, mean_state, sz, mats, vecs):
    """``sz[:p, :p]`` for the measurement deviations ``dz[comps[:p], :m]`` (a row per
    component, a column per sigma point) and ``r``, component i's noise scaled by
    ``rsc[i]``; True if repaired."""
    n2 = m - 1
    a = mats[M_A]
    rsub = mats[M_RSUB]
    lr = mats[M_LR]
    for i in range(p):
        for j in range(p):
            rsub[i, j] = r[comps[i], comps[j]] * math.sqrt(rsc[i] * rsc[j])
    chol_nb(rsub, p, lr)
    c = math.sqrt(wc[1])
    dev0 = vecs[V_DEV]
    for i in range(p):
        ci = comps[i]
        for k in range(1, m):
            a[i, k - 1] = c * dz[ci, k]
        for j in range(p):
            a[i, n2 + j] = lr[i, j] if j <= i else 0.0
        dev0[i] = dz[ci, 0]
    return sqrt_w0_nb(a, p, n2 + p, dev0, 0.0 if mean_state else wc[0], sz, mats, vecs)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def gate_nb(t, k, z, zm, comps, p, groups, thr, inflate, reset_s, since, counts, nis, sz,
            keep, rsc, yv, rows, pg, lg):
    """The gates of :func:`update_nb` on each group's marginal innovation covariance (from
    the rows of ``sz[:p, :p]`` of its components): writes ``nis[k]``, ``counts``,
    ``since``, and per component ``keep`` (1 or 0) and ``rsc`` (the noise scale); returns
    ``(keep_any, changed)``: some group is used, some group is inflated or rejected."""
    keep_any = False
    changed = False
    for g in range(since.shape[0]):
        d = 0
        for jj in range(p):
            if groups[comps[jj]] == g:
                for kk in range(p):
                    rows[d, kk] = sz[jj, kk]
                yv[d] = z[k, comps[jj]] - zm[comps[jj]]
                d += 1
        if d == 0:
            continue
        val = 0.0
        if d == 1:
            acc = 0.0
            for kk in range(p):
                acc += rows[0, kk] * rows[0, kk]
            val = yv[0] * yv[0] / acc
        else:
            for i in range(d):
                for j in range(i + 1):
                    acc = 0.0
                    for kk in range(p):
                        acc += rows[i, kk] * rows[j, kk]
                    pg[i, j] = acc
                    pg[j, i] = acc
            chol_nb(pg, d, lg)
            for i in range(d):
                acc = yv[i]
                for kk in range(i):
                    acc -= lg[i, kk] * yv[kk]
                yv[i] = acc / lg[i, i]
                val += yv[i] * yv[i]
        nis[k, g] = val
        counts[g, 0] += 1
        ok = True
        lam = 1.0
        if val <= thr[d]:
            since[g] = np.nan
            counts[g, 1] += 1
        elif inflate:
            counts[g, 4] += 1
            lam = val / thr[d]
            changed = True
        else:
            if math.isnan(since[g]):
                since[g] = t
            if t - since[g] >= reset_s:
                counts[g, 1] += 1
                counts[g, 3] += 1
            else:
                counts[g, 2] += 1
                ok = False
                changed = True
        if ok:
            keep_any = True
        for jj in range(p):
            if groups[comps[jj]] == g:
                keep[jj] = 1.0 if ok else 0.0
                rsc[jj] = lam
    return keep_any, changed


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _cross_cov_t(xs, x, n, dz, comps, p, wc, m, ct, dxt):
    """``ct[:p, :n] = sum_{i>=1} Wc_i dz[comps, i] (xs_i - x)^T``, the transposed cross
    covariance: inner products over the sigma points of the rows of ``dz`` and of the state
    deviations, kept in ``dxt[:n, :m]``."""
    for a in range(n):
        for i in range(m):
            dxt[a, i] = xs[i, a] - x[a]
    for jj in range(p):
        cj = comps[jj]
        for a in range(n):
            acc = 0.0
            for i in range(1, m):
                acc += wc[i] * dz[cj, i] * dxt[a, i]
            ct[jj, a] = acc


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _apply_gain(x, s, n, z, k, zm, comps, p, kt, sz, mats, vecs):
    """The state and square-root covariance updates in place of ``x``, ``s`` from the
    transposed cross covariance ``kt[:p, :n]`` (turned into the gain's transpose ``K^T``)
    and the innovation square root ``sz[:p, :p]``: ``x += K (z - z-)``,
    ``S = cholupdate(S, K Sz, -1)`` (one downdate per column, repaired from
    ``S S^T - (K Sz)(K Sz)^T`` if one fails); returns the number of repairs."""
    solve_llt_rows(sz, p, kt, n)  # K^T = Sz^-T Sz^-1 Pxz^T
    work = mats[M_E]
    for a in range(n):
        work[0, a] = 0.0
    for jj in range(p):
        axpy_rows(work, 0, kt, jj, z[k, comps[jj]] - zm[comps[jj]], 0, n)
    for a in range(n):
        x[a] += work[0, a]
    ut = mats[M_UM]  # (K Sz)^T, a row per downdate
    for jj in range(p):
        for a in range(n):
            ut[jj, a] = 0.0
        for kk in range(jj, p):
            axpy_rows(ut, jj, kt, kk, sz[kk, jj], 0, n)
    s0 = mats[M_S0]
    for i in range(n):
        for j in range(i + 1):
            s0[i, j] = s[i, j]
    if downdate_nb(s, n, ut, p, mats[M_VT]):
        return 0
    pm = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for kk in range(min(i, j) + 1):
                acc += s0[i, kk] * s0[j, kk]
            for kk in range(p):
                acc -= ut[kk, i] * ut[kk, j]
            pm[i, j] = acc
    repair_nb(pm, n, s)
    return 1


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def update_nb(t, k, x, s, n, xs, zs, z, groups, thr, inflate, reset_s, r, wm, wc, mean_state,
              since, counts, nis, mats, vecs, comps):
    """Gated measurement update in place of ``x``, ``s`` from the sigma points ``xs``
    (2n+1, n) and their measurements ``zs`` (2n+1, nz), with the finite entries of row ``k``
    of ``z``.

    ``groups`` (nz,) int gives each component's gating group, ``thr[d]`` the gate for d
    dimensions, ``inflate`` the gate mode (True: inflate, False: reject), ``since`` and
    ``counts`` the per-group state, ``nis[k]`` receives each group's NIS (see
    :func:`estimation.filters.srukf.update`). Returns the number of repairs.
    """
    m = 2 * n + 1
    nz = z.shape[1]
    for g in range(since.shape[0]):
        nis[k, g] = np.nan
    p = 0
    for j in range(nz):
        if math.isfinite(z[k, j]):
            comps[p] = j
            p += 1
    if p == 0:
        return 0
    zm = vecs[V_ZM]
    dz = mats[M_DZ]
    for jj in range(p):
        j = comps[jj]
        if mean_state:
            zm[j] = zs[0, j]
        else:
            acc = 0.0
            for i in range(m):
                acc += wm[i] * zs[i, j]
            zm[j] = acc
        for i in range(m):
            dz[j, i] = zs[i, j] - zm[j]
    rsc = vecs[V_RSC]
    keep = vecs[V_KEEP]
    for jj in range(p):
        rsc[jj] = 1.0
        keep[jj] = 1.0
    sz = mats[M_SZ]
    repairs = int(_innovation_sqrt(dz, m, comps, p, r, rsc, wc, mean_state, sz, mats, vecs))
    keep_any, changed = gate_nb(t, k, z, zm, comps, p, groups, thr, inflate, reset_s, since,
                                counts, nis, sz, keep, rsc, vecs[V_YV], mats[M_ROWS],
                                mats[M_PG], mats[M_LG])
    if not keep_any:
        return repairs
    if changed:
        q = 0
        for jj in range(p):
            if keep[jj] > 0.5:
                comps[q] = comps[jj]
                rsc[q] = rsc[jj]
                q += 1
        p = q
        repairs += int(_innovation_sqrt(dz, m, comps, p, r, rsc, wc, mean_state, sz, mats,
                                        vecs))
    kt = mats[M_KT]
    _cross_cov_t(xs, x, n, dz, comps, p, wc, m, kt, mats[M_DX])
    return repairs + _apply_gain(x, s, n, z, k, zm, comps, p, kt, sz, mats, vecs)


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
def smooth_nb(xf, sf, xs, y, n, xs_next, ss_next, wm, wc, sq, q, mean_state, x_out, s_out,
              mats, vecs):
    """One backward step of the square-root unscented RTS smoother
    (:func:`estimation.filters.urts.smooth_step`): ``xs`` are the sigma points of the
    filtered ``xf``, ``sf``, ``y`` their propagation, ``sq[:n, :q]`` the step's process-noise
    square root. Writes ``x_out``, ``s_out``; returns True if repaired."""
    m = 2 * n + 1
    xm = vecs[V_XM]
    sp = mats[M_SP]
    dyt = mats[M_DY]
    bad = _predict_dev(y, n, wm, wc, sq, q, mean_state, xm, sp, dyt, mats, vecs)
    dxt = mats[M_DX]
    for a in range(n):
        for i in range(m):
            dxt[a, i] = xs[i, a] - xf[a]
    gt = mats[M_GT]  # D^T = sum_{i>=1} Wc_i dY_i dX_i^T, then G^T = sp^-T sp^-1 D^T
    for b in range(n):
        for a in range(n):
            acc = 0.0
            for i in range(1, m):
                acc += wc[i] * dyt[b, i] * dxt[a, i]
            gt[b, a] = acc
    solve_llt_rows(sp, n, gt, n)
    for a in range(n):
        acc = 0.0
        for b in range(n):
            acc += gt[b, a] * (xs_next[b] - xm[b])
        x_out[a] = xf[a] + acc
    bm = mats[M_A]
    e0 = vecs[V_DEV]
    _smoothed_factor(dxt, dyt, gt, sq, q, ss_next, n, math.sqrt(wc[1]), bm, e0, mats[M_Z])
    return sqrt_w0_nb(bm, n, 3 * n + q, e0, 0.0 if mean_state else wc[0], s_out, mats,
                      vecs) or bad
