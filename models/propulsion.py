"""Propulsion model from steady bench points: coefficients, fitted CT(J), CP(J), eta(J).

Definitions (n = rpm / 60 in rev/s, omega = 2 pi n, D in m, V in m/s, rho in kg/m^3)::

    J = V / (n D),        CT = T / (rho n^2 D^4),     CQ = Q / (rho n^2 D^5),
    CP = P / (rho n^3 D^5) = 2 pi CQ  (P = Q omega),  eta_prop = J CT / CP = T V / (Q omega),
    eta_motor_esc = Q omega / (V_el I),                eta_total = T V / (V_el I)

The curves are fitted by :func:`estimation.propulsion.fit_propulsion` (polynomials in J,
with an optional first-order rpm term; degree by BIC), the motor constants by
:func:`estimation.propulsion.fit_motor`; the model file (JSON) is read and written by
:func:`estimation.propulsion.load_model` and :func:`estimation.propulsion.save_model` from
the dict of :meth:`PropulsionModel.to_dict` / :meth:`PropulsionModel.from_dict`: this module
evaluates, it does not fit (issue 15). Its one file access is kept for the Python API that
ARCHITECTURE.md names: :meth:`PropulsionModel.load` and :meth:`~PropulsionModel.save`, one line
each over :meth:`~PropulsionModel.from_json` / :meth:`~PropulsionModel.to_json` (the same as
:func:`estimation.propulsion.load_model` / :func:`~estimation.propulsion.save_model`).
A model may lack parts the data cannot give: CP and eta without a torque column (``cp_fit``
None), eta_total without electrical data, the motor constants without throttle pulses; a
static stand (every point at J = 0) gives CT0 and CP0 as functions of rpm and a ``j_range``
of [0, 0].
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from models._validate import FloatOrArray, out
from models.curvefit import Array, CurveFit, get_key, pair, same_shape
from models.motor_fit import MotorFit

__all__ = ["SCHEMA", "STATIC_J", "CoefficientTable", "CurveFit", "PropulsionModel",
           "coefficients"]

SCHEMA = "benchctl.propulsion/1"
STATIC_J = 0.02  # every point below this advance ratio: a static stand
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class CoefficientTable:
    """Non-dimensional coefficients of steady points (arrays of one shape; NaN = undefined).

    Attributes
    ----------
    j, ct, cp, cq : ndarray
        Advance ratio and thrust, power and torque coefficients.
    eta_prop, eta_motor_esc, eta_total : ndarray
        Propeller, motor+ESC and total efficiency (NaN without electrical data).
    rpm : ndarray
        The rotational speed of each point in rev/min (NaN if unknown).
    """

    j: Array
    ct: Array
    cp: Array
    cq: Array
    eta_prop: Array
    eta_motor_esc: Array
    eta_total: Array
    rpm: Array

    @classmethod
    def from_nondimensional(
        cls, j: ArrayLike, ct: ArrayLike, cp: ArrayLike, rpm: ArrayLike | None = None
    ) -> CoefficientTable:
        """Table from published J, CT, CP (e.g. UIUC files): CQ = CP / (2 pi),
        eta_prop = J CT / CP (NaN where CP <= 0); no electrical data (NaN)."""
        arrs = same_shape({"j": j, "ct": ct, "cp": cp, "rpm": np.nan if rpm is None else rpm})
        jj, c_t, c_p = arrs["j"], arrs["ct"], arrs["cp"]
        nan = np.full(jj.shape, np.nan)
        return cls(jj, c_t, c_p, c_p / _TWO_PI, _ratio(jj * c_t, c_p), nan, nan.copy(),
                   np.broadcast_to(arrs["rpm"], jj.shape).astype(float))


def _ratio(num: Array, den: Array) -> Array:
    """num / den, NaN where den <= 0 or not finite."""
    ok = np.isfinite(den) & (den > 0.0)
    return np.where(ok, num / np.where(ok, den, 1.0), np.nan)


def coefficients(
    airspeed_m_s: ArrayLike, rho_kg_m3: ArrayLike, rpm: ArrayLike, thrust_n: ArrayLike,
    torque_nm: ArrayLike, diameter_m: float, voltage_v: ArrayLike | None = None,
    current_a: ArrayLike | None = None,
) -> CoefficientTable:
    """Coefficients of steady points (equations in the module docstring).

    Parameters
    ----------
    airspeed_m_s, rho_kg_m3, rpm, thrust_n, torque_nm : array_like
        Axial airspeed V, air density, speed in rev/min, thrust T, shaft torque Q.
    diameter_m : float
        Propeller diameter D > 0.
    voltage_v, current_a : array_like, optional
        Electrical input (ESC supply side); both needed for eta_motor_esc and eta_total.

    Returns
    -------
    CoefficientTable
        NaN where undefined: J, CT, CP, CQ where n <= 0 or rho <= 0; eta_prop where
        P = Q omega <= 0; the electrical efficiencies where V_el I <= 0 or data are missing.
        Raises ValueError (naming the argument) for mismatched shapes or diameter <= 0.
    """
    d = float(diameter_m) if np.ndim(diameter_m) == 0 else math.nan
    if not (math.isfinite(d) and d > 0.0):
        raise ValueError(f"diameter_m must be a finite scalar > 0, got {diameter_m!r}")
    a = same_shape({
        "airspeed_m_s": airspeed_m_s, "rho_kg_m3": rho_kg_m3, "rpm": rpm,
        "thrust_n": thrust_n, "torque_nm": torque_nm,
        "voltage_v": np.nan if voltage_v is None else voltage_v,
        "current_a": np.nan if current_a is None else current_a,
    })
    ok = (a["rpm"] > 0.0) & (a["rho_kg_m3"] > 0.0)
    n_s, rho = np.where(ok, a["rpm"] / 60.0, np.nan), np.where(ok, a["rho_kg_m3"], np.nan)
    j = a["airspeed_m_s"] / (n_s * d)
    ct = a["thrust_n"] / (rho * n_s**2 * d**4)
    cq = a["torque_nm"] / (rho * n_s**2 * d**5)
    cp = _TWO_PI * cq
    shaft_w = a["torque_nm"] * _TWO_PI * n_s
    elec_w = a["voltage_v"] * a["current_a"]
    return CoefficientTable(
        j=j, ct=ct, cp=cp, cq=cq,
        eta_prop=_ratio(a["thrust_n"] * a["airspeed_m_s"], shaft_w),
        eta_motor_esc=_ratio(shaft_w, elec_w),
        eta_total=_ratio(a["thrust_n"] * a["airspeed_m_s"], elec_w),
        rpm=a["rpm"].copy(),
    )


@dataclass(frozen=True)
class PropulsionModel:
    """Fitted propulsion model of one propeller (and drive, where electrical data exist).

    ``ct``, ``cp``, ``eta_total`` evaluate the fitted curves; ``eta(J) = J CT(J) / CP(J)``
    (NaN where CP <= 0). All take an optional ``rpm`` (default: each fit's ``rpm_ref``) and
    refuse a J outside ``j_range`` unless ``extrapolate=True``. ``cp_fit`` is None for
    thrust-only data (no torque), ``eta_total_fit`` without electrical data, ``motor_fit``
    without throttle pulses; :attr:`missing` names what is absent. The file form:
    :func:`estimation.propulsion.load_model` / :func:`estimation.propulsion.save_model`.
    """

    prop_diameter_m: float
    j_range: tuple[float, float]
    ct_fit: CurveFit
    cp_fit: CurveFit | None = None
    eta_total_fit: CurveFit | None = None
    provenance: dict[str, Any] | None = None
    motor_fit: MotorFit | None = None

    @property
    def static(self) -> bool:
        """True for a static-stand model (J range [0, 0])."""
        return self.j_range[1] <= STATIC_J

    @property
    def missing(self) -> list[str]:
        """What the data could not give: 'cp', 'eta', 'eta_total', 'motor'."""
        m = [] if self.cp_fit is not None else ["cp", "eta"]
        return m + [name for name, part in (("eta_total", self.eta_total_fit),
                                            ("motor", self.motor_fit)) if part is None]

    @property
    def motor(self) -> dict[str, float | None]:
        """``kv_rpm_per_v``, ``r_ohm``, ``i0_a`` (None where not fitted)."""
        f = self.motor_fit
        return {"kv_rpm_per_v": f.kv_rpm_per_v if f else None, "r_ohm": f.r_ohm if f else None,
                "i0_a": f.i0_a if f else None}

    def _cp(self) -> CurveFit:
        if self.cp_fit is None:
            raise ValueError("CP was not fitted (the data have no torque)")
        return self.cp_fit

    def ct(self, j: ArrayLike, rpm: ArrayLike | None = None, *, extrapolate: bool = False
           ) -> FloatOrArray:
        """Thrust coefficient CT(J[, rpm])."""
        return self.ct_fit.predict(j, rpm, extrapolate=extrapolate)

    def cp(self, j: ArrayLike, rpm: ArrayLike | None = None, *, extrapolate: bool = False
           ) -> FloatOrArray:
        """Power coefficient CP(J[, rpm]); ValueError for a thrust-only model."""
        return self._cp().predict(j, rpm, extrapolate=extrapolate)

    def eta(self, j: ArrayLike, rpm: ArrayLike | None = None, *,
            extrapolate: bool = False) -> FloatOrArray:
        """Propeller efficiency J CT / CP from the fitted curves."""
        jj = np.asarray(j, dtype=np.float64)
        ct, cp = (np.asarray(f.predict(jj, rpm, extrapolate=extrapolate))
                  for f in (self.ct_fit, self._cp()))
        return out(_ratio(jj * ct, cp))

    def eta_total(self, j: ArrayLike, rpm: ArrayLike | None = None, *,
                  extrapolate: bool = False) -> FloatOrArray:
        """Total efficiency T V / (V_el I) where it was fitted; ValueError otherwise."""
        if self.eta_total_fit is None:
            raise ValueError("eta_total was not fitted (no electrical data)")
        return self.eta_total_fit.predict(j, rpm, extrapolate=extrapolate)

    def to_dict(self) -> dict[str, Any]:
        """The ``benchctl.propulsion/1`` JSON document."""
        motor: dict[str, Any] = dict(self.motor)
        if self.motor_fit is not None:
            motor.update(self.motor_fit.to_dict())
        return {
            "schema": SCHEMA, "prop_diameter_m": self.prop_diameter_m,
            "j_range": list(self.j_range), "static": self.static, "missing": self.missing,
            "ct": self.ct_fit.to_dict(),
            "cp": None if self.cp_fit is None else self.cp_fit.to_dict(),
            "eta": None if self.cp_fit is None else {"form": "j_ct_over_cp",
                                                     "expression": "J * CT(J) / CP(J)"},
            "eta_total": None if self.eta_total_fit is None else self.eta_total_fit.to_dict(),
            "motor": motor, "provenance": dict(self.provenance or {}),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> PropulsionModel:
        """Inverse of :meth:`to_dict`; ValueError naming ``source`` and the bad key."""
        try:
            if get_key(data, "schema", "model") != SCHEMA:
                raise ValueError(f"schema: expected {SCHEMA!r}, got {data['schema']!r}")
            cp, et = data.get("cp"), data.get("eta_total")
            motor = data.get("motor") or {}
            return cls(
                prop_diameter_m=float(get_key(data, "prop_diameter_m", "model")),
                j_range=pair(get_key(data, "j_range", "model")),
                ct_fit=CurveFit.from_dict(get_key(data, "ct", "model"), "ct"),
                cp_fit=None if cp is None else CurveFit.from_dict(cp, "cp"),
                eta_total_fit=None if et is None else CurveFit.from_dict(et, "eta_total"),
                provenance=dict(data.get("provenance") or {}),
                motor_fit=MotorFit.from_dict(motor) if motor.get("kv_rpm_per_v") is not None
                and "esc" in motor else None,
            )
        except (TypeError, AttributeError) as exc:
            raise ValueError(f"{source}: malformed propulsion model ({exc})") from exc
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from exc

    @classmethod
    def from_json(cls, text: str, source: str = "<json>") -> PropulsionModel:
        """Parse the JSON model document (no file access); ValueError naming ``source``."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{source}: not JSON ({exc})") from exc
        return cls.from_dict(data, source=source)

    def to_json(self) -> str:
        """The JSON model document: :meth:`to_dict`, 2-space indent, final newline."""
        return json.dumps(self.to_dict(), indent=2) + "\n"

    @classmethod
    def load(cls, path: str | Path) -> PropulsionModel:
        """Read a model file (ARCHITECTURE.md's API); ValueError naming the file and key."""
        return cls.from_json(Path(path).read_text(encoding="utf-8"), source=str(path))

    def save(self, path: str | Path) -> None:
        """Write the model file (UTF-8); :meth:`load` reads it back."""
        Path(path).write_text(self.to_json(), encoding="utf-8")
