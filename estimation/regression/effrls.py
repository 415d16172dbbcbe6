"""Extended forgetting-factor recursive least squares (EFFRLS).

References
----------
.. [Ljung] L. Ljung and T. Soderstrom, *Theory and Practice of Recursive Identification*,
   MIT Press, 1983, sec. 2.6 (RLS with exponential forgetting) and 3.7 (extended form).
.. [Girija] G. Girija, Basappa, J. R. Raol and Padma Madhuranath, "Estimation methods for
   determination of drag characteristics of fly-by-wire aircraft", Defence Science Journal
   51(1), 83-92, 2001: EFFRLS needs no noise statistics, only the forgetting factor
   lambda, chosen from the ratio of process to measurement noise and the conditioning of
   the data (so lambda = 1 for constant parameters).

:func:`choose_forgetting_factor` is a general rule for parameters known to change (the
shortest memory meeting a noise target; its docstring cites Fortescue, Kershenbaum & Ydstie
1981). The drag-polar estimators use :mod:`estimation.dragpolar.forgetting` instead, which
gives lambda = 1 unless the data show the parameters change.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from estimation.filters.eudf import jacobian
from models.types import Array


@dataclass(frozen=True)
class EFFRLSResult:
    """Parameter estimates after each sample ``theta[k]``, the final ``P`` and residuals."""

    theta: Array
    P: Array
    residuals: Array
    forgetting_factor: float

    @property
    def final(self) -> Array:
        """The estimate after the last sample."""
        return self.theta[-1]


def _check_lambda(lam: float) -> float:
    if not 0.0 < lam <= 1.0:
        raise ValueError(f"forgetting_factor: must be in (0, 1], got {lam!r}")
    return float(lam)


def effrls(
    ys: ArrayLike,
    hx: Callable[[Array, int], Array],
    theta0: ArrayLike,
    forgetting_factor: float = 0.999,
    p0: float = 1e4,
    hx_jacobian: Callable[[Array, int], Array] | None = None,
) -> EFFRLSResult:
    """EFFRLS for ``y_k = h(theta, k) + v_k`` [Ljung]_, [Girija]_.

    With ``H_k = dh/dtheta`` at the current estimate (central differences) and forgetting
    factor ``lambda``::

        e_k     = y_k - h(theta_{k-1}, k)
        K_k     = P H^T (lambda I + H P H^T)^{-1}
        theta_k = theta_{k-1} + K_k e_k
        P_k     = (P - K_k H P) / lambda

    Data ``N`` samples old are weighted by ``lambda^N`` (memory about ``1/(1 - lambda)``
    samples), so the estimate follows parameters that change. Rows with a NaN are skipped.
    ``hx_jacobian(theta, k)`` replaces the central differences where given.
    """
    lam = _check_lambda(forgetting_factor)
    y = np.asarray(ys, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    th = np.asarray(theta0, dtype=float).ravel().copy()
    p = np.eye(th.size) * float(p0)
    out = np.empty((y.shape[0], th.size))
    res = np.full(y.shape, np.nan)
    eye_m = np.eye(y.shape[1])
    for k in range(y.shape[0]):
        if np.all(np.isfinite(y[k])):
            if hx_jacobian is not None:
                hk = np.atleast_2d(hx_jacobian(th, k))
            else:
                def hx_k(t: Array, k: int = k) -> Array:
                    return np.atleast_1d(hx(t, k))
                hk = jacobian(hx_k, th)
            e = y[k] - np.atleast_1d(hx(th, k))
            ph = p @ hk.T
            gain = np.linalg.solve(lam * eye_m + hk @ ph, ph.T).T
            th = th + gain @ e
            p = (p - gain @ ph.T) / lam
            p = 0.5 * (p + p.T)
            res[k] = e
        out[k] = th
    return EFFRLSResult(theta=out, P=p, residuals=res, forgetting_factor=lam)


def ffrls(
    y: ArrayLike, X: ArrayLike, forgetting_factor: float = 0.999, p0: float = 1e4
) -> EFFRLSResult:
    """Linear forgetting-factor RLS ``y_k = x_k^T theta + v_k`` (the special case of EFFRLS).

    Raises
    ------
    ValueError
        If ``X`` is not 2-D with as many rows as ``y``.
    """
    xm = np.asarray(X, dtype=float)
    yv = np.asarray(y, dtype=float).ravel()
    if xm.ndim != 2 or xm.shape[0] != yv.size:
        raise ValueError(f"X: expected shape ({yv.size}, p), got {xm.shape}")
    return effrls(yv, lambda t, k: xm[k] @ t, np.zeros(xm.shape[1]), forgetting_factor, p0)


# --- data-driven choice of the forgetting factor ------------------------------------------


@dataclass(frozen=True)
class ForgettingChoice:
    """The chosen forgetting factor and the diagnostics it was chosen from.

    ``memory_samples = 1 / (1 - lambda)`` (``inf`` for lambda = 1), ``memory_s`` the same in
    seconds (None without ``dt``). ``column_rank``, ``condition_number``: of the
    column-equilibrated regressor matrix of the whole record. ``noise_std``, ``noise_ratio =
    noise_std / rms(y)``. ``window_condition_number`` and ``estimate_noise`` (the largest
    nu_i of :func:`choose_forgetting_factor`): the worst over the checked samples at the
    chosen lambda. ``limited_by``: ``"noise"`` or ``"conditioning"`` (the criterion that set
    the memory), ``"minimum"`` (the shortest memory tried passed) or ``"record"`` (no memory
    passed; lambda = 1 is returned with ``message`` saying so).
    """

    forgetting_factor: float
    memory_samples: float
    memory_s: float | None
    column_rank: int
    n_params: int
    condition_number: float
    window_condition_number: float
    noise_std: float
    noise_ratio: float
    estimate_noise: float
    target: float
    max_condition: float
    limited_by: str
    message: str

    def to_dict(self) -> dict[str, float | int | str | None]:
        """JSON-ready dict (``memory_samples`` is None for lambda = 1)."""
        d = dict(self.__dict__)
        if not np.isfinite(self.memory_samples):
            d["memory_samples"] = None
            d["memory_s"] = None
        return d


def _as_rows(X: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
    xm = np.asarray(X, dtype=float)
    yv = np.asarray(y, dtype=float)
    if xm.ndim == 2:
        xm = xm[:, None, :]
    if yv.ndim == 1:
        yv = yv[:, None]
    if xm.ndim != 3 or yv.ndim != 2 or xm.shape[:2] != yv.shape:
        raise ValueError(f"X: expected shape (n, p) or (n, m, p) matching y {yv.shape}, "
                         f"got {xm.shape}")
    ok = np.all(np.isfinite(yv), axis=1) & np.all(np.isfinite(xm), axis=(1, 2))
    return xm[ok], yv[ok]


def _block_noise_std(xm: Array, yv: Array, block: int) -> float:
    """Noise standard deviation from least-squares fits in blocks of ``block`` samples::

        s_b^2 = RSS_b / (m L - rank_b),   sigma^2 = median_b(s_b^2) / (1 - 2 / (9 nu))^3

    (the median is robust to the few blocks that straddle a parameter change; the factor
    is the Wilson-Hilferty median of chi^2_nu / nu, nu the median degrees of freedom).
    """
    n, m, p = xm.shape
    s2, dof = [], []
    for a in range(0, n - block + 1, block):
        A = xm[a:a + block].reshape(-1, p)
        b = yv[a:a + block].ravel()
        theta, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
        nu = b.size - rank
        if nu >= 1:
            s2.append(float(np.sum((b - A @ theta) ** 2)) / nu)
            dof.append(nu)
    if not s2:
        raise ValueError(f"block: {block} samples leave no degrees of freedom")
    nu_med = float(np.median(dof))
    return float(np.sqrt(np.median(s2) / (1.0 - 2.0 / (9.0 * nu_med)) ** 3))


def _window_stats(g: Array, lam: float, first: int, sigma: float, rms_y: float,
                  m: int) -> tuple[float, float]:
    """Worst window condition number and estimate noise over samples ``k >= first``."""
    from scipy.signal import lfilter

    n, p, _ = g.shape
    flat = g.reshape(n, p * p)
    mk: np.ndarray
    m2: np.ndarray
    w: np.ndarray
    if lam < 1.0:
        mk = lfilter([1.0], [1.0, -lam], flat, axis=0)[first:]
        m2 = lfilter([1.0], [1.0, -lam * lam], flat, axis=0)[first:]
        w = (1.0 - lam ** (np.arange(first, n) + 1.0)) / (1.0 - lam)
    else:
        mk = np.cumsum(flat, axis=0)[first:]
        m2, w = mk, np.arange(first, n) + 1.0
    mk, m2 = mk.reshape(-1, p, p), m2.reshape(-1, p, p)
    d = np.sqrt(np.einsum("kii->ki", mk))
    if np.any(d <= 0):
        return float("inf"), float("inf")
    ms = mk / (d[:, :, None] * d[:, None, :])
    ev = np.linalg.eigvalsh(ms)
    if np.any(ev[:, 0] <= ev[:, -1] * 1e-13):
        return float("inf"), float("inf")
    kappa = float(np.max(np.sqrt(ev[:, -1] / ev[:, 0])))
    # C = sigma^2 M^-1 M2 M^-1 in the scaled variables, nu_i^2 = C_ii M_ii / (m W) / rms_y^2
    msi = np.linalg.inv(ms)
    m2s = m2 / (d[:, :, None] * d[:, None, :])
    c = np.einsum("kij,kjl,kli->ki", msi, m2s, msi)
    nu = sigma / rms_y * np.sqrt(np.max(c, axis=1) / (m * w))
    return kappa, float(np.max(nu))


def choose_forgetting_factor(
    X: ArrayLike,
    y: ArrayLike,
    *,
    dt: float | None = None,
    noise_std: float | None = None,
    target: float = 1e-3,
    max_condition: float = 1e3,
    settle: float = 2.0,
    block: int | None = None,
) -> ForgettingChoice:
    """Forgetting factor from the noise ratio, condition number and column rank of the data.

    Girija et al. (2001) choose EFFRLS's lambda from these three [Girija]_; this is a rule
    that does so. For ``y_k = X_k theta + v_k`` (``X_k`` one row, or ``m`` rows per sample;
    for a nonlinear model the Jacobian rows), exponential forgetting weights sample ``j`` at
    time ``k`` by ``lambda^(k-j)``, so the estimate at ``k`` is weighted least squares with::

        M_k  = sum_j lambda^(k-j) X_j^T X_j,   M2_k = sum_j lambda^(2(k-j)) X_j^T X_j,
        W_k  = sum_j lambda^(k-j),             Cov(theta_k) = sigma^2 M_k^-1 M2_k M_k^-1

    (white noise of standard deviation sigma; [Ljung]_ sec. 2.6). With ``D = diag(M_k)``
    the column-equilibrated window matrix is ``S_k = D^-1/2 M_k D^-1/2`` (van der Sluis'
    near-optimal scaling), its condition number ``kappa_k = sqrt(cond(S_k))`` is that of
    the weighted regressor matrix, and the noise each parameter puts on the fit, relative
    to the signal, is::

        nu_i,k = sqrt(Cov_ii M_ii / (m W_k)) / rms(y)
               ~ (sigma / rms(y)) sqrt(VIF_i / (m N (1 + lambda)))   (stationary data)

    with ``N = 1 / (1 - lambda)`` the memory and ``VIF_i = (S^-1)_ii <= 1 / lambda_min(S)``
    the variance inflation of parameter ``i``: noise ratio / sqrt(N), inflated by the
    conditioning. The rule takes the *shortest* memory ``N`` (best tracking, [Ljung]_ sec.
    2.6: memory trades noise against tracking lag) for which, at every sample
    ``k >= settle N`` (the window has filled; the last sample if that is past the end),

    1. ``S_k`` is full rank and ``kappa_k <= max_condition``, and
    2. ``max_i nu_i,k <= target``.

    The memory is searched on a grid of powers of 2 from ``2 p`` to ``10 n`` samples,
    then lambda = 1, and refined by bisection (in log N, to 0.3 %). This balances the
    information in the window against the noise, in the spirit of the variable forgetting
    factor of Fortescue, Kershenbaum & Ydstie, whose nominal memory is
    ``N0 = Sigma0 / sigma^2`` [Fortescue]_; here lambda is fixed, its memory the shortest
    that meets the noise target. If the whole record does
    not meet the criteria, lambda = 1 is returned (``limited_by = "record"``, with a message).

    Parameters
    ----------
    X, y
        Regressors ``(n, p)`` or ``(n, m, p)`` and measurements ``(n,)`` or ``(n, m)``;
        samples with a NaN are dropped (EFFRLS skips them without forgetting).
    dt
        Sample interval in s, for ``memory_s``.
    noise_std
        Known noise standard deviation; by default estimated from least-squares fits in
        blocks of ``block`` samples (default ``max(4 p, n / 20)``), which follow slow
        parameter changes: ``sigma^2 = median_b RSS_b / (m L - rank_b)`` (Wilson-Hilferty
        corrected median).
    target
        Largest relative noise ``nu`` on the fit allowed from the estimate.
    max_condition
        Largest condition number of the equilibrated window matrix.
    settle
        Memories after which the window counts as filled.

    Raises
    ------
    ValueError
        For bad shapes, too few samples, or a column-rank-deficient regressor matrix (then
        no forgetting factor can identify the parameters; the message names the column
        most involved in the null space).

    References
    ----------
    .. [Fortescue] T. R. Fortescue, L. S. Kershenbaum and B. E. Ydstie, "Implementation of
       self-tuning regulators with variable forgetting factors", Automatica 17(6), 831-835,
       1981.
    """
    xm, yv = _as_rows(X, y)
    n, m, p = xm.shape
    if n < 2 * p + 2:
        raise ValueError(f"X: {n} complete samples, need >= {2 * p + 2} for {p} parameters")
    if not (target > 0 and max_condition > 1 and settle >= 0):
        raise ValueError("target must be > 0, max_condition > 1 and settle >= 0")
    rank, cond = _full_rank(xm.reshape(-1, p))
    if noise_std is None:
        noise_std = _block_noise_std(xm, yv, int(block or max(4 * p, n // 20)))
    elif not noise_std > 0:
        raise ValueError(f"noise_std: must be > 0, got {noise_std!r}")
    rms_y = float(np.sqrt(np.mean(yv**2)))
    g = np.einsum("kri,krj->kij", xm, xm)

    def check(mem: float) -> tuple[bool, str, float, float]:
        lam = 1.0 - 1.0 / mem if np.isfinite(mem) else 1.0
        first = min(n - 1, int(np.ceil(settle * mem))) if np.isfinite(mem) else n - 1
        kap, nu = _window_stats(g, lam, first, float(noise_std), rms_y, m)
        bad = "conditioning" if not kap <= max_condition else "noise" if nu > target else ""
        return not bad, bad, kap, nu

    grid = [*(2.0 * p * 2.0**i for i in range(64) if 2.0 * p * 2.0**i <= 10.0 * n),
            float("inf")]
    found = _shortest_memory(check, grid)
    if found is None:
        _, _, kap, nu = check(float("inf"))
        msg = (f"no memory meets the criteria (on the whole record: window condition "
               f"{kap:.3g} vs {max_condition:.3g}, estimate noise {nu:.3g} vs {target:.3g}); "
               "using lambda = 1, the longest memory")
        return ForgettingChoice(1.0, float("inf"), None, rank, p, cond, kap, float(noise_std),
                                float(noise_std) / rms_y, nu, target, max_condition,
                                "record", msg)
    mem, why, kap, nu = found
    lam = 1.0 - 1.0 / mem if np.isfinite(mem) else 1.0
    msg = (f"memory {mem:.4g} samples set by the {why} criterion" if why != "minimum"
           else f"the shortest memory tried ({mem:.4g} samples) meets the criteria")
    return ForgettingChoice(lam, mem, None if dt is None or not np.isfinite(mem) else mem * dt,
                            rank, p, cond, kap, float(noise_std), float(noise_std) / rms_y,
                            nu, target, max_condition, why, msg)


def _full_rank(a: np.ndarray) -> tuple[int, float]:
    """Rank and condition number of the column-normalised regressors ``a`` (rows, p);
    ValueError naming the column when a column is zero or the rank is below p."""
    p = a.shape[1]
    norms = np.linalg.norm(a, axis=0)
    if np.any(norms == 0):
        j = int(np.flatnonzero(norms == 0)[0])
        raise ValueError(f"X: column {j} is zero: column rank < {p}, the parameters are not "
                         "identifiable from these data (no forgetting factor helps)")
    _, sv, vt = np.linalg.svd(a / norms, full_matrices=False)
    rank = int(np.sum(sv > sv[0] * max(a.shape) * np.finfo(float).eps))
    if rank < p:
        j = int(np.argmax(np.abs(vt[-1])))
        raise ValueError(f"X: column rank {rank} < {p} parameters (column {j} is a "
                         "combination of the others): not identifiable from these data, no "
                         "forgetting factor helps")
    return rank, float(sv[0] / sv[-1])


def _shortest_memory(check: Callable[[float], tuple[bool, str, float, float]],
                     grid: list[float]) -> tuple[float, str, float, float] | None:
    """The shortest memory on ``grid`` that passes ``check``, refined by 8 bisections in
    log N against the last failing one: (memory, limiting criterion, kappa, nu); None if
    none passes. The criterion is "minimum" when the first grid point passes."""
    prev_fail, why = None, "minimum"
    for mem in grid:
        ok, bad, kap, nu = check(mem)
        if ok:
            break
        prev_fail, why = mem, bad
    else:
        return None
    if prev_fail is not None and np.isfinite(mem):
        lo, hi = prev_fail, mem
        for _ in range(8):
            mid = float(np.sqrt(lo * hi))
            ok_m, bad_m, kap_m, nu_m = check(mid)
            if ok_m:
                hi, kap, nu = mid, kap_m, nu_m
            else:
                lo, why = mid, bad_m
        mem = hi
    return mem, why, kap, nu
