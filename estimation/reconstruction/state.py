"""Reconstruction state and its IMU-driven propagation with a hydrostatic atmosphere.

Base state ``x = (r_n, r_e, r_d, v_n, v_e, v_d, q_w, q_x, q_y, q_z, p, rho)`` (flat earth,
NED, altitude ``h = -r_d``; free-stream static pressure ``p`` and density ``rho``), optionally
extended (:class:`StateLayout`, all off by default) after these 12 by

- NED wind ``w = (w_n, w_e, w_d)`` (m/s): the air-relative velocity is ``v - w``;
- accelerometer and gyro biases ``b_a`` (m/s^2), ``b_g`` (rad/s), body axes;
- a pitot scale factor ``k`` (the pitot reads ``k |C(q)^T (v - w)|``);
- the aerodynamic database's systematic error at the pressure ports: a common scale ``s``
  of the tabulated Cp and one offset ``c_i`` per port (``Cp_i = s Cp_table,i + c_i``,
  :func:`estimation.reconstruction.measurements.port_model`).

Input ``u = (f_b, omega_b)``, the IMU's mean specific force and body rate over the interval
(its delta-velocity and delta-angle divided by the interval), corrected by the bias states
(``f = f_b - b_a``, ``omega = omega_b - b_g``; zero without them). One step of length ``dt``
(negative for the backward pass, where it is the exact inverse of the forward step)::

    q1 = q (x) exp(omega dt / 2),    qm = q (x) exp(omega dt / 4)
    v1 = v + (C(qm) f + g) dt,       r1 = r + (v + v1) dt / 2
    p1 = p exp(-g rho (h1 - h) / p),  rho1 = rho p1 / p
    w1 = w,  b_a1 = b_a,  b_g1 = b_g,  k1 = k,  s1 = s,  c1 = c   (constants)

Because the added states are constant in the deterministic step, the backward step with the
same ``u`` still inverts the forward one exactly. The atmosphere is hydrostatic,
``dp/dh = -rho g``, and isothermal over the step (``rho = p/(R T)`` with ``R T = p/rho``
constant), which integrates exactly to the exponential above (the approach of the EDL
reconstruction literature, e.g. Karlgaard et al., "Mars Science Laboratory entry atmospheric
data system trajectory and atmosphere reconstruction", *J. Spacecr. Rockets* 51(4), 2014).

Process noise: the IMU white noise mapped through the input Jacobian,
``Q = G diag(sa^2 I3, sg^2 I3) G^T`` with ``G = df/du``, plus random walks on ``p`` and
``rho`` that absorb the departure of the real atmosphere from the isothermal model, and
random walks ``sigma^2 dt I`` on wind, biases and pitot scale (a sigma of zero: a constant
estimated from its prior; the Cp scale and offsets are always constants, ``Q = 0``; the
usual INS/GPS bias and air-data wind models, e.g. Groves,
*Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems*, 2nd ed.,
Artech House, 2013, ch. 14 and 16). The process Jacobian: ``df/d(b_a, b_g) = -G``
exactly (the biases enter only through ``u - b``), the base block by central differences,
identity on the wind, scale and Cp states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimation.filters.ekf import ProcessModel, numerical_jacobian
from estimation.reconstruction.frames import dcm, quat_exp, quat_mul
from models.atmosphere import G0
from models.types import Array

STATE_NAMES = ("north_m", "east_m", "down_m", "vn", "ve", "vd", "qw", "qx", "qy", "qz",
               "pressure_pa", "density_kg_m3")
POS, VEL, QUAT, P, RHO = slice(0, 3), slice(3, 6), slice(6, 10), 10, 11
N_STATES = 12
"""Size of the base state (the 12 above, the first entries of every layout)."""
_U_STEP = np.array([1e-3] * 3 + [1e-6] * 3)
"""Central-difference steps of the input Jacobian (m/s^2, rad/s)."""


@dataclass(frozen=True)
class StateLayout:
    """Which optional states follow the 12 base states, and where (module docstring).

    Order after the base: wind (3), accelerometer bias (3), gyro bias (3), pitot scale (1),
    Cp scale (1), Cp offsets (``cp_offsets``, one per port), each present only if its
    option is on (``cp_offsets = 0``: none). ``StateLayout()`` is the base 12-state layout.
    The base slices (:data:`POS`, :data:`VEL`, :data:`QUAT`, :data:`P`, :data:`RHO`) are the
    same in every layout, so :func:`normalize` and the base measurement models need no
    layout; the pitot, sideslip and port models take it for ``v - w`` and ``k``.

    Observability (GPS + baro + pitot, measured on the simulated small UAV,
    tests/test_reconstruction_uav.py): with heading changes (a circle) the horizontal wind,
    the pitot scale and all six IMU biases are observable and consistent. In straight flight
    the pitot scale and the along-track wind are not separable (``z = k |v - w|``): with the
    scale state on, the EKF -- linearised at a moving estimate -- then reports false
    confidence (35 s straight cruise + climb, seed 3: scale 0.13 off with sigma 0.013, north
    wind 1.7 m/s rms off with sigma 0.22; the iterated update does not cure it). Use the
    scale state only on logs with turns, or fix ``k`` from a calibration; likewise the
    horizontal accelerometer biases trade against tilt without turns.
    """

    wind: bool = False
    imu_bias: bool = False
    pitot_scale: bool = False
    cp_scale: bool = False
    cp_offsets: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.cp_offsets, bool) or not isinstance(self.cp_offsets, int) \
                or self.cp_offsets < 0:
            raise ValueError("StateLayout.cp_offsets must be an int >= 0 (the number of "
                             f"ports), got {self.cp_offsets!r}")

    def _blocks(self) -> list[tuple[str, tuple[str, ...]]]:
        out: list[tuple[str, tuple[str, ...]]] = []
        if self.wind:
            out.append(("wind", ("wind_n", "wind_e", "wind_d")))
        if self.imu_bias:
            out.append(("accel_bias", ("accel_bias_x", "accel_bias_y", "accel_bias_z")))
            out.append(("gyro_bias", ("gyro_bias_x", "gyro_bias_y", "gyro_bias_z")))
        if self.pitot_scale:
            out.append(("pitot_scale", ("pitot_scale",)))
        if self.cp_scale:
            out.append(("cp_scale", ("cp_scale",)))
        if self.cp_offsets:
            out.append(("cp_offset", tuple(f"cp_offset_{i + 1}"
                                           for i in range(self.cp_offsets))))
        return out

    def _slice(self, block: str) -> slice | None:
        i = N_STATES
        for name, cols in self._blocks():
            if name == block:
                return slice(i, i + len(cols))
            i += len(cols)
        return None

    @property
    def names(self) -> tuple[str, ...]:
        """State names in order (the base :data:`STATE_NAMES`, then the optional ones)."""
        return STATE_NAMES + tuple(c for _, cols in self._blocks() for c in cols)

    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.names)

    @property
    def wind_slice(self) -> slice | None:
        """NED wind (m/s), or ``None``."""
        return self._slice("wind")

    @property
    def accel_bias_slice(self) -> slice | None:
        """Accelerometer bias (m/s^2, body), or ``None``."""
        return self._slice("accel_bias")

    @property
    def gyro_bias_slice(self) -> slice | None:
        """Gyro bias (rad/s, body), or ``None``."""
        return self._slice("gyro_bias")

    @property
    def pitot_scale_index(self) -> int | None:
        """Index of the pitot scale factor, or ``None``."""
        s = self._slice("pitot_scale")
        return None if s is None else s.start

    @property
    def cp_scale_index(self) -> int | None:
        """Index of the Cp scale ``s``, or ``None``."""
        s = self._slice("cp_scale")
        return None if s is None else s.start

    @property
    def cp_offset_slice(self) -> slice | None:
        """The per-port Cp offsets ``c_i``, or ``None``."""
        return self._slice("cp_offset")

    @property
    def cp_indices(self) -> list[int]:
        """Indices of all the Cp database states (scale, then offsets; empty: none)."""
        out = [] if self.cp_scale_index is None else [self.cp_scale_index]
        if (co := self.cp_offset_slice) is not None:
            out.extend(range(co.start, co.stop))
        return out

    def air_velocity(self, x: Array) -> Array:
        """NED air-relative velocity ``v - w`` (``v`` without wind states)."""
        w = self.wind_slice
        return x[VEL] - x[w] if w is not None else x[VEL].copy()

    def corrected_input(self, x: Array, u: Array) -> Array:
        """``u - (b_a, b_g)`` (``u`` without bias states)."""
        if not self.imu_bias:
            return np.asarray(u, dtype=float)
        return np.asarray(u, dtype=float) - np.concatenate([x[self.accel_bias_slice],
                                                            x[self.gyro_bias_slice]])


BASE_LAYOUT = StateLayout()


def _base_step(x: Array, u: Array, dt: float) -> Array:
    """The 12 base states after ``dt`` with the corrected input ``u`` (module docstring)."""
    f_b, omega = u[:3], u[3:6]
    q = x[QUAT]
    q1 = quat_mul(q, quat_exp(omega * dt))
    qm = quat_mul(q, quat_exp(omega * (0.5 * dt)))
    a_n = dcm(qm) @ f_b + np.array([0.0, 0.0, G0])
    v1 = x[VEL] + a_n * dt
    r1 = x[POS] + 0.5 * (x[VEL] + v1) * dt
    dh = -(r1[2] - x[2])
    p, rho = x[P], x[RHO]
    p1 = p * np.exp(-G0 * rho * dh / p)
    return np.concatenate([r1, v1, q1, [p1, rho * p1 / p]])


def _base_step_rows(xs: Array, us: Array, dt: float) -> Array:
    """:func:`_base_step` of every row of ``xs`` (m, >=12) with ``us`` (m, 6), vectorised
    (the same formulas; used for the Jacobians of the extended layouts)."""
    f_b, omega = us[:, :3], us[:, 3:6]
    q = xs[:, QUAT]
    q1 = quat_mul(q, quat_exp(omega * dt))
    qm = quat_mul(q, quat_exp(omega * (0.5 * dt)))
    a_n = np.einsum("mij,mj->mi", dcm(qm), f_b)
    a_n[:, 2] += G0
    v1 = xs[:, VEL] + a_n * dt
    r1 = xs[:, POS] + 0.5 * (xs[:, VEL] + v1) * dt
    dh = -(r1[:, 2] - xs[:, 2])
    p, rho = xs[:, P], xs[:, RHO]
    p1 = p * np.exp(-G0 * rho * dh / p)
    return np.column_stack([r1, v1, q1, p1, rho * p1 / p])


def _base_jacobians(x: Array, uc: Array, dt: float) -> tuple[Array, Array]:
    """``(d base / d x_base, d base / du)`` (12x12, 12x6) by central differences in one
    vectorised call: steps ``eps^(1/3) max(1, |x_j|)`` as
    :func:`estimation.filters.ekf.numerical_jacobian`, and :data:`_U_STEP` for ``u``."""
    xb = x[:N_STATES]
    hx = np.cbrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(xb))
    dx, du = np.diag(hx), np.diag(_U_STEP)
    xs = np.vstack([xb + dx, xb - dx, np.tile(xb, (12, 1))])
    us = np.vstack([np.tile(uc, (2 * N_STATES, 1)), uc + du, uc - du])
    f = _base_step_rows(xs, us, dt)
    n = N_STATES
    jx = ((f[:n] - f[n:2 * n]) / (2.0 * hx[:, None])).T
    ju = ((f[2 * n:2 * n + 6] - f[2 * n + 6:]) / (2.0 * _U_STEP[:, None])).T
    return jx, ju


def step(x: Array, u: Array, t0: float, t1: float,
         layout: StateLayout = BASE_LAYOUT) -> Array:
    """Propagate the state from ``t0`` to ``t1`` (module docstring)."""
    x = np.asarray(x, dtype=float)
    base = _base_step(x, layout.corrected_input(x, u), t1 - t0)
    return base if x.size == N_STATES else np.concatenate([base, x[N_STATES:]])


def normalize(x: Array) -> Array:
    """Renormalise the quaternion part."""
    y = x.copy()
    y[QUAT] = y[QUAT] / np.linalg.norm(y[QUAT])
    return y


@dataclass(frozen=True)
class ImuNoise:
    """IMU white noise per sample (1-sigma) and the random-walk densities of the states.

    The ``*_per_sqrt_s`` densities of wind, biases and pitot scale are used only where the
    layout has those states (zero: a constant with its prior).
    """

    accel_m_s2: float
    gyro_rad_s: float
    pressure_pa_per_sqrt_s: float = 30.0
    density_per_sqrt_s: float = 3e-3
    velocity_m_s_per_sqrt_s: float = 0.01
    quat_norm_per_sqrt_s: float = 1e-6
    wind_m_s_per_sqrt_s: float = 0.2
    accel_bias_m_s2_per_sqrt_s: float = 0.0
    gyro_bias_rad_s_per_sqrt_s: float = 0.0
    pitot_scale_per_sqrt_s: float = 0.0
    density_per_sqrt_m: float = 0.0
    """Density random walk per sqrt(metre) of altitude change, ``Q_rho += s^2 |v_d dt|``:
    the isothermal step's error grows with the climb, not with time (a lapse ``L`` changes
    ``rho`` by ``rho L dh / T`` beyond the isothermal model: 0.0027 kg/m^3 over the
    ballistic shot's 100 m climb, nearly all in its first 0.6 s)."""

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"ImuNoise.{name} must be finite and >= 0, got {value!r}")


