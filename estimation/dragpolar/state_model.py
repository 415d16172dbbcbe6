"""State model of the model-based approaches (MBA): V, alpha, theta driven by the measured
pitch and yaw rates, bank angle and thrust, with the aerodynamic model and bias parameters.

Girija et al. (2001), after Raol, Girija & Singh (*Modelling and Parameter Estimation of
Dynamic Systems*, IEE 2004, eq. 9.65), here with the bank angle ``phi`` so that turns are
covered (zero sideslip; the wings-level case ``phi = 0, r = 0`` is the paper's)::

    V'     = (T cos(alpha) - qbar S CD) / m + g (-sin(theta) cos(alpha)
                                                 + cos(phi) cos(theta) sin(alpha))
    alpha' = q - (qbar S CL + T sin(alpha)) / (m V)
               + g (sin(theta) sin(alpha) + cos(phi) cos(theta) cos(alpha)) / V
    theta' = q cos(phi) - r sin(phi),      q = q_m - b_q,  r = r_m - b_r

with ``qbar = rho V^2 / 2``, CL and CD of :mod:`estimation.dragpolar.structure`
(``qhat = q c / (2V)``, ``M = V / a``). Observations ``[V_m, aoa_m, theta_m, a_x,m, a_z,m]``::

    aoa_m = s_a atan2(V sin(alpha) - q x_v, V cos(alpha)) + b_a       (vane on a boom)
    a_x,m = s_x (T + qbar S (-CD cos(alpha) + CL sin(alpha))) / m + b_x
    a_z,m = s_z qbar S (-CL cos(alpha) - CD sin(alpha)) / m + b_z

The bias parameters of the state equations are the gyro biases ``b_q, b_r``, and the thrust
model's relative error ``b_T`` (the true thrust is ``T_m / (1 + b_T)``). Integration:
classical Runge-Kutta at the sample interval, inputs linear between samples. With
``stabilise`` (SOEM, :func:`simulate`) the aerodynamic terms use the measured alpha
(corrected by the vane parameters) instead of the integrated one: the artificial
stabilisation (equation decoupling) that keeps an unstable airframe's integration bounded
(Jategaonkar, *Flight Vehicle System Identification*, AIAA 2006, ch. 9).

The full parameter vector has the layout :data:`PARAMS`; an estimator frees a subset.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from models.atmosphere import G0
from models.types import Array

PARAMS = ("cl0", "cl_alpha", "cl_q", "cl_de", "cl_alpha2", "cd0", "k", "cd_alpha2", "cd_mach",
          "cd_cl", "gyro_q_bias_rad_s", "gyro_r_bias_rad_s", "aoa_scale", "aoa_bias_rad",
          "vane_x_m", "accel_x_scale", "accel_x_bias_m_s2", "accel_z_scale",
          "accel_z_bias_m_s2", "v0_m_s", "alpha0_rad", "theta0_rad", "thrust_bias_frac")
INDEX = {n: i for i, n in enumerate(PARAMS)}
AERO = PARAMS[:10]
N_OUT = 5
OUTPUTS = ("airspeed", "aoa", "pitch", "accel_x", "accel_z")
# input columns
U_Q, U_R, U_PHI, U_T, U_RHO, U_A, U_DE, U_AOA = range(8)


@nb.njit(cache=True)
def _aero(p, v, al, q, de, a_sound, rho, c):
    """CL, CD and qbar S at ``(v, al)``; ``c = [m, S, c/2, M_ref]``."""
    qh = q * c[2] / v
    cl = p[0] + p[1] * al + p[2] * qh + p[3] * de + p[4] * al * al
    cd = p[5] + p[6] * cl * cl + p[7] * al * al + p[8] * (v / a_sound - c[3]) + p[9] * cl
    return cl, cd, 0.5 * rho * v * v * c[1]


@nb.njit(cache=True)
def _alpha_meas(p, u, v):
    """The measured alpha corrected by the vane parameters (stabilisation input)."""
    al_v = (u[U_AOA] - p[13]) / p[12]
    return np.arctan(np.tan(al_v) + (u[U_Q] - p[10]) * p[14] / (v * np.cos(al_v)))


@nb.njit(cache=True)
def rhs(x, u, p, c, stabilise):
    """``[V', alpha', theta']`` (module doc)."""
    v, al, th = x[0], x[1], x[2]
    q, r, phi, t = u[U_Q] - p[10], u[U_R] - p[11], u[U_PHI], u[U_T] / (1.0 + p[22])
    al_a = _alpha_meas(p, u, v) if stabilise else al
    cl, cd, qs = _aero(p, v, al_a, q, u[U_DE], u[U_A], u[U_RHO], c)
    m = c[0]
    sa, ca, st, ct, cp = np.sin(al), np.cos(al), np.sin(th), np.cos(th), np.cos(phi)
    out = np.empty(3)
    out[0] = (t * ca - qs * cd) / m + G0 * (-st * ca + cp * ct * sa)
    out[1] = q - (qs * cl + t * sa) / (m * v) + G0 * (st * sa + cp * ct * ca) / v
    out[2] = q * cp - r * np.sin(phi)
    return out


@nb.njit(cache=True)
def outputs(x, u, p, c, stabilise):
    """``[V_m, aoa_m, theta_m, a_x,m, a_z,m]`` (module doc)."""
    v, al, th = x[0], x[1], x[2]
    q = u[U_Q] - p[10]
    al_a = _alpha_meas(p, u, v) if stabilise else al
    cl, cd, qs = _aero(p, v, al_a, q, u[U_DE], u[U_A], u[U_RHO], c)
    m = c[0]
    sa, ca = np.sin(al_a), np.cos(al_a)
    y = np.empty(N_OUT)
    y[0] = v
    y[1] = p[12] * np.arctan2(v * np.sin(al) - q * p[14], v * np.cos(al)) + p[13]
    y[2] = th
    y[3] = p[15] * (u[U_T] / (1.0 + p[22]) + qs * (-cd * ca + cl * sa)) / m + p[16]
    y[4] = p[17] * qs * (-cl * ca - cd * sa) / m + p[18]
    return y


@nb.njit(cache=True)
def step(x, u0, u1, p, c, dt, stabilise):
    """One Runge-Kutta step over ``dt`` with the inputs linear from ``u0`` to ``u1``."""
    um = 0.5 * (u0 + u1)
    k1 = rhs(x, u0, p, c, stabilise)
    k2 = rhs(x + 0.5 * dt * k1, um, p, c, stabilise)
    k3 = rhs(x + 0.5 * dt * k2, um, p, c, stabilise)
    k4 = rhs(x + dt * k3, u1, p, c, stabilise)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@nb.njit(cache=True)
def simulate(p, u, c, dt, stabilise):
    """Integrate from ``p``'s initial state over the inputs ``u`` (N, 8): outputs (N, 5)."""
    n = u.shape[0]
    y = np.empty((n, N_OUT))
    x = np.array([p[19], p[20], p[21]])
    for k in range(n):
        y[k] = outputs(x, u[k], p, c, stabilise)
        if k + 1 < n:
            x = step(x, u[k], u[k + 1], p, c, dt, stabilise)
            if not (x[0] > 1.0):  # diverged: keep the outputs finite and far off
                x[0] = 1.0
    return y


@nb.njit(cache=True)
def augmented(z, u0, u1, p, free, c, dt, observe):
    """EUDF-MBA model of ``z = [V, alpha, theta, p[free]]`` (parameters constant): the
    observations at ``u0`` if ``observe``, else the state propagated from ``u0`` to ``u1``."""
    pf = p.copy()
    for i in range(free.size):
        pf[free[i]] = z[3 + i]
    if observe:
        return outputs(z[:3], u0, pf, c, False)
    out = z.copy()
    out[:3] = step(z[:3], u0, u1, pf, c, dt, False)
    return out


@nb.njit(cache=True)
def fd_jacobian(z, u0, u1, p, free, c, dt, observe):
    """Central-difference Jacobian of :func:`augmented` with respect to ``z``."""
    n = z.size
    jac = np.zeros((N_OUT if observe else n, n))
    for j in range(n):
        h = 1e-6 * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        jac[:, j] = (augmented(zp, u0, u1, p, free, c, dt, observe)
                     - augmented(zm, u0, u1, p, free, c, dt, observe)) / (2.0 * h)
    return jac


def inputs(data) -> tuple[Array, Array]:
    """The input matrix ``u`` (N, 8) and the constants ``[m, S, c/2, M_ref]`` of ``data``."""
    de = data.elevator if data.has_elevator else np.zeros(len(data))
    a_sound = data.airspeed / data.mach
    u = np.column_stack([data.q, data.r, data.phi, data.thrust, data.rho, a_sound, de,
                         data.aoa])
    half_chord = 0.5 * data.chord_m if np.isfinite(data.chord_m) else 0.0
    return u, np.array([data.mass_kg, data.wing_area_m2, half_chord, float(np.mean(data.mach))])


def measurements(data) -> Array:
    """``[V_m, aoa_m, theta_m, a_x,m, a_z,m]`` (N, 5)."""
    return np.column_stack([data.airspeed, data.aoa, data.theta, data.ax, data.az])


def nominal() -> Array:
    """A full parameter vector of the layout :data:`PARAMS` with unit scales, no biases."""
    p = np.zeros(len(PARAMS))
    for n in ("aoa_scale", "accel_x_scale", "accel_z_scale"):
        p[INDEX[n]] = 1.0
    return p
