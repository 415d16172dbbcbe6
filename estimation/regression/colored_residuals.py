"""Parameter covariance when the residuals are coloured (autocorrelated).

The usual bounds, ``s^2 (X^T X)^-1`` for least squares and the Cramer-Rao bound ``M^-1``
for output error, assume white residuals. Flight-data residuals are coloured (unmodelled
dynamics, turbulence, slowly drifting biases), and with thousands of correlated samples those
bounds can be many times too small. The residual-spectrum correction of Morelli & Klein
replaces the white-noise assumption by the residual autocovariance estimated from the
residuals themselves [KM]_ (equation-error and output-error chapters); [GM]_ applies it to
recursive least squares and notes that a few lags of the autocorrelation suffice. (The
original Morelli & Klein papers named in issue 13, a 1994 NASA contractor report and a 1997
J. Guidance, Control, and Dynamics article, could not be checked here; their numbers are not
repeated.)

With the biased sample auto/cross-covariance of the ``m``-dimensional residuals ``e_i``::

    R_vv(k) = 1/N sum_{i=1}^{N-k} e_i e_{i+k}^T,        k = 0 .. L

and sensitivities ``S_i = dy_i/dtheta`` (m x p), weighting ``R`` (m x m)::

    M        = sum_i S_i^T R^-1 S_i
    Cov(th)  = M^-1 [ sum_i sum_j S_i^T R^-1 R_vv(j - i) R^-1 S_j ] M^-1

(``R_vv(-k) = R_vv(k)^T``; only ``|i - j| <= L`` kept). Least squares (equation error)
``y = X theta + v`` is the case ``m = 1``, ``S_i = x_i^T``::

    Cov(th)  = (X^T X)^-1 [ sum_i sum_j x_i R_vv(i - j) x_j^T ] (X^T X)^-1

Both are evaluated as lag sums, ``D = A_0 + sum_{k=1}^L (A_k + A_k^T)`` with
``A_k = sum_i U_i^T R_vv(k) U_{i+k}``, ``U_i = R^-1 S_i``: O(N m^2 p L) work, never the
N x N double sum.

Truncation lag ``L`` (reported in the result): the residual autocorrelation
``rho_k = R_vv(k) / R_vv(0)`` of each output is compared with the band ``+-2 / sqrt(N)``, the
2-sigma band of the sample autocorrelation of a white sequence (its large-lag standard error
is ``1/sqrt(N)``, [Bartlett]_). ``L`` is the last lag before the first run of
``run`` (default 5) consecutive lags that all lie inside the band, the largest such lag over
the outputs, capped at ``N // 4``. The rule depends only on the residuals, so the result is
reproducible; a fixed ``max_lag`` overrides it.

The effective number of independent samples of a residual series [BH]_::

    N_eff = N / (1 + 2 sum_{k=1}^L rho_k)

over the same truncated lags, clipped to ``[1, N]``.

References
----------
.. [KM] V. Klein and E. A. Morelli, *Aircraft System Identification: Theory and Practice*,
   AIAA Education Series, AIAA, Reston VA, 2006 (ISBN 1-56347-832-3): the colored-residual
   correction of E. A. Morelli and V. Klein for equation error and for output error.
.. [GM] J. A. Grauer and E. A. Morelli, "Parameter uncertainty for aircraft aerodynamic
   modeling using recursive least squares", NASA Langley Research Center, NASA Technical
   Reports Server document 20160007740.
.. [BH] G. V. Bayley and J. M. Hammersley, "The effective number of independent observations
   in an autocorrelated time series", Supplement to the Journal of the Royal Statistical
   Society 8(2), 1946, pp. 184-197.
.. [Bartlett] M. S. Bartlett, "On the theoretical specification and sampling properties of
   autocorrelated time-series", Supplement to the Journal of the Royal Statistical Society
   8(1), 1946, pp. 27-41.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.types import Array

METHOD = "morelli-klein residual spectrum"
BAND_SIGMAS = 2.0  # the white-noise band is +-2/sqrt(N)
DEFAULT_RUN = 5  # consecutive in-band lags that end the correlated part


@dataclass(frozen=True)
class ColoredResidualCovariance:
    """Parameter covariance corrected for coloured residuals, with the plain bound beside it.

    Attributes
    ----------
    covariance : (p, p) corrected covariance ``M^-1 D M^-1``.
    std : (p,) corrected standard errors ``sqrt(diag(covariance))``; NaN where that
        diagonal is not positive (the truncated lag sum is not guaranteed positive
        definite; it happens only with strongly negative residual correlations).
    plain_std : (p,) the white-residual bound: ``sqrt(diag(R_vv(0) (X^T X)^-1))`` for least
        squares (ML noise estimate ``RSS / N``), ``sqrt(diag(M^-1))`` for output error.
    ratio : (p,) ``std / plain_std``, how optimistic the plain bound was (1 = white).
    lag : truncation lag ``L`` used (0 = white residuals, no correction).
    lag_rule : ``"fixed"`` (``max_lag`` given), ``"band"`` (white-noise band rule) or
        ``"cap"`` (the band was not reached before ``N // 4``).
    n_samples : number of (finite) samples used.
    method : name of the correction.
    """

    covariance: Array
    std: Array
    plain_std: Array
    ratio: Array
    lag: int
    lag_rule: str
    n_samples: int
    method: str = METHOD

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready plain values (lists and numbers; NaN as ``None``)."""
        def plain(a: Array) -> list:
            out = a.astype(object)
            out[~np.isfinite(a)] = None
            return out.tolist()

        return {
            "method": self.method,
            "lag": int(self.lag),
            "lag_rule": self.lag_rule,
            "n_samples": int(self.n_samples),
            "std": plain(self.std),
            "plain_std": plain(self.plain_std),
            "ratio": plain(self.ratio),
            "covariance": plain(self.covariance),
        }


def _residual_matrix(e: ArrayLike, name: str = "e") -> tuple[Array, NDArray[np.bool_]]:
    """``e`` as (N, m) with non-finite rows zeroed, and the mask of finite rows."""
    ev = np.asarray(e, dtype=float)
    if ev.ndim == 1:
        ev = ev[:, None]
    if ev.ndim != 2 or ev.shape[0] == 0 or ev.shape[1] == 0:
        raise ValueError(f"{name}: expected shape (N,) or (N, m), got {np.shape(e)}")
    ok = np.all(np.isfinite(ev), axis=1)
    return np.where(ok[:, None], ev, 0.0), ok


def _autocovariance(ev: Array, n_valid: int, max_lag: int) -> Array:
    """``R_vv(k)``, k = 0..max_lag, shape (L+1, m, m), by FFT (zero-padded, no wrap)."""
    n = ev.shape[0]
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(ev, n=nfft, axis=0)
    # sum_i e_{i,a} e_{i+k,b}: the cross-correlation, conj(F_a) F_b in frequency
    cross = np.fft.irfft(np.conj(f)[:, :, None] * f[:, None, :], n=nfft, axis=0)
    return cross[: max_lag + 1] / n_valid


def residual_autocorrelation(e: ArrayLike, max_lag: int) -> Array:
    """Biased sample auto/cross-covariance ``R_vv(k) = 1/N sum_i e_i e_{i+k}^T``.

    Parameters
    ----------
    e : (N,) or (N, m) residuals, in time order. A row with a NaN/inf is missing: it is
        left in place (the time lags are kept) but contributes nothing, and ``N`` counts
        the finite rows only.
    max_lag : highest lag ``k`` (``0 <= max_lag < N``).

    Returns
    -------
    (max_lag + 1,) for 1-D ``e``, else (max_lag + 1, m, m) with ``[k, a, b] =
    1/N sum_i e_{i,a} e_{i+k,b}``. Not normalised: divide by ``R_vv(0)`` for correlations.

    Raises
    ------
    ValueError
        If ``e`` has the wrong shape or fewer than 2 finite rows, or ``max_lag`` is out of
        range.
    """
    ev, ok = _residual_matrix(e)
    n_valid = int(ok.sum())
    if n_valid < 2:
        raise ValueError(f"e: needs at least 2 finite rows, got {n_valid}")
    _check_max_lag(max_lag, ev.shape[0])
    r = _autocovariance(ev, n_valid, int(max_lag))
    return r[:, 0, 0] if np.ndim(e) == 1 else r


def _check_max_lag(max_lag: int, n: int) -> None:
    if isinstance(max_lag, bool) or int(max_lag) != max_lag or not 0 <= max_lag < n:
        raise ValueError(f"max_lag: must be an integer in [0, N-1] = [0, {n - 1}], "
                         f"got {max_lag!r}")


def _band_lag(r: Array, n_valid: int, run: int, cap: int) -> tuple[int, str]:
    """The white-noise band rule on ``R_vv`` (L+1, m, m); ``(lag, "band" | "cap")``."""
    diag = np.einsum("kaa->ka", r)  # auto-covariances of each output, (L+1, m)
    var0 = diag[0]
    live = var0 > 0
    if not np.any(live):
        return 0, "band"
    rho = diag[:, live] / var0[live]
    inside = np.abs(rho[1:]) <= BAND_SIGMAS / np.sqrt(n_valid)  # lags 1..cap+run
    lag = 0
    for col in inside.T:
        if col.size < run:  # too short to see a run: no evidence the correlation ended
            return cap, "cap"
        # win[s]: the `run` consecutive lags s+1 .. s+run are all inside the band
        win = np.asarray(np.lib.stride_tricks.sliding_window_view(col, run).all(axis=1))
        hit = np.flatnonzero(win[: cap + 1])
        if hit.size == 0:
            return cap, "cap"
        lag = max(lag, int(hit[0]))
    return lag, "band"


def truncation_lag(e: ArrayLike, run: int = DEFAULT_RUN) -> tuple[int, str]:
    """The truncation lag by the white-noise band rule (see the module docstring).

    Returns
    -------
    ``(lag, rule)`` with ``rule`` ``"band"`` or ``"cap"`` (no run of ``run`` in-band lags
    before ``N // 4``; the lag is then ``N // 4``).
    """
    ev, ok = _residual_matrix(e)
    lag, rule, _ = _lag_and_covariance(ev, int(ok.sum()), None, run)
    return lag, rule


def _lag_and_covariance(ev: Array, n_valid: int, max_lag: int | None,
                        run: int) -> tuple[int, str, Array]:
    n = ev.shape[0]
    if run < 1:
        raise ValueError(f"run: must be >= 1, got {run!r}")
    if max_lag is not None:
        _check_max_lag(max_lag, n)
        return int(max_lag), "fixed", _autocovariance(ev, n_valid, int(max_lag))
    cap = max(n // 4, 0)
    r = _autocovariance(ev, n_valid, min(cap + run, n - 1))
    lag, rule = _band_lag(r, n_valid, run, cap)
    return lag, rule, r[: lag + 1]


def _sandwich_middle(u: Array, r: Array) -> Array:
    """``D = A_0 + sum_k (A_k + A_k^T)``, ``A_k = sum_i U_i^T R_vv(k) U_{i+k}``.

    ``u`` is (N, m, p) (``R^-1 S_i``), ``r`` is (L+1, m, m). O(N m^2 p L).
    """
    n, m, p = u.shape
    flat = u.reshape(n, m * p)
    d = np.zeros((p, p))
    for k in range(r.shape[0]):
        # C_k[(a, p), (b, q)] = sum_i U_{i,a,p} U_{i+k,b,q}, then A_k = sum_ab R_ab C_k
        c = (flat[: n - k].T @ flat[k:]).reshape(m, p, m, p)
        a = np.einsum("ab,apbq->pq", r[k], c)
        d += a if k == 0 else a + a.T
    return d


def _inverse(m: Array, name: str) -> Array:
    if not np.all(np.isfinite(m)) or np.linalg.matrix_rank(m) < m.shape[0]:
        raise ValueError(f"{name}: information matrix is singular (a parameter is not "
                         "identifiable from these data)")
    return np.asarray(np.linalg.inv(m), dtype=np.float64)


def output_error_covariance(
    sensitivities: ArrayLike,
    residuals: ArrayLike,
    weighting: ArrayLike | None = None,
    *,
    max_lag: int | None = None,
    run: int = DEFAULT_RUN,
) -> ColoredResidualCovariance:
    """Output-error / ML parameter covariance with coloured residuals [KM]_.

    ``Cov = M^-1 [sum_i sum_j S_i^T R^-1 R_vv(j-i) R^-1 S_j] M^-1``,
    ``M = sum_i S_i^T R^-1 S_i`` (the module docstring gives the lag sums and the lag rule).

    Parameters
    ----------
    sensitivities : (N, m, p) ``S_i = dy_i/dtheta`` at the estimate ((N, p) for ``m = 1``).
    residuals : (N, m) (or (N,)) ``z_i - y_i(theta)`` in time order. Rows with a NaN/inf
        (in the residuals or the sensitivities) are left out of every sum (the time lags of
        the other rows are kept).
    weighting : (m, m) the ``R`` of the cost ``1/2 sum e^T R^-1 e``, or (m,) its diagonal.
        It must be the weighting the estimate minimised (for
        :func:`estimation.output_error.output_error` that is ``result.r_diag``): the
        sandwich assumes ``sum_i S_i^T R^-1 e_i = 0``. Default ``diag(R_vv(0))``, the
        diagonal relaxation estimate that estimator uses. The corrected covariance does not
        depend on a scaling of ``R``; the plain bound ``M^-1`` does.
    max_lag : fixed truncation lag; default the white-noise band rule.
    run : consecutive in-band lags that end the correlated part (band rule only).

    Raises
    ------
    ValueError
        Naming the argument: wrong shapes, fewer finite samples than parameters + 1,
        ``max_lag`` outside ``[0, N-1]``, ``weighting`` not positive definite, or a
        singular information matrix.
    """
    s = np.asarray(sensitivities, dtype=float)
    ev0 = np.asarray(residuals, dtype=float)
    if ev0.ndim == 1:
        ev0 = ev0[:, None]
    if s.ndim == 2:
        s = s[:, None, :]
    if s.ndim != 3 or ev0.ndim != 2 or s.shape[:2] != ev0.shape:
        raise ValueError(f"sensitivities: expected shape (N, m, p) matching residuals (N, m)"
                         f" = {ev0.shape}, got {np.shape(sensitivities)}")
    ev, ok = _residual_matrix(ev0, "residuals")
    ok &= np.all(np.isfinite(s), axis=(1, 2))
    n, m, p = s.shape
    n_valid = int(ok.sum())
    if n_valid < p + 1:
        raise ValueError(f"residuals: {n_valid} finite samples, need more than the "
                         f"{p} parameters")
    ev = np.where(ok[:, None], ev, 0.0)
    s = np.where(ok[:, None, None], s, 0.0)
    lag, rule, r = _lag_and_covariance(ev, n_valid, max_lag, run)
    w = _weighting_inverse(weighting, r[0], m)
    u = np.einsum("ab,ibp->iap", w, s)
    info_inv = _inverse(np.einsum("iap,iaq->pq", s, u), "sensitivities")
    cov = info_inv @ _sandwich_middle(u, r) @ info_inv
    cov = 0.5 * (cov + cov.T)
    return _result(cov, np.diag(info_inv), lag, rule, n_valid)


def _weighting_inverse(weighting: ArrayLike | None, r0: Array, m: int) -> Array:
    wm = np.diag(np.diag(r0)) if weighting is None else np.asarray(weighting, dtype=float)
    if wm.ndim == 1:
        wm = np.diag(wm)
    if wm.shape != (m, m) or not np.all(np.isfinite(wm)):
        raise ValueError(f"weighting: expected a finite ({m}, {m}) matrix or ({m},) "
                         f"diagonal, got shape {wm.shape}")
    wm = 0.5 * (wm + wm.T)
    if np.any(np.linalg.eigvalsh(wm) <= 0):
        raise ValueError("weighting: must be positive definite (a zero residual variance?)")
    return np.linalg.inv(wm)


def _result(cov: Array, plain_var: Array, lag: int, rule: str,
            n_valid: int) -> ColoredResidualCovariance:
    var = np.diag(cov)
    std = np.where(var > 0, np.sqrt(np.abs(var)), np.nan)  # the uniform window is not PSD
    plain = np.sqrt(plain_var)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(plain > 0, std / plain, np.nan)
    return ColoredResidualCovariance(covariance=cov, std=std, plain_std=plain, ratio=ratio,
                                     lag=lag, lag_rule=rule, n_samples=n_valid)


def equation_error_covariance(
    regressors: ArrayLike,
    residuals: ArrayLike,
    *,
    max_lag: int | None = None,
    run: int = DEFAULT_RUN,
) -> ColoredResidualCovariance:
    """Least-squares (equation-error) parameter covariance with coloured residuals [KM]_.

    For ``y = X theta + v`` fitted by least squares with residuals ``e = y - X theta``::

        Cov = (X^T X)^-1 [ sum_k R_vv(k) sum_i (x_i x_{i+k}^T + x_{i+k} x_i^T) ] (X^T X)^-1

    (the ``k = 0`` term counted once). The plain bound is ``R_vv(0) (X^T X)^-1`` with the
    ML noise estimate ``R_vv(0) = RSS / N``; statsmodels' ``bse`` uses ``RSS / (N - p)``, a
    factor ``sqrt(N / (N - p))`` larger. It is :func:`output_error_covariance` with one
    output, ``S_i = x_i^T`` and ``R = R_vv(0)``.

    Parameters
    ----------
    regressors : (N, p) ``X`` (include the intercept column if the model has one).
    residuals : (N,) least-squares residuals, in time order (NaN rows: see
        :func:`output_error_covariance`).
    max_lag, run : the truncation lag (see :func:`output_error_covariance`).
    """
    x = np.asarray(regressors, dtype=float)
    e = np.asarray(residuals, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or e.ndim != 1 or x.shape[0] != e.shape[0]:
        raise ValueError(f"regressors: expected shape (N, p) with N = len(residuals) = "
                         f"{e.shape[0] if e.ndim == 1 else e.shape}, got {np.shape(regressors)}")
    return output_error_covariance(x[:, None, :], e[:, None], None, max_lag=max_lag, run=run)


def effective_sample_size(e: ArrayLike, max_lag: int | None = None,
                          run: int = DEFAULT_RUN) -> float:
    """``N_eff = N / (1 + 2 sum_{k=1}^L rho_k)``, clipped to ``[1, N]`` [BH]_.

    ``rho_k = R_vv(k) / R_vv(0)`` of the 1-D series ``e`` over the lags ``1..L`` of the
    band rule (or ``max_lag``); ``N`` counts its finite values.
    """
    ev, ok = _residual_matrix(e)
    if np.ndim(e) != 1:
        raise ValueError(f"e: expected a 1-D series, got shape {np.shape(e)}")
    n_valid = int(ok.sum())
    if n_valid < 2:
        raise ValueError(f"e: needs at least 2 finite values, got {n_valid}")
    lag, _, r = _lag_and_covariance(ev, n_valid, max_lag, run)
    r = r[:, 0, 0]
    if r[0] <= 0:
        return float(n_valid)
    tau = 1.0 + 2.0 * float(np.sum(r[1: lag + 1])) / float(r[0])
    return float(np.clip(n_valid / tau, 1.0, n_valid)) if tau > 0 else float(n_valid)
