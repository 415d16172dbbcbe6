"""The innovation gates of the compiled square-root UKF update (numba, cached).

Each group ``g`` of measurement components (one sensor, e.g. the three GPS velocity
components) has the normalised innovation squared on its marginal innovation covariance,
``NIS_g = nu_g^T (Sz Sz^T)_gg^-1 nu_g`` with ``nu = z - z-`` (Bar-Shalom, Li & Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, 2001, sec. 5.4.2), compared with
the chi-square quantile ``thr[d]`` for its dimension ``d``. Outside the gate a group is either
kept with its noise scaled by ``NIS_g / thr[d]`` (``inflate``; Chang, J. Geodesy 88, 2014) or
rejected, and taken again after ``reset_s`` seconds of rejections (*forced*); the numpy
version and its docstring are :func:`estimation.filters.srukf.update`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from estimation.filters.kernels_linalg import FASTMATH, chol_nb, njit
from estimation.filters.kernels_workspace import M_LG, M_PG, M_ROWS, V_KEEP, V_RSC, V_YV

__all__ = ["GateState", "Gates", "gate_nb"]


class Gates(NamedTuple):
    """The gates' configuration."""

    groups: NDArray[np.int64]
    """(nz,) the gating group of each measurement component."""
    thr: NDArray[np.float64]
    """``thr[d]``: the gate (chi-square quantile) for d dimensions."""
    inflate: bool
    """True: inflate the noise of a group outside its gate; False: reject the group."""
    reset_s: float
    """Seconds of continuous rejection after which a group is taken again."""


class GateState(NamedTuple):
    """The gates' running state and record (written by the update)."""

    since: NDArray[np.float64]
    """(groups,) the time each group's current run of rejections began (NaN: none)."""
    counts: NDArray[np.int64]
    """(groups, 5) :data:`estimation.filters.result.COUNT_FIELDS`."""
    nis: NDArray[np.float64]
    """(N, groups) each step's NIS per group (NaN where the group had no sample)."""


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _group_nis(g, k, z, zm, comps, p, sz, groups, yv, rows, pg, lg):
    """``(NIS_g, d)`` of group ``g`` from the rows of ``sz[:p, :p]`` of its ``d``
    components: ``(Sz Sz^T)_gg = L L^T``, ``NIS_g = |L^-1 nu_g|^2`` (d = 0: no sample)."""
    d = 0
    for jj in range(p):
        if groups[comps[jj]] == g:
            for kk in range(p):
                rows[d, kk] = sz[jj, kk]
            yv[d] = z[k, comps[jj]] - zm[comps[jj]]
            d += 1
    if d == 0:
        return 0.0, 0
    val = 0.0
    if d == 1:
        acc = 0.0
        for kk in range(p):
            acc += rows[0, kk] * rows[0, kk]
        return yv[0] * yv[0] / acc, 1
    for i in range(d):
        for j in range(i + 1):
            acc = 0.0
            for kk in range(p):
                acc += rows[i, kk] * rows[j, kk]
            pg[i, j] = acc
            pg[j, i] = acc
    chol_nb(pg, d, lg)
    for i in range(d):
        acc = yv[i]
        for kk in range(i):
            acc -= lg[i, kk] * yv[kk]
        yv[i] = acc / lg[i, i]
        val += yv[i] * yv[i]
    return val, d


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def _decide(t, g, val, d, gates, state):
    """The gate's decision on group ``g`` with ``NIS_g = val`` at time ``t``, counted in
    ``state.counts[g]``: ``(ok, lam, changed)``, the group is used, its noise scale, the
    update has to be rebuilt (inflated or rejected)."""
    counts, since = state.counts, state.since
    counts[g, 0] += 1
    if val <= gates.thr[d]:
        since[g] = np.nan
        counts[g, 1] += 1
        return True, 1.0, False
    if gates.inflate:
        counts[g, 4] += 1
        return True, val / gates.thr[d], True
    if math.isnan(since[g]):
        since[g] = t
    if t - since[g] >= gates.reset_s:
        counts[g, 1] += 1
        counts[g, 3] += 1
        return True, 1.0, False
    counts[g, 2] += 1
    return False, 1.0, True


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, inline="always")
def gate_nb(t, k, z, zm, p, sz, gates, state, ws):
    """The gates of step ``k`` (time ``t``) on each group's marginal innovation covariance
    from ``sz[:p, :p]``, the innovation square root of the components ``ws.comps[:p]``
    (innovations ``z[k] - zm``): writes ``state.nis[k]``, ``state.counts``, ``state.since``,
    and per component ``ws.vecs[V_KEEP]`` (1 or 0) and ``ws.vecs[V_RSC]`` (the noise scale).
    Returns ``(keep_any, changed)``: some group is used, some group is inflated or
    rejected."""
    comps, keep, rsc = ws.comps, ws.vecs[V_KEEP], ws.vecs[V_RSC]
    yv, rows, pg, lg = ws.vecs[V_YV], ws.mats[M_ROWS], ws.mats[M_PG], ws.mats[M_LG]
    keep_any = False
    changed = False
    for g in range(state.since.shape[0]):
        val, d = _group_nis(g, k, z, zm, comps, p, sz, gates.groups, yv, rows, pg, lg)
        if d == 0:
            continue
        state.nis[k, g] = val
        ok, lam, moved = _decide(t, g, val, d, gates, state)
        changed = changed or moved
        if ok:
            keep_any = True
        for jj in range(p):
            if gates.groups[comps[jj]] == g:
                keep[jj] = 1.0 if ok else 0.0
                rsc[jj] = lam
    return keep_any, changed
