"""Fitted DC motor constants Kv, R, I0 with standard errors (the record; no fitting).

The fit is :func:`estimation.propulsion.motor.fit_motor` (moved there from this module,
issue 15); its equations, summarised:

The first-order model of :mod:`models.motor` (Drela, "First-Order DC Electric Motor Model",
MIT, 2007) at a steady point, with the motor terminal quantities recovered from the bus side
through the averaged ESC of :mod:`models.esc` (duty d from the throttle pulse, conversion
efficiency eta_esc, logic current I_q)::

    V_m = d V_bus,                   I_m = eta_esc (I_bus - I_q) / d          (ESC)
    V_m = omega / Kv + R I_m                                                  (voltage)
    I_m = I0 + Q / Kt                                                         (torque)

with omega = 2 pi rpm / 60 in rad/s, Kv in rad/s/V and Q the shaft (reaction) torque. Two
weighted least-squares regressions (statsmodels WLS, weights d^2: the bus-current noise
reaches I_m as sigma_I / d) give the constants and their standard errors:

* the voltage equation, V_m on [omega, I_m] without intercept: slope 1/Kv and R. It uses
  rpm, bus voltage and current only, so it does not depend on the load-cell calibration;
  ``se(Kv) = se(1/Kv) Kv^2`` (delta method).
* the torque equation, I_m on [1, Q]: intercept I0 and slope 1/Kt. For the ideal motor
  Kt = 1/Kv; the fit reports Kt separately and the consistency ``(Kt Kv - 1)`` so that a
  torque-cell scale error or a motor that departs from the model shows.

Points with duty below ``min_duty`` are left out: there I_m = eta (I_bus - I_q)/d magnifies
the current error by 1/d, and real ESCs are least linear there. The duty is taken as linear
in the pulse between the ESC's calibrated end points (the RC convention); a bench whose ESC
has a throttle curve must give its own duty.

Points where the propeller drives the motor (shaft torque Q <= 0: windmilling at low
throttle and high tunnel speed) are left out too: there the back-EMF exceeds d V_bus, a
non-regenerative ESC blocks the reverse current (I_m = 0) and the voltage equation does not
hold. On a glider drive's 7 x 7 bench grid (0-24 m/s, 1300-1900 us) the 6 such points had
biased Kv by +7 % and R by +50 % (tests/test_operating_point.py).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

RAD_S_PER_RPM = 2.0 * math.pi / 60.0
#: |Kt Kv - 1| above this is reported: a 15 % disagreement is beyond calibration errors.
KT_KV_TOLERANCE = 0.15
#: Voltage-equation residual (relative) above this is reported. On the simulator it is
#: 0.01 %; on the Tyto 16x5.4 step tests that give the catalogue Kv it is 1.0-1.6 %, on
#: those that do not, 1.9-7 % (with |Kt Kv - 1| up to 2.2).
VOLTAGE_REL_TOLERANCE = 0.02


@dataclass(frozen=True)
class EscAssumption:
    """How the bus side maps to the motor terminals (see the module docstring)."""

    pulse_min_us: float = 1000.0
    pulse_max_us: float = 2000.0
    efficiency: float = 0.97
    quiescent_current_a: float = 0.05

    def __post_init__(self) -> None:
        if not self.pulse_max_us > self.pulse_min_us:
            raise ValueError("esc pulse_max_us must be > pulse_min_us")
        if not 0.0 < self.efficiency <= 1.0:
            raise ValueError(f"esc efficiency must be in (0, 1], got {self.efficiency}")
        if not self.quiescent_current_a >= 0.0:
            raise ValueError("esc quiescent_current_a must be >= 0")

    def duty(self, pulse_us: ArrayLike) -> np.ndarray:
        p = np.asarray(pulse_us, dtype=np.float64)
        return np.clip((p - self.pulse_min_us) / (self.pulse_max_us - self.pulse_min_us), 0, 1)


@dataclass(frozen=True)
class MotorFit:
    """Fitted motor constants with 1-sigma standard errors.

    Attributes
    ----------
    kv_rpm_per_v, r_ohm, i0_a : float
        Speed constant (rev/min per V), winding resistance, no-load current.
    kv_stderr_rpm_per_v, r_stderr_ohm, i0_stderr_a : float
        Their standard errors.
    kt_nm_per_a, kt_stderr_nm_per_a : float
        Torque constant from the torque equation and its standard error.
    kt_kv_minus_1 : float
        ``Kt Kv - 1`` (Kv in rad/s/V): 0 for the ideal motor.
    voltage_rmse_v, current_rmse_a : float
        Residual RMS of the voltage and torque regressions.
    voltage_rel_rmse : float
        ``voltage_rmse_v`` over the mean motor voltage.
    n : int
        Points used (duty >= ``min_duty``).
    rpm_range : tuple of float
    esc : EscAssumption
    cov_inv_kv_r : tuple, optional
        Covariance of the voltage regression's (1/Kv [V s/rad], R); None in model files
        written before it was stored.
    cov_i0_inv_kt : tuple, optional
        Covariance of the torque regression's (I0, 1/Kt [A/(N m)]); likewise.
    """

    kv_rpm_per_v: float
    r_ohm: float
    i0_a: float
    kv_stderr_rpm_per_v: float
    r_stderr_ohm: float
    i0_stderr_a: float
    kt_nm_per_a: float
    kt_stderr_nm_per_a: float
    kt_kv_minus_1: float
    voltage_rmse_v: float
    current_rmse_a: float
    voltage_rel_rmse: float
    n: int
    rpm_range: tuple[float, float]
    esc: EscAssumption
    cov_inv_kv_r: tuple[tuple[float, float], tuple[float, float]] | None = None
    cov_i0_inv_kt: tuple[tuple[float, float], tuple[float, float]] | None = None

    @property
    def kv_rad_s_per_v(self) -> float:
        return self.kv_rpm_per_v * RAD_S_PER_RPM

    @property
    def physical(self) -> bool:
        """False if R <= 0 or I0 < 0 by more than 2 standard errors: the data do not follow
        the model (usually the duty is not linear in the pulse between the end points)."""
        return (self.r_ohm + 2 * self.r_stderr_ohm > 0 and self.kv_rpm_per_v > 0
                and self.i0_a + 2 * self.i0_stderr_a >= 0)

    @property
    def warnings(self) -> list[str]:
        """Why the constants should not be trusted (empty when they can)."""
        w = []
        if not self.physical:
            w.append(f"unphysical constants (R {self.r_ohm:.4g} ohm, I0 {self.i0_a:.4g} A)")
        if self.voltage_rel_rmse > VOLTAGE_REL_TOLERANCE:
            w.append(f"the voltage equation leaves {100 * self.voltage_rel_rmse:.1f} % RMS "
                     "residual: the duty or the ESC efficiency assumed is off")
        if abs(self.kt_kv_minus_1) > KT_KV_TOLERANCE:
            w.append(f"Kt Kv = {1 + self.kt_kv_minus_1:.3f}, not 1: the torque and voltage "
                     "equations disagree (ESC duty not linear in the pulse between "
                     f"{self.esc.pulse_min_us:g} and {self.esc.pulse_max_us:g} us, or the "
                     "torque calibration)")
        return w

    def to_dict(self) -> dict[str, Any]:
        """The ``motor`` object of the model file (the three constants at the top level)."""
        d = asdict(self)
        d["rpm_range"] = list(self.rpm_range)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "motor") -> MotorFit:
        optional = ("cov_inv_kv_r", "cov_i0_inv_kt")
        try:
            kw = {k: data[k] for k in cls.__dataclass_fields__ if k not in optional}
            kw["esc"] = EscAssumption(**kw["esc"])
            kw["rpm_range"] = tuple(float(x) for x in kw["rpm_range"])
            kw["n"] = int(kw["n"])
            for k, v in kw.items():
                if k not in ("esc", "rpm_range", "n"):
                    kw[k] = float(v)
            for k in optional:
                if data.get(k) is not None:
                    c = np.asarray(data[k], dtype=np.float64)
                    if c.shape != (2, 2) or not np.isfinite(c).all():
                        raise ValueError(f"{k} must be a finite 2 x 2 matrix")
                    kw[k] = tuple(tuple(float(x) for x in row) for row in c)
            return cls(**kw)
        except KeyError as exc:
            raise ValueError(f"{where}: missing key {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {exc}") from None
