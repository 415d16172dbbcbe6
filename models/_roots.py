"""Vectorised bracketed root finding shared by the ``models`` modules (private)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from models.types import Array

#: Halvings of the bracket: 2**-60 of its width, below float64 resolution for any bracket.
BISECTION_STEPS = 60


def bisect_falling(g: Callable[[Array], Array], a: Array, b: Array,
                   steps: int = BISECTION_STEPS) -> Array:
    """Root of ``g`` in ``[a, b]`` elementwise, for ``g`` falling through zero there.

    Bisection keeps ``g(a) > 0 >= g(b)``; the caller checks that the bracket holds (the
    result is meaningless where it does not). Returns the bracket's midpoint.
    """
    a, b = np.array(a, dtype=np.float64), np.array(b, dtype=np.float64)
    for _ in range(steps):
        m = 0.5 * (a + b)
        above = g(m) > 0
        a, b = np.where(above, m, a), np.where(above, b, m)
    return 0.5 * (a + b)


def refine_falling(g: Callable[[Array], Array], a: Array, b: Array,
                   max_iter: int = 200) -> Array:
    """Root of ``g`` in ``[a, b]`` elementwise, for ``g(a) > 0 >= g(b)``, by the Illinois
    variant of regula falsi (Dowell & Jarratt, BIT 11, 1971): the secant point of the
    bracket, falling back to the midpoint when it leaves the bracket, and the function value
    of an end point kept twice in a row halved, so that both ends converge superlinearly.

    Iterates until each bracket is a few ulps wide or ``g(b) = 0``; returns the bracket's
    midpoint (``b`` where ``g(b) = 0``). The caller checks the bracket (as for
    :func:`bisect_falling`): the result is meaningless where it does not hold.
    """
    a, b = np.array(a, dtype=np.float64), np.array(b, dtype=np.float64)
    if a.size == 1:  # one point: Python floats, the models' scalar fast paths
        return np.full(a.shape, _refine_scalar(g, float(a.flat[0]), float(b.flat[0]),
                                               max_iter))
    fa, fb = np.asarray(g(a), dtype=np.float64), np.asarray(g(b), dtype=np.float64)
    side = np.zeros(a.shape, dtype=np.int8)  # +1: a moved last, -1: b moved last
    eps = np.finfo(np.float64).eps
    for _ in range(max_iter):
        active = (b - a > 4.0 * eps * np.maximum(np.abs(a), np.abs(b)) + 1e-300) & (fb != 0.0)
        if not active.any():
            break
        c = b + fb * (b - a) / np.where(fa - fb > 0.0, fa - fb, 1.0)
        c = np.where((c > a) & (c < b), c, 0.5 * (a + b))
        fc = np.asarray(g(c), dtype=np.float64)
        up, down = active & (fc > 0.0), active & ~(fc > 0.0)
        fb = np.where(up & (side == 1), 0.5 * fb, fb)
        fa = np.where(down & (side == -1), 0.5 * fa, fa)
        a, fa = np.where(up, c, a), np.where(up, fc, fa)
        b, fb = np.where(down, c, b), np.where(down, fc, fb)
        side = np.where(up, 1, np.where(down, -1, side)).astype(np.int8)
    return np.where(fb == 0.0, b, 0.5 * (a + b))


def _refine_scalar(g: Callable[[Array], Array], a: float, b: float, max_iter: int) -> float:
    """:func:`refine_falling` for one bracket, step for step, on Python floats."""
    def gf(x: float) -> float:
        return float(np.asarray(g(x)).reshape(-1)[0])  # type: ignore[arg-type]

    fa, fb = gf(a), gf(b)
    side = 0
    eps = float(np.finfo(np.float64).eps)
    for _ in range(max_iter):
        if not (b - a > 4.0 * eps * max(abs(a), abs(b)) + 1e-300 and fb != 0.0):
            break
        c = b + fb * (b - a) / (fa - fb if fa - fb > 0.0 else 1.0)
        if not a < c < b:
            c = 0.5 * (a + b)
        fc = gf(c)
        if fc > 0.0:
            if side == 1:
                fb *= 0.5
            a, fa, side = c, fc, 1
        else:
            if side == -1:
                fa *= 0.5
            b, fb, side = c, fc, -1
    return b if fb == 0.0 else 0.5 * (a + b)
