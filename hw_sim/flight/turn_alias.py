"""The part of a wind field that circling flight cannot tell from a pitot-gain and a heading
error: the first harmonic of the gusts along the circle.

A glider circling in a thermal drifts with the air mass and flies nearly the same circle of
air every turn (:mod:`hw_sim.flight.turbulence`). With a gust ``g = ds a + dpsi (k x a)`` along
the path (``a`` the horizontal air velocity, ``k x a`` it turned by +90 deg, NED), the ground
velocity ``v = a + W0 + g`` is also that of the air velocity ``(1 + ds) a`` turned by ``dpsi``
in the constant wind ``W0``: a pitot reading ``1 + ds`` times low and an AHRS heading
``dpsi`` off. Data that are only ``v``, the pitot and the heading cannot separate the two, so
an estimate of the gain and the offset from circles carries the gusts' part ``(ds, dpsi)``,
whatever its tuning.

:func:`calibration_alias` is that part in a known wind (the simulator's truth): the least-
squares fit of the true wind to ``W0 + ds a + dpsi (k x a)``. :func:`one_circle_alias_std`
is its spread for one circle of radius ``R`` in an isotropic field of correlation ``C(r) =
sigma^2 exp(-r / L)`` (the MIL-F-8785C Dryden form the simulator uses). The circle-mean of
the tangential gust is ``(A_e - B_n) / 2`` in the Fourier coefficients ``A = (1/pi) int g
cos``, ``B = (1/pi) int g sin`` of the north and east components, and with the chord ``r =
2 R |sin(D / 2)|`` between two points ``D`` apart::

    Var(ds V) = Var(dpsi V) = (1 / (2 pi)) int_0^2pi C(2 R |sin(D / 2)|) cos D dD
              ~= 4 sigma^2 R / (3 pi L)        (R << L)

(the constant part of ``C`` integrates to zero against ``cos D``, and ``int_0^2pi sin(D / 2)
cos D dD = -4 / 3``). A whole flight's part differs from the one-circle figure (turns at
climbing heights sample partly new air; the circle drifts and is not exact);
``benchmarks/wind_turn_alias.py`` measures both.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import quad


def calibration_alias(wind_ne: NDArray[np.float64],
                      air_ne: NDArray[np.float64]) -> tuple[float, float]:
    """``(ds, dpsi)``: the fit of ``wind_ne`` (N, 2; north, east, m/s) to ``W0 + ds a +
    dpsi (k x a)`` with ``a = air_ne`` (N, 2), by least squares over both components
    (``dpsi`` in rad; module docstring)."""
    w = np.asarray(wind_ne, dtype=np.float64)
    a = np.asarray(air_ne, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != 2 or a.shape != w.shape or w.shape[0] < 4:
        raise ValueError(f"wind_ne and air_ne must both be (N >= 4, 2), got {w.shape} and "
                         f"{a.shape}")
    n = w.shape[0]
    x = np.zeros((2 * n, 4))
    x[:n, 0], x[n:, 1] = 1.0, 1.0
    x[:n, 2], x[n:, 2] = a[:, 0], a[:, 1]
    x[:n, 3], x[n:, 3] = -a[:, 1], a[:, 0]
    beta = np.linalg.lstsq(x, np.concatenate([w[:, 0], w[:, 1]]), rcond=None)[0]
    return float(beta[2]), float(beta[3])


def one_circle_alias_std(sigma_m_s: float, length_m: float, radius_m: float,
                         airspeed_m_s: float) -> float:
    """The standard deviation of ``ds`` (and of ``dpsi`` in rad) for one circle: the exact
    integral of the module docstring divided by ``V``; 0 in calm air."""
    if not sigma_m_s >= 0 or not length_m > 0 or not radius_m > 0 or not airspeed_m_s > 0:
        raise ValueError("sigma_m_s must be >= 0 and length_m, radius_m, airspeed_m_s > 0")
    if sigma_m_s == 0:
        return 0.0

    def c(d: float) -> float:
        r = 2.0 * radius_m * abs(math.sin(d / 2.0))
        return sigma_m_s ** 2 * math.exp(-r / length_m) * math.cos(d)

    var = quad(c, 0.0, 2.0 * math.pi, limit=200)[0] / (2.0 * math.pi)
    return math.sqrt(max(var, 0.0)) / airspeed_m_s
