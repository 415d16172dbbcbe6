"""Trajectory and atmosphere reconstruction: forward EKF, backward EKF, Fraser-Potter smoother.

The IMU drives the state (:mod:`estimation.reconstruction.state`); every other sensor updates
it with its own ``h``, ``H`` and ``R`` (:mod:`estimation.reconstruction.measurements`), so the
estimate leans toward the less uncertain data. The forward pass starts from the prior at the
first sample; the backward pass starts at the last sample and runs to the first; the two are
combined by Fraser & Potter (1969) (:mod:`estimation.filters.two_filter`). This is the scheme
of the EDL reconstructions of Karlgaard et al. (Mars Science Laboratory, *J. Spacecr. Rockets*
51(4), 2014) demonstrated on a ballistic-range shot of an Orion capsule model.

The backward prior. Fraser-Potter needs a backward filter that has not seen the forward
pass's information. An uninformative (diffuse) start cannot be used with an EKF here: the
first backward updates would fit the few measurements in a state that is still
undetermined (attitude off by many degrees, p and rho traded against each other) and the
pass linearises about that (measured: backward NEES ~2x its dimension). So the backward pass
starts from the forward end state ``x_f(N)`` (a good linearisation point) with the covariance
``kappa^2 P_f(N)`` (``Setup.backward_inflation = kappa``). Its prior is then the forward end
information scaled by ``1/kappa^2``, so the information the combination counts twice is at
most ``1/kappa^2`` of the forward pass's (1 % for ``kappa = 10``: the smoothed sigma is at
most 0.5 % small), *in every direction* -- including the states the data do not observe,
where a fixed prior width (the earlier 1500 Pa, equal to the forward prior) counted the
forward prior twice and made the smoothed sigma of p and rho sqrt(2) too small without ports.
The quaternion's norm direction (unobservable, no model depends on it) is reset to
``QUAT_NORM_SIGMA``.

Constant states seen by both passes (the Cp database scale and offsets,
:func:`estimation.reconstruction.measurements.port_model`). ``kappa^2 P_f(N)`` would start
the backward pass 10 forward sigmas wide on them, wider than their prior (~4x on the Cp
scale), and the EKF linearisation of ``s rho qbar`` at such a spread made that pass
over-confident (measured with a 3 % scale prior: backward density within 1-sigma 0.29 of
the time over 8 shots, 0.72 with the prior start).
So the backward pass starts them from their prior ``P0`` about ``x_f(N)``, uncorrelated
with the rest, and the smoother takes that prior out again: these states have no dynamics
and no process noise, so the backward pass's prior information on them stays ``P0^-1``
along the whole pass and the two-filter combination counts it exactly once too often
(linear theory); :func:`remove_constant_prior` subtracts it,
``P_s^-1 = P_f^-1 + P_b^-1 - E P0^-1 E^T``. The smoothed sigma of a constant is then the
forward end's at every sample, as the posterior given all the data must be
(tests/test_reconstruction_cp.py). A Schmidt "consider" treatment was not used: it would
leave both passes with the same unestimated parameter, whose errors the Fraser-Potter
combination assumes independent.

Optional states (``Setup.layout``, :class:`estimation.reconstruction.state.StateLayout`):
NED wind, IMU biases and a pitot scale factor for small-UAV logs; they follow the 12 base
states, get their prior 1-sigmas from :class:`Sigmas` and appear in
:meth:`Reconstruction.to_frame` under their layout names. With the default layout the
reconstruction is the 12-state one, unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from estimation.filters.ekf import FilterHistory, Measurement, MeasurementModel, run_ekf
from estimation.filters.two_filter import SmoothedHistory, fraser_potter
from estimation.reconstruction.frames import quat_covariance, quat_exp, quat_mul
from estimation.reconstruction.measurements import air_data
from estimation.reconstruction.state import (
    BASE_LAYOUT,
    N_STATES,
    QUAT,
    RHO,
    ImuNoise,
    P,
    StateLayout,
    normalize,
    process_model,
)
from models.types import Array

QUAT_NORM_SIGMA = 1e-2
"""1-sigma given to the quaternion's norm direction: no model depends on it (``h`` and ``f``
use the normalised quaternion), so its value only keeps the covariances well conditioned."""
IMU_COLUMNS = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")


@dataclass(frozen=True)
class Sensor:
    """A measurement model and the log columns that hold its ``z`` (in order)."""

    model: MeasurementModel
    columns: tuple[str, ...]


@dataclass(frozen=True)
class Sigmas:
    """Prior 1-sigma of a state: position, velocity, attitude (per body axis), p, rho, and
    of the optional states (used only where the layout has them)."""

    position_m: float
    velocity_m_s: float
    attitude_rad: float
    pressure_pa: float
    density_kg_m3: float
    wind_m_s: float = 5.0
    accel_bias_m_s2: float = 0.1
    gyro_bias_rad_s: float = 0.01
    pitot_scale: float = 0.05
    cp_scale: float = 0.02
    """Aerodynamic database: 1-sigma of the common Cp scale ``s`` (2 %: a modified-Newtonian
    or CFD port database is good to a few per cent of ``Cp_max``). The ports measure the
    product ``s rho``; at 3 % the EKF's linearisation of that product made ``rho`` and ``s``
    over-confident on the ballistic shot (their errors 1.5-1.9 sigma rms over 16 Monte Carlo
    shots, 0.8-1.1 at 1 % and 1.0-1.4 at 2 %, ``benchmarks/recon_coverage.py --cp-mismatch
    --sigma-cp 3e-4``).
    """
    cp_offset: float = 0.01
    """1-sigma of each port's Cp offset ``c_i`` (0.01 in Cp, of the order of the port
    installation and local-flow errors of flush air data databases)."""

    def covariance(self, x: Array, layout: StateLayout = BASE_LAYOUT) -> Array:
        """``layout.n`` square covariance about ``x`` (quaternion block by
        :func:`quat_covariance`, the rest diagonal)."""
        p = np.zeros((layout.n, layout.n))
        p[:3, :3] = np.eye(3) * self.position_m**2
        p[3:6, 3:6] = np.eye(3) * self.velocity_m_s**2
        p[QUAT, QUAT] = quat_covariance(x[QUAT], [self.attitude_rad] * 3, QUAT_NORM_SIGMA)
        p[P, P] = self.pressure_pa**2
        p[RHO, RHO] = self.density_kg_m3**2
        for sl, s in self._extra(layout):
            p[sl, sl] = np.eye(sl.stop - sl.start) * s**2
        return p

    def _extra(self, layout: StateLayout) -> list[tuple[slice, float]]:
        k, s = layout.pitot_scale_index, layout.cp_scale_index
        pairs = [(layout.wind_slice, self.wind_m_s),
                 (layout.accel_bias_slice, self.accel_bias_m_s2),
                 (layout.gyro_bias_slice, self.gyro_bias_rad_s),
                 (None if k is None else slice(k, k + 1), self.pitot_scale),
                 (None if s is None else slice(s, s + 1), self.cp_scale),
                 (layout.cp_offset_slice, self.cp_offset)]
        return [(sl, s) for sl, s in pairs if sl is not None]

    def perturb(self, x: Array, rng: np.random.Generator,
                layout: StateLayout = BASE_LAYOUT) -> Array:
        """``x`` plus a draw from these 1-sigmas (attitude: a body-axis rotation vector,
        ``q (x) exp(dtheta / 2)``), e.g. a prior mean about a simulated truth, as a Monte
        Carlo test of consistency needs (the truth must be a draw from the prior)."""
        y = np.asarray(x, dtype=float).copy()
        y[0:3] += rng.normal(0.0, self.position_m, 3)
        y[3:6] += rng.normal(0.0, self.velocity_m_s, 3)
        y[QUAT] = quat_mul(y[QUAT], quat_exp(rng.normal(0.0, self.attitude_rad, 3)))
        y[P] += rng.normal(0.0, self.pressure_pa)
        y[RHO] += rng.normal(0.0, self.density_kg_m3)
        for sl, s in self._extra(layout):
            y[sl] += rng.normal(0.0, s, sl.stop - sl.start)
        return normalize(y)


@dataclass(frozen=True)
class Setup:
    """Prior ``x0`` with its 1-sigmas, IMU noise, the sensors and the backward prior width."""

    x0: Array
    sigma0: Sigmas
    noise: ImuNoise
    sensors: tuple[Sensor, ...]
    backward_inflation: float = 10.0
    """``kappa``: the backward prior is ``N(x_f(N), kappa^2 P_f(N))`` (module docstring), so
    the double-counted information is ``1/kappa^2`` of the forward end's, while the backward
    EKF starts within ``kappa`` forward sigmas of the truth (a fixed 100 m / 30 m/s / 10 deg
    start biased the backward p by ~0.5 kPa and made that pass over-confident)."""

    layout: StateLayout = BASE_LAYOUT
    """Optional states (wind, IMU biases, pitot scale); ``x0`` must have ``layout.n``
    entries and the pitot / port models must be built with the same layout."""

    def __post_init__(self) -> None:
        if np.asarray(self.x0).shape != (self.layout.n,):
            raise ValueError(f"Setup.x0: expected {self.layout.n} states "
                             f"({', '.join(self.layout.names[N_STATES:]) or 'base'}), "
                             f"got shape {np.asarray(self.x0).shape}")
        if not self.backward_inflation >= 1.0:
            raise ValueError("Setup.backward_inflation must be >= 1, got "
                             f"{self.backward_inflation!r}")


def initial_state(position_ned_m: ArrayLike, velocity_ned_m_s: ArrayLike, quat: ArrayLike,
                  pressure_pa: float, density_kg_m3: float,
                  layout: StateLayout = BASE_LAYOUT, wind_ned_m_s: ArrayLike = (0.0, 0.0, 0.0),
                  accel_bias_m_s2: ArrayLike = (0.0, 0.0, 0.0),
                  gyro_bias_rad_s: ArrayLike = (0.0, 0.0, 0.0),
                  pitot_scale: float = 1.0, cp_scale: float = 1.0,
                  cp_offset: ArrayLike | None = None) -> Array:
    """The state vector of ``layout`` (``layout.names``); the optional values are used only
    where the layout has those states (``cp_offset``: ``layout.cp_offsets`` values, default
    zeros)."""
    x = np.concatenate([np.asarray(position_ned_m, float), np.asarray(velocity_ned_m_s, float),
                        np.asarray(quat, float), [pressure_pa, density_kg_m3]])
    if x.shape != (N_STATES,):
        raise ValueError(f"initial state: expected 3 + 3 + 4 + 1 + 1 values, got {x.size}")
    extra = []
    for on, val in ((layout.wind, wind_ned_m_s), (layout.imu_bias, accel_bias_m_s2),
                    (layout.imu_bias, gyro_bias_rad_s)):
        if on:
            v = np.asarray(val, dtype=float)
            if v.shape != (3,):
                raise ValueError(f"initial state: wind / bias needs 3 values, got {v.size}")
            extra.append(v)
    if layout.pitot_scale:
        extra.append(np.array([float(pitot_scale)]))
    if layout.cp_scale:
        extra.append(np.array([float(cp_scale)]))
    if layout.cp_offsets:
        c = np.zeros(layout.cp_offsets) if cp_offset is None else np.asarray(cp_offset, float)
        if c.shape != (layout.cp_offsets,):
            raise ValueError(f"initial state: cp_offset needs {layout.cp_offsets} values "
                             f"(one per port), got {c.size}")
        extra.append(c)
    return normalize(np.concatenate([x, *extra]))


def measurements_from_log(log: pd.DataFrame, sensors: tuple[Sensor, ...]) -> list[Measurement]:
    """One :class:`Measurement` per row where all of a sensor's columns are finite."""
    out: list[Measurement] = []
    t = log.index.to_numpy(dtype=float)
    for s in sensors:
        missing = [c for c in s.columns if c not in log.columns]
        if missing:
            raise ValueError(f"log: sensor {s.model.name!r} needs column(s) {missing}")
        z = log[list(s.columns)].to_numpy(dtype=float)
        ok = np.all(np.isfinite(z), axis=1)
        out.extend(Measurement(float(t[k]), s.model.name, z[k]) for k in np.flatnonzero(ok))
    return out


