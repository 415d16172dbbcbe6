"""Kinematic consistency of the accelerometers, vane and pitot with the GPS velocity (NMBA).

The non-model-based approaches (NMBA) of Girija et al. (2001) first make the measured
signals kinematically consistent, then compute the forces. Here, with the attitude
``C_bn(phi, theta, psi)`` (NED to body) and the GPS ground velocity ``v_g``:

- the specific force from GPS in body axes, signed (no sign is lost below 0 g)::

      f_b = C_bn (d v_g / dt - [0, 0, g0])        (five-point derivative, A&S 25.3.6)

- the air velocity in body axes with the wind ``w`` (a constant horizontal wind
  ``[w_n, w_e, 0]`` estimated with the sensor errors, or a known series)::

      v_b = C_bn (v_g - w),   V = |v_b|,   alpha = atan2(v_b,z, v_b,x)

Sensor model: ``a_x,m = s_x a_x + b_x``, ``a_z,m = s_z a_z + b_z``; the vane on a boom
``x_v`` ahead of the centre of gravity sees the local flow ``v_b + omega x r``::

      aoa_m = s_a atan2(v_b,z - q x_v, v_b,x) + b_a

the pitot reads ``V`` (calibrated air data), and the flight is coordinated
(``v_b,y = 0``). The measurement vector per sample is ``y = [f_b,x, f_b,z, aoa_m, V_m, 0]``
and its model ``h(theta) = [(a_x,m - b_x)/s_x, (a_z,m - b_z)/s_z, aoa(theta), V(theta),
v_b,y(theta)]`` with ``theta = [s_x, b_x, s_z, b_z, s_a, b_a, x_v, w_n, w_e]`` (the last two
only when the wind is estimated).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from estimation.dragpolar.data import PolarData
from estimation.filters.eudf import jacobian
from models.atmosphere import G0
from models.types import Array

SENSOR_PARAMS = ("accel_x_scale", "accel_x_bias_m_s2", "accel_z_scale", "accel_z_bias_m_s2",
                 "aoa_scale", "aoa_bias_rad", "vane_x_m", "wind_n_m_s", "wind_e_m_s")
THETA0 = np.array([1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
CHANNELS = ("f_x", "f_z", "aoa", "airspeed", "v_side")
STRIDE = 5


def five_point_derivative(y: Array, dt: float, stride: int = 1) -> Array:
    """Centrally pivoted five-point derivative (Abramowitz & Stegun 25.3.6)::

        y'_k = (y_{k-2s} - 8 y_{k-s} + 8 y_{k+s} - y_{k+2s}) / (12 s dt)

    truncation error O((s dt)^4); the ``2 s`` samples at each end are NaN. Works along the
    first axis.
    """
    y = np.asarray(y, dtype=float)
    s = int(stride)
    if s < 1:
        raise ValueError(f"stride: must be >= 1, got {stride!r}")
    out = np.full_like(y, np.nan)
    if y.shape[0] > 4 * s:
        out[2 * s:-2 * s] = (y[:-4 * s] - 8 * y[s:-3 * s] + 8 * y[3 * s:-s] - y[4 * s:]) / (
            12.0 * s * dt)
    return out


def c_bn(data: PolarData) -> Array:
    """NED-to-body direction cosine matrices ``(N, 3, 3)`` from the 3-2-1 Euler angles."""
    rot = Rotation.from_euler("ZYX", np.column_stack([data.psi, data.theta, data.phi]))
    return rot.inv().as_matrix()


def corrected(data: PolarData, theta: Array) -> tuple[Array, Array, Array]:
    """Sensor-corrected ``a_x``, ``a_z`` and alpha (vane scale, bias and boom removed)::

        alpha_v = (aoa_m - b_a) / s_a,   tan(alpha) = tan(alpha_v) + q x_v / u,
        u = V cos(alpha_v)   (V: the measured airspeed)
    """
    sx, bx, sz, bz, sa, ba, xv = theta[:7]
    al_v = (data.aoa - ba) / sa
    u = data.airspeed * np.cos(al_v)
    al = np.arctan(np.tan(al_v) + data.q * xv / u)
    return (data.ax - bx) / sx, (data.az - bz) / sz, al


def coefficients(data: PolarData, theta: Array) -> tuple[Array, Array, Array]:
    """CL, CD and alpha from the corrected accelerometers (the NMBA force step)::

        X = m a_x - T,  Z = m a_z,  CX = X / (qbar S),  CZ = Z / (qbar S)
        CL = -CZ cos(alpha) + CX sin(alpha),  CD = -CX cos(alpha) - CZ sin(alpha)

    (signed: a push-over's negative lift comes out negative).
    """
    ax, az, al = corrected(data, theta)
    cx = (data.mass_kg * ax - data.thrust) / data.qs
    cz = data.mass_kg * az / data.qs
    return -cz * np.cos(al) + cx * np.sin(al), -cx * np.cos(al) - cz * np.sin(al), al


@dataclass(frozen=True)
class KinematicModel:
    """The per-sample consistency model of the module doc on the valid samples.

    ``y`` (n, 5) the measurements, ``idx`` their sample indices, ``n_params`` 9 with the
    wind estimated, 7 with a known wind series.
    """

    y: Array
    idx: NDArray[np.int_]
    cbn: Array
    vg_air: Array  # v_g minus the known wind (zeros when the wind is estimated)
    ax: Array
    az: Array
    q: Array
    n_params: int

    @property
    def names(self) -> tuple[str, ...]:
        return SENSOR_PARAMS[:self.n_params]

    @property
    def theta0(self) -> Array:
        return THETA0[:self.n_params].copy()

    def h(self, theta: Array) -> Array:
        """``h(theta)`` on all valid samples, shape (n, 5) (compiled, :func:`_h_nb`)."""
        return _h_all_nb(theta, self.cbn, self.vg_air, self.ax, self.az, self.q)

    def subset(self, rows: slice) -> KinematicModel:
        """The model on a block of its samples."""
        return KinematicModel(y=self.y[rows], idx=self.idx[rows], cbn=self.cbn[rows],
                              vg_air=self.vg_air[rows], ax=self.ax[rows], az=self.az[rows],
                              q=self.q[rows], n_params=self.n_params)

    def h_k(self, theta: Array, k: int) -> Array:
        """``h(theta)`` at valid sample ``k`` (compiled, :func:`_h_nb`)."""
        return _h_nb(theta, self.cbn[k], self.vg_air[k], self.ax[k], self.az[k], self.q[k])

    def jacobian_k(self, theta: Array, k: int) -> Array:
        """``dh/dtheta`` at valid sample ``k``, ``(5, p)`` (compiled central differences)."""
        return _jac_nb(theta, self.cbn[k], self.vg_air[k], self.ax[k], self.az[k], self.q[k])

    def jacobian(self, theta: Array) -> Array:
        """``dh/dtheta`` on all samples, ``(n, 5, p)``, by central differences."""
        return jacobian(self.h, theta)


@nb.njit(cache=True)
def _h_nb(theta, cbn, vg, ax, az, q):
    """``h(theta)`` of the module doc at one sample."""
    wn = theta[7] if theta.size > 7 else 0.0
    we = theta[8] if theta.size > 8 else 0.0
    d = np.array([vg[0] - wn, vg[1] - we, vg[2]])
    vb = cbn @ d
    out = np.empty(5)
    out[0] = (ax - theta[1]) / theta[0]
    out[1] = (az - theta[3]) / theta[2]
    out[2] = theta[4] * np.arctan2(vb[2] - q * theta[6], vb[0]) + theta[5]
    out[3] = np.sqrt(vb[0] ** 2 + vb[1] ** 2 + vb[2] ** 2)
    out[4] = vb[1]
    return out


@nb.njit(cache=True)
def _h_all_nb(theta, cbn, vg, ax, az, q):
    out = np.empty((ax.size, 5))
    for k in range(ax.size):
        out[k] = _h_nb(theta, cbn[k], vg[k], ax[k], az[k], q[k])
    return out


@nb.njit(cache=True)
def _jac_nb(theta, cbn, vg, ax, az, q):
    n = theta.size
    jac = np.empty((5, n))
    for j in range(n):
        h = 1e-6 * max(1.0, abs(theta[j]))
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        jac[:, j] = (_h_nb(tp, cbn, vg, ax, az, q) - _h_nb(tm, cbn, vg, ax, az, q)) / (2 * h)
    return jac


def kinematic_model(data: PolarData) -> KinematicModel:
    """Build :class:`KinematicModel` from ``data`` (samples where the derivative exists)."""
    cbn = c_bn(data)
    acc = five_point_derivative(data.v_ned, data.dt, STRIDE) - np.array([0.0, 0.0, G0])
    fb = np.einsum("kij,kj->ki", cbn, acc)
    ok = np.all(np.isfinite(fb), axis=1)
    idx = np.flatnonzero(ok)
    wind = data.wind_ned
    known = wind is not None
    vg = data.v_ned - (wind if wind is not None else 0.0)
    y = np.column_stack([fb[:, 0], fb[:, 2], data.aoa, data.airspeed,
                         np.zeros(len(data))])[idx]
    return KinematicModel(y=y, idx=idx, cbn=cbn[idx], vg_air=vg[idx], ax=data.ax[idx],
                          az=data.az[idx], q=data.q[idx], n_params=7 if known else 9)


def noise_var(e: Array, lag: int) -> Array:
    """Robust white-noise variance per column from lag-``lag`` differences of residuals::

        sigma^2 = (1.4826 MAD(e_k - e_{k-lag}))^2 / 2

    (the MAD scale of a normal variable; the difference of two independent samples has
    twice the variance). Slowly varying model error cancels in the difference; ``lag`` must
    exceed the noise's correlation length (4 strides for the five-point derivative).
    """
    de = e[lag:] - e[:-lag]
    mad = np.median(np.abs(de - np.median(de, axis=0)), axis=0)
    return (1.4826 * mad) ** 2 / 2.0


def channel_noise(model: KinematicModel, theta: Array) -> Array:
    """Noise variance of the five channels at ``theta`` (GPS-derived channels: lag 4 strides,
    the others lag 1), floored at tiny positive values."""
    e = model.y - model.h(theta)
    var = np.concatenate([noise_var(e[:, :2], 4 * STRIDE), noise_var(e[:, 2:], 1)])
    return np.maximum(var, 1e-12)


def gauss_newton(model: KinematicModel, theta: Array, r_var: Array,
                 iterations: int = 6) -> Array:
    """Batch weighted least squares of the consistency model (Gauss-Newton from ``theta``)."""
    w = 1.0 / np.sqrt(r_var)
    for _ in range(iterations):
        jac = (model.jacobian(theta) * w[None, :, None]).reshape(-1, theta.size)
        res = ((model.y - model.h(theta)) * w).ravel()
        step = np.linalg.lstsq(jac, res, rcond=None)[0]
        theta = theta + step
        if np.max(np.abs(step)) < 1e-10:
            break
    return theta
