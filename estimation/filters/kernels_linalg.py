"""The square-root covariance algebra of :mod:`estimation.filters.kernels`, compiled with numba
(cached on disk): triangularisation, rank-1 Cholesky updates and downdates, Cholesky
factorisation, the eigenvalue repair and the gain's triangular solves, on the leading blocks of
preallocated arrays.

The triangularisation is an LQ decomposition by Householder reflections on the rows of the
compound matrix (the transpose of the QR decomposition of ``A^T`` that the SR-UKF uses;
Golub & Van Loan, *Matrix Computations*, 4th ed., sec. 5.2.1), the rank-1 updates those of
:mod:`estimation.filters.sqrtlin`. numba leaves LLVM's SLP vectoriser off, so the inner
products and row updates are plain loops along rows, which the loop vectoriser handles (four
doubles at a time, unrolled four times: a loop of 16 or more iterations with no scalar
remainder is the fast case, hence the zero padding of :func:`tria_inplace_nb`).

Re-exported by :mod:`estimation.filters.kernels`; numba's cache is keyed on each function's
own source file, so after editing this file delete the ``*.nbi``/``*.nbc`` files of the
modules that call it (see :mod:`estimation.filters.kernels`).
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is a dependency; this is the safety net
    HAVE_NUMBA = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        def wrap(fn):
            return fn
        return wrap(args[0]) if args and callable(args[0]) else wrap

EIG_FLOOR = 1e-12
FASTMATH = {"contract", "arcp", "reassoc"}
"""LLVM fast-math flags of the kernels: fused multiply-add, reciprocal and reassociation
(which let it vectorise the loops); not ``nnan``/``ninf``, since NaN marks a missing sample."""


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def axpy_rows(dst, r, src, j, f, lo, hi):
    """``dst[r, lo:hi] += f src[j, lo:hi]``."""
    for k in range(lo, hi):
        dst[r, k] += f * src[j, k]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _reflect(w, j, n, lo, hi, f0):
    """Rows ``j+1..n-1`` of ``w`` reflected by row ``j`` over the columns ``lo <= k < hi``:
    ``w[r] -= f0 (w[j] . w[r]) w[j]``."""
    for r in range(j + 1, n):
        dot = 0.0
        for k in range(lo, hi):
            dot += w[j, k] * w[r, k]
        f = f0 * dot
        for k in range(lo, hi):
            w[r, k] -= f * w[j, k]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def tria_inplace_nb(w, n, m, low):
    """``low[:n, :n]`` lower with positive diagonal, ``low low^T = w w^T`` for the block
    ``w[:n, :m]`` (m >= n), which is overwritten.

    The LQ decomposition ``w = L Q`` by Householder reflections applied from the right, the
    reflector of step ``j`` kept in row ``j``; it is applied up to the row's last nonzero
    column only, and not at all where the row is zero right of the diagonal (the nearly
    triangular ``T S`` of the covariance reset costs two short reflections). Each row's
    entries left of the diagonal are final when its step comes: they go to ``low`` and are
    zeroed, so that the reflector is a whole row. When ``w`` has room, its columns are padded
    with zeros to a multiple of 16 and every inner product and row update runs over whole
    rows from column 0 (loops that the compiler vectorises without a remainder); otherwise
    they start at the diagonal."""
    hp = (m + 15) & -16
    if hp > w.shape[1]:
        hp = m
    whole = (hp & 15) == 0
    for i in range(n):
        for k in range(m, hp):
            w[i, k] = 0.0
    for j in range(n):
        for k in range(j):
            low[j, k] = w[j, k]
            w[j, k] = 0.0
        x0 = w[j, j]
        low[j, j] = x0
        last = m - 1
        while last > j and w[j, last] == 0.0:
            last -= 1
        if last == j:  # nothing right of the diagonal: no reflection (the sign comes last)
            continue
        hi = hp if whole else last + 1  # row j is zero from column last + 1 on
        norm2 = 0.0
        if whole:
            for k in range(hp):
                norm2 += w[j, k] * w[j, k]
        else:
            for k in range(j, hi):
                norm2 += w[j, k] * w[j, k]
        norm = math.sqrt(norm2)
        alpha = -norm if x0 >= 0.0 else norm
        v0 = x0 - alpha  # the reflector: row j with v0 on the diagonal
        vn2 = norm2 - x0 * x0 + v0 * v0
        low[j, j] = alpha
        if vn2 > 0.0:
            w[j, j] = v0
            if whole:
                _reflect(w, j, n, 0, hp, 2.0 / vn2)
            else:
                _reflect(w, j, n, j, hi, 2.0 / vn2)
    _positive_diagonal(low, n)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _positive_diagonal(low, n):
    """``low[:n, :n]`` made lower triangular with a positive diagonal: each column whose
    diagonal is negative changes sign (``L Q = (L D)(D Q)``, ``D = diag(+-1)``)."""
    for j in range(n):
        sg = -1.0 if low[j, j] < 0.0 else 1.0
        for i in range(j):
            low[i, j] = 0.0
        for i in range(j, n):
            low[i, j] *= sg


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def tria_nb(a, n, m, low, w):
    """``low[:n, :n]`` lower with positive diagonal, ``low low^T = a a^T`` for the block
    ``a[:n, :m]`` (m >= n), which is left alone; ``w`` is work of at least (n, m).

    :func:`tria_inplace_nb` on a copy of ``a`` in ``w``."""
    for i in range(n):
        for j in range(m):
            w[i, j] = a[i, j]
    tria_inplace_nb(w, n, m, low)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def cholupdate_nb(low, n, v, sign):
    """In place ``low low^T + sign v v^T`` on the block ``low[:n, :n]`` (``v`` is
    overwritten); False if a downdate would make the matrix indefinite."""
    s = 1.0 if sign > 0 else -1.0
    for k in range(n):
        d = low[k, k]
        r2 = d * d + s * v[k] * v[k]
        if not (r2 > 0.0) or d == 0.0:
            if v[k] == 0.0 and d > 0.0:
                continue
            return False
        r = math.sqrt(r2)
        inv_d = 1.0 / d
        c = r * inv_d
        inv_c = d / r
        sn = v[k] * inv_d
        low[k, k] = r
        for i in range(k + 1, n):
            low[i, k] = (low[i, k] + s * sn * v[i]) * inv_c
            v[i] = c * v[i] - sn * low[i, k]
    return True


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def downdate_nb(low, n, ut, p, vt):
    """In place ``low low^T - U U^T`` on the block ``low[:n, :n]`` for the rows of
    ``ut[:p, :n]`` (``U^T``): the downdates of :func:`cholupdate_nb` by the rows one after
    the other, done column of ``low`` by column (the same operations on the same numbers, in
    an order whose steps overlap); ``vt`` is work of at least (p, n). False if a downdate
    would make the matrix indefinite (``low`` is then partly updated)."""
    for jj in range(p):
        for i in range(n):
            vt[jj, i] = ut[jj, i]
    for k in range(n):
        for jj in range(p):
            d = low[k, k]
            vk = vt[jj, k]
            r2 = d * d - vk * vk
            if not (r2 > 0.0) or d == 0.0:
                if vk == 0.0 and d > 0.0:
                    continue
                return False
            r = math.sqrt(r2)
            inv_d = 1.0 / d
            c = r * inv_d
            inv_c = d / r
            sn = vk * inv_d
            low[k, k] = r
            for i in range(k + 1, n):
                low[i, k] = (low[i, k] - sn * vt[jj, i]) * inv_c
                vt[jj, i] = c * vt[jj, i] - sn * low[i, k]
    return True


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def chol_nb(p, n, low):
    """Cholesky factor of the positive-definite block ``p[:n, :n]`` into ``low``; False if
    it is not positive definite."""
    for j in range(n):
        for i in range(j):
            low[i, j] = 0.0
        d = p[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        low[j, j] = d
        for i in range(j + 1, n):
            e = p[i, j]
            for k in range(j):
                e -= low[i, k] * low[j, k]
            low[i, j] = e / d
    return True


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def repair_nb(p, n, low):
    """``low[:n, :n]`` = Cholesky factor of ``p[:n, :n]`` made symmetric positive definite
    (eigenvalues raised to ``EIG_FLOOR`` times the largest; allocates, for the rare case)."""
    sym = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            sym[i, j] = 0.5 * (p[i, j] + p[j, i])
    vals, vecs = np.linalg.eigh(sym)
    big = 0.0
    for i in range(n):
        big = max(big, abs(vals[i]))
    floor = max(EIG_FLOOR * big, 1e-30)
    a = np.empty((n, n))
    for j in range(n):
        r = math.sqrt(max(vals[j], floor))
        for i in range(n):
            a[i, j] = vecs[i, j] * r
    tria_inplace_nb(a, n, n, low)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def solve_llt_rows(low, p, b, n):
    """In place ``b[:p, :n] = L^-T L^-1 b`` for the lower-triangular ``low[:p, :p]``:
    forward then back substitution on whole rows of ``b`` (all n right-hand sides at once).
    With ``b = C^T`` for a cross covariance ``C`` this is the gain's transpose ``(C P^-1)^T``,
    ``P = L L^T``."""
    for i in range(p):
        for kk in range(i):
            axpy_rows(b, i, b, kk, -low[i, kk], 0, n)
        d = low[i, i]
        for a in range(n):
            b[i, a] /= d
    for i in range(p - 1, -1, -1):
        for kk in range(i + 1, p):
            axpy_rows(b, i, b, kk, -low[kk, i], 0, n)
        d = low[i, i]
        for a in range(n):
            b[i, a] /= d
