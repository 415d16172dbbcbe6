"""Propeller performance from non-dimensional coefficients CT(J), CP(J).

Definitions (n in rev/s, D in m, V in m/s, rho in kg/m^3)::

    J = V / (n D),   T = CT rho n^2 D^4,   P = CP rho n^3 D^5,
    Q = P / (2 pi n) = CP rho n^2 D^5 / (2 pi),   eta = T V / P = J CT / CP

References
----------
.. [UIUC] J. B. Brandt, R. W. Deters, G. K. Ananda, O. D. Dantsker, M. S. Selig,
   "UIUC Propeller Database, Vols 1-4", University of Illinois at Urbana-Champaign,
   https://m-selig.ae.illinois.edu/props/propDB.html
.. [BS11] J. B. Brandt, M. S. Selig, "Propeller Performance Data at Low Reynolds Numbers",
   AIAA 2011-1255, 49th AIAA Aerospace Sciences Meeting, 2011.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from models._validate import FloatOrArray, out, require_finite, require_positive


@dataclass(frozen=True)
class PropellerCoefficients:
    """Polynomial thrust and power coefficients of a fixed-pitch propeller.

    ``CT(J) = sum_k ct[k] J^k`` and ``CP(J) = sum_k cp[k] J^k`` (increasing powers). The
    advance ratio is clamped to ``[0, j_max]`` before evaluation, so the coefficients stay
    finite when n -> 0 (J -> infinity) and the polynomial is never extrapolated beyond
    ``j_max``. Negative J (reverse flow) is clamped to 0 (static values).

    Attributes
    ----------
    ct, cp : tuple of float
        Polynomial coefficients in increasing powers of J (at least one each).
    j_max : float
        Upper clamp of J, > 0.
    """

    ct: tuple[float, ...]
    cp: tuple[float, ...]
    j_max: float

    def __post_init__(self) -> None:
        for name in ("ct", "cp"):
            coeffs = tuple(float(c) for c in getattr(self, name))
            if not coeffs or not all(math.isfinite(c) for c in coeffs):
                raise ValueError(f"{name} must be a non-empty sequence of finite floats")
            object.__setattr__(self, name, coeffs)
        require_positive("j_max", self.j_max)
        object.__setattr__(self, "j_max", float(self.j_max))

    def _clamp(self, j: ArrayLike) -> np.ndarray:
        jj = require_finite("j", j)
        if type(jj) is float:  # the simulator's scalar fast path (np.clip costs ~7 us)
            return min(max(jj, 0.0), self.j_max)
        return np.clip(jj, 0.0, self.j_max)

    def _poly(self, j: ArrayLike, c: tuple[float, ...]) -> FloatOrArray:
        x = self._clamp(j)
        if type(x) is float:
            acc = 0.0
            for ck in reversed(c):  # Horner, the same sum as polyval
                acc = acc * x + ck
            return acc
        return out(np.polynomial.polynomial.polyval(x, c))

    def ct_of(self, j: ArrayLike) -> FloatOrArray:
        """Thrust coefficient ``CT(clip(J, 0, j_max))``."""
        return self._poly(j, self.ct)

    def cp_of(self, j: ArrayLike) -> FloatOrArray:
        """Power coefficient ``CP(clip(J, 0, j_max))``."""
        return self._poly(j, self.cp)

    def eta_of(self, j: ArrayLike) -> FloatOrArray:
        """Propulsive efficiency ``eta = J CT / CP`` (J clamped); NaN where CP <= 0."""
        jc = self._clamp(j)
        ct = np.polynomial.polynomial.polyval(jc, self.ct)
        cp = np.polynomial.polynomial.polyval(jc, self.cp)
        safe_cp = np.where(cp > 0.0, cp, 1.0)
        return out(np.where(cp > 0.0, jc * ct / safe_cp, np.nan))


# APC Thin Electric 10x7, fitted offline to UIUC Propeller Database vol. 1 [UIUC]_:
# 31 points = static test apce_10x7_static_pg0811.txt at 5011 rpm (taken as J = 0) plus the
# two ~5000 rpm forward-flight runs apce_10x7_pg0813_5018.txt and apce_10x7_pg0814_5001.txt
# (J = 0.112 .. 0.841). Ordinary least squares on a reduced cubic basis chosen so that the
# monotonicity requirements hold by construction:
#   CT = a0 + a2 J^2 + a3 J^3  (a1 = 0): CT' = J (2 a2 + 3 a3 J) < 0 for 0 < J < 1.574,
#   CP = b0 + b3 J^3           (b1 = b2 = 0, b3 < 0): strictly decreasing, no bumps.
# (An unconstrained cubic puts a spurious CT maximum at J = 0.09 and a 7 % CP hump at J = 0.2.)
# RMSE vs the 31 points: CT 0.0024 (max |err| 0.0050, at J = 0: static CT 0.1071 vs 0.1121),
# CP 0.0017 (max 0.0031). Zero crossings: CT at J = 0.814 (data ~0.82), CP at J = 0.875
# (data extrapolates to ~0.91). j_max = 0.95 is ~13 % beyond the last measured J, where
# CT = -0.0272 and CP = -0.0152 (windmilling: negative thrust, shaft driven by the air).
APCE_10X7 = PropellerCoefficients(
    ct=(0.112141, 0.0, -0.258263, 0.109386),
    cp=(0.0542309, 0.0, 0.0, -0.0809819),
    j_max=0.95,
)
APCE_10X7_DIAMETER_M = 0.254


@dataclass(frozen=True)
class Propeller:
    """A fixed-pitch propeller of diameter ``diameter_m`` described by ``coefficients``.

    All methods are vectorised; the rotational speed ``n_rev_s`` is in rev/s. The formulas
    use ``n^2`` and ``n^3`` literally; for n <= 0 the coefficients are frozen at J = j_max,
    which keeps forces bounded and continuous at n = 0 but is not a model of reverse rotation.
    """

    diameter_m: float
    coefficients: PropellerCoefficients = APCE_10X7

    def __post_init__(self) -> None:
        require_positive("diameter_m", self.diameter_m)
        object.__setattr__(self, "diameter_m", float(self.diameter_m))

    def advance_ratio(self, airspeed_m_s: ArrayLike, n_rev_s: ArrayLike) -> FloatOrArray:
        """Advance ratio ``J = V / (n D)``; returns ``j_max`` where n <= 0.

        Parameters
        ----------
        airspeed_m_s : array_like
            Axial inflow speed V in m/s.
        n_rev_s : array_like
            Rotational speed n in rev/s.

        Returns
        -------
        float or ndarray
            J (not clamped for n > 0; the coefficient evaluation clamps it).
        """
        v = require_finite("airspeed_m_s", airspeed_m_s)
        n = require_finite("n_rev_s", n_rev_s)
        if type(n) is float and type(v) is float:  # scalar fast path
            return v / (n * self.diameter_m) if n > 0.0 else self.coefficients.j_max
        spinning = n > 0.0
        safe_n = np.where(spinning, n, 1.0)
        return out(np.where(spinning, v / (safe_n * self.diameter_m), self.coefficients.j_max))

    def _coeff(self, n: ArrayLike, v: ArrayLike,
               c: tuple[float, ...]) -> tuple[FloatOrArray, FloatOrArray]:
        """``(n, C(J))`` for the coefficient polynomial ``c`` (one of ``ct``, ``cp``): Python
        floats when ``n`` and ``v`` are (the simulator's scalar path), arrays otherwise."""
        n_arr = require_finite("n_rev_s", n)
        j = self.advance_ratio(v, n_arr)
        return n_arr, self.coefficients._poly(j, c)

    def thrust_n(
        self, density_kg_m3: ArrayLike, n_rev_s: ArrayLike, airspeed_m_s: ArrayLike = 0.0
    ) -> FloatOrArray:
        """Thrust ``T = CT(J) rho n^2 D^4`` in N."""
        rho = require_positive("density_kg_m3", density_kg_m3)
        n, ct = self._coeff(n_rev_s, airspeed_m_s, self.coefficients.ct)
        return out(ct * rho * n**2 * self.diameter_m**4)

    def power_w(
        self, density_kg_m3: ArrayLike, n_rev_s: ArrayLike, airspeed_m_s: ArrayLike = 0.0
    ) -> FloatOrArray:
        """Shaft power absorbed ``P = CP(J) rho n^3 D^5`` in W (= 2 pi n Q)."""
        rho = require_positive("density_kg_m3", density_kg_m3)
        n, cp = self._coeff(n_rev_s, airspeed_m_s, self.coefficients.cp)
        return out(cp * rho * n**3 * self.diameter_m**5)

    def torque_nm(
        self, density_kg_m3: ArrayLike, n_rev_s: ArrayLike, airspeed_m_s: ArrayLike = 0.0
    ) -> FloatOrArray:
        """Shaft torque absorbed ``Q = CP(J) rho n^2 D^5 / (2 pi)`` in N m.

        Positive Q opposes positive rotation; negative Q (CP < 0, windmilling) means the
        airflow drives the shaft. ``n * n``, not ``n**2``: numpy squares an array exactly,
        while ``**`` on a Python float calls libm's ``pow``, which is one bit off about once
        in a thousand; so a float and an array give the same torque, to the bit (the flight
        simulator's balance evaluates single speeds where it once tabulated arrays).
        """
        rho = require_positive("density_kg_m3", density_kg_m3)
        n, cp = self._coeff(n_rev_s, airspeed_m_s, self.coefficients.cp)
        return out(cp * rho * (n * n) * self.diameter_m**5 / (2.0 * np.pi))
