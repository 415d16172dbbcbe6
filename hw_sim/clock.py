"""A board's own microsecond clock: arbitrary start, crystal error in ppm, uint32 on the wire.

board_ticks(t) = start_us + round(t * 1e6 * (1 + drift_ppm * 1e-6)), with t the simulation
time in seconds; on the wire the value is board_ticks mod 2^32. The inverse gives the truth
against which the host's time alignment is measured.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import overload

import numpy as np

WRAP = 1 << 32


@dataclass(frozen=True)
class BoardClock:
    """Board clock model. ``start_us`` may be near 2^32 to force an early wrap."""

    start_us: int = 0
    drift_ppm: float = 0.0

    @property
    def rate(self) -> float:
        """Board ticks per simulated second."""
        return 1e6 * (1.0 + self.drift_ppm * 1e-6)

    def ticks(self, t_s: float) -> int:
        """Unwrapped board ticks at simulation time ``t_s``."""
        return self.start_us + int(round(t_s * self.rate))

    def wire(self, t_s: float) -> int:
        """The uint32 value the board sends at ``t_s``."""
        return self.ticks(t_s) % WRAP

    @overload
    def sim_time(self, ticks: float) -> float: ...

    @overload
    def sim_time(self, ticks: np.ndarray) -> np.ndarray: ...

    def sim_time(self, ticks: float | np.ndarray) -> float | np.ndarray:
        """Simulation time of unwrapped board ``ticks`` (the inverse of :meth:`ticks`)."""
        return (ticks - self.start_us) / self.rate
