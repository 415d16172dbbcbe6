"""The array types every package's annotations share (one definition, not one per module)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
"""A float64 numpy array of any shape (SI values, radians)."""

__all__ = ["Array"]
