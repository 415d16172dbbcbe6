"""The wind model: state, inputs, process and measurement equations (numpy, vectorised over
sigma points).

State (body-axis air-relative velocity and NED wind, after Condomines, Bronz, Hattenberger &
Erdelyi, "Experimental wind field estimation and aircraft identification", IMAV 2015; with
the airspeed scale factor of the Paparazzi ``wind_estimator`` module of the same group)::

    x = [u, v, w, wn, we, wd]            (m/s)   + [c] with the scale factor
                                                  + [dpsi] with the heading offset (rad)
                                                  + [bx, by, bz] with the IMU bias (m/s^2)
    pitot airspeed = c * true airspeed,  airspeed_scale = 1 / c  (> 1: the pitot reads low)
    AHRS yaw = true yaw + dpsi           (a magnetometer calibration or mounting error)

The heading offset ``dpsi`` rotates the body-to-NED matrix the log's attitude gives:
``R_true = Rz(-dpsi) R_b2n`` (``Rz`` the rotation about the down axis). An airspeed-based
wind estimate with an uncorrected offset carries an error ``V_a (Rz(-dpsi) - I) e_air``
(0.087 V_a per 5 deg, perpendicular to the air velocity) that turns with the heading; in
turns the GPS velocity separates it from the wind (the air-velocity vector's phase against
the heading), on a straight leg at constant airspeed it cannot be told from a crosswind
(:mod:`estimation.wind.observability` decides). It is a random walk, like the gain.

The bias states ``b`` are the body-axis acceleration error of the air-velocity dynamics, the
combination of the IMU errors that the measurements can see: an accelerometer bias enters
``u', v', w'`` as it is, and a gyro bias ``b_q`` or ``b_r`` as ``b_q u`` or ``-b_r u`` (the
airspeed is nearly constant, so the two are not separable: 0.02 rad/s at 13 m/s is
0.26 m/s^2), like the slowly wandering gravity leak of the AHRS attitude error. They are a
random walk. ``bx`` is seen through the pitot, ``by`` through the sideslip, ``bz`` through
the vane (without one it trades with the vertical wind).

(the pitot gain ``c`` multiplies the airspeed as in Paparazzi, which keeps the measurement
bilinear; the estimate reports ``airspeed_scale = 1 / c``, true = scale * pitot).

Inputs of a step (:data:`INPUTS`): gyro ``(p, q, r)``, accelerometer specific force
``(ax, ay, az)``, the gravity vector in body axes ``g_b = g (-sin theta, cos theta sin phi,
cos theta cos phi)``, ``R_b2n = Rz(psi) Ry(theta) Rx(phi)`` (3-2-1 Euler angles) and the
wind walk intensities ``sigma_w`` of the step (m/s/sqrt(s): the options' constants, or the
adaptive filter's values, :mod:`estimation.wind.adapt`, so that the smoother uses the
process noise the filter used).

Process (the air-relative velocity obeys ``dV_a/dt = f + g_b - omega x V_a - R^T dW/dt``;
the wind is a random walk, so its rate enters only the noise), first-order (Euler)::

    u' = u + dt (ax - bx + g_bx + r v - q w)
    v' = v + dt (ay - by + g_by + p w - r u)
    w' = w + dt (az - bz + g_bz + q u - p v)
    W' = W + eta_W,   c' = c + eta_c,   dpsi' = dpsi + eta_psi,   b' = b + eta_b

Option ``tau`` (``wind_d_tau_s``): the vertical wind as a first-order Gauss-Markov process
instead of a random walk, ``wd' = wd (1 - dt / tau) + eta_d`` (zero mean: vertical air motion
averages out over minutes; useful without an AoA vane, when the vertical wind is otherwise
weakly observable). The deterministic part moves ``u, v, w`` by ``+R^T e_d wd dt / tau``
so that the ground velocity ``R [u v w] + W`` is left unchanged, as for the noise.

Process noise: accelerometer and attitude errors ``sigma_a sqrt(dt)`` on ``u, v, w``; the
wind walk ``eta_W ~ N(0, diag(sigma_w)^2 dt)`` which, through ``-R^T dW``, moves the
air-relative velocity the opposite way (so a change of wind does not change the ground
velocity); ``eta_c ~ N(0, sigma_c^2 dt)``, ``eta_psi ~ N(0, sigma_psi^2 dt)``,
``eta_b ~ N(0, sigma_b^2 dt I)``. Its square root (the columns are the independent noises;
``R`` is the AHRS rotation: with a heading offset of a few degrees the wind walk's coupling
to the air velocity is off by that angle, a second-order error against the walk itself)::

    G = [[sigma_a sqrt(dt) I,  -R^T diag(sigma_w) sqrt(dt),  0,                 0            ],
         [0,                    diag(sigma_w) sqrt(dt),       0,                 0            ],
         [0,                    0,                            sigma_c sqrt(dt),  0            ],
         [0,                    0,                            0,       sigma_b sqrt(dt) I]]

(the rows and columns of ``c``, ``dpsi`` (``sigma_psi sqrt(dt)`` on its diagonal) and ``b``
only where the state has them: their indices are the :class:`Layout`'s ``gain``,
``heading`` and ``bias``, -1 for none; the noises are :class:`ProcessNoise`).

A step longer than ``max_step_s`` (a hole in the log's time base) adds ``gap_std_m_s`` of
noise to ``u, v, w``: the held IMU sample no longer describes the interval.

Measurements (:data:`MEASUREMENTS`), each with its own rate (NaN = no sample)::

    [vn, ve, vd] = Rz(-dpsi) R_b2n [u, v, w] + W  GPS ground velocity (dpsi = 0 without
                                                 the heading state)
    va    = c |[u, v, w]|                       pitot airspeed
    alpha = atan2(w, u)                          AoA vane (minus its offset)
    beta  = asin(v / |[u, v, w]|)                sideslip (vane, or zero-sideslip pseudo-
                                                 measurement)

Covariance reset after an update (:func:`reset_matrix`): the mode ``V -> (1 + e) V``,
``c -> c / (1 + e)``, ``W -> W - e R V`` leaves every measurement unchanged, so it is seen
only slowly, through the dynamics and the wind walk, and the filter carries a large
uncertainty along it: in the covariance, along the air velocity ``V_psi`` of the estimates it
was built at. An update that rotates the estimate to ``V_phi`` (the vane does, by its noise at
every sample) leaves that uncertainty along ``V_psi``; the vane's Jacobian, perpendicular to
``V_phi``, then has the component ``sin(psi - phi)`` along it, so the next vane innovation
moves the unobservable mode by ``K nu ~ -sin(psi - phi) nu``. Both factors are odd in the
estimate's angle error (the innovation corrects it), so their product has a positive mean:
the vane's white noise drives ``|V|`` up and ``c`` down, more the more the vane is trusted
(the inconsistency of the EKF in unobservable directions from Jacobians at different
estimates: Huang, Mourikis & Roumeliotis, "Observability-based rules for designing
consistent EKF SLAM estimators", Int. J. Robotics Research 29(5), 2010). The reset keeps the
errors in the coordinates in which the mode is a constant direction and every measurement
is invariant along it: ``(rho = log |V|, alpha, beta)``, the ground velocity
``G = R V + W`` and ``log c`` (the error-state reset of Sola, "Quaternion kinematics for the
error-state Kalman filter", arXiv:1711.02508, 2017, sec. 7.2; Markley, "Attitude error
representations for Kalman filtering", J. Guidance 26(2), 2003). With ``J(V) = dV /
d(rho, alpha, beta) = |V| Q(alpha, beta) diag(1, cos beta, 1)``, ``Q = [V / |V|,
(-sin alpha, 0, cos alpha), (-cos alpha sin beta, cos beta, -sin alpha sin beta)]``
orthonormal, the posterior square root from prior mean ``x-`` to posterior ``x+`` is::

    S+ <- tria(T S+),   T = I except  T_VV = J(V+) J(V-)^-1
                                      = (|V+| / |V-|) Q+ diag(1, cos b+ / cos b-, 1) Q-^T,
                                      T_WV = R (I - T_VV)      (keeps the error of G;
                                                 R = Rz(-dpsi+) R_b2n)
                                      T_cc = c+ / c-           (keeps the error of log c)

only in flight, where both ``|V-|`` and ``|V+|`` exceed ``min_airspeed_m_s`` (the air-data
sensors are used only there; near zero airspeed the polar coordinates are singular). The
RTS smoother takes the smoothed estimate at ``k + 1`` back to the frame of the filter's
prediction with the inverse, ``T(x+ -> x-) = T(x- -> x+)^-1`` (the same formula with the
two means swapped), before its step (:func:`estimation.filters.urts.smooth_step`): the
reset is not a conditioning, and a smoother that took the reset posterior for one amplifies
the difference without bound over a long record.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.constants import g as G0

STATES = ("u", "v", "w", "wind_n", "wind_e", "wind_d", "pitot_gain", "heading_offset",
          "bias_x", "bias_y", "bias_z")
MEASUREMENTS = ("vn", "ve", "vd", "airspeed", "alpha", "beta")
GROUPS = (0, 0, 0, 1, 2, 3)
GROUP_NAMES = ("gps", "airspeed", "aoa", "sideslip")
INPUTS = ("p", "q", "r", "ax", "ay", "az", "g_bx", "g_by", "g_bz",
          "r00", "r01", "r02", "r10", "r11", "r12", "r20", "r21", "r22",
          "walk_n", "walk_e", "walk_d")
NU = len(INPUTS)
U_GYRO, U_ACCEL, U_GRAVITY, U_ROT, U_WALK = 0, 3, 6, 9, 18
"""The first columns of the gyro, accelerometer, gravity, ``R_b2n`` (row-major) and wind
walk inputs in :data:`INPUTS`."""


class Layout(NamedTuple):
    """The state's size and the indices of its optional parts (-1: not in the state)."""

    n: int
    gain: int
    heading: int
    bias: int


