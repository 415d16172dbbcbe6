"""Square-root covariance algebra (numpy): triangularisation by QR and rank-1 Cholesky
updates and downdates.

``tria(A)``
    The lower-triangular ``L`` with positive diagonal such that ``L L^T = A A^T``: the
    transpose of the R factor of the QR decomposition of ``A^T`` (LAPACK ``dgeqrf`` through
    :func:`numpy.linalg.qr`), with the signs of its columns fixed. For ``A A^T`` positive
    definite this is the Cholesky factor, so it is unique.
``cholupdate(L, v, sign)``
    ``L'`` with ``L' L'^T = L L^T + sign v v^T`` (sign = +1 update, -1 downdate): the
    classical rotation-free algorithm (Golub & Van Loan, *Matrix Computations*, 4th ed.,
    sec. 6.5.4; the ``cholupdate`` of the square-root UKF, van der Merwe & Wan 2001, eq. 18).
    A downdate that would leave ``L L^T`` indefinite returns ``None``.
``repair(P)``
    The Cholesky factor of the symmetric part of ``P`` with its eigenvalues raised to a floor
    (``1e-12`` times the largest, at least ``1e-30``): the fallback when a downdate fails
    numerically (Higham, "Computing a nearest symmetric positive semidefinite matrix", 1988).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

EIG_FLOOR = 1e-12
"""Relative eigenvalue floor of :func:`repair`."""


def tria(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Lower-triangular ``L`` (positive diagonal) with ``L L^T = A A^T``; ``A`` is (n, m)."""
    n, m = a.shape
    if m < n:
        a = np.hstack([a, np.zeros((n, n - m))])
    r: NDArray[np.float64] = np.linalg.qr(a.T, mode="r")  # type: ignore[assignment]
    lo = r.T.copy()
    sign = np.where(np.diag(lo) < 0.0, -1.0, 1.0)
    return np.tril(lo * sign[None, :])


def cholupdate(low: NDArray[np.float64], v: NDArray[np.float64],
               sign: float) -> NDArray[np.float64] | None:
    """Rank-1 update (``sign > 0``) or downdate (``sign < 0``) of a lower Cholesky factor.

    Returns a new array, or ``None`` if a downdate would make the matrix indefinite.
    """
    lo = low.copy()
    w = np.array(v, dtype=np.float64, copy=True)
    s = 1.0 if sign > 0 else -1.0
    n = lo.shape[0]
    for k in range(n):
        d = lo[k, k]
        r2 = d * d + s * w[k] * w[k]
        if not r2 > 0.0 or d == 0.0:
            if w[k] == 0.0 and d > 0.0:
                continue
            return None
        r = np.sqrt(r2)
        c, sn = r / d, w[k] / d
        lo[k, k] = r
        if k + 1 < n:
            lo[k + 1:, k] = (lo[k + 1:, k] + s * sn * w[k + 1:]) / c
            w[k + 1:] = c * w[k + 1:] - sn * lo[k + 1:, k]
    return lo


def repair(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cholesky factor of ``P`` made symmetric positive definite (see the module docstring)."""
    sym = 0.5 * (p + p.T)
    vals, vecs = np.linalg.eigh(sym)
    floor = max(EIG_FLOOR * float(np.max(np.abs(vals))), 1e-30)
    vals = np.maximum(vals, floor)
    return tria(vecs * np.sqrt(vals)[None, :])


def solve_lower(low: NDArray[np.float64], b: NDArray[np.float64],
                trans: bool = False) -> NDArray[np.float64]:
    """``L^-1 b`` (or ``L^-T b`` with ``trans``) for lower-triangular ``L``.

    :func:`numpy.linalg.solve` (LAPACK ``dgesv``; exact for a triangular matrix up to
    rounding): on the filters' small matrices scipy's ``solve_triangular`` (``dtrtrs`` in
    scipy's threaded OpenBLAS) was measured 100-1000 times slower on a loaded machine."""
    return np.asarray(np.linalg.solve(low.T if trans else low, b), dtype=np.float64)


def gain(pxz: NDArray[np.float64], sz: NDArray[np.float64]) -> NDArray[np.float64]:
    """``K = Pxz (Sz Sz^T)^-1`` by two triangular solves (van der Merwe & Wan 2001, eq. 27)."""
    return solve_lower(sz, solve_lower(sz, pxz.T), trans=True).T
