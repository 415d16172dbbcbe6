"""Generic extended Kalman filter, run forward or backward in time over one set of models.

A process model propagates the state between the times of a grid (e.g. the IMU samples),
driven by inputs held constant over each interval; any number of measurement models, each
with its own ``h``, ``H`` and ``R``, update the state at the grid times where their data fall.

Equations (forward pass, step ``k -> k+1``, Gelb 1974 ch. 6; Simon 2006 sec. 13.2)::

    x_{k+1|k} = f(x_{k|k}, u_k, t_k, t_{k+1})
    F_k       = df/dx at x_{k|k}                  (analytic, or central differences)
    P_{k+1|k} = F_k P_{k|k} F_k^T + Q_k

and at each measurement ``z`` of model ``(h, H, R)`` at ``t_k``::

    y = z - h(x)       (or the model's own residual, e.g. wrapped angles)
    S = H P H^T + R,   K = P H^T S^-1
    x <- x + K y
    P <- (I - K H) P (I - K H)^T + K R K^T      (Joseph form, Bucy & Joseph 1968)

A strongly nonlinear ``h`` (pressure ports: second order in the attitude error, ~2 kPa
at 3 deg against ~0.5 kPa of noise) can be updated by the iterated EKF (Gelb 1974
sec. 6.1; Bell & Cathey 1993), Gauss-Newton on the MAP cost: from ``x_0 = x``::

    H_i = dh/dx at x_i,   K_i = P H_i^T (H_i P H_i^T + R)^-1
    x_{i+1} = x + K_i (z - h(x_i) - H_i (x - x_i))

and the Joseph covariance update with the last ``H_i, K_i`` (one iteration: the EKF).

The backward pass (Fraser & Potter 1969) starts at the last grid time from its own prior and
propagates toward the first with the same ``f`` integrated backward (``t1 < t0``)::

    x_{k|k+1} = f(x_{k+1|k+1}, u_k, t_{k+1}, t_k),   F^b_k = df/dx there
    P_{k|k+1} = F^b_k (P_{k+1|k+1} + Q_k) F^b_k^T

i.e. the process noise of interval ``k`` enters before the inverse transition, which for a
linear model ``x_{k+1} = F x_k + w`` is exactly ``x_k = F^-1 (x_{k+1} - w)``. The passes are
combined in :mod:`estimation.filters.two_filter`.

References
----------
.. [Gelb] A. Gelb (ed.), *Applied Optimal Estimation*, MIT Press, 1974, ch. 4 and 6.
.. [Simon] D. Simon, *Optimal State Estimation*, Wiley, 2006, sec. 9.4 and 13.2.
.. [Joseph] R. S. Bucy and P. D. Joseph, *Filtering for Stochastic Processes with
   Applications to Guidance*, Interscience, 1968 (the Joseph-form covariance update).
.. [FP] D. C. Fraser and J. E. Potter, "The optimum linear smoother as a combination of two
   optimum linear filters", *IEEE Trans. Autom. Control* 14(4), 387-390, 1969.
.. [BC] B. M. Bell and F. W. Cathey, "The iterated Kalman filter update as a Gauss-Newton
   method", *IEEE Trans. Autom. Control* 38(2), 294-297, 1993.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
StepFn = Callable[[Array, Array, float, float], Array]
"""``f(x, u, t0, t1)``: the state at ``t1`` from the state at ``t0`` (``t1 < t0`` allowed)."""


def numerical_jacobian(fun: Callable[[Array], Array], x: ArrayLike,
                       step: ArrayLike | None = None) -> Array:
    """Central-difference Jacobian ``J_ij = (f_i(x + h_j e_j) - f_i(x - h_j e_j)) / (2 h_j)``.

    The default step ``h_j = eps^(1/3) max(1, |x_j|)`` balances truncation (O(h^2)) against
    round-off (O(eps/h)) (Nocedal & Wright, *Numerical Optimization*, 2nd ed., sec. 8.1).
    """
    x = np.asarray(x, dtype=float)
    h = (np.cbrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x)) if step is None
         else np.broadcast_to(np.asarray(step, dtype=float), x.shape))
    cols = []
    for j in range(x.size):
        dx = np.zeros_like(x)
        dx[j] = h[j]
        cols.append((np.atleast_1d(fun(x + dx)) - np.atleast_1d(fun(x - dx))) / (2.0 * h[j]))
    return np.column_stack(cols)


@dataclass(frozen=True)
class ProcessModel:
    """State propagation ``f``, its Jacobian ``F`` (``None``: numerical) and noise ``Q``.

    ``Q`` is the discrete process-noise covariance of the interval ``[t0, t1]``: a matrix, or
    ``Q(x, u, t0, t1)`` (always called with ``t0 < t1``). ``normalize`` (optional) maps a
    state back onto its manifold after each step and update, e.g. renormalises a quaternion.
    """

    f: StepFn
    Q: Array | Callable[[Array, Array, float, float], Array]
    F: Callable[[Array, Array, float, float], Array] | None = None
    normalize: Callable[[Array], Array] | None = None

    def jacobian(self, x: Array, u: Array, t0: float, t1: float) -> Array:
        if self.F is not None:
            return np.asarray(self.F(x, u, t0, t1), dtype=float)
        return numerical_jacobian(lambda s: self.f(s, u, t0, t1), x)

    def noise(self, x: Array, u: Array, t0: float, t1: float) -> Array:
        q = self.Q(x, u, t0, t1) if callable(self.Q) else self.Q
        return np.asarray(q, dtype=float)


@dataclass(frozen=True)
class MeasurementModel:
    """One measurement type: ``z = h(x, t) + v``, ``v ~ N(0, R)``.

    ``R`` is a matrix, or ``R(x, t)`` where the noise depends on the state (e.g. a
    database uncertainty that scales with dynamic pressure). ``H(x, t)`` is the Jacobian
    dh/dx (``None``: central differences); ``residual(z, zhat)`` replaces ``z - zhat``
    where a component wraps (angles).
    """

    name: str
    h: Callable[[Array, float], Array]
    R: ArrayLike | Callable[[Array, float], ArrayLike]
    H: Callable[[Array, float], Array] | None = None
    residual: Callable[[Array, Array], Array] | None = None
    iterations: int = 1
    """Gauss-Newton iterations of the update (1: the plain EKF; more: the iterated EKF,
    which relinearises ``h`` about the updated state, module docstring)."""

    def jacobian(self, x: Array, t: float) -> Array:
        if self.H is not None:
            return np.atleast_2d(np.asarray(self.H(x, t), dtype=float))
        return numerical_jacobian(lambda s: np.atleast_1d(self.h(s, t)), x)


@dataclass(frozen=True)
class Measurement:
    """A measurement ``z`` of the model named ``model`` taken at time ``t``."""

    t: float
    model: str
    z: ArrayLike


@dataclass(frozen=True)
class FilterHistory:
    """One pass over the grid, in grid order (index ``k`` is time ``t[k]``) for both passes.

    ``x_prior[k], P_prior[k]``: before the measurements at ``t[k]`` (the prediction);
    ``x_post[k], P_post[k]``: after them. ``F[k]`` is the Jacobian of the step that produced
    the prediction at ``k`` (forward: from ``k-1``; backward: from ``k+1``; identity at the
    pass's first index). ``n_updates[k]`` counts the measurements used at ``t[k]``.
    """

    t: Array
    x_prior: Array
    P_prior: Array
    x_post: Array
    P_post: Array
    F: Array
    n_updates: NDArray[np.int_]
    direction: str

    @property
    def sigma(self) -> Array:
        """1-sigma of every state after the update, shape (N, n)."""
        return np.sqrt(np.maximum(np.einsum("kii->ki", self.P_post), 0.0))


def joseph_update(x: Array, P: Array, z: ArrayLike, model: MeasurementModel,
                  t: float) -> tuple[Array, Array]:
    """One EKF measurement update in Joseph form (see the module docstring).

    With ``model.iterations > 1`` the update is iterated (Gauss-Newton on the MAP cost,
    module docstring): ``h``, ``H`` and ``R`` are re-evaluated at each iterate ``x_i`` and the
    covariance is updated with the final gain. It stops early once the step is below
    ``1e-3`` of the prior 1-sigma in every state.
    """
    z = np.atleast_1d(np.asarray(z, dtype=float))
    sig = np.sqrt(np.maximum(np.diag(P), np.finfo(float).tiny))
    xi = x
    for _ in range(max(1, model.iterations)):
        zhat = np.atleast_1d(np.asarray(model.h(xi, t), dtype=float))
        if z.shape != zhat.shape:
            raise ValueError(f"measurement {model.name!r} at t={t}: z has shape {z.shape}, "
                             f"h(x) gives {zhat.shape}")
        R = np.atleast_2d(np.asarray(model.R(xi, t) if callable(model.R) else model.R,
                                     dtype=float))
        H = model.jacobian(xi, t)
        y = model.residual(z, zhat) if model.residual is not None else z - zhat
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T  # P H^T S^-1 with S, P symmetric
        x_new = x + K @ (y - H @ (x - xi))
        done = bool(np.all(np.abs(x_new - xi) <= 1e-3 * sig))
        xi = x_new
        if done:
            break
    ikh = np.eye(x.size) - K @ H
    P_new = ikh @ P @ ikh.T + K @ R @ K.T
    return xi, 0.5 * (P_new + P_new.T)


def _schedule(times: Array, measurements: Sequence[Measurement],
              models: dict[str, MeasurementModel]) -> list[list[Measurement]]:
    """Measurements grouped by the grid index of their time (must lie on the grid)."""
    at: list[list[Measurement]] = [[] for _ in times]
    tol = 1e-6 * float(np.min(np.diff(times))) if times.size > 1 else 1e-9
    for i, m in enumerate(measurements):
        if m.model not in models:
            raise ValueError(f"measurement {i} (t={m.t}): unknown model {m.model!r}; "
                             f"known: {sorted(models)}")
        k = int(np.clip(np.searchsorted(times, m.t), 0, times.size - 1))
        near = min((j for j in (k - 1, k) if 0 <= j < times.size),
                   key=lambda j: abs(times[j] - m.t))
        if abs(times[near] - m.t) > tol:
            raise ValueError(f"measurement {i} ({m.model}) at t={m.t} is not on the time grid "
                             f"[{times[0]}, {times[-1]}]; add its time to the grid")
        at[near].append(m)
    return at


def _check(x0: ArrayLike, P0: ArrayLike, times: ArrayLike,
           inputs: ArrayLike | None) -> tuple[Array, Array, Array, Array]:
    x = np.asarray(x0, dtype=float).ravel()
    P = np.asarray(P0, dtype=float)
    if P.shape != (x.size, x.size):
        raise ValueError(f"P0: expected shape ({x.size}, {x.size}), got {P.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
        raise ValueError("x0/P0: contain NaN or inf")
    t = np.asarray(times, dtype=float).ravel()
    if t.size < 1 or np.any(np.diff(t) <= 0.0):
        raise ValueError("times: must be a non-empty, strictly increasing grid")
    u = (np.zeros((t.size, 0)) if inputs is None
         else np.asarray(inputs, dtype=float).reshape(t.size, -1))
    return x, P, t, u


def run_ekf(process: ProcessModel, models: Sequence[MeasurementModel], x0: ArrayLike,
            P0: ArrayLike, times: ArrayLike, measurements: Sequence[Measurement],
            inputs: ArrayLike | None = None, backward: bool = False) -> FilterHistory:
    """Run the EKF over ``times`` (forward from ``t[0]``, or backward from ``t[-1]``).

    Parameters
    ----------
    process : ProcessModel
    models : sequence of MeasurementModel
        Named measurement types; every ``Measurement.model`` must name one.
    x0, P0 : array_like
        Prior at the pass's first time (``t[0]`` forward, ``t[-1]`` backward).
    times : array_like
        Strictly increasing grid; every measurement time must be on it.
    measurements : sequence of Measurement
    inputs : array_like, optional
        ``u[k]`` (shape (N, m)) drives the interval ``[t[k], t[k+1]]`` in both passes.
    backward : bool
        Run the backward pass (module docstring).

    Returns
    -------
    FilterHistory
    """
    x, P, t, u = _check(x0, P0, times, inputs)
    by_name = {m.name: m for m in models}
    sched = _schedule(t, measurements, by_name)
    n, N = x.size, t.size
    xs_prior, xs_post = np.empty((N, n)), np.empty((N, n))
    Ps_prior, Ps_post = np.empty((N, n, n)), np.empty((N, n, n))
    Fs = np.broadcast_to(np.eye(n), (N, n, n)).copy()
    n_upd = np.zeros(N, dtype=int)
    order = range(N - 1, -1, -1) if backward else range(N)
    prev: int | None = None
    for k in order:
        if prev is not None:
            i = min(k, prev)  # interval index [t_i, t_{i+1}]
            F = process.jacobian(x, u[i], t[prev], t[k])
            Q = process.noise(x, u[i], t[i], t[i + 1])
            x = np.asarray(process.f(x, u[i], t[prev], t[k]), dtype=float)
            P = F @ (P + Q) @ F.T if backward else F @ P @ F.T + Q
            P = 0.5 * (P + P.T)
            if process.normalize is not None:
                x = process.normalize(x)
            Fs[k] = F
        xs_prior[k], Ps_prior[k] = x, P
        for m in sched[k]:
            x, P = joseph_update(x, P, m.z, by_name[m.model], t[k])
            if process.normalize is not None:
                x = process.normalize(x)
        n_upd[k] = len(sched[k])
        xs_post[k], Ps_post[k] = x, P
        prev = k
    return FilterHistory(t=t, x_prior=xs_prior, P_prior=Ps_prior, x_post=xs_post,
                         P_post=Ps_post, F=Fs, n_updates=n_upd,
                         direction="backward" if backward else "forward")
