"""The wind filter and smoother loops compiled with numba (cached): the equations of
:mod:`estimation.wind.model` on one sigma point at a time, driving the compiled square-root
UKF steps of :mod:`estimation.filters.kernels`. They give the numbers of the numpy
implementation (:func:`estimation.filters.run` / :func:`~estimation.filters.smooth` with the
functions of :mod:`estimation.wind.model`) to rounding.

Parameters are named tuples read by name: the model's
:class:`~estimation.wind.model.WindParams` (layout, process noise, walk adaptation, fixed
gain, reset speed), the filter's :class:`~estimation.filters.kernels.Unscented` and
:class:`~estimation.filters.kernels.Gates`, and the outputs :class:`FilterRecord`; the walk
adaptation's running state is a vector indexed by the ``ST_*`` names.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from estimation.filters.kernels import (
    FASTMATH,
    GateState,
    mean_nb,
    njit,
    predict_nb,
    sigma_nb,
    smooth_nb,
    tria_nb,
    update_nb,
    workspace,
)
from estimation.wind.model import U_ROT, U_WALK

# the walk adaptation's state vector (adapt_walk): the lag-1 correlation sums C_h, V_h,
# C_v, V_v, the previous fix's standardised innovations (3), its time, the two log walks
ST_CH, ST_VH, ST_CV, ST_VV, ST_PREV, ST_T, ST_LOG_H, ST_LOG_V = 0, 1, 2, 3, 4, 7, 8, 9
N_ST = 10


class FilterRecord(NamedTuple):
    """The outputs of :func:`filter_loop`, written in place."""

    x: NDArray[np.float64]
    """(N, n) the filtered means."""
    s: NDArray[np.float64]
    """(N, n, n) their lower square roots."""
    nis: NDArray[np.float64]
    """(N, groups) each group's NIS (NaN where none)."""
    innovations: NDArray[np.float64]
    """(N, nz) the standardised innovations (NaN where none)."""
    counts: NDArray[np.int64]
    """(groups, 5) the gate counts (:data:`estimation.filters.result.COUNT_FIELDS`)."""


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _fx(xs, u, k, dt, tau, ib, ys):
    """The process function on every sigma point (rows of ``xs``) with input row ``u[k]``;
    ``ib`` >= 0: the index of the bias states."""
    m, n = xs.shape
    p, q, r = u[k, 0], u[k, 1], u[k, 2]
    fx0, fy0, fz0 = u[k, 3] + u[k, 6], u[k, 4] + u[k, 7], u[k, 5] + u[k, 8]
    for i in range(m):
        a, b, c = xs[i, 0], xs[i, 1], xs[i, 2]
        fx_, fy_, fz_ = fx0, fy0, fz0
        if ib >= 0:
            fx_ -= xs[i, ib]
            fy_ -= xs[i, ib + 1]
            fz_ -= xs[i, ib + 2]
        ys[i, 0] = a + dt * (fx_ + r * b - q * c)
        ys[i, 1] = b + dt * (fy_ + p * c - r * a)
        ys[i, 2] = c + dt * (fz_ + q * a - p * b)
        for j in range(3, n):
            ys[i, j] = xs[i, j]
        if tau > 0.0:
            dwd = xs[i, 5] * (dt / tau)
            ys[i, 5] = xs[i, 5] - dwd
            for j in range(3):
                ys[i, j] += dwd * u[k, 15 + j]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _hx(xs, u, k, gain, ic, ih, z, zs):
    """The measurements that ``z[k]`` has (finite) at every sigma point; the others are left
    alone. The pitot gain is the state ``ic`` or, with ``ic`` = -1, ``gain``; ``ih`` >= 0
    the heading offset's index (the GPS velocity's air part is rotated by ``Rz(-dpsi)``)."""
    m, n = xs.shape
    gps = math.isfinite(z[k, 0]) or math.isfinite(z[k, 1]) or math.isfinite(z[k, 2])
    va = math.isfinite(z[k, 3])
    aoa = math.isfinite(z[k, 4])
    ssa = math.isfinite(z[k, 5])
    for i in range(m):
        a, b, c = xs[i, 0], xs[i, 1], xs[i, 2]
        if gps:
            for j in range(3):
                zs[i, j] = u[k, 9 + 3 * j] * a + u[k, 10 + 3 * j] * b + u[k, 11 + 3 * j] * c
            if ih >= 0:
                cp, sp = math.cos(xs[i, ih]), math.sin(xs[i, ih])
                hn, he = zs[i, 0], zs[i, 1]
                zs[i, 0] = cp * hn + sp * he
                zs[i, 1] = cp * he - sp * hn
            for j in range(3):
                zs[i, j] += xs[i, 3 + j]
        if va or ssa:
            speed = math.sqrt(a * a + b * b + c * c)
            if va:
                zs[i, 3] = speed * (xs[i, ic] if ic >= 0 else gain)
            if ssa:
                zs[i, 5] = math.asin(min(1.0, max(-1.0, b / speed))) if speed > 0.0 else np.nan
        if aoa:
            zs[i, 4] = math.atan2(c, a)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _sqrt_q(u, k, dt, p, g):
    """The process-noise square root ``G`` of step ``k`` into ``g`` (n, n)
    (:func:`estimation.wind.model.sqrt_q`; ``p`` the :class:`~estimation.wind.model.WindParams`)."""
    n = g.shape[0]
    noise, lay = p.noise, p.layout
    rt = math.sqrt(dt)
    for i in range(n):
        for j in range(n):
            g[i, j] = 0.0
    va = noise.accel_std * rt
    if dt > noise.max_step_s:
        va = math.sqrt(va * va + noise.gap_std * noise.gap_std)
    for i in range(3):
        g[i, i] = va
        sw = u[k, U_WALK + i] * rt
        g[3 + i, 3 + i] = sw
        for j in range(3):  # -R^T diag(sw): element (j, i) = -R[i, j] sw_i
            g[j, 3 + i] = -u[k, U_ROT + 3 * i + j] * sw
    if lay.gain >= 0:
        g[lay.gain, lay.gain] = noise.gain_walk * rt
    if lay.heading >= 0:
        g[lay.heading, lay.heading] = noise.heading_walk * rt
    if lay.bias >= 0:
        for i in range(3):
            g[lay.bias + i, lay.bias + i] = noise.bias_walk * rt


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _polar_frame(v0, v1, v2, q):
    """``q`` = Q(alpha, beta) of the air velocity; returns ``(cos beta, |V|)``, |V| = 0 when
    undefined (:func:`estimation.wind.model.reset`)."""
    speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    hor = math.sqrt(v0 * v0 + v2 * v2)
    if not (speed > 0.0 and hor > 0.0):
        return 0.0, 0.0
    ca, sa, cb, sb = v0 / hor, v2 / hor, hor / speed, v1 / speed
    q[0, 0], q[0, 1], q[0, 2] = ca * cb, -sa, -ca * sb
    q[1, 0], q[1, 1], q[1, 2] = sb, 0.0, cb
    q[2, 0], q[2, 1], q[2, 2] = sa * cb, ca, -sa * sb
    return cb, speed


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _reset_t(xm, x, min_speed, qa, qb, tvv):
    """``tvv`` = T_VV of the reset from mean ``xm`` to ``x``; False (no reset) unless both air
    speeds exceed ``min_speed`` (:func:`estimation.wind.model.reset_matrix`)."""
    cba, ra = _polar_frame(xm[0], xm[1], xm[2], qa)
    cbb, rb = _polar_frame(x[0], x[1], x[2], qb)
    if not (ra > min_speed and rb > min_speed and ra > 0.0 and rb > 0.0):
        return False
    f, g = rb / ra, cbb / cba
    for i in range(3):
        for j in range(3):
            tvv[i, j] = f * (qb[i, 0] * qa[j, 0] + g * qb[i, 1] * qa[j, 1]
                             + qb[i, 2] * qa[j, 2])
    return True


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _apply_t(xm, x, u, k, ic, ih, tvv, src, ncol, dst):
    """``dst[:, :ncol] = T src[:, :ncol]`` for the reset ``T`` from ``xm`` to ``x`` (``tvv``
    from :func:`_reset_t`, ``R`` of input row ``u[k]``, turned by ``Rz(-x[ih])`` when
    ``ih`` >= 0)."""
    n = x.shape[0]
    cp, sp = (math.cos(x[ih]), math.sin(x[ih])) if ih >= 0 else (1.0, 0.0)
    for j in range(ncol):
        for i in range(n):
            dst[i, j] = src[i, j]
        for i in range(3):
            dst[i, j] = tvv[i, 0] * src[0, j] + tvv[i, 1] * src[1, j] + tvv[i, 2] * src[2, j]
        dw0 = dw1 = dw2 = 0.0  # T_WV = R (I - T_VV): W += R (s_V - T_VV s_V)
        for m in range(3):
            d = src[m, j] - dst[m, j]
            dw0 += u[k, 9 + m] * d
            dw1 += u[k, 12 + m] * d
            dw2 += u[k, 15 + m] * d
        dst[3, j] += cp * dw0 + sp * dw1
        dst[4, j] += cp * dw1 - sp * dw0
        dst[5, j] += dw2
        if ic >= 0:
            dst[ic, j] = src[ic, j] * (x[ic] / xm[ic])


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _reset_work(n):
    """The work arrays of the reset: ``Q(alpha, beta)`` of the two means and ``T_VV``
    (3, 3), the product ``T S`` and the triangularisation's work (n, n)."""
    return (np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((n, n)),
            np.empty((n, n)))


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _reset(xm, x, s, u, k, ic, ih, min_speed, rw):
    """The covariance reset of :func:`estimation.wind.model.reset_matrix` in place of ``s``
    from the prior mean ``xm`` to the posterior ``x`` (input row ``u[k]``), where both air
    speeds exceed ``min_speed``; ``rw`` the work arrays of :func:`_reset_work`."""
    n = x.shape[0]
    qa, qb, tvv, a, w = rw
    if _reset_t(xm, x, min_speed, qa, qb, tvv):
        _apply_t(xm, x, u, k, ic, ih, tvv, s, n, a)
        tria_nb(a, n, n, s, w)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def adapt_walk(inn, u, k, t, walk, st):
    """The wind walk of step ``k -> k + 1`` into ``u[k, U_WALK:U_WALK + 3]``: at a GPS fix
    (finite ``inn[k, 0:3]``, the standardised innovations ``e``) the lag-1 correlations of
    the horizontal and vertical GPS innovations are updated and the log walks move
    (:mod:`estimation.wind.adapt`, ``walk`` the
    :class:`~estimation.wind.model.WalkAdaptation`)::

        lam = exp(-dt / T),   C <- lam C + (1 - lam) e_k e_k-1,   V <- lam V + (1 - lam) e_k^2
        log sigma_w <- clip(log sigma_w + kappa dt C / V, log lo, log hi)

    ``st`` (:data:`N_ST`,): the state, indexed by the ``ST_*`` constants."""
    lo, hi = math.log(walk.lo), math.log(walk.hi)
    if math.isfinite(inn[k, 0]) and math.isfinite(inn[k, 1]) and math.isfinite(inn[k, 2]):
        prev = ST_PREV
        if math.isfinite(st[ST_T]):
            dt = t[k] - st[ST_T]
            lam = math.exp(-dt / walk.window_s)
            ch = 0.5 * (inn[k, 0] * st[prev] + inn[k, 1] * st[prev + 1])
            vh = 0.5 * (inn[k, 0] * inn[k, 0] + inn[k, 1] * inn[k, 1])
            st[ST_CH] = lam * st[ST_CH] + (1.0 - lam) * ch
            st[ST_VH] = lam * st[ST_VH] + (1.0 - lam) * vh
            st[ST_CV] = lam * st[ST_CV] + (1.0 - lam) * inn[k, 2] * st[prev + 2]
            st[ST_VV] = lam * st[ST_VV] + (1.0 - lam) * inn[k, 2] * inn[k, 2]
            st[ST_LOG_H] = min(max(st[ST_LOG_H] + walk.rate * dt * st[ST_CH] / st[ST_VH], lo),
                               hi)
            st[ST_LOG_V] = min(max(st[ST_LOG_V] + walk.rate * dt * st[ST_CV] / st[ST_VV], lo),
                               hi)
        for i in range(3):
            st[prev + i] = inn[k, i]
        st[ST_T] = t[k]
    wh = math.exp(st[ST_LOG_H])
    u[k, U_WALK] = wh
    u[k, U_WALK + 1] = wh
    u[k, U_WALK + 2] = math.exp(st[ST_LOG_V])


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def walk_state(walk):
    """The starting state of :func:`adapt_walk`: unit variances, no previous fix, the
    options' walks."""
    st = np.zeros(N_ST)
    st[ST_VH] = st[ST_VV] = 1.0
    st[ST_T] = np.nan
    st[ST_LOG_H], st[ST_LOG_V] = math.log(walk.walk_h), math.log(walk.walk_d)
    return st


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _innovations(zs, z, k, wm, wc, r, mean_state, out):
    """The standardised innovations ``(z_j - z^-_j) / sqrt(S_jj)`` of row ``k``'s finite
    measurements from the prior's sigma-point measurements ``zs`` into ``out[k]``
    (:mod:`estimation.wind.diagnostics`)."""
    m = zs.shape[0]
    for j in range(z.shape[1]):
        if not math.isfinite(z[k, j]):
            continue
        if mean_state:
            zm = zs[0, j]
        else:
            zm = 0.0
            for i in range(m):
                zm += wm[i] * zs[i, j]
        var = r[j, j]
        for i in range(m):
            d = zs[i, j] - zm
            var += wc[i] * d * d
        out[k, j] = (z[k, j] - zm) / math.sqrt(var)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _store(x, s, k, x_out, s_out):
    """``x_out[k] = x``, ``s_out[k] = s``."""
    n = x.shape[0]
    for i in range(n):
        x_out[k, i] = x[i]
        for j in range(n):
            s_out[k, i, j] = s[i, j]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _has_sample(z, k):
    """True if row ``k`` of ``z`` has a finite measurement."""
    have = False
    for j in range(z.shape[1]):
        if math.isfinite(z[k, j]):
            have = True
    return have


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def filter_loop(t, u, z, x0, s0, r, ut, gates, p, out):
    """The square-root UKF over the record, in place of ``out``; returns the number of
    covariance repairs.

    Parameters
    ----------
    t, u, z : (N,), (N, NU), (N, nz)
        Times, inputs (:data:`estimation.wind.model.INPUTS`; with the walk adaptation on,
        the walk columns are written) and measurements (NaN: no sample).
    x0, s0 : (n,), (n, n)
        The prior mean and lower square root.
    r : (nz, nz)
        The measurement noise covariance.
    ut : :class:`~estimation.filters.kernels.Unscented`
    gates : :class:`~estimation.filters.kernels.Gates`
    p : :class:`~estimation.wind.model.WindParams`
        The layout, noises and walk adaptation; ``p.reset_speed``: the covariance reset after
        each update where both air speeds exceed it (:func:`_reset`; inf: none).
    out : :class:`FilterRecord`

    Each step: predict from ``k - 1`` (sigma points, :func:`_fx`, :func:`_sqrt_q`, then
    :func:`~estimation.filters.kernels.predict_nb`), then, with a sample, the standardised
    innovations and the gated update on redrawn sigma points (:func:`_hx`,
    :func:`~estimation.filters.kernels.update_nb`) and the reset, then the walk adaptation.
    """
    n = x0.shape[0]
    m = 2 * n + 1
    lay = p.layout
    x = x0.copy()
    s = s0.copy()
    xs = np.empty((m, n))
    ys = np.empty((m, n))
    zs = np.zeros((m, z.shape[1]))
    g = np.empty((n, n))
    state = GateState(np.full(out.counts.shape[0], np.nan), out.counts, out.nis)
    ws = workspace(n, z.shape[1], n)
    xm = np.empty(n)
    reset_work = _reset_work(n)
    repairs = 0
    adapt = p.walk.window_s > 0.0
    st = walk_state(p.walk)
    # the arrays of the tuples bound once (a tuple's arrays are counted each time it is bound)
    wm, wc, inn, nis, x_out, s_out = ut.wm, ut.wc, out.innovations, out.nis, out.x, out.s
    for k in range(t.shape[0]):
        if k > 0:
            dt = t[k] - t[k - 1]
            sigma_nb(x, s, ut.gamma, xs)
            _fx(xs, u, k - 1, dt, p.noise.tau_d_s, lay.bias, ys)
            _sqrt_q(u, k - 1, dt, p, g)
            repairs += int(predict_nb(ys, g, n, ut, x, s, ws))
        for i in range(n):
            xm[i] = x[i]
        if _has_sample(z, k):
            sigma_nb(x, s, ut.gamma, xs)
            _hx(xs, u, k, p.gain, lay.gain, lay.heading, z, zs)
            _innovations(zs, z, k, wm, wc, r, ut.mean_state, inn)
            repairs += update_nb(t[k], k, x, s, xs, zs, z, r, ut, gates, state, ws)
            if p.reset_speed < math.inf:
                _reset(xm, x, s, u, k, lay.gain, lay.heading, p.reset_speed, reset_work)
        else:
            for gi in range(nis.shape[1]):
                nis[k, gi] = np.nan
        if adapt:
            adapt_walk(inn, u, k, t, p.walk, st)
        _store(x, s, k, x_out, s_out)
    return repairs


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _undo_reset(xf1, xp, u, k1, p, xn, sn, dv, dvt, rw):
    """Take the smoothed ``xn``, ``sn`` at ``k1`` back from the frame of the filter's reset
    posterior ``xf1`` to that of its prediction ``xp``: ``T' = T(x+ -> x-)``,
    ``xn <- x+ + T' (xn - x+)``, ``sn <- tria(T' sn)`` (:mod:`estimation.filters.urts`);
    ``dv``, ``dvt`` (n, 1) and ``rw`` (:func:`_reset_work`) are work."""
    n = xn.shape[0]
    qa, qb, tvv, ra, w = rw
    if not _reset_t(xf1, xp, p.reset_speed, qa, qb, tvv):
        return
    lay = p.layout
    for i in range(n):
        dv[i, 0] = xn[i] - xf1[i]
    _apply_t(xf1, xp, u, k1, lay.gain, lay.heading, tvv, dv, 1, dvt)
    for i in range(n):
        xn[i] = xf1[i] + dvt[i, 0]
    _apply_t(xf1, xp, u, k1, lay.gain, lay.heading, tvv, sn, n, ra)
    tria_nb(ra, n, n, sn, w)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def smooth_loop(t, u, xf, sf, ut, p, x_out, s_out):
    """The square-root unscented RTS smoother over a filtered record ``xf`` (N, n), ``sf``
    (N, n, n), in place of ``x_out``, ``s_out``; returns the number of covariance repairs.

    Each backward step repeats the filter's prediction ``k -> k + 1`` (sigma points of the
    filtered ``k``, :func:`_fx`, :func:`_sqrt_q`), undoes the filter's covariance reset on
    the smoothed ``k + 1`` where ``p.reset_speed`` < inf (:func:`_undo_reset`), and takes the
    step :func:`~estimation.filters.kernels.smooth_nb`; ``ut`` the
    :class:`~estimation.filters.kernels.Unscented`, ``p`` the
    :class:`~estimation.wind.model.WindParams` of the filter.
    """
    big, n = xf.shape
    m = 2 * n + 1
    xs = np.empty((m, n))
    ys = np.empty((m, n))
    g = np.empty((n, n))
    ws = workspace(n, n, n)
    xk = np.empty(n)
    sk = np.empty((n, n))
    xn = xf[big - 1].copy()
    sn = sf[big - 1].copy()
    xo = np.empty(n)
    so = np.empty((n, n))
    xp = np.empty(n)
    dv = np.empty((n, 1))
    dvt = np.empty((n, 1))
    rw = _reset_work(n)
    _store(xn, sn, big - 1, x_out, s_out)
    repairs = 0
    for k in range(big - 2, -1, -1):
        dt = t[k + 1] - t[k]
        for i in range(n):
            xk[i] = xf[k, i]
            for j in range(n):
                sk[i, j] = sf[k, i, j]
        sigma_nb(xk, sk, ut.gamma, xs)
        _fx(xs, u, k, dt, p.noise.tau_d_s, p.layout.bias, ys)
        _sqrt_q(u, k, dt, p, g)
        if p.reset_speed < math.inf:
            mean_nb(ys, ut, xp)
            _undo_reset(xf[k + 1], xp, u, k + 1, p, xn, sn, dv, dvt, rw)
        repairs += int(smooth_nb(xk, sk, xs, ys, xn, sn, g, n, ut, xo, so, ws))
        for i in range(n):
            xn[i] = xo[i]
            for j in range(n):
                sn[i, j] = so[i, j]
        _store(xo, so, k, x_out, s_out)
    return repairs
