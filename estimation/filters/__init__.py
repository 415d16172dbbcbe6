"""Filters and smoothers for flight-log estimation.

- :mod:`~estimation.filters.sigma`: scaled sigma points (alpha, beta, kappa).
- :mod:`~estimation.filters.sqrtlin`: QR triangularisation, rank-1 Cholesky updates/downdates.
- :mod:`~estimation.filters.srukf`: square-root UKF (numpy), generic over the process and
  measurement functions; mean-state prediction option; asynchronous measurements (NaN = no
  sample); innovation gating with counts.
- :mod:`~estimation.filters.urts`: the unscented Rauch-Tung-Striebel smoother, square-root
  form.
- :mod:`~estimation.filters.kernels`: the same algorithm compiled with numba (cached), as
  building blocks for a model's compiled loop (see :mod:`estimation.wind.kernel`), one module
  per job: ``kernels_linalg`` (square-root algebra), ``kernels_filter`` (sigma points,
  predict, update), ``kernels_gate`` (the update's gates), ``kernels_smoother`` (the RTS
  step); parameters in named tuples (``Unscented``, ``Gates``, ``GateState``, ``Workspace``).

>>> from estimation.filters import SquareRootUKF, merwe_weights, run, smooth
>>> model = SquareRootUKF(fx, hx, sqrt_q, r, merwe_weights(n))        # doctest: +SKIP
>>> filtered = run(model, t, u, z, x0, s0); smoothed = smooth(model, filtered, u)  # doctest: +SKIP
"""

from estimation.filters.result import COUNT_FIELDS, FilterResult
from estimation.filters.sigma import SigmaWeights, merwe_weights, sigma_points
from estimation.filters.srukf import SquareRootUKF, gate_thresholds, predict, run, update
from estimation.filters.urts import smooth, smooth_step

__all__ = ["COUNT_FIELDS", "FilterResult", "SigmaWeights", "SquareRootUKF", "gate_thresholds",
           "merwe_weights", "predict", "run", "sigma_points", "smooth", "smooth_step", "update"]
