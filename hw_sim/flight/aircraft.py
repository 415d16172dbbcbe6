"""The simulated aircraft: airframe geometry, mass and aerodynamics (forces in body axes).

Aerodynamic model: the longitudinal polar :class:`models.aero.Polar` (default the field
study's, :data:`models.aero.FIELD_STUDY_POLAR`) plus a linear side force from sideslip::

    qbar = rho V^2 / 2
    L = qbar S CL(alpha),   D = qbar S CD(CL),   Y = qbar S CY_beta beta

turned from wind to body axes (:mod:`hw_sim.flight.frames`; Stevens, Lewis & Johnson 2016,
ch. 2). Thrust acts
along the body x axis. The default airframe is the field-study motor glider: 2.16 m span,
0.42 m^2 wing (aspect ratio 11.1), 1.5 kg. CY_beta = -0.3 /rad is an assumed, representative
value for a small glider with a slender fuselage and fin (the field study gives no lateral
data); the autopilot keeps beta near zero, so it matters only in gusts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from models.aero import FIELD_STUDY_POLAR, Polar

G0 = 9.80665


@dataclass(frozen=True)
class Airframe:
    """Mass, geometry and aerodynamics of the glider (SI, angles in rad)."""

    mass_kg: float = 1.5
    wing_area_m2: float = 0.42
    span_m: float = 2.16
    polar: Polar = field(default_factory=lambda: FIELD_STUDY_POLAR)
    cy_beta_per_rad: float = -0.3
    alpha_min_rad: float = math.radians(-4.0)
    alpha_max_rad: float = math.radians(15.0)

    def __post_init__(self) -> None:
        for name in ("mass_kg", "wing_area_m2", "span_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if not self.alpha_min_rad < self.alpha_max_rad:
            raise ValueError("alpha_min_rad must be < alpha_max_rad")

    @property
    def weight_n(self) -> float:
        return self.mass_kg * G0

    @property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.wing_area_m2

    @property
    def cl_max(self) -> float:
        """The largest CL the autopilot will use (the polar at ``alpha_max_rad``)."""
        return float(self.polar.cl(self.alpha_max_rad))

    def min_airspeed_m_s(self, rho_kg_m3: float, bank_rad: float = 0.0) -> float:
        """``V_min = sqrt(2 W / (rho S CL_max cos(bank)))``: the slowest plannable speed."""
        return math.sqrt(2.0 * self.weight_n
                         / (rho_kg_m3 * self.wing_area_m2 * self.cl_max * math.cos(bank_rad)))


@dataclass(frozen=True, slots=True)
class AeroForces:
    """Aerodynamic coefficients and forces at one instant (body axes x, y, z in N)."""

    cl: float
    cd: float
    cy: float
    lift_n: float
    drag_n: float
    side_n: float
    fx_n: float
    fy_n: float
    fz_n: float


def aero_forces(af: Airframe, rho: float, airspeed: float, alpha: float,
                beta: float) -> AeroForces:
    """Lift, drag, side force and their body-axis components (floats, for the step loop).

    ``X = -D cos a cos b - Y cos a sin b + L sin a``, ``Y_b = -D sin b + Y cos b``,
    ``Z = -D sin a cos b - Y sin a sin b - L cos a``.
    """
    qs = 0.5 * rho * airspeed * airspeed * af.wing_area_m2
    cl = float(af.polar.cl(alpha))  # a scalar alpha gives scalar coefficients
    cd = float(af.polar.cd(cl))
    cy = af.cy_beta_per_rad * beta
    lift, drag, side = qs * cl, qs * cd, qs * cy
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    fx = -drag * ca * cb - side * ca * sb + lift * sa
    fy = -drag * sb + side * cb
    fz = -drag * sa * cb - side * sa * sb - lift * ca
    return AeroForces(cl, cd, cy, lift, drag, side, fx, fy, fz)