@dataclass(frozen=True)
class Reconstruction:
    """Forward and backward passes and their Fraser-Potter combination."""

    forward: FilterHistory
    backward: FilterHistory
    smoothed: SmoothedHistory
    layout: StateLayout = BASE_LAYOUT

    def to_frame(self) -> pd.DataFrame:
        """Smoothed states with 1-sigma (``*_sigma``), altitude, Mach, and the passes' sigmas."""
        x, s = self.smoothed.x, self.smoothed.sigma
        cols: dict[str, Array] = {}
        for i, name in enumerate(self.layout.names):
            cols[name] = x[:, i]
            cols[f"{name}_sigma"] = s[:, i]
        cols["alt_m"] = -x[:, 2]
        cols["alt_m_sigma"] = s[:, 2]
        cols["alt_m_sigma_forward"] = self.forward.sigma[:, 2]
        cols["alt_m_sigma_backward"] = self.backward.sigma[:, 2]
        cols["mach"] = np.array([air_data(xk, self.layout)[3] for xk in x])
        frame = pd.DataFrame(cols, index=pd.Index(self.smoothed.t, name="time_s"))
        return frame


def state_difference(xb: Array, xf: Array) -> Array:
    """``xb - xf`` with the quaternion part projected onto the tangent space at ``q_f``.

    The quaternion covariances of both passes are (nearly) singular along ``q`` (the norm is
    not observable); the second-order norm part of ``q_b - q_f`` is removed so that the
    Fraser-Potter gain does not act on it: ``dq <- dq - (dq . q_f) q_f``.
    """
    d = xb - xf
    qf = xf[QUAT] / np.linalg.norm(xf[QUAT])
    d[QUAT] = d[QUAT] - (d[QUAT] @ qf) * qf
    return d


