"""Square-root unscented Kalman filter (numpy), generic over the process and measurement
functions, with asynchronous measurements and innovation gating.

Algorithm (van der Merwe & Wan, "The square-root unscented Kalman filter for state and
parameter-estimation", ICASSP 2001, Algorithm 3.1, additive noise; ``S`` lower triangular
with ``P = S S^T``, sigma points and weights from :mod:`estimation.filters.sigma`, ``c`` the
common weight ``Wc_i, i >= 1``; ``tria`` and ``cholupdate`` from
:mod:`estimation.filters.sqrtlin`)::

    predict   X = sigma(x, S),  Y_i = f(X_i, u, dt)
              x- = sum_i Wm_i Y_i                      (mean_state: x- = Y_0 = f(x, u, dt))
              S- = tria([sqrt(c) (Y_1..2n - x-), sqrt(Q)]),  S- = cholupdate(S-, Y_0 - x-, Wc_0)
    update    X = sigma(x-, S-)   (redrawn, as filterpy's UnscentedKalmanFilter),  Z_i = h(X_i, u)
              z- = sum_i Wm_i Z_i                      (mean_state: z- = Z_0 = h(x-, u))
              Sz = tria([sqrt(c) (Z_1..2n - z-), sqrt(R)]),  Sz = cholupdate(Sz, Z_0 - z-, Wc_0)
              Pxz = sum_i Wc_i (X_i - x-)(Z_i - z-)^T,   K = (Pxz / Sz^T) / Sz
              x = x- + K (z - z-),   S = cholupdate(S-, K Sz, -1)   (one downdate per column)

The *mean-state* option (``mean_state=True``) predicts the state and the measurements from the
mean state and keeps the sigma points for the covariance only (their deviations are taken
about ``f(x)`` and ``h(x-)``): the fix of Condomines, Bronz, Hattenberger & Erdelyi,
"Experimental wind field estimation and aircraft identification", IMAV 2015, for the drift of
the weighted sigma-point mean from the direct prediction under strong nonlinearity.

Asynchronous measurements: ``z`` has one entry per measurement component with NaN where the
sensor has no sample; only the finite components are used, with the matching block of ``R``.

Gating: components belong to groups (one sensor each, e.g. the three GPS velocity
components). Each group's normalised innovation squared ``NIS_g = nu_g^T (Sz Sz^T)_gg^-1 nu_g``
(the marginal innovation covariance) is compared with the chi-square quantile ``thr`` of
probability ``gate_prob`` for its dimension (Bar-Shalom, Li & Kirubarajan, *Estimation with
Applications to Tracking and Navigation*, 2001, sec. 5.4.2 and 11.3.2). A group outside its
gate is, by ``gate_mode``:

``"inflate"``
    kept with its noise covariance scaled by ``NIS_g / thr`` (the Mahalanobis-distance
    scaling of Chang, "Robust Kalman filtering based on Mahalanobis distance as outlier
    judging criterion", J. Geodesy 88, 2014): a spike moves the state little, a real change
    is still followed (counted as *inflated*);
``"reject"``
    left out of the update; a group rejected continuously for ``gate_reset_s`` seconds is
    taken again (counted as *forced*) until an innovation falls inside the gate, so that a
    real change is not locked out forever.

Reset (``reset``, optional): a model whose errors are better kept in coordinates other than
the state's (an error-state filter's reset, Sola, "Quaternion kinematics for the error-state
Kalman filter", arXiv:1711.02508, 2017, sec. 7.2) re-expresses the posterior at its new mean
by a Jacobian ``T = reset(x-, x, u)`` (None: the identity), ``S = tria(T S)`` (see
:func:`estimation.wind.model.reset_matrix`; the smoother undoes it with ``reset(x, x-, u)``).

If a downdate fails numerically the covariance is rebuilt from ``S- S-^T - U U^T`` by
:func:`~estimation.filters.sqrtlin.repair` (counted in ``repairs``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import chi2

from estimation.filters.result import COUNT_FIELDS, FilterResult
from estimation.filters.sigma import SigmaWeights, sigma_points
from estimation.filters.sqrtlin import cholupdate, gain, repair, solve_lower, tria

ProcessFn = Callable[[NDArray[np.float64], NDArray[np.float64], float], NDArray[np.float64]]
MeasureFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
SqrtQFn = Callable[[NDArray[np.float64], float], NDArray[np.float64]]
ResetFn = Callable[[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
                   NDArray[np.float64] | None]
GATE_MODES = ("inflate", "reject")
AdaptFn = Callable[[int, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                   NDArray[np.float64]], None]




@dataclass(frozen=True)
class SquareRootUKF:
    """A filter model: process and measurement functions, noise and options.

    Attributes
    ----------
    fx : callable
        ``fx(X, u, dt) -> Y``: the process function applied to every sigma point, ``X`` and
        ``Y`` of shape (2n + 1, n), ``u`` the input vector of the step's start, ``dt`` (s).
    hx : callable
        ``hx(X, u) -> Z``: every measurement component at every sigma point, (2n + 1, nz).
    sqrt_q : array (n, q) or callable
        A square root ``G`` of the discrete process-noise covariance, ``Q = G G^T``; a
        callable ``sqrt_q(u, dt)`` when it depends on the input or the step.
    r : array (nz, nz)
        Measurement-noise covariance (positive definite).
    weights : SigmaWeights
        Sigma-point weights (:func:`~estimation.filters.sigma.merwe_weights`).
    mean_state : bool
        Predict the state and the measurements from the mean state (module docstring).
    groups : tuple of int
        Gating group of each measurement component (default: one group for all).
    group_names : tuple of str
        A name per group (for the counts).
    gate_prob : float or None
        Chi-square probability of the gate (e.g. 0.9999); None: no gating.
    gate_mode : str
        ``"inflate"`` or ``"reject"`` (module docstring).
    gate_reset_s : float
        ``"reject"``: seconds of continuous rejection after which a group is taken again.
    reset : callable or None
        ``reset(x_prior, x_post, u) -> T`` (n, n) or None: the Jacobian that re-expresses
        the posterior at its new mean after an update, ``S = tria(T S)`` (module docstring);
        None: no reset.
    adapt : callable or None
        ``adapt(k, x_prior, s_prior, x_post, u)``, called by :func:`run` after the update of
        step ``k`` with the prior (mean, square root) it started from: it may record what it
        needs (e.g. the innovations) and write the inputs of later steps into ``u`` (the
        array :func:`run` was given, when it is float64), e.g. an adapted process noise that
        ``sqrt_q`` reads (:mod:`estimation.wind.adapt`). None: nothing.
    """

    fx: ProcessFn
    hx: MeasureFn
    sqrt_q: NDArray[np.float64] | SqrtQFn
    r: NDArray[np.float64]
    weights: SigmaWeights
    mean_state: bool = False
    groups: tuple[int, ...] = ()
    group_names: tuple[str, ...] = ()
    gate_prob: float | None = None
    gate_mode: str = "inflate"
    gate_reset_s: float = math.inf
    reset: ResetFn | None = None
    adapt: AdaptFn | None = None
    _thresholds: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        r = np.asarray(self.r, dtype=np.float64)
        if r.ndim != 2 or r.shape[0] != r.shape[1] or not np.all(np.isfinite(r)):
            raise ValueError(f"SquareRootUKF: r must be a finite square matrix, got shape "
                             f"{r.shape}")
        try:
            np.linalg.cholesky(r)
        except np.linalg.LinAlgError:
            raise ValueError("SquareRootUKF: r is not positive definite") from None
        nz = r.shape[0]
        groups = self.groups or (0,) * nz
        if len(groups) != nz or min(groups) < 0:
            raise ValueError(f"SquareRootUKF: groups needs one index >= 0 per measurement "
                             f"component ({nz}), got {self.groups!r}")
        ng = max(groups) + 1
        names = self.group_names or tuple(f"group{g}" for g in range(ng))
        if len(names) != ng:
            raise ValueError(f"SquareRootUKF: group_names needs {ng} names, got {names!r}")
        if self.gate_prob is not None and not 0.0 < self.gate_prob < 1.0:
            raise ValueError(f"SquareRootUKF: gate_prob must be within (0, 1), got "
                             f"{self.gate_prob!r}")
        if self.gate_mode not in GATE_MODES:
            raise ValueError(f"SquareRootUKF: gate_mode must be one of {', '.join(GATE_MODES)}, "
                             f"got {self.gate_mode!r}")
        if not self.gate_reset_s > 0:
            raise ValueError(f"SquareRootUKF: gate_reset_s must be > 0, got {self.gate_reset_s}")
        object.__setattr__(self, "r", r)
        object.__setattr__(self, "groups", tuple(int(g) for g in groups))
        object.__setattr__(self, "group_names", tuple(names))
        object.__setattr__(self, "_thresholds", gate_thresholds(self.gate_prob, nz))

    @property
    def n(self) -> int:
        return self.weights.n

    @property
    def nz(self) -> int:
        return self.r.shape[0]

    def sqrt_q_at(self, u: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """The process-noise square root of a step."""
        return self.sqrt_q(u, dt) if callable(self.sqrt_q) else np.asarray(self.sqrt_q)


def gate_thresholds(gate_prob: float | None, nz: int) -> NDArray[np.float64]:
    """``thr[d]``: the chi-square quantile of ``gate_prob`` for d = 0..nz dimensions (inf when
    there is no gate)."""
    thr = np.full(nz + 1, np.inf)
    if gate_prob is not None:
        thr[1:] = chi2.ppf(gate_prob, np.arange(1, nz + 1))
    return thr


def _with_weight0(low: NDArray[np.float64], dev0: NDArray[np.float64], wc0: float,
                  base: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
    """``cholupdate(low, sqrt|wc0| dev0, sign wc0)``; ``base`` = A of the tria (for repair)."""
    if wc0 == 0.0 or not np.any(dev0):
        return low, False
    out = cholupdate(low, math.sqrt(abs(wc0)) * dev0, wc0)
    if out is not None:
        return out, False
    return repair(base @ base.T + wc0 * np.outer(dev0, dev0)), True


def predict(model: SquareRootUKF, x: NDArray[np.float64], s: NDArray[np.float64],
            u: NDArray[np.float64], dt: float
            ) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """One prediction: ``(x-, S-, repaired)`` (module docstring, *predict*)."""
    w = model.weights
    y = np.asarray(model.fx(sigma_points(x, s, w.gamma), u, dt), dtype=np.float64)
    xm = y[0].copy() if model.mean_state else w.wm @ y
    dy = y - xm
    a = np.hstack([math.sqrt(w.wc[1]) * dy[1:].T, model.sqrt_q_at(u, dt)])
    sp = tria(a)
    sp, bad = _with_weight0(sp, dy[0], 0.0 if model.mean_state else w.wc[0], a)
    return xm, sp, bad


def _innovation_sqrt(dz: NDArray[np.float64], r: NDArray[np.float64], wc: NDArray[np.float64],
                     mean_state: bool) -> tuple[NDArray[np.float64], bool]:
    a = np.hstack([math.sqrt(wc[1]) * dz[1:].T, np.linalg.cholesky(r)])
    return _with_weight0(tria(a), dz[0], 0.0 if mean_state else wc[0], a)


@dataclass
class GateState:
    """Per group: time its current run of rejections began (NaN: none) and the counts."""

    since: NDArray[np.float64]
    counts: NDArray[np.int64]

    @classmethod
    def new(cls, groups: int) -> GateState:
        return cls(np.full(groups, np.nan), np.zeros((groups, len(COUNT_FIELDS)), np.int64))


def update(model: SquareRootUKF, x: NDArray[np.float64], s: NDArray[np.float64],
           u: NDArray[np.float64], z: NDArray[np.float64], t: float = 0.0,
           gate: GateState | None = None
           ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int]:
    """One measurement update with the finite components of ``z``.

    Returns
    -------
    x, S : arrays
        The posterior.
    nis : array (groups,)
        Each group's normalised innovation squared (NaN where it had no sample).
    repairs : int
        Covariance repairs done (0 normally).
    """
    ng = len(model.group_names)
    gate = gate or GateState.new(ng)
    nis = np.full(ng, np.nan)
    idx = np.flatnonzero(np.isfinite(z))
    if idx.size == 0:
        return x, s, nis, 0
    w = model.weights
    xs = sigma_points(x, s, w.gamma)
    zs = np.asarray(model.hx(xs, u), dtype=np.float64)[:, idx]
    zm = zs[0].copy() if model.mean_state else w.wm @ zs
    dz = zs - zm
    nu = z[idx] - zm
    r = model.r[np.ix_(idx, idx)]
    sz, bad = _innovation_sqrt(dz, r, w.wc, model.mean_state)
    repairs = int(bad)
    keep, scale = _gate(model, sz, nu, np.asarray(model.groups)[idx], t, gate, nis)
    if not keep.any():
        return x, s, nis, repairs
    if not keep.all() or np.any(scale != 1.0):
        dz, nu = dz[:, keep], nu[keep]
        root = np.sqrt(scale[keep])
        r_k = r[np.ix_(keep, keep)] * np.outer(root, root)
        sz, bad = _innovation_sqrt(dz, r_k, w.wc, model.mean_state)
        repairs += int(bad)
    dx = xs - x
    pxz = (w.wc[:, None] * dx).T @ dz
    k = gain(pxz, sz)
    x_new = x + k @ nu
    s_new, bad = _downdate(s, k @ sz)
    repairs += int(bad)
    if model.reset is not None:
        t_reset = model.reset(x, x_new, u)
        if t_reset is not None:
            s_new = tria(t_reset @ s_new)
    return x_new, s_new, nis, repairs


def _gate(model: SquareRootUKF, sz: NDArray[np.float64], nu: NDArray[np.float64],
          grp: NDArray[np.int64], t: float, gate: GateState, nis: NDArray[np.float64]
          ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """The gates of :func:`update` (module docstring) on each group's marginal innovation
    covariance from the rows of ``sz`` of its components (groups ``grp``) and innovations
    ``nu``: writes ``nis``, the counts and ``since`` of ``gate``; returns per component
    whether it is kept and its noise scale."""
    keep = np.ones(nu.size, dtype=bool)
    scale = np.ones(nu.size)
    for g in np.unique(grp):
        pos = np.flatnonzero(grp == g)
        rows = sz[pos]
        y = solve_lower(np.asarray(np.linalg.cholesky(rows @ rows.T), dtype=np.float64), nu[pos])
        nis[g] = float(y @ y)
        gate.counts[g, 0] += 1
        thr = model._thresholds[pos.size]
        if nis[g] <= thr:
            gate.since[g] = np.nan
            gate.counts[g, 1] += 1
        elif model.gate_mode == "inflate":
            gate.counts[g, 4] += 1
            scale[pos] = nis[g] / thr
        else:
            if np.isnan(gate.since[g]):
                gate.since[g] = t
            if t - gate.since[g] >= model.gate_reset_s:
                gate.counts[g, 1] += 1
                gate.counts[g, 3] += 1
            else:
                gate.counts[g, 2] += 1
                keep[pos] = False
    return keep, scale


def _downdate(s: NDArray[np.float64], um: NDArray[np.float64]
              ) -> tuple[NDArray[np.float64], bool]:
    """``S = cholupdate(S, U, -1)``, one downdate per column of ``U = K Sz``, or the repair
    of ``S S^T - U U^T`` if one fails (True)."""
    cur = s
    for j in range(um.shape[1]):
        nxt = cholupdate(cur, um[:, j], -1.0)
        if nxt is None:
            return repair(s @ s.T - um @ um.T), True
        cur = nxt
    return cur, False


def _check_inputs(model: SquareRootUKF, t: ArrayLike, u: ArrayLike, z: ArrayLike,
                  x0: ArrayLike, s0: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    ta = np.asarray(t, dtype=np.float64)
    ua = np.asarray(u, dtype=np.float64)
    za = np.asarray(z, dtype=np.float64)
    xa = np.asarray(x0, dtype=np.float64)
    sa = np.asarray(s0, dtype=np.float64)
    n, nz = model.n, model.nz
    if ta.ndim != 1 or ta.size < 1 or not np.all(np.isfinite(ta)) or np.any(np.diff(ta) <= 0):
        raise ValueError("filter: t must be a non-empty, finite, strictly increasing 1-D array")
    if ua.ndim != 2 or ua.shape[0] != ta.size:
        raise ValueError(f"filter: u must have shape ({ta.size}, nu), got {ua.shape}")
    if za.shape != (ta.size, nz):
        raise ValueError(f"filter: z must have shape ({ta.size}, {nz}), got {za.shape}")
    if xa.shape != (n,) or sa.shape != (n, n):
        raise ValueError(f"filter: x0 must have shape ({n},) and S0 ({n}, {n})")
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(sa))):
        raise ValueError("filter: x0 and S0 must be finite")
    return ta, ua, za, xa, tria(sa)


def run(model: SquareRootUKF, t: ArrayLike, u: ArrayLike, z: ArrayLike, x0: ArrayLike,
        s0: ArrayLike) -> FilterResult:
    """Filter a whole record.

    Step ``k`` predicts from ``t[k-1]`` to ``t[k]`` with the input ``u[k-1]`` (held over the
    interval) and then updates with the finite components of ``z[k]``; step 0 only updates
    the prior ``(x0, S0 S0^T)``.

    Parameters
    ----------
    model : SquareRootUKF
    t : array (N,)
        Strictly increasing times (s).
    u : array (N, nu)
        Inputs.
    z : array (N, nz)
        Measurements, NaN where a sensor has no sample.
    x0, s0 : arrays (n,), (n, n)
        Prior mean and a square root of its covariance (any, it is triangularised).

    Returns
    -------
    FilterResult
    """
    ta, ua, za, x, s = _check_inputs(model, t, u, z, x0, s0)
    n, ng, big = model.n, len(model.group_names), ta.size
    xs_out = np.empty((big, n))
    ss_out = np.empty((big, n, n))
    nis_out = np.empty((big, ng))
    gate = GateState.new(ng)
    repairs = 0
    for k in range(big):
        if k:
            x, s, bad = predict(model, x, s, ua[k - 1], float(ta[k] - ta[k - 1]))
            repairs += int(bad)
        x_prior, s_prior = x, s
        x, s, nis_out[k], rep = update(model, x, s, ua[k], za[k], float(ta[k]), gate)
        repairs += rep
        if model.adapt is not None:
            model.adapt(k, x_prior, s_prior, x, ua)
        xs_out[k], ss_out[k] = x, s
    return FilterResult(t=ta, x=xs_out, s=ss_out, nis=nis_out, counts=gate.counts.copy(),
                        group_names=model.group_names, repairs=repairs)
