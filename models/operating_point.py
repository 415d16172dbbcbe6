"""Operating point of a fitted drive: rpm, thrust and current from throttle, supply and airspeed.

The fitted propulsion model (:mod:`models.propulsion`: CT, CP against J and rpm) and the
fitted motor constants (:mod:`models.motor_fit`: Kv, R, I0, Kt and the ESC assumption) give
the steady operating point the way QPROP does (Drela, "QPROP Formulation", MIT, 2006; the
motor of Drela, "First-Order DC Electric Motor Model", MIT, 2007): the speed at which the
motor's torque equals the propeller's,

.. math::

    d = (p - p_{min}) / (p_{max} - p_{min}),\\qquad
    I_m = \\frac{d\\,(V_s - R_s I_q) - \\omega / K_v - e_V}{R + d^2 R_s / \\eta},\\qquad
    I_{bus} = d\\,I_m / \\eta + I_q,\\qquad V_{bus} = V_s - R_s I_{bus},

    Q_m = K_t\\,(I_m - I_0 - e_I),\\qquad
    Q_p = C_P(J, \\mathrm{rpm})\\,\\rho\\,n^2 D^5 / (2\\pi),\\qquad
    n = \\omega / (2\\pi),\\; J = V / (n D),

    f(\\omega) = Q_m - Q_p = 0,\\qquad T = C_T(J, \\mathrm{rpm})\\,\\rho\\,n^2 D^4.

``V_s`` is the source voltage and ``R_s`` its resistance (``R_s = 0``: ``V_s`` is the bus
voltage, as a flight log's battery voltage is); the supply/ESC/motor network is the one of
:func:`models.drivetrain.electrical_state` (motoring branch; the ESC is taken as
non-regenerative, so ``I_m >= 0``). ``f`` falls with omega (the motor's torque falls and the
propeller's rises), so the root is unique; it is found by the shared equilibrium solver
(:func:`models.equilibrium.solve_balance`, the highest stable root, ``SAMPLES`` speeds
sampled: they only choose among roots should a fit make ``f`` rise somewhere) between the
speeds the model covers (J and rpm inside the fitted ranges, omega below the free-run speed)
where ``f`` is positive at the lowest and not at the highest of them. Points whose root lies
outside are NaN and ``in_range`` False: flagged, never extrapolated.

Uncertainty: the delta method through the implicit function theorem,
``d omega / d theta = -f_theta / f_omega`` and ``dy/dtheta = y_theta + y_omega d omega/d theta``
for each output y, over the parameters theta: the CT and CP curve parameters (their fitted
covariances), Kv, R, I0, Kt (their standard errors, taken independent), and one lack-of-fit
offset per fitted relation with the fit's RMS residual as its sigma (CT, CP, the voltage
equation ``e_V`` and the torque equation ``e_I``), as :mod:`models.propulsion_flight` does for
eta_total. The derivatives are central differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.curvefit import CurveFit
from models.equilibrium import solve_balance
from models.propulsion import PropulsionModel
from models.types import Array

TWO_PI = 2.0 * math.pi
#: Relative step of the central differences (of a parameter's size or its sigma).
DIFF_STEP = 1e-6
#: Speeds sampled in the covered range by the equilibrium solver (the root is unique there).
SAMPLES = 64


@dataclass(frozen=True)
class OperatingPoint:
    """Steady operating point per input sample (arrays of the broadcast input shape).

    Attributes
    ----------
    duty : ndarray
        ESC duty from the throttle pulse (the motor fit's ESC end points).
    rpm, rpm_std : ndarray
        Shaft speed and its 1-sigma model uncertainty.
    j : ndarray
        Advance ratio V / (n D).
    thrust_n, thrust_std_n : ndarray
        Thrust and its 1-sigma.
    torque_nm : ndarray
        Shaft torque (motor = propeller).
    bus_voltage_v, bus_current_a, bus_current_std_a : ndarray
        ESC supply-side voltage and current (with its 1-sigma).
    electrical_power_w, shaft_power_w : ndarray
        ``V_bus I_bus`` and ``Q omega``.
    eta_total : ndarray
        ``T V / (V_bus I_bus)`` (0 at V = 0).
    in_range : ndarray of bool
        False where the operating point lies outside what the bench data covered (the
        other arrays are NaN there).
    """

    duty: Array
    rpm: Array
    rpm_std: Array
    j: Array
    thrust_n: Array
    thrust_std_n: Array
    torque_nm: Array
    bus_voltage_v: Array
    bus_current_a: Array
    bus_current_std_a: Array
    electrical_power_w: Array
    shaft_power_w: Array
    eta_total: Array
    in_range: NDArray[np.bool_]


class _Drive:
    """The equations of the module docstring with every uncertain parameter in one vector.

    ``p`` = CT coefficients, CP coefficients, then (e_CT, e_CP, 1/Kv [V s/rad], R, I0,
    1/Kt [A/(N m)], e_V, e_I): the motor constants as their regressions estimate them, so
    that the fitted covariances of (1/Kv, R) and (I0, 1/Kt) apply; ``cov`` is its
    covariance (the lack-of-fit offsets' variances are 0 with ``lack_of_fit`` False).
    """

    def __init__(self, model: PropulsionModel, lack_of_fit: bool = True) -> None:
        m, ct, cp = model.motor_fit, model.ct_fit, model.cp_fit
        assert m is not None and cp is not None
        self.ct, self.cp, self.esc = ct, cp, m.esc
        self.d_m = model.prop_diameter_m
        self.n_ct, self.n_cp = len(ct.coefficients), len(cp.coefficients)
        k = self.n_ct + self.n_cp
        self.k = k
        inv_kv, inv_kt = 1.0 / m.kv_rad_s_per_v, 1.0 / m.kt_nm_per_a
        self.p0 = np.r_[ct.coefficients, cp.coefficients, 0.0, 0.0, inv_kv, m.r_ohm, m.i0_a,
                        inv_kt, 0.0, 0.0]
        self.cov = np.zeros((k + 8, k + 8))
        self.cov[:self.n_ct, :self.n_ct] = np.asarray(ct.covariance)
        self.cov[self.n_ct:k, self.n_ct:k] = np.asarray(cp.covariance)
        if lack_of_fit:
            self.cov[k, k], self.cov[k + 1, k + 1] = ct.rmse**2, cp.rmse**2
            self.cov[k + 6, k + 6], self.cov[k + 7, k + 7] = (m.voltage_rmse_v**2,
                                                              m.current_rmse_a**2)
        if m.cov_inv_kv_r is not None and m.cov_i0_inv_kt is not None:
            self.cov[k + 2:k + 4, k + 2:k + 4] = np.asarray(m.cov_inv_kv_r)
            self.cov[k + 4:k + 6, k + 4:k + 6] = np.asarray(m.cov_i0_inv_kt)
        else:  # an older model file: standard errors only, taken independent
            se_inv_kv = m.kv_stderr_rpm_per_v / m.kv_rpm_per_v * inv_kv
            se_inv_kt = m.kt_stderr_nm_per_a / m.kt_nm_per_a * inv_kt
            self.cov[k + 2:k + 6, k + 2:k + 6] = np.diag(
                np.square([se_inv_kv, m.r_stderr_ohm, m.i0_stderr_a, se_inv_kt]))

    def _coeff(self, fit: CurveFit, theta: Array, j: Array, rpm: Array) -> Array:
        x = fit._design(j, None if fit.rpm_ref is None else rpm, True)
        return x @ theta

    def network(self, w: Array, p: Array, duty: Array, v_s: Array, r_s: Array
                ) -> tuple[Array, Array, Array]:
        """Motor current, bus current and bus voltage at shaft speed ``w`` (rad/s)."""
        k = self.k
        inv_kv, r, e_v = p[k + 2], p[k + 3], p[k + 6]
        eta, i_q = self.esc.efficiency, self.esc.quiescent_current_a
        i_m = (duty * (v_s - r_s * i_q) - w * inv_kv - e_v) / (r + duty**2 * r_s / eta)
        i_m = np.maximum(i_m, 0.0)  # non-regenerative ESC: the freewheel diodes block
        i_bus = duty * i_m / eta + i_q
        return i_m, i_bus, v_s - r_s * i_bus

    def outputs(self, w: Array, p: Array, duty: Array, v: Array, rho: Array, v_s: Array,
                r_s: Array) -> tuple[Array, Array, Array, Array]:
        """Torque balance f, thrust, motor torque and bus current at ``w``."""
        k = self.k
        n = w / TWO_PI
        rpm = 60.0 * n
        j = v / (n * self.d_m)
        c_t = self._coeff(self.ct, p[:self.n_ct], j, rpm) + p[k]
        c_p = self._coeff(self.cp, p[self.n_ct:k], j, rpm) + p[k + 1]
        i_m, i_bus, _ = self.network(w, p, duty, v_s, r_s)
        q_m = (i_m - p[k + 4] - p[k + 7]) / p[k + 5]
        q_p = c_p * rho * n**2 * self.d_m**5 / TWO_PI
        return q_m - q_p, c_t * rho * n**2 * self.d_m**4, q_m, i_bus


def _speed_bounds(model: PropulsionModel, drive: _Drive, duty: Array, v: Array,
                  v_s: Array) -> tuple[Array, Array]:
    """The shaft speeds (rad/s) the bench data cover: J and rpm in the fitted ranges, and
    below the free-run speed ``Kv d V_s``."""
    d = model.prop_diameter_m
    j_lo, j_hi = model.j_range
    rpm_lo, rpm_hi = 1.0, math.inf
    for f in (model.ct_fit, model.cp_fit):
        if f is not None and f.rpm_range is not None:
            rpm_lo, rpm_hi = max(rpm_lo, f.rpm_range[0]), min(rpm_hi, f.rpm_range[1])
    n_lo = np.maximum(rpm_lo / 60.0, np.where(j_hi > 0, v / (max(j_hi, 1e-12) * d), 0.0))
    with np.errstate(divide="ignore"):
        n_hi = np.where(j_lo > 0, v / (max(j_lo, 1e-12) * d), np.inf)
    free = duty * v_s / drive.p0[drive.k + 2] / TWO_PI
    n_hi = np.minimum(np.minimum(n_hi, rpm_hi / 60.0), free)
    return TWO_PI * n_lo, TWO_PI * n_hi


def operating_point(
    model: PropulsionModel, pulse_us: ArrayLike, airspeed_m_s: ArrayLike, rho_kg_m3: ArrayLike,
    source_voltage_v: ArrayLike, source_resistance_ohm: ArrayLike = 0.0, *,
    lack_of_fit: bool = True,
) -> OperatingPoint:
    """Steady rpm, thrust and current of the fitted drive (equations: module docstring).

    Parameters
    ----------
    model : PropulsionModel
        A model with CP and motor constants (``benchctl fit`` on data with torque, voltage,
        current and throttle pulse).
    pulse_us : array_like
        ESC throttle pulse (us); the duty follows from the motor fit's ESC end points.
    airspeed_m_s, rho_kg_m3 : array_like
        Axial airspeed at the propeller and air density.
    source_voltage_v : array_like
        Battery / supply voltage: the open-circuit voltage with ``source_resistance_ohm``,
        the bus voltage itself when that is 0 (a logged battery voltage).
    source_resistance_ohm : array_like
        Internal plus wiring resistance of the source (ohm, >= 0).
    lack_of_fit : bool
        Add each fitted relation's RMS residual as a lack-of-fit offset to the uncertainty
        (module docstring). True suits real drives; with exactly-modelled data (the
        simulator) it makes the bounds conservative.

    Returns
    -------
    OperatingPoint
        Arrays of the inputs' broadcast shape.

    Raises
    ------
    ValueError
        The model lacks CP or the motor constants, or an input is not finite / out of range.
    """
    arrays = _checked_inputs(model, pulse_us, airspeed_m_s, rho_kg_m3, source_voltage_v,
                             source_resistance_ohm)
    pulse, v, rho, v_s, r_s = (np.atleast_1d(a).ravel() for a in arrays)
    drive = _Drive(model, lack_of_fit)
    duty = drive.esc.duty(pulse)
    args = (duty, v, rho, v_s, r_s)
    p0 = drive.p0
    w_lo, w_hi = _speed_bounds(model, drive, duty, v, v_s)
    ok = (duty > 0) & (w_hi > w_lo)
    a, b = np.where(ok, w_lo, 1.0), np.where(ok, w_hi, 2.0)
    ok &= (drive.outputs(a, p0, *args)[0] > 0) & (drive.outputs(b, p0, *args)[0] <= 0)
    root = solve_balance(lambda x: drive.outputs(x, p0, *args)[0], a, b, samples=SAMPLES)
    ok &= root.found
    w = np.where(ok, root.omega_rad_s, 0.5 * (a + b))
    _, thrust, torque, i_bus = drive.outputs(w, p0, *args)
    rpm_std, t_std, i_std = _uncertainty(drive, w, args)
    v_bus = drive.network(w, p0, duty, v_s, r_s)[2]
    p_el = v_bus * i_bus
    shape = arrays[0].shape

    def res(x: Array) -> Array:
        return np.where(ok, x, math.nan).reshape(shape)

    return OperatingPoint(
        duty=duty.reshape(shape), rpm=res(60.0 * w / TWO_PI), rpm_std=res(rpm_std),
        j=res(v / (w / TWO_PI * model.prop_diameter_m)), thrust_n=res(thrust),
        thrust_std_n=res(t_std), torque_nm=res(torque), bus_voltage_v=res(v_bus),
        bus_current_a=res(i_bus), bus_current_std_a=res(i_std), electrical_power_w=res(p_el),
        shaft_power_w=res(torque * w), eta_total=res(thrust * v / p_el),
        in_range=ok.reshape(shape),
    )


def _checked_inputs(model: PropulsionModel, *inputs: ArrayLike) -> list[np.ndarray]:
    """The inputs broadcast to one shape, or ValueError naming the bad one (and the model
    parts an operating point needs: CP and motor constants with R > 0, Kt > 0)."""
    pulse_us, airspeed_m_s, rho_kg_m3, source_voltage_v, source_resistance_ohm = inputs
    missing = [name for name, part in (("cp", model.cp_fit), ("motor", model.motor_fit))
               if part is None]
    if missing:
        raise ValueError(f"the model has no {' or '.join(missing)} fit: the operating point "
                         "needs the torque, voltage, current and throttle of the bench data")
    arrays = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (
        pulse_us, airspeed_m_s, rho_kg_m3, source_voltage_v, source_resistance_ohm)))
    for name, a in zip(("pulse_us", "airspeed_m_s", "rho_kg_m3", "source_voltage_v",
                        "source_resistance_ohm"), arrays, strict=True):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
    flat = [np.atleast_1d(a).ravel() for a in arrays]
    v, rho, v_s, r_s = flat[1:]
    for name, a, lo in (("airspeed_m_s", v, 0.0), ("source_resistance_ohm", r_s, 0.0)):
        if np.any(a < lo):
            raise ValueError(f"{name} must be >= 0")
    for name, a in (("rho_kg_m3", rho), ("source_voltage_v", v_s)):
        if np.any(a <= 0):
            raise ValueError(f"{name} must be > 0")
    m = model.motor_fit
    assert m is not None
    if not (m.r_ohm > 0 and m.kt_nm_per_a > 0):
        raise ValueError(f"the motor fit's R = {m.r_ohm:.4g} ohm and Kt = "
                         f"{m.kt_nm_per_a:.4g} N m/A must be > 0 for an operating point "
                         "(refit with the ESC's calibrated pulse range)")
    return list(arrays)


def _uncertainty(drive: _Drive, w: Array, args: tuple[Array, ...]) -> tuple[Array, Array, Array]:
    """1-sigma of rpm, thrust and bus current by the implicit-function delta method."""
    p0, cov = drive.p0, drive.cov
    h_w = DIFF_STEP * w
    up, dn = drive.outputs(w + h_w, p0, *args), drive.outputs(w - h_w, p0, *args)
    f_w, t_w, _, i_w = ((u - d) / (2 * h_w) for u, d in zip(up, dn, strict=True))
    sens = np.empty((3, w.size, p0.size))  # d(omega, T, I_bus)/dp
    sigma = np.sqrt(np.diag(cov))
    for k in range(p0.size):
        h = DIFF_STEP * max(abs(p0[k]), sigma[k], 1e-12)
        pp, pm = p0.copy(), p0.copy()
        pp[k] += h
        pm[k] -= h
        f_p, t_p, _, i_p = ((u - d) / (2 * h) for u, d in zip(
            drive.outputs(w, pp, *args), drive.outputs(w, pm, *args), strict=True))
        dw = -f_p / f_w
        sens[:, :, k] = (dw, t_p + t_w * dw, i_p + i_w * dw)
    var = np.einsum("snk,kl,snl->sn", sens, cov, sens)
    std = np.sqrt(np.maximum(var, 0.0))
    return std[0] * 60.0 / TWO_PI, std[1], std[2]
