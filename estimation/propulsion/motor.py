"""Fit of the DC motor constants Kv, R, I0 (and Kt) to steady bench points (statsmodels WLS).

Equations, point selection and the ESC assumption: :mod:`models.motor_fit`, which holds the
result record (:class:`models.motor_fit.MotorFit`). Moved here from ``models.motor_fit``
(issue 15): ``models`` evaluates, ``estimation`` fits.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from models.motor_fit import RAD_S_PER_RPM, EscAssumption, MotorFit


def fit_motor(
    voltage_v: ArrayLike, current_a: ArrayLike, rpm: ArrayLike, torque_nm: ArrayLike,
    pulse_us: ArrayLike, esc: EscAssumption | None = None, min_duty: float = 0.15,
) -> MotorFit:
    """Fit Kv, R, I0 (and Kt) to steady points (equations in the module docstring).

    Parameters
    ----------
    voltage_v, current_a : array_like
        Bus (ESC supply side) voltage and current of each point.
    rpm, torque_nm : array_like
        Shaft speed (rev/min) and shaft torque (N m).
    pulse_us : array_like
        Throttle pulse of each point; the duty follows from ``esc``.
    esc : EscAssumption, optional
        ESC end points, efficiency and logic current (defaults: 1000-2000 us, 0.97, 0.05 A).
    min_duty : float
        Points below this duty are not used.

    Returns
    -------
    MotorFit
        ValueError if fewer than 4 usable points remain, or if speed and current do not
        vary enough to separate Kv from R.
    """
    esc = esc or EscAssumption()
    a = [np.asarray(x, dtype=np.float64).ravel() for x in
         (voltage_v, current_a, rpm, torque_nm, pulse_us)]
    if len({x.size for x in a}) != 1:
        raise ValueError("voltage_v, current_a, rpm, torque_nm, pulse_us: different lengths")
    v_bus, i_bus, n_rpm, q, pulse = a
    d = esc.duty(np.where(np.isfinite(pulse), pulse, 0.0))
    finite = np.isfinite(v_bus + i_bus + n_rpm + q + pulse)
    ok = finite & (d >= min_duty) & (n_rpm > 0) & (np.where(finite, q, 0.0) > 0)
    if np.count_nonzero(ok) < 4:
        raise ValueError(f"motor fit: {np.count_nonzero(ok)} usable points (duty >= "
                         f"{min_duty:g}, finite V, I, rpm, torque > 0), need at least 4")
    d, v_bus, i_bus, n_rpm, q = d[ok], v_bus[ok], i_bus[ok], n_rpm[ok], q[ok]
    v_m = d * v_bus
    i_m = esc.efficiency * (i_bus - esc.quiescent_current_a) / d
    omega = n_rpm * RAD_S_PER_RPM
    xv = np.column_stack([omega, i_m])
    if np.linalg.cond(xv / np.abs(xv).max(axis=0)) > 1e6:
        raise ValueError("motor fit: speed and current do not vary independently enough to "
                         "separate Kv and R (sweep throttle at more than one airspeed)")
    import statsmodels.api as sm  # here: its 0.7 s import is not the command line's start-up

    vres = sm.WLS(v_m, xv, weights=d**2).fit()
    inv_kv, r = (float(x) for x in vres.params)
    se_inv_kv, se_r = (float(x) for x in vres.bse)
    tres = sm.WLS(i_m, sm.add_constant(q, has_constant="add"), weights=d**2).fit()
    i0, inv_kt = (float(x) for x in tres.params)
    se_i0, se_inv_kt = (float(x) for x in tres.bse)
    kv = 1.0 / inv_kv
    kt = 1.0 / inv_kt
    return MotorFit(
        kv_rpm_per_v=kv / RAD_S_PER_RPM, r_ohm=r, i0_a=i0,
        kv_stderr_rpm_per_v=se_inv_kv * kv**2 / RAD_S_PER_RPM, r_stderr_ohm=se_r,
        i0_stderr_a=se_i0, kt_nm_per_a=kt, kt_stderr_nm_per_a=se_inv_kt * kt**2,
        kt_kv_minus_1=kt * kv - 1.0,
        voltage_rmse_v=float(np.sqrt(np.mean(vres.resid**2))),
        current_rmse_a=float(np.sqrt(np.mean(tres.resid**2))),
        voltage_rel_rmse=float(np.sqrt(np.mean(vres.resid**2)) / np.mean(v_m)),
        n=int(d.size), rpm_range=(float(n_rpm.min()), float(n_rpm.max())), esc=esc,
        cov_inv_kv_r=_pair_cov(vres), cov_i0_inv_kt=_pair_cov(tres),
    )


def _pair_cov(res: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """The 2 x 2 parameter covariance of a two-parameter statsmodels fit, as tuples."""
    c = np.asarray(res.cov_params(), dtype=np.float64)
    return ((float(c[0, 0]), float(c[0, 1])), (float(c[1, 0]), float(c[1, 1])))
