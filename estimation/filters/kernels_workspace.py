"""The scratch space of the compiled square-root UKF steps (numba, cached): one stacked
array of matrices and one of vectors, named by the ``M_*`` and ``V_*`` indices, and the
measurement components of an update, in the named tuple :class:`Workspace`."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from estimation.filters.kernels_linalg import FASTMATH, njit

# indices of the workspace matrices and vectors
M_A, M_W, M_SP, M_E, M_GT, M_RSUB, M_LR, M_SZ, M_DZ, M_KT, M_UM, M_S0, M_ROWS, M_PG, M_LG, \
    M_DX, M_DY, M_VT, M_Z = range(19)
N_MATS = 19
V_ZM, V_RSC, V_KEEP, V_YV, V_DEV, V_V, V_XM = range(7)
N_VECS = 7

__all__ = ["N_MATS", "N_VECS", "Workspace", "workspace"]


class Workspace(NamedTuple):
    """Scratch space of the steps (:func:`workspace`)."""

    mats: NDArray[np.float64]
    """(N_MATS, rows, cols): the matrices ``mats[M_*]``, each in its leading block."""
    vecs: NDArray[np.float64]
    """(N_VECS, side): the vectors ``vecs[V_*]``."""
    comps: NDArray[np.int64]
    """(nz,): the indices of the measurement components an update uses."""


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def workspace(n: int, nz: int, q: int) -> Workspace:
    """The scratch space of the steps for n states, nz measurements and q process-noise
    columns.

    One stacked array of matrices and one of vectors rather than a tuple of arrays: numba
    counts references to every array member of a tuple each time it is bound, and those
    atomic operations cost a fifth of a step. The compound matrices have room for the zero
    padding of :func:`~estimation.filters.kernels_linalg.tria_inplace_nb`; deviations from a
    mean are stored a row per state (or measurement), a column per sigma point."""
    rows = max(n, nz, 2)
    cols = (max(3 * n + q, 2 * n + nz) + 15) & -16  # the widest compound matrix, padded
    side = max(n, nz)
    return Workspace(np.zeros((N_MATS, rows, cols)), np.zeros((N_VECS, side)),
                     np.empty(max(nz, 1), dtype=np.int64))
