"""Private helpers shared by the ``models`` modules (array handling and input checks).

Not part of the public API.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatOrArray = float | NDArray[np.float64]


def as_array(value: ArrayLike) -> NDArray[np.float64]:
    """Return ``value`` as a float64 ndarray (0-d for scalars)."""
    return np.asarray(value, dtype=np.float64)


def out(value: NDArray[np.float64]) -> FloatOrArray:
    """Return a Python float for 0-d results, the array otherwise."""
    if type(value) is float:
        return value
    arr = np.asarray(value, dtype=np.float64)
    return float(arr) if arr.ndim == 0 else arr


def require_finite(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """Raise ``ValueError`` naming ``name`` unless every element is finite.

    Python scalars take a fast path and come back as a Python float (the simulator calls
    the models thousands of times per simulated second)."""
    if type(value) is float or type(value) is int:
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
        return float(value)
    arr = as_array(value)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def require_positive(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """Raise ``ValueError`` naming ``name`` unless every element is finite and > 0."""
    arr = require_finite(name, value)
    if type(arr) is float:
        if not arr > 0.0:
            raise ValueError(f"{name} must be > 0, got {value!r}")
        return arr
    if not np.all(arr > 0.0):
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return arr


def require_non_negative(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """Raise ``ValueError`` naming ``name`` unless every element is finite and >= 0."""
    arr = require_finite(name, value)
    if type(arr) is float:
        if not arr >= 0.0:
            raise ValueError(f"{name} must be >= 0, got {value!r}")
        return arr
    if not np.all(arr >= 0.0):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return arr


def require_in_range(name: str, value: ArrayLike, lo: float, hi: float) -> NDArray[np.float64]:
    """Raise ``ValueError`` naming ``name`` unless every element lies in ``[lo, hi]``."""
    arr = require_finite(name, value)
    if type(arr) is float:
        if not lo <= arr <= hi:
            raise ValueError(f"{name} must be within [{lo}, {hi}], got {value!r}")
        return arr
    if not np.all((arr >= lo) & (arr <= hi)):
        raise ValueError(f"{name} must be within [{lo}, {hi}], got {value!r}")
    return arr
