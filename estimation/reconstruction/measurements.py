"""Measurement models of the reconstruction: radar, pressure ports, GPS, static pressure, pitot.

Each returns an :class:`estimation.filters.ekf.MeasurementModel` (``h``, ``R``; Jacobians by
central differences). The air-relative velocity is ``v - w`` with the wind states of the
:class:`~estimation.reconstruction.state.StateLayout` (``v``, still air, without them).

- Tracking radar at a fixed station ``s`` (NED), ``d = r - s``::

      range = |d|,  range rate = d . v / |d|,
      azimuth = atan2(d_e, d_n),  elevation = atan2(-d_d, sqrt(d_n^2 + d_e^2))

- Forebody pressure port ``i``: ``p_i = p + Cp_i(alpha_T, M, phi) rho V^2 / 2`` with
  ``v_b = C(q)^T v``, ``V = |v_b|``, ``alpha_T = acos(u_b / V)``, wind clock angle
  ``phi = atan2(w_b, v_b)``, ``M = V / sqrt(gamma p / rho)`` and ``Cp`` linearly interpolated
  in the tabulated aerodynamic database (scipy ``RegularGridInterpolator``), as in the
  Mars Science Laboratory entry air data system reconstruction (Karlgaard et al., *J. Spacecr.
  Rockets* 51(4), 2014).
- GPS position (NED) and velocity; static pressure (a baro port reads ``p``); pitot true
  airspeed ``k |C(q)^T (v - w)|`` (``k = 1`` without the scale state; ``|v|`` in the base
  layout, which has neither attitude dependence nor wind, as before); sideslip
  ``sin(beta) = v_b,y / |v_b|`` (a vane, or the coordinated-flight pseudo-measurement 0).

Systematic and white errors. The error of an aerodynamic database is the same at every
sample of a flight (the same law at the same flow conditions): a white term
``sigma_cp qbar`` on each of ``N`` samples is averaged down by ``1/sqrt(N)``, so a
filter that puts the database error there claims a Cp known ``sqrt(N)`` times better
than it is, and its consistency excludes the very error that the port data must be told
apart from the atmosphere (issue 13; measured on mismatched Monte Carlo truth,
``benchmarks/recon_coverage.py --cp-mismatch``). So the database error is modelled as
constant states -- the common scale ``s`` (the error of a modified-Newtonian
``Cp_max cos^2 eta`` law in ``Cp_max``, or of a CFD database's level) and an offset per
port (installation, local flow) -- appended through :class:`StateLayout`, with a prior
1-sigma (:class:`~estimation.reconstruction.reconstruct.Sigmas`: 2 % and 0.01 by
default) and no process noise. Only what is white stays in ``R``: the transducer noise
``sigma_pa`` and, optionally, the table's interpolation error ``sigma_cp qbar`` (it
varies as the flow conditions move across the grid cells: 1.4-3.1e-4 RMS on the default
grid and shot, correlated over ~5 port samples, so 1e-3 per sample as white).

Why augmented states and not a Schmidt-Kalman "consider" parameter (Schmidt, "Application
of state-space methods to navigation problems", *Advances in Control Systems* 3, 1966;
the consider covariance of Bierman, *Factorization Methods for Discrete Sequential
Estimation*, Academic Press, 1977, and Tapley, Schutz & Born, *Statistical Orbit
Determination*, Elsevier, 2004, ch. 6): (1) the forward/backward scheme combines the
passes by Fraser-Potter, which needs their errors independent. A consider parameter is
never updated, so both passes carry the same prior on it and their errors are
correlated through it; the combination would need its own cross-covariance term. As
estimated states, the backward pass starts them from their prior and the smoother takes
that prior out exactly once (:func:`~estimation.reconstruction.reconstruct.
remove_constant_prior`: they have no dynamics and no process noise), so the smoothed
sigma of an offset equals the forward end's at every sample to 0.4 %, as it must for a
constant (tests/test_reconstruction_cp.py; the scale, which the ports see only in the
product ``s rho qbar``, dips to 0.70 of it mid-shot). (2) The data do separate part of
the error: as the shot decelerates ``qbar`` falls 20 fold (514 to 26 kPa) while ``p``
changes only hydrostatically, so the offsets are told from ``p``, and ``Cp_max(M)``
with ``M = V sqrt(rho / (gamma p))`` ties ``rho`` apart from ``s``; a consider filter
would keep the prior's full width.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import RegularGridInterpolator

from estimation.filters.ekf import MeasurementModel
from estimation.reconstruction.frames import dcm
from estimation.reconstruction.state import (
    BASE_LAYOUT,
    POS,
    QUAT,
    RHO,
    VEL,
    P,
    StateLayout,
)
from models.atmosphere import GAMMA_AIR
from models.types import Array


def _wrap(a: Array) -> Array:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def radar_model(station_ned_m: ArrayLike, sigma_range_m: float, sigma_range_rate_m_s: float,
                sigma_angle_rad: float, name: str = "radar") -> MeasurementModel:
    """Range, range rate, azimuth, elevation from a fixed station (module docstring)."""
    s = np.asarray(station_ned_m, dtype=float)
    if s.shape != (3,):
        raise ValueError(f"radar station: expected 3 NED coordinates, got shape {s.shape}")

    def h(x: Array, t: float) -> Array:
        d = x[POS] - s
        rng = float(np.linalg.norm(d))
        return np.array([rng, float(d @ x[VEL]) / rng, np.arctan2(d[1], d[0]),
                         np.arctan2(-d[2], np.hypot(d[0], d[1]))])

    def residual(z: Array, zhat: Array) -> Array:
        y = z - zhat
        y[2] = _wrap(y[2])
        return y

    r = np.diag([sigma_range_m**2, sigma_range_rate_m_s**2, sigma_angle_rad**2,
                 sigma_angle_rad**2])
    return MeasurementModel(name, h, r, residual=residual)


@dataclass(frozen=True)
class PortTable:
    """``values[port, i_alpha, i_mach, i_phi]`` of Cp on the grid (phi over 0..2 pi)."""

    alpha_total_rad: Array
    mach: Array
    wind_clock_rad: Array
    values: Array

    def __post_init__(self) -> None:
        shape = (self.alpha_total_rad.size, self.mach.size, self.wind_clock_rad.size)
        if self.values.ndim != 4 or self.values.shape[1:] != shape:
            raise ValueError(f"Cp table: values must have shape (ports, {shape[0]}, "
                             f"{shape[1]}, {shape[2]}), got {self.values.shape}")


def air_data(x: Array, layout: StateLayout = BASE_LAYOUT
             ) -> tuple[float, float, float, float, float]:
    """``(V, alpha_T, phi, Mach, dynamic pressure)`` of the state (module docstring)."""
    vb = dcm(x[QUAT]).T @ layout.air_velocity(x)
    speed = float(np.linalg.norm(vb))
    at = float(np.arccos(np.clip(vb[0] / speed, -1.0, 1.0)))
    phi = float(np.mod(np.arctan2(vb[2], vb[1]), 2.0 * np.pi))
    mach = speed / float(np.sqrt(GAMMA_AIR * x[P] / x[RHO]))
    return speed, at, phi, mach, 0.5 * float(x[RHO]) * speed**2


def port_model(table: PortTable, sigma_pa: float, sigma_cp: float = 0.0,
               name: str = "ports", iterations: int | None = None,
               layout: StateLayout = BASE_LAYOUT) -> MeasurementModel:
    """All ports as one vector measurement (module docstring), with the aero database error.

    Port ``i`` reads::

        p_i = p + (s Cp_i(alpha_T, M, phi) + c_i) qbar + v_i,
        v_i ~ N(0, sigma_pa^2 + (sigma_cp qbar)^2)   (white, independent per sample)

    with ``Cp_i`` the tabulated database, ``s`` its scale (``s = 1`` without
    ``layout.cp_scale``) and ``c_i`` the port's offset (0 without ``layout.cp_offsets``).

    Systematic and white errors, and why states rather than a consider parameter: module
    docstring.

    ``iterations`` (default 5, 12 with Cp states): the Cp scale enters as the product
    ``s rho qbar``, whose Gauss-Newton steps converge more slowly at the first high-``qbar``
    samples (150 mismatched shots, ``benchmarks/recon_coverage.py --cp-mismatch``: smoothed
    density within 1-sigma 0.629 +- 0.033 with 5, 0.641 +- 0.032 with 12; the iteration
    stops early where converged, so the cost is small).

    The ports are updated by the iterated EKF (``iterations``; see
    :func:`estimation.filters.ekf.joseph_update`): ``Cp = Cp_max cos^2(eta)`` is second order
    in the attitude error, ``~Cp_max qbar dtheta^2 ~ 2 kPa`` at a 3 deg prior attitude error
    against ``~0.5 kPa`` of noise, and the plain EKF update linearised at the prior made the
    forward pass over-confident (Monte Carlo over 150 shots with the prior drawn from its
    covariance, ``benchmarks/recon_coverage.py``: NEES of position, velocity, p, rho
    17.5 +- 1.1 for 8 states, roll error 2.5 sigma rms; iterated: 7.5 +- 0.3, 0.8 sigma).
    """
    n = table.values.shape[0]
    if layout.cp_offsets not in (0, n):
        raise ValueError(f"port model: the layout has {layout.cp_offsets} Cp offsets, the "
                         f"table {n} ports")
    ks, co = layout.cp_scale_index, layout.cp_offset_slice
    if iterations is None:
        iterations = 12 if layout.cp_indices else 5
    interp = RegularGridInterpolator(
        (table.alpha_total_rad, table.mach, table.wind_clock_rad),
        np.moveaxis(table.values, 0, -1), bounds_error=False, fill_value=None)
    lo = np.array([table.alpha_total_rad[0], table.mach[0], table.wind_clock_rad[0]])
    hi = np.array([table.alpha_total_rad[-1], table.mach[-1], table.wind_clock_rad[-1]])

    def h_rows(xs: Array) -> Array:
        """``h`` of each row of ``xs`` (m, 12) in one table look-up, shape (m, ports)."""
        w = layout.wind_slice
        vel = xs[:, VEL] - xs[:, w] if w is not None else xs[:, VEL]
        vb = np.einsum("mij,mi->mj", dcm(xs[:, QUAT]), vel)  # v_b = C(q)^T v, row by row
        speed = np.linalg.norm(vb, axis=1)
        at = np.arccos(np.clip(vb[:, 0] / speed, -1.0, 1.0))
        phi = np.mod(np.arctan2(vb[:, 2], vb[:, 1]), 2.0 * np.pi)
        mach = speed / np.sqrt(GAMMA_AIR * xs[:, P] / xs[:, RHO])
        pts = np.clip(np.column_stack([at, mach, phi]), lo, hi)
        cp = interp(pts)
        if ks is not None:
            cp = cp * xs[:, [ks]]
        if co is not None:
            cp = cp + xs[:, co]
        return xs[:, [P]] + cp * (0.5 * xs[:, [RHO]] * speed[:, None] ** 2)

    def h(x: Array, t: float) -> Array:
        return h_rows(np.asarray(x, dtype=float)[None, :])[0]

    def jac(x: Array, t: float) -> Array:
        """Central differences as :func:`numerical_jacobian` (same steps), batched."""
        x = np.asarray(x, dtype=float)
        step = np.cbrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x))
        d = np.diag(step)
        f = h_rows(np.vstack([x + d, x - d]))
        return ((f[:x.size] - f[x.size:]) / (2.0 * step[:, None])).T

    def r_fn(x: Array, t: float) -> Array:
        return np.eye(n) * (sigma_pa**2 + (sigma_cp * air_data(x, layout)[4]) ** 2)

    return MeasurementModel(name, h, r_fn, H=jac, iterations=iterations)


def _selector(rows: list[int], n: int) -> Array:
    """``H`` that picks the states ``rows`` out of an ``n``-state vector."""
    h_mat = np.zeros((len(rows), n))
    h_mat[np.arange(len(rows)), rows] = 1.0
    return h_mat


def gps_model(sigma_pos_m: float, sigma_vel_m_s: float, name: str = "gps") -> MeasurementModel:
    """GPS NED position and velocity (any layout: ``H`` is sized by the state)."""
    return MeasurementModel(name, lambda x, t: x[:6].copy(),
                            np.diag([sigma_pos_m**2] * 3 + [sigma_vel_m_s**2] * 3),
                            H=lambda x, t: _selector(list(range(6)), x.size))


def static_pressure_model(sigma_pa: float, name: str = "baro") -> MeasurementModel:
    """A static port reading the free-stream pressure state ``p`` (any layout)."""
    return MeasurementModel(name, lambda x, t: np.array([x[P]]), np.array([[sigma_pa**2]]),
                            H=lambda x, t: _selector([P], x.size))


def airspeed_model(sigma_m_s: float, name: str = "pitot",
                   layout: StateLayout = BASE_LAYOUT) -> MeasurementModel:
    """Pitot true airspeed (module docstring), analytic ``H``::

        z = k |C(q)^T (v - w)| = k |v - w|     (C orthogonal: no attitude dependence),
        dz/dv = k (v - w)^T / V,  dz/dw = -dz/dv,  dz/dk = V = |v - w|

    with ``w = 0`` and ``k = 1`` where the layout lacks those states (base layout: ``|v|``,
    still air, as the simulator's pitot reads the magnitude of the air-relative velocity).
    """
    ks = layout.pitot_scale_index

    def h(x: Array, t: float) -> Array:
        v = float(np.linalg.norm(layout.air_velocity(x)))
        return np.array([v * (x[ks] if ks is not None else 1.0)])

    def jac(x: Array, t: float) -> Array:
        k = float(x[ks]) if ks is not None else 1.0
        va = layout.air_velocity(x)
        v = float(np.linalg.norm(va))
        row = np.zeros((1, x.size))
        row[0, VEL] = k * va / v
        if (w := layout.wind_slice) is not None:
            row[0, w] = -k * va / v
        if ks is not None:
            row[0, ks] = v
        return row

    if layout == BASE_LAYOUT:  # the original model, numerical H (numbers unchanged)
        return MeasurementModel(name, h, np.array([[sigma_m_s**2]]))
    return MeasurementModel(name, h, np.array([[sigma_m_s**2]]), H=jac)


def sideslip_model(sigma_rad: float, name: str = "sideslip",
                   layout: StateLayout = BASE_LAYOUT) -> MeasurementModel:
    """Sideslip ``sin(beta) = v_b,y / |v_b|``, ``v_b = C(q)^T (v - w)`` (numerical ``H``).

    Fed with a sideslip vane, or with zeros as the coordinated-flight pseudo-measurement
    ``beta = 0 +- sigma`` of small-UAV wind estimation (Johansen et al., "On estimation of
    wind velocity, angle-of-attack and sideslip angle of small UAVs using standard sensors",
    ICUAS 2015; Cho et al., "Wind estimation and airspeed calibration using a UAV with a
    single-antenna GPS receiver and pitot tube", *IEEE Trans. Aerosp. Electron. Syst.*
    47(1), 2011, use heading changes instead). It makes the crosswind observable in
    straight flight, where the pitot's ``|v - w|`` is blind to it to first order (its
    gradient is along the air velocity): an EKF linearised at a wrong wind then takes
    information along a direction that is not observable, a known cause of EKF
    over-confidence (Huang, Mourikis & Roumeliotis, *Int. J. Robot. Res.* 29(5), 2010).
    """
    def h(x: Array, t: float) -> Array:
        vb = dcm(x[QUAT]).T @ layout.air_velocity(x)
        return np.array([vb[1] / np.linalg.norm(vb)])

    return MeasurementModel(name, h, np.array([[sigma_rad**2]]))