def backward_prior(x: Array, p_end: Array, kappa: float,
                   constants: list[int] | None = None,
                   p_constants: Array | None = None) -> Array:
    """``kappa^2 P_f(N)`` with the quaternion's norm direction reset (module docstring)::

        T = blockdiag(I_6, I_4 - q q^T, I_(n-10)),   P_b0 = kappa^2 T P_f(N) T^T + s^2 e_q e_q^T

    where ``e_q`` is ``q`` in the quaternion slots and ``s = QUAT_NORM_SIGMA``. The states
    ``constants`` (the Cp database states) get instead their prior ``p_constants``,
    uncorrelated with the rest; :func:`remove_constant_prior` takes it out of the smoothed
    estimate again (module docstring).
    """
    q = x[QUAT] / np.linalg.norm(x[QUAT])
    n = x.size
    proj = np.eye(n)
    proj[QUAT, QUAT] -= np.outer(q, q)
    e_q = np.zeros(n)
    e_q[QUAT] = q
    pb = kappa**2 * proj @ p_end @ proj.T + QUAT_NORM_SIGMA**2 * np.outer(e_q, e_q)
    if constants:
        pb[constants, :] = 0.0
        pb[:, constants] = 0.0
        pb[np.ix_(constants, constants)] = p_constants
    return 0.5 * (pb + pb.T)