def process_model(noise: ImuNoise, layout: StateLayout = BASE_LAYOUT) -> ProcessModel:
    """:class:`ProcessModel` of :func:`step` (Jacobians and noise: module docstring)."""
    sigma_u = np.diag([noise.accel_m_s2**2] * 3 + [noise.gyro_rad_s**2] * 3)
    n = layout.n

    cache: dict[str, tuple[bytes, Array, Array]] = {}

    def jacobians(x: Array, u: Array, dt: float) -> tuple[Array, Array]:
        """``(d base/d x_base, G)`` of the extended layouts, the last call's kept (the EKF
        asks for ``F`` and ``Q`` of the same forward step)."""
        key = x.tobytes() + np.asarray(u, dtype=float).tobytes() + np.float64(dt).tobytes()
        if "last" not in cache or cache["last"][0] != key:
            cache["last"] = (key, *_base_jacobians(x, layout.corrected_input(x, u), dt))
        return cache["last"][1], cache["last"][2]

    def input_jacobian(x: Array, u: Array, dt: float) -> Array:
        """``G = d base / du`` (12 x 6) at the corrected input."""
        if n == N_STATES:  # base layout: the original computation, numbers unchanged
            return numerical_jacobian(lambda uu: _base_step(x, uu, dt), u, step=_U_STEP)
        return jacobians(x, u, dt)[1]

    def f(x: Array, u: Array, t0: float, t1: float) -> Array:
        return step(x, u, t0, t1, layout)

    def f_jac(x: Array, u: Array, t0: float, t1: float) -> Array:
        jx, g = jacobians(x, u, t1 - t0)
        jac = np.eye(n)
        jac[:N_STATES, :N_STATES] = jx
        if layout.imu_bias:
            jac[:N_STATES, layout.accel_bias_slice] = -g[:, :3]
            jac[:N_STATES, layout.gyro_bias_slice] = -g[:, 3:]
        return jac

    def q_fn(x: Array, u: Array, t0: float, t1: float) -> Array:
        dt = t1 - t0
        g = input_jacobian(x, u, dt)
        q = np.zeros((n, n))
        q[:N_STATES, :N_STATES] = g @ sigma_u @ g.T
        q[VEL, VEL] += np.eye(3) * noise.velocity_m_s_per_sqrt_s**2 * dt
        q[QUAT, QUAT] += np.eye(4) * noise.quat_norm_per_sqrt_s**2 * dt
        q[P, P] += noise.pressure_pa_per_sqrt_s**2 * dt
        q[RHO, RHO] += noise.density_per_sqrt_s**2 * dt
        if noise.density_per_sqrt_m:
            q[RHO, RHO] += noise.density_per_sqrt_m**2 * abs(x[5] * dt)
        for sl, dens in ((layout.wind_slice, noise.wind_m_s_per_sqrt_s),
                         (layout.accel_bias_slice, noise.accel_bias_m_s2_per_sqrt_s),
                         (layout.gyro_bias_slice, noise.gyro_bias_rad_s_per_sqrt_s)):
            if sl is not None:
                q[sl, sl] += np.eye(3) * dens**2 * dt
        if (k := layout.pitot_scale_index) is not None:
            q[k, k] += noise.pitot_scale_per_sqrt_s**2 * dt
        return q

    if n == N_STATES:  # base layout: exactly the previous model (numerical F over 12 states)
        return ProcessModel(f=f, Q=q_fn, normalize=normalize)
    return ProcessModel(f=f, Q=q_fn, F=f_jac, normalize=normalize)