def layout(estimate_scale: bool, estimate_bias: bool, estimate_heading: bool = False
           ) -> Layout:
    """The :class:`Layout` of a state: ``u, v, w, W``, then ``c``, ``dpsi``, ``b`` where on."""
    ic = 6 if estimate_scale else -1
    ih = 6 + int(estimate_scale) if estimate_heading else -1
    ib = 6 + int(estimate_scale) + int(estimate_heading) if estimate_bias else -1
    return Layout(6 + int(estimate_scale) + int(estimate_heading) + 3 * int(estimate_bias),
                  ic, ih, ib)


class ProcessNoise(NamedTuple):
    """The process noise of the model (module docstring), from the options."""

    accel_std: float
    """``sigma_a`` on ``u, v, w`` (m/s^2/sqrt(s))."""
    gain_walk: float
    """``sigma_c`` (1/sqrt(s))."""
    heading_walk: float
    """``sigma_psi`` (rad/sqrt(s))."""
    bias_walk: float
    """``sigma_b`` (m/s^2/sqrt(s))."""
    max_step_s: float
    """A step longer than this is a hole in the time base..."""
    gap_std: float
    """... and adds this noise to ``u, v, w`` (m/s)."""
    tau_d_s: float
    """The vertical wind's Gauss-Markov time constant (s; 0: a random walk)."""


