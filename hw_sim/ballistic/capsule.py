"""The ballistic-range capsule: geometry, axial-force table and forebody pressure ports.

Modelled on the Orion crew-module ballistic-range shot used to demonstrate EDL trajectory and
atmosphere reconstruction (6.5 in diameter model of 18.4 lb). Aerodynamics:

- axial force ``F_x = -q S CA(M)``, normal force ``F_n = -q S CN_alpha alpha_T`` in the plane
  of the wind (opposing the cross-flow), ``q = rho V^2 / 2``, ``S = pi D^2 / 4``. The CA(M)
  table below has the shape of blunt-capsule data (about 1.0 subsonic, a rise through the
  transonic range to about 1.45 supersonic, cf. the Apollo command-module wind-tunnel data of
  Moseley et al., NASA TN D-3890, 1967); its values are illustrative, not a published table.
- port pressures by modified Newtonian theory (Lees 1955)::

      Cp = Cp_max cos^2(eta),   cos(eta) = n . d  (0 on the lee side)
      n = (cos th, sin th cos lam, sin th sin lam)         port normal, cone th, clock lam
      d = (cos aT, sin aT cos phi, sin aT sin phi)         free-stream direction in body axes

  with ``Cp_max`` the stagnation-point value: supersonic, the Rayleigh pitot formula
  ``p02/p = [(g+1)^2 M^2 / (4 g M^2 - 2 (g-1))]^(g/(g-1)) (1 - g + 2 g M^2)/(g+1)``,
  subsonic the isentropic ``p0/p = (1 + (g-1) M^2/2)^(g/(g-1))``; ``Cp_max = (p0'/p - 1) /
  (g M^2 / 2)`` (Anderson, *Hypersonic and High-Temperature Gas Dynamics*, 2nd ed., 2006,
  sec. 3.2; NACA Report 1135, 1953, eqs. 44 and 100).

References
----------
.. [Lees] L. Lees, "Hypersonic flow", Proc. 5th Int. Aeronautical Conf., Los Angeles, IAS,
   1955, 241-276 (the modified Newtonian pressure law).
.. [NACA1135] Ames Research Staff, "Equations, tables, and charts for compressible flow",
   NACA Report 1135, 1953.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from models.atmosphere import GAMMA_AIR
from models.types import Array

INCH_M = 0.0254
POUND_KG = 0.45359237

CA_MACH = np.array([0.0, 0.5, 0.8, 0.9, 1.0, 1.1, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0])
CA_VALUES = np.array([0.95, 1.0, 1.1, 1.18, 1.28, 1.36, 1.40, 1.44, 1.45, 1.45, 1.44, 1.43])


@dataclass(frozen=True)
class Capsule:
    """Model geometry, mass and aerodynamic tables (defaults: the paper's model)."""

    diameter_m: float = 6.5 * INCH_M
    mass_kg: float = 18.4 * POUND_KG
    cn_alpha_per_rad: float = 0.08
    ca_mach: Array = field(default_factory=lambda: CA_MACH.copy())
    ca_values: Array = field(default_factory=lambda: CA_VALUES.copy())
    port_cone_rad: Array = field(
        default_factory=lambda: np.radians([0.0, 20.0, 20.0, 20.0, 20.0]))
    port_clock_rad: Array = field(
        default_factory=lambda: np.radians([0.0, 0.0, 90.0, 180.0, 270.0]))

    @property
    def area_m2(self) -> float:
        return float(np.pi * self.diameter_m**2 / 4.0)

    def ca(self, mach: ArrayLike) -> Array:
        """Axial-force coefficient, linear in the table (held constant beyond its ends)."""
        return np.interp(np.asarray(mach, dtype=float), self.ca_mach, self.ca_values)


def cp_max(mach: ArrayLike, gamma: float = GAMMA_AIR) -> Array:
    """Stagnation pressure coefficient (module docstring) [NACA1135]_."""
    m = np.maximum(np.asarray(mach, dtype=float), 1e-3)
    g = gamma
    sub = (1.0 + 0.5 * (g - 1.0) * m**2) ** (g / (g - 1.0))
    ms = np.maximum(m, 1.0)
    sup = (((g + 1.0) ** 2 * ms**2 / (4.0 * g * ms**2 - 2.0 * (g - 1.0))) ** (g / (g - 1.0))
           * (1.0 - g + 2.0 * g * ms**2) / (g + 1.0))
    ratio = np.where(m <= 1.0, sub, sup)
    return (ratio - 1.0) / (0.5 * g * m**2)


def newtonian_cp(alpha_total: ArrayLike, wind_clock: ArrayLike, mach: ArrayLike,
                 cone: float, clock: float) -> Array:
    """Modified Newtonian Cp of a port (cone, clock angles) [Lees]_; module docstring."""
    at, phi = np.asarray(alpha_total, dtype=float), np.asarray(wind_clock, dtype=float)
    cos_eta = np.cos(cone) * np.cos(at) + np.sin(cone) * np.sin(at) * np.cos(clock - phi)
    return cp_max(mach) * np.maximum(cos_eta, 0.0) ** 2


@dataclass(frozen=True)
class CpTable:
    """Cp on a grid: ``values[port, i_alpha, i_mach, i_phi]`` (phi periodic, 0..2 pi)."""

    alpha_total_rad: Array
    mach: Array
    wind_clock_rad: Array
    values: Array


def cp_table(capsule: Capsule, alpha_max_rad: float = np.radians(40.0),
             mach: ArrayLike | None = None, n_alpha: int = 41, n_phi: int = 37) -> CpTable:
    """Tabulate :func:`newtonian_cp` for every port, as an aerodynamic database would be.

    The default grid (total angle of attack 0..40 deg in 1 deg steps, Mach 0.2..3.2 in
    0.05, wind clock angle in 10 deg) must cover the flight: the prescribed body rates let
    the total angle of attack of the default 3 s shot grow past 20 deg as the trajectory
    bends, and a filter reading a table clipped at 20 deg there is given a systematically
    wrong Cp (the backward pass, which starts at the end, was biased by 1.4 sigma in p).
    """
    a = np.linspace(0.0, alpha_max_rad, n_alpha)
    m = np.asarray(mach if mach is not None else np.arange(0.2, 3.21, 0.05), dtype=float)
    phi = np.linspace(0.0, 2.0 * np.pi, n_phi)
    aa, mm, pp = np.meshgrid(a, m, phi, indexing="ij")
    vals = np.stack([newtonian_cp(aa, pp, mm, th, lam)
                     for th, lam in zip(capsule.port_cone_rad, capsule.port_clock_rad,
                                        strict=True)])
    return CpTable(alpha_total_rad=a, mach=m, wind_clock_rad=phi, values=vals)


def aero_angles(v_body: Array) -> tuple[Array, Array, Array]:
    """Speed, total angle of attack ``acos(u/V)`` and wind clock angle ``atan2(w, v)``."""
    v_body = np.asarray(v_body, dtype=float)
    speed = np.linalg.norm(v_body, axis=-1)
    at = np.arccos(np.clip(v_body[..., 0] / speed, -1.0, 1.0))
    phi = np.mod(np.arctan2(v_body[..., 2], v_body[..., 1]), 2.0 * np.pi)
    return speed, at, phi
