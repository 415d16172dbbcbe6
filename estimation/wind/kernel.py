"""The wind filter and smoother loops compiled with numba (cached): the equations of
:mod:`estimation.wind.model` on one sigma point at a time, driving the compiled square-root
UKF steps of :mod:`estimation.filters.kernels`. They give the numbers of the numpy
implementation (:func:`estimation.filters.run` / :func:`~estimation.filters.smooth` with the
functions of :mod:`estimation.wind.model`) to rounding.
"""

from __future__ import annotations

import math

import numpy as np

from estimation.filters.kernels import (
    FASTMATH,
    mean_nb,
    njit,
    predict_nb,
    sigma_nb,
    smooth_nb,
    tria_nb,
    update_nb,
    workspace,
)
from estimation.wind.model import (
    QP_BIAS,
    QP_BIAS_WALK,
    QP_GAIN,
    QP_HEADING,
    QP_HEADING_WALK,
    QP_TAU,
    QP_WALK_MAX,
    QP_WALK_MIN,
    QP_WALK_RATE,
    QP_WALK_WINDOW,
)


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
def _sqrt_q(u, k, dt, qpar, g):
    n = g.shape[0]
    rt = math.sqrt(dt)
    for i in range(n):
        for j in range(n):
            g[i, j] = 0.0
    va = qpar[0] * rt
    if dt > qpar[5]:
        va = math.sqrt(va * va + qpar[6] * qpar[6])
    for i in range(3):
        g[i, i] = va
        sw = u[k, 18 + i] * rt
        g[3 + i, 3 + i] = sw
        for j in range(3):  # -R^T diag(sw): element (j, i) = -R[i, j] sw_i
            g[j, 3 + i] = -u[k, 9 + 3 * i + j] * sw
    ic, ib, ih = int(qpar[QP_GAIN]), int(qpar[QP_BIAS]), int(qpar[QP_HEADING])
    if ic >= 0:
        g[ic, ic] = qpar[4] * rt
    if ih >= 0:
        g[ih, ih] = qpar[QP_HEADING_WALK] * rt
    if ib >= 0:
        for i in range(3):
            g[ib + i, ib + i] = qpar[QP_BIAS_WALK] * rt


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
def _reset(xm, x, s, u, k, ic, ih, min_speed, qa, qb, tvv, a, w):
    """The covariance reset of :func:`estimation.wind.model.reset_matrix` in place of ``s``
    from the prior mean ``xm`` to the posterior ``x`` (input row ``u[k]``), where both air
    speeds exceed ``min_speed``; ``qa``, ``qb``, ``tvv`` (3, 3), ``a``, ``w`` (n, n) are
    work."""
    n = x.shape[0]
    if _reset_t(xm, x, min_speed, qa, qb, tvv):
        _apply_t(xm, x, u, k, ic, ih, tvv, s, n, a)
        tria_nb(a, n, n, s, w)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def adapt_walk(inn, u, k, t, qpar, st):
    """The wind walk of step ``k -> k + 1`` into ``u[k, 18:21]``: at a GPS fix (finite
    ``inn[k, 0:3]``, the standardised innovations) the lag-1 correlation of the horizontal
    and vertical GPS innovations is updated and the log walks move by ``rate dt rho``
    (:mod:`estimation.wind.adapt`). ``st`` (10,): the correlation sums, the previous fix's
    innovations and time, the two log walks."""
    window, lo, hi = qpar[QP_WALK_WINDOW], qpar[QP_WALK_MIN], qpar[QP_WALK_MAX]
    rate = qpar[QP_WALK_RATE]
    if math.isfinite(inn[k, 0]) and math.isfinite(inn[k, 1]) and math.isfinite(inn[k, 2]):
        if math.isfinite(st[7]):
            dt = t[k] - st[7]
            lam = math.exp(-dt / window)
            ch = 0.5 * (inn[k, 0] * st[4] + inn[k, 1] * st[5])
            vh = 0.5 * (inn[k, 0] * inn[k, 0] + inn[k, 1] * inn[k, 1])
            st[0] = lam * st[0] + (1.0 - lam) * ch
            st[1] = lam * st[1] + (1.0 - lam) * vh
            st[2] = lam * st[2] + (1.0 - lam) * inn[k, 2] * st[6]
            st[3] = lam * st[3] + (1.0 - lam) * inn[k, 2] * inn[k, 2]
            st[8] = min(max(st[8] + rate * dt * st[0] / st[1], math.log(lo)), math.log(hi))
            st[9] = min(max(st[9] + rate * dt * st[2] / st[3], math.log(lo)), math.log(hi))
        for i in range(3):
            st[4 + i] = inn[k, i]
        st[7] = t[k]
    wh = math.exp(st[8])
    u[k, 18] = wh
    u[k, 19] = wh
    u[k, 20] = math.exp(st[9])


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


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def filter_loop(t, u, z, x0, s0, wm, wc, gamma, qpar, gain, r, groups, thr, inflate, reset_s,
                mean_state, reset_speed, x_out, s_out, nis_out, inn_out, counts):
    """Filter the record in place of ``x_out`` (N, n), ``s_out`` (N, n, n), ``nis_out``
    (N, groups), ``inn_out`` (N, nz: the standardised innovations, NaN where none),
    ``counts`` (groups, 5); returns the number of covariance repairs.
    ``reset_speed``: the covariance reset after each update where both air speeds exceed it
    (:func:`_reset`; inf: none)."""
    big = t.shape[0]
    n = x0.shape[0]
    nz = z.shape[1]
    ng = counts.shape[0]
    m = 2 * n + 1
    x = x0.copy()
    s = s0.copy()
    xs = np.empty((m, n))
    ys = np.empty((m, n))
    zs = np.zeros((m, nz))
    g = np.empty((n, n))
    since = np.full(ng, np.nan)
    mats, vecs = workspace(n, nz, n)
    comps = np.empty(nz, dtype=np.int64)
    ic, ib, ih = int(qpar[QP_GAIN]), int(qpar[QP_BIAS]), int(qpar[QP_HEADING])
    xm = np.empty(n)
    qa = np.empty((3, 3))
    qb = np.empty((3, 3))
    tvv = np.empty((3, 3))
    ra = np.empty((n, n))
    rw = np.empty((n, n))
    repairs = 0
    adapt = qpar[QP_WALK_WINDOW] > 0.0
    st = np.zeros(10)  # the walk adaptation's state (adapt_walk), from the options' walks
    st[1] = st[3] = 1.0
    st[7] = np.nan
    st[8], st[9] = math.log(qpar[1]), math.log(qpar[3])
    for k in range(big):
        dt = t[k] - t[k - 1] if k > 0 else 0.0
        if k > 0:
            sigma_nb(x, s, n, gamma, xs)
            _fx(xs, u, k - 1, dt, qpar[QP_TAU], ib, ys)
            _sqrt_q(u, k - 1, dt, qpar, g)
            repairs += int(predict_nb(ys, n, wm, wc, g, n, mean_state, x, s, mats, vecs))
        have = False
        for j in range(nz):
            if math.isfinite(z[k, j]):
                have = True
        for i in range(n):
            xm[i] = x[i]
        if have:
            sigma_nb(x, s, n, gamma, xs)
            _hx(xs, u, k, gain, ic, ih, z, zs)
            _innovations(zs, z, k, wm, wc, r, mean_state, inn_out)
            repairs += update_nb(t[k], k, x, s, n, xs, zs, z, groups, thr, inflate, reset_s, r,
                                 wm, wc, mean_state, since, counts, nis_out, mats, vecs, comps)
            if reset_speed < math.inf:
                _reset(xm, x, s, u, k, ic, ih, reset_speed, qa, qb, tvv, ra, rw)
        else:
            for gi in range(ng):
                nis_out[k, gi] = np.nan
        if adapt:
            adapt_walk(inn_out, u, k, t, qpar, st)
        for i in range(n):
            x_out[k, i] = x[i]
            for j in range(n):
                s_out[k, i, j] = s[i, j]
    return repairs


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def smooth_loop(t, u, xf, sf, wm, wc, gamma, qpar, mean_state, reset_speed, x_out, s_out):
    """The square-root unscented RTS smoother over a filtered record, in place of ``x_out``,
    ``s_out``; returns the number of covariance repairs. ``reset_speed``: the filter's
    covariance reset, undone on the smoothed ``k + 1`` before each step
    (:mod:`estimation.filters.urts`; inf: none)."""
    big, n = xf.shape
    m = 2 * n + 1
    xs = np.empty((m, n))
    ys = np.empty((m, n))
    g = np.empty((n, n))
    mats, vecs = workspace(n, n, n)
    xk = np.empty(n)
    sk = np.empty((n, n))
    xn = np.empty(n)
    sn = np.empty((n, n))
    xo = np.empty(n)
    so = np.empty((n, n))
    ic, ib, ih = int(qpar[QP_GAIN]), int(qpar[QP_BIAS]), int(qpar[QP_HEADING])
    xp = np.empty(n)
    dv = np.empty((n, 1))
    dvt = np.empty((n, 1))
    qa = np.empty((3, 3))
    qb = np.empty((3, 3))
    tvv = np.empty((3, 3))
    ra = np.empty((n, n))
    rw = np.empty((n, n))
    for i in range(n):
        xn[i] = xf[big - 1, i]
        x_out[big - 1, i] = xn[i]
        for j in range(n):
            sn[i, j] = sf[big - 1, i, j]
            s_out[big - 1, i, j] = sn[i, j]
    repairs = 0
    for k in range(big - 2, -1, -1):
        dt = t[k + 1] - t[k]
        for i in range(n):
            xk[i] = xf[k, i]
            for j in range(n):
                sk[i, j] = sf[k, i, j]
        sigma_nb(xk, sk, n, gamma, xs)
        _fx(xs, u, k, dt, qpar[QP_TAU], ib, ys)
        _sqrt_q(u, k, dt, qpar, g)
        if reset_speed < math.inf:
            mean_nb(ys, n, wm, mean_state, xp)
            if _reset_t(xf[k + 1], xp, reset_speed, qa, qb, tvv):
                for i in range(n):
                    dv[i, 0] = xn[i] - xf[k + 1, i]
                _apply_t(xf[k + 1], xp, u, k + 1, ic, ih, tvv, dv, 1, dvt)
                for i in range(n):
                    xn[i] = xf[k + 1, i] + dvt[i, 0]
                _apply_t(xf[k + 1], xp, u, k + 1, ic, ih, tvv, sn, n, ra)
                tria_nb(ra, n, n, sn, rw)
        repairs += int(smooth_nb(xk, sk, xs, ys, n, xn, sn, wm, wc, g, n, mean_state, xo, so,
                                 mats, vecs))
        for i in range(n):
            xn[i] = xo[i]
            x_out[k, i] = xo[i]
            for j in range(n):
                sn[i, j] = so[i, j]
                s_out[k, i, j] = so[i, j]
    return repairs