class WalkAdaptation(NamedTuple):
    """The wind walk's adaptation (:mod:`estimation.wind.adapt`), off with ``window_s`` 0."""

    window_s: float
    """``T``, the correlation window (s)."""
    lo: float
    """The smallest walk (m/s/sqrt(s))."""
    hi: float
    """The largest walk."""
    rate: float
    """``kappa`` (1/s)."""
    walk_h: float
    """The starting horizontal walk."""
    walk_d: float
    """The starting vertical walk."""


class WindParams(NamedTuple):
    """The parameters of the compiled filter and smoother loops (:mod:`estimation.wind.kernel`)
    and of :func:`sqrt_q`: named tuples of scalars, which numba passes by value."""

    layout: Layout
    noise: ProcessNoise
    walk: WalkAdaptation
    gain: float
    """The fixed pitot gain ``c`` where it is not a state."""
    reset_speed: float
    """The covariance reset where both air speeds exceed it (m/s; inf: no reset)."""


def state_names(estimate_scale: bool, estimate_bias: bool, estimate_heading: bool = False
                ) -> tuple[str, ...]:
    """The names of the state's components for a layout."""
    return STATES[:6] + (STATES[6:7] if estimate_scale else ()) + (
        STATES[7:8] if estimate_heading else ()) + (STATES[8:] if estimate_bias else ())


