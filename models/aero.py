"""Aerodynamic polar of a fixed-wing aircraft: linear lift curve and parabolic drag polar.

Equations (alpha in rad inside the code; the published values are per degree)::

    CL(alpha) = CL0 + CLalpha alpha
    CD(CL)    = CD0 + k CL^2
    alpha(CL) = (CL - CL0) / CLalpha

Derived figures of the parabolic polar: maximum lift-to-drag ratio
``(L/D)max = 1 / (2 sqrt(CD0 k))`` at ``CL* = sqrt(CD0 / k)``; minimum sink at
``CL = sqrt(3 CD0 / k)`` (J. D. Anderson, *Aircraft Performance and Design*, 1999, ch. 5).

The default polar, :data:`FIELD_STUDY_POLAR`, is the one identified in flight for the
field-study aircraft: the field study (2.16 m motor glider; CL0 0.2831, CLalpha 0.04119/deg,
CD0 0.01848, k 0.2034). It is a linear (attached-flow) model: it has no stall, so callers must
keep alpha within the range it was identified over (roughly -2 .. 14 deg).

All methods are pure arithmetic: they accept floats or numpy arrays and return the same kind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from models._validate import FloatOrArray, require_finite, require_non_negative, require_positive

DEG = math.pi / 180.0


@dataclass(frozen=True)
class Polar:
    """Linear lift curve and parabolic drag polar.

    Attributes
    ----------
    cl0 : float
        Lift coefficient at zero angle of attack.
    cla_per_rad : float
        Lift-curve slope dCL/dalpha, per radian, > 0.
    cd0 : float
        Zero-lift (parasite) drag coefficient, >= 0.
    k : float
        Induced-drag factor in ``CD = CD0 + k CL^2``, >= 0 (``k = 1 / (pi e AR)``).
    """

    cl0: float
    cla_per_rad: float
    cd0: float
    k: float

    def __post_init__(self) -> None:
        require_finite("cl0", self.cl0)
        require_positive("cla_per_rad", self.cla_per_rad)
        require_non_negative("cd0", self.cd0)
        require_non_negative("k", self.k)
        for name in ("cl0", "cla_per_rad", "cd0", "k"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @classmethod
    def from_degrees(cls, cl0: float, cla_per_deg: float, cd0: float, k: float) -> Polar:
        """Build a polar from a lift-curve slope given per degree (``CLalpha_rad = 180/pi x``)."""
        return cls(cl0=cl0, cla_per_rad=float(cla_per_deg) / DEG, cd0=cd0, k=k)

    @property
    def cla_per_deg(self) -> float:
        """Lift-curve slope per degree."""
        return self.cla_per_rad * DEG

    def cl(self, alpha_rad: FloatOrArray) -> FloatOrArray:
        """Lift coefficient ``CL = CL0 + CLalpha alpha`` (alpha in rad)."""
        return self.cl0 + self.cla_per_rad * alpha_rad

    def cd(self, cl: FloatOrArray) -> FloatOrArray:
        """Drag coefficient ``CD = CD0 + k CL^2``."""
        return self.cd0 + self.k * cl * cl

    def cd_of_alpha(self, alpha_rad: FloatOrArray) -> FloatOrArray:
        """Drag coefficient at an angle of attack, ``CD(CL(alpha))``."""
        return self.cd(self.cl(alpha_rad))

    def alpha_for_cl(self, cl: FloatOrArray) -> FloatOrArray:
        """Angle of attack (rad) that gives ``cl``: ``alpha = (CL - CL0) / CLalpha``."""
        return (cl - self.cl0) / self.cla_per_rad

    @property
    def cl_max_ld(self) -> float:
        """Lift coefficient of maximum L/D, ``CL* = sqrt(CD0 / k)`` (inf when k = 0)."""
        return math.sqrt(self.cd0 / self.k) if self.k > 0 else math.inf

    @property
    def max_ld(self) -> float:
        """Maximum lift-to-drag ratio ``1 / (2 sqrt(CD0 k))`` (inf when CD0 k = 0)."""
        prod = self.cd0 * self.k
        return 1.0 / (2.0 * math.sqrt(prod)) if prod > 0 else math.inf


FIELD_STUDY_POLAR = Polar.from_degrees(cl0=0.2831, cla_per_deg=0.04119, cd0=0.01848, k=0.2034)
"""The field study (2.16 m motor glider; CL0 0.2831, CLalpha 0.04119/deg, CD0 0.01848,
k 0.2034). CLalpha = 0.04119 / deg = 2.3600 / rad."""