def remove_constant_prior(sm: SmoothedHistory, idx: list[int], p0: Array,
                          m0: Array) -> SmoothedHistory:
    """Take the backward pass's prior ``N(m0, P0)`` on the constant states ``idx`` out of
    the Fraser-Potter estimate: the inverse of a Kalman update by the pseudo-measurement
    ``E^T x = m0 +- P0`` (``E`` selects ``idx``)::

        W = P_1 E (P0 - E^T P_1 E)^-1,   x_s = x_1 + W (E^T x_1 - m0),   P_s = P_1 + W E^T P_1

    i.e. ``P_s^-1 = P_1^-1 - E P0^-1 E^T`` (module docstring: exact for a linear system,
    since these states have no dynamics and no process noise). ``P0 - E^T P_1 E`` is
    positive definite because ``P_1`` holds the forward prior on them as well.
    """
    x, p = sm.x.copy(), sm.P.copy()
    for k in range(x.shape[0]):
        pe = p[k][:, idx]
        gain = np.linalg.solve(p0 - pe[idx], pe.T).T
        x[k] = x[k] + gain @ (x[k][idx] - m0)
        pk = p[k] + gain @ pe.T
        p[k] = 0.5 * (pk + pk.T)
    return SmoothedHistory(t=sm.t, x=x, P=p, method=sm.method)


def reconstruct(log: pd.DataFrame, setup: Setup) -> Reconstruction:
    """Forward, backward and smoothed estimates over the log's IMU time grid.

    Parameters
    ----------
    log : DataFrame
        Indexed by ``time_s``; IMU columns ``accel_*`` (m/s^2) and ``gyro_*`` (rad/s), each
        row the mean over the interval to the next row; the sensors' columns, NaN where a
        sensor has no sample.
    setup : Setup

    Raises
    ------
    ValueError
        Naming the missing column or the bad IMU row.
    """
    missing = [c for c in IMU_COLUMNS if c not in log.columns]
    if missing:
        raise ValueError(f"log: missing IMU column(s) {missing}")
    t = log.index.to_numpy(dtype=float)
    u = log[list(IMU_COLUMNS)].to_numpy(dtype=float)
    bad = np.flatnonzero(~np.all(np.isfinite(u[:-1]), axis=1))
    if bad.size:
        raise ValueError(f"log: IMU sample missing at time_s={t[bad[0]]} (row {bad[0]})")
    meas = measurements_from_log(log, setup.sensors)
    models = [s.model for s in setup.sensors]
    proc = process_model(setup.noise, setup.layout)
    x0 = normalize(np.asarray(setup.x0, dtype=float))
    fwd = run_ekf(proc, models, x0, setup.sigma0.covariance(x0, setup.layout), t, meas,
                  inputs=u)
    xb = fwd.x_post[-1]
    cst = setup.layout.cp_indices
    p0c = setup.sigma0.covariance(x0, setup.layout)[np.ix_(cst, cst)]
    bwd = run_ekf(proc, models, xb,
                  backward_prior(xb, fwd.P_post[-1], setup.backward_inflation, cst, p0c),
                  t, meas, inputs=u, backward=True)
    sm = fraser_potter(fwd, bwd, difference=state_difference, normalize=normalize)
    if cst:
        sm = remove_constant_prior(sm, cst, p0c, xb[cst])
    return Reconstruction(forward=fwd, backward=bwd, smoothed=sm, layout=setup.layout)