def rotate_heading(v_n: NDArray[np.float64], v_e: NDArray[np.float64],
                   dpsi: NDArray[np.float64] | float
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The north and east components of ``Rz(-dpsi) v``: the AHRS frame's vector in the true
    frame when the AHRS heading reads ``dpsi`` too high."""
    c, s = np.cos(dpsi), np.sin(dpsi)
    return c * v_n + s * v_e, c * v_e - s * v_n


def inputs(gyro: NDArray[np.float64], accel: NDArray[np.float64],
           euler: NDArray[np.float64]) -> NDArray[np.float64]:
    """The (N, 21) input array from gyro (N, 3), accel (N, 3) and roll, pitch, yaw (N, 3);
    the wind walk columns (m/s/sqrt(s), the process noise of each step) are NaN: the caller
    fills them (:mod:`estimation.wind.inputs`, or the adaptive filter).

    ``R_b2n = Rz(yaw) Ry(pitch) Rx(roll)`` written out (Stevens, Lewis & Johnson, *Aircraft
    Control and Simulation*, 3rd ed., eq. 1.3-20), the matrix of
    ``scipy.spatial.transform.Rotation.from_euler("ZYX", [yaw, pitch, roll])`` (the tests
    check it; the formula is ten times faster on a 1-hour log); standard gravity
    ``g = 9.80665 m/s^2`` (:data:`scipy.constants.g`).
    """
    sr, cr = np.sin(euler[:, 0]), np.cos(euler[:, 0])
    sp, cp = np.sin(euler[:, 1]), np.cos(euler[:, 1])
    sy, cy = np.sin(euler[:, 2]), np.cos(euler[:, 2])
    out = np.empty((euler.shape[0], NU))
    out[:, 0:3] = gyro
    out[:, 3:6] = accel
    out[:, 6] = -G0 * sp
    out[:, 7] = G0 * cp * sr
    out[:, 8] = G0 * cp * cr
    out[:, 9] = cp * cy
    out[:, 10] = sr * sp * cy - cr * sy
    out[:, 11] = cr * sp * cy + sr * sy
    out[:, 12] = cp * sy
    out[:, 13] = sr * sp * sy + cr * cy
    out[:, 14] = cr * sp * sy - sr * cy
    out[:, 15] = -sp
    out[:, 16] = sr * cp
    out[:, 17] = cr * cp
    out[:, 18:21] = np.nan
    return out


def fx(xs: NDArray[np.float64], u: NDArray[np.float64], dt: float,
       tau: float = 0.0, ib: int = -1) -> NDArray[np.float64]:
    """Process function on sigma points ``xs`` (m, n); ``tau`` > 0 makes the vertical wind
    Gauss-Markov, ``ib`` >= 0 is the index of the bias states (module docstring)."""
    p, q, r, ax, ay, az, gx, gy, gz = u[:9]
    a, b, c = xs[:, 0], xs[:, 1], xs[:, 2]
    fb = [ax + gx, ay + gy, az + gz]
    if ib >= 0:
        fb = [fb[i] - xs[:, ib + i] for i in range(3)]
    out = xs.copy()
    out[:, 0] = a + dt * (fb[0] + r * b - q * c)
    out[:, 1] = b + dt * (fb[1] + p * c - r * a)
    out[:, 2] = c + dt * (fb[2] + q * a - p * b)
    if tau > 0.0:
        dwd = xs[:, 5] * (dt / tau)
        out[:, 5] = xs[:, 5] - dwd
        out[:, 0:3] += dwd[:, None] * u[15:18][None, :]
    return out


def hx(xs: NDArray[np.float64], u: NDArray[np.float64], gain: float = 1.0,
       ic: int = -1, ih: int = -1) -> NDArray[np.float64]:
    """All six measurements at sigma points ``xs`` (m, n); the pitot gain ``c`` is the state
    ``ic`` or, with ``ic`` = -1, the fixed ``gain``; ``ih`` >= 0 is the heading offset's
    index."""
    rot = u[9:18].reshape(3, 3)
    vb = xs[:, 0:3]
    speed = np.sqrt(np.sum(vb * vb, axis=1))
    c = xs[:, ic] if ic >= 0 else gain
    out = np.empty((xs.shape[0], 6))
    air = vb @ rot.T
    if ih >= 0:
        air[:, 0], air[:, 1] = rotate_heading(air[:, 0], air[:, 1], xs[:, ih])
    out[:, 0:3] = air + xs[:, 3:6]
    out[:, 3] = speed * c
    out[:, 4] = np.arctan2(vb[:, 2], vb[:, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        out[:, 5] = np.arcsin(np.clip(vb[:, 1] / speed, -1.0, 1.0))
    return out


def sqrt_q(u: NDArray[np.float64], dt: float, p: WindParams) -> NDArray[np.float64]:
    """The process-noise square root ``G`` (n, n) of a step (module docstring)."""
    n, ic, ih, ib = p.layout
    noise = p.noise
    rt = math.sqrt(dt)
    rot = u[9:18].reshape(3, 3)
    g = np.zeros((n, n))
    va = noise.accel_std * rt
    if dt > noise.max_step_s:
        va = math.sqrt(va * va + noise.gap_std * noise.gap_std)
    sw = u[18:21] * rt
    g[0:3, 0:3] = va * np.eye(3)
    g[0:3, 3:6] = -rot.T * sw[None, :]
    g[3:6, 3:6] = np.diag(sw)
    if ic >= 0:
        g[ic, ic] = noise.gain_walk * rt
    if ih >= 0:
        g[ih, ih] = noise.heading_walk * rt
    if ib >= 0:
        for i in range(3):
            g[ib + i, ib + i] = noise.bias_walk * rt
    return g


def _polar_frame(v: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, float] | None:
    """``(Q, cos beta, |V|)`` of the air velocity ``v`` (module docstring), None at |V| = 0 or
    beta = +-90 deg."""
    speed = math.sqrt(float(v @ v))
    hor = math.hypot(float(v[0]), float(v[2]))
    if not (speed > 0.0 and hor > 0.0):
        return None
    ca, sa, cb, sb = v[0] / hor, v[2] / hor, hor / speed, v[1] / speed
    q = np.array([[ca * cb, -sa, -ca * sb], [sb, 0.0, cb], [sa * cb, ca, -sa * sb]])
    return q, cb, speed


def reset_matrix(x_prior: NDArray[np.float64], x_post: NDArray[np.float64],
                 u: NDArray[np.float64], ic: int = -1, min_speed: float = 0.0,
                 ih: int = -1) -> NDArray[np.float64] | None:
    """The reset ``T`` (n, n) of an update from ``x_prior`` to ``x_post`` with input row ``u``
    (module docstring); None (no reset) when either air speed is not above ``min_speed``.
    ``ih`` >= 0: the heading offset's index (``R`` is then ``Rz(-dpsi+) R_b2n``)."""
    a, b = _polar_frame(x_prior[0:3]), _polar_frame(x_post[0:3])
    if a is None or b is None or not (a[2] > min_speed and b[2] > min_speed):
        return None
    n = x_prior.size
    tvv = (b[2] / a[2]) * (b[0] * np.array([1.0, b[1] / a[1], 1.0])) @ a[0].T
    t = np.eye(n)
    t[0:3, 0:3] = tvv
    rot = u[9:18].reshape(3, 3).copy()
    if ih >= 0:
        rot[0], rot[1] = rotate_heading(rot[0], rot[1], float(x_post[ih]))
    t[3:6, 0:3] = rot @ (np.eye(3) - tvv)
    if ic >= 0:
        t[ic, ic] = x_post[ic] / x_prior[ic]
    return t

