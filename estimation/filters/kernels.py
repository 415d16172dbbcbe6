"""The square-root UKF and its RTS smoother compiled with numba (cached on disk): the public
names of the compiled kernels, by job in their own modules.

- :mod:`~estimation.filters.kernels_linalg`: the square-root algebra (triangularisation by
  Householder LQ, rank-1 Cholesky updates and downdates, Cholesky, repair, the gain's
  triangular solves).
- :mod:`~estimation.filters.kernels_filter`: the filter step -- sigma points, prediction,
  measurement update -- with the named tuple :class:`Unscented`.
- :mod:`~estimation.filters.kernels_gate`: the update's innovation gates, with
  :class:`Gates` and :class:`GateState`.
- :mod:`~estimation.filters.kernels_smoother`: the RTS smoother's backward step.
- :mod:`~estimation.filters.kernels_workspace`: the steps' scratch space,
  :class:`Workspace` from :func:`workspace`.

The same algorithm as :mod:`estimation.filters.srukf` and :mod:`estimation.filters.urts`
(their docstrings have the equations and sources), written as loops over small arrays with
explicit sizes so that numba compiles them without allocations or array views inside a step.
numba compiles with LLVM's loop vectoriser only (no SLP), so the inner loops run along long
contiguous rows: the sigma-point deviations are stored a row per state (or measurement), a
column per sigma point, so that sums over the sigma points are inner products of rows.

These are building blocks for a model's own compiled loop, which calls its process and
measurement functions on the sigma points between them (numba caches a function on disk only
when the functions it calls are module globals, so the loop lives next to the model: see
:mod:`estimation.wind.kernel`).

numba's cache is keyed on the source file of each compiled function only: after editing one
of these modules, delete the ``*.nbi``/``*.nbc`` files of the modules that call them (or
touch them) so that they are compiled again.

If numba cannot be imported, :data:`HAVE_NUMBA` is False and the functions run as plain
Python (slowly; the numpy implementation is then the one to use).
"""

from __future__ import annotations

from estimation.filters.kernels_filter import (
    Unscented,
    mean_nb,
    predict_dev_nb,
    predict_nb,
    sigma_nb,
    sqrt_w0_nb,
    update_nb,
)
from estimation.filters.kernels_gate import Gates, GateState, gate_nb
from estimation.filters.kernels_linalg import (
    EIG_FLOOR,
    FASTMATH,
    HAVE_NUMBA,
    axpy_rows,
    chol_nb,
    cholupdate_nb,
    downdate_nb,
    njit,
    repair_nb,
    solve_llt_rows,
    tria_inplace_nb,
    tria_nb,
)
from estimation.filters.kernels_smoother import smooth_nb
from estimation.filters.kernels_workspace import Workspace, workspace

__all__ = ["EIG_FLOOR", "FASTMATH", "HAVE_NUMBA", "GateState", "Gates", "Unscented",
           "Workspace", "axpy_rows", "chol_nb", "cholupdate_nb", "downdate_nb", "gate_nb",
           "mean_nb", "njit", "predict_dev_nb", "predict_nb", "repair_nb", "sigma_nb",
           "smooth_nb", "solve_llt_rows", "sqrt_w0_nb", "tria_inplace_nb", "tria_nb",
           "update_nb", "workspace"]
