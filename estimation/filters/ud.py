"""U-D factorised Kalman filter: Bierman measurement update, Thornton MWGS time update.

The covariance is carried as ``P = U diag(d) U^T`` with ``U`` unit upper triangular and
``d > 0``; it is never formed during the recursion, so round-off cannot make it indefinite.

References
----------
.. [Bierman] G. J. Bierman, *Factorization Methods for Discrete Sequential Estimation*,
   Academic Press, 1977: ch. III (U-D factorisation, the scalar measurement update,
   "Bierman's algorithm") and ch. VI (Thornton's modified weighted Gram-Schmidt time update).
.. [Thornton] C. L. Thornton and G. J. Bierman, "Gram-Schmidt algorithms for covariance
   propagation", *Int. J. Control* 25(2), 243-260, 1977.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class UDState:
    """Estimate ``x`` with covariance ``P = U diag(d) U^T``."""

    x: Array
    U: Array
    d: Array

    @property
    def P(self) -> Array:
        """The covariance ``U diag(d) U^T`` (formed only on request)."""
        return (self.U * self.d) @ self.U.T


def _square(name: str, a: ArrayLike, n: int | None = None) -> Array:
    m = np.atleast_2d(np.asarray(a, dtype=float))
    if m.ndim != 2 or m.shape[0] != m.shape[1] or (n is not None and m.shape[0] != n):
        want = f"({n}, {n})" if n is not None else "square"
        raise ValueError(f"{name}: expected a {want} matrix, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{name}: contains NaN or inf")
    return m


def ud_decompose(P: ArrayLike) -> tuple[Array, Array]:
    """Factor a symmetric positive (semi-)definite ``P = U diag(d) U^T`` [Bierman]_ III.

    Column by column from the last::

        d_j  = P_jj - sum_{k>j} d_k U_jk^2
        U_ij = (P_ij - sum_{k>j} d_k U_ik U_jk) / d_j,   i < j

    Raises
    ------
    ValueError
        If ``P`` is not square and symmetric or has a negative pivot (not PSD).
    """
    p = _square("P", P)
    if not np.allclose(p, p.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(p).max())):
        raise ValueError("P: not symmetric")
    n = p.shape[0]
    U = np.eye(n)
    d = np.zeros(n)
    scale = max(np.abs(np.diag(p)).max(), 1e-300)
    for j in range(n - 1, -1, -1):
        tail = slice(j + 1, n)
        d[j] = p[j, j] - np.sum(d[tail] * U[j, tail] ** 2)
        if d[j] < -1e-12 * scale:
            raise ValueError(f"P: not positive semi-definite (pivot {j} is {d[j]:.3g})")
        if d[j] <= 0.0:
            d[j] = 0.0
            continue
        U[:j, j] = (p[:j, j] - (U[:j, tail] * d[tail]) @ U[j, tail]) / d[j]
    return U, d


def bierman_update(state: UDState, h: ArrayLike, r: float, z: float) -> UDState:
    """Scalar measurement ``z = h^T x + v``, ``var(v) = r`` (Bierman's algorithm [Bierman]_).

    With ``f = U^T h``, ``v = d * f``, ``alpha_0 = r``, for ``j = 1..n``::

        alpha_j = alpha_{j-1} + f_j v_j
        d_j'    = d_j alpha_{j-1} / alpha_j
        U_ij'   = U_ij - (f_j / alpha_{j-1}) b_i,   b_i <- b_i + U_ij v_j   (i < j)

    starting from ``b_j = v_j``; the gain is ``K = b / alpha_n`` and
    ``x' = x + K (z - h^T x)``. Algebraically the conventional update
    ``P' = P - K h^T P`` [Bierman]_ III.4.
    """
    if not r > 0.0:
        raise ValueError(f"r: measurement variance must be > 0, got {r!r}")
    h = np.asarray(h, dtype=float).ravel()
    n = state.x.size
    if h.size != n:
        raise ValueError(f"h: expected {n} elements, got {h.size}")
    U = state.U.copy()
    d = state.d.copy()
    x = state.x.copy()
    _bierman_nb(U, d, x, h, float(r), float(z))
    return UDState(x=x, U=U, d=d)


@nb.njit(cache=True)
def _bierman_nb(U, d, x, h, r, z):
    """In-place recursion of :func:`bierman_update` (compiled)."""
    n = x.size
    f = U.T @ h
    v = d * f
    b = np.zeros(n)
    alpha = r
    for j in range(n):
        alpha_old = alpha
        alpha = alpha_old + f[j] * v[j]
        d[j] *= alpha_old / alpha
        b[j] = v[j]
        lam = -f[j] / alpha_old
        for i in range(j):
            u_old = U[i, j]
            U[i, j] = u_old + b[i] * lam
            b[i] += u_old * v[j]
    innov = z - h @ x
    for i in range(n):
        x[i] += b[i] / alpha * innov


def measurement_update(state: UDState, H: ArrayLike, R: ArrayLike, z: ArrayLike) -> UDState:
    """Vector measurement ``z = H x + v``, ``cov(v) = R``, as scalar Bierman updates.

    A non-diagonal ``R = L L^T`` is decorrelated first (``L^{-1} z = L^{-1} H x + w``,
    ``cov(w) = I``) [Bierman]_ III.3.
    """
    z = np.atleast_1d(np.asarray(z, dtype=float))
    m = z.size
    Hm = np.asarray(H, dtype=float).reshape(m, state.x.size)
    Rm = _square("R", R, m)
    if np.count_nonzero(Rm - np.diag(np.diag(Rm))):
        L = np.linalg.cholesky(Rm)
        Hm = np.linalg.solve(L, Hm)
        z = np.linalg.solve(L, z)
        rv = np.ones(m)
    else:
        rv = np.diag(Rm)
    for i in range(m):
        state = bierman_update(state, Hm[i], float(rv[i]), float(z[i]))
    return state


def thornton_predict(
    state: UDState,
    Phi: ArrayLike,
    Q: ArrayLike,
    G: ArrayLike | None = None,
    x_pred: ArrayLike | None = None,
) -> UDState:
    """Time update ``x' = Phi x``, ``P' = Phi P Phi^T + G Q G^T`` by Thornton's MWGS.

    ``Q = Uq diag(dq) Uq^T`` is factored, ``W = [Phi U, G Uq]`` and ``Dw = diag(d, dq)``;
    then ``P' = W Dw W^T`` and the modified weighted Gram-Schmidt sweep, for ``j = n..1``::

        c    = Dw w_j,    d_j' = w_j^T c
        U_ij' = w_i^T c / d_j',    w_i <- w_i - U_ij' w_j     (i < j)

    gives ``P' = U' diag(d') U'^T`` directly [Thornton]_, [Bierman]_ VI.2. ``x_pred``
    replaces ``Phi x`` for an extended filter (nonlinear state propagation).
    """
    n = state.x.size
    phi = _square("Phi", Phi, n)
    q = _square("Q", Q)
    g = np.eye(n) if G is None else np.asarray(G, dtype=float).reshape(n, q.shape[0])
    uq, dq = ud_decompose(q)
    W = np.hstack([phi @ state.U, g @ uq])
    Dw = np.concatenate([state.d, dq])
    U, d = _mwgs_nb(W, Dw)
    x = phi @ state.x if x_pred is None else np.asarray(x_pred, dtype=float).ravel()
    return UDState(x=x, U=U, d=d)


@nb.njit(cache=True)
def _mwgs_nb(W, Dw):
    """The modified weighted Gram-Schmidt sweep of :func:`thornton_predict` (compiled)."""
    n = W.shape[0]
    U = np.eye(n)
    d = np.zeros(n)
    for j in range(n - 1, -1, -1):
        c = Dw * W[j]
        d[j] = W[j] @ c
        if d[j] <= 0.0:
            d[j] = 0.0
            continue
        for i in range(j):
            U[i, j] = (W[i] @ c) / d[j]
        for i in range(j):
            W[i] -= U[i, j] * W[j]
    return U, d


def ud_init(x0: ArrayLike, P0: ArrayLike) -> UDState:
    """A :class:`UDState` from a mean and a covariance."""
    x = np.asarray(x0, dtype=float).ravel()
    U, d = ud_decompose(_square("P0", P0, x.size))
    return UDState(x=x, U=U, d=d)


@dataclass(frozen=True)
class UDFilterResult:
    """Filtered estimates ``x[k]`` and the diagonals of their covariances ``p_diag[k]``."""

    x: Array
    p_diag: Array
    final: UDState


def ud_filter(
    zs: ArrayLike,
    Phi: ArrayLike,
    H: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    x0: ArrayLike,
    P0: ArrayLike,
) -> UDFilterResult:
    """Linear time-invariant U-D filter over measurements ``zs`` (shape (N, m)).

    For each k: predict (Thornton, :func:`thornton_predict`) then update (Bierman,
    :func:`measurement_update`); identical in exact arithmetic to the Kalman filter
    ``x' = Phi x``, ``P' = Phi P Phi^T + Q``, ``K = P' H^T (H P' H^T + R)^-1``.
    """
    z = np.asarray(zs, dtype=float)
    if z.ndim == 1:
        z = z[:, None]
    state = ud_init(x0, P0)
    xs = np.empty((z.shape[0], state.x.size))
    ps = np.empty_like(xs)
    for k in range(z.shape[0]):
        state = thornton_predict(state, Phi, Q)
        state = measurement_update(state, H, R, z[k])
        xs[k] = state.x
        ps[k] = np.einsum("ij,j,ij->i", state.U, state.d, state.U)
    return UDFilterResult(x=xs, p_diag=ps, final=state)
