"""What a fighter run is: its configuration, its result, and the wind's truth columns.

Shared by the point-mass (:mod:`hw_sim.fighter.sim`) and the rigid-body
(:mod:`hw_sim.fighter.rigid`) dynamics, so neither imports the other's module for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hw_sim.fighter.aero import FighterAero
from hw_sim.fighter.fbw import FbwGains, RigidAirframe
from hw_sim.fighter.sensors import FighterSensors

MANOEUVRES = ("rc", "wut", "po")
DYNAMICS = ("point", "rigid")


@dataclass(frozen=True)
class FighterConfig:
    """A run: manoeuvre ``rc``, ``wut`` or ``po`` (push-over) at ``mach`` and ``altitude_m``
    (defaults: 8 km), in a constant wind ``wind_ned_m_s`` (m/s, NED; default calm).

    ``dynamics``: ``"rigid"`` (default; :mod:`hw_sim.fighter.rigid`: rigid body flown by the
    FBW laws of :mod:`hw_sim.fighter.fbw`, which use ``airframe`` and ``fbw``) or ``"point"``
    (this module's point mass, alpha solved from the scheduled load factor).
    """

    manoeuvre: str = "rc"
    mach: float = 0.6
    altitude_m: float = 8000.0
    mass_kg: float = 8500.0
    wing_area_m2: float = 38.4
    span_m: float = 8.2
    n_limit: float = 7.0
    alpha_limit_rad: float = math.radians(20.0)
    rate_hz: float = 50.0
    seed: int = 1
    aero: FighterAero = field(default_factory=FighterAero)
    sensors: FighterSensors = field(default_factory=FighterSensors)
    dynamics: str = "rigid"
    airframe: RigidAirframe = field(default_factory=RigidAirframe)
    fbw: FbwGains = field(default_factory=FbwGains)
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.dynamics not in DYNAMICS:
            raise ValueError(f"dynamics: expected one of {DYNAMICS}, got {self.dynamics!r}")
        if self.manoeuvre not in MANOEUVRES:
            raise ValueError(f"manoeuvre: expected one of {MANOEUVRES}, got {self.manoeuvre!r}")
        if not 0.5 <= self.mach <= 1.2:
            raise ValueError(f"mach: expected 0.5..1.2, got {self.mach!r}")
        if not 0.0 <= self.altitude_m <= 15000.0:
            raise ValueError(f"altitude_m: expected 0..15000, got {self.altitude_m!r}")
        if not 10.0 <= self.rate_hz <= 400.0:
            raise ValueError(f"rate_hz: expected 10..400, got {self.rate_hz!r}")
        if len(self.wind_ned_m_s) != 3 or not all(math.isfinite(w) and abs(w) <= 50.0
                                                  for w in self.wind_ned_m_s):
            raise ValueError(f"wind_ned_m_s: expected 3 finite values within +-50 m/s, "
                             f"got {self.wind_ned_m_s!r}")


@dataclass(frozen=True)
class FighterRun:
    """A simulated run: the canonical ``log``, the engine ``thrust`` (N), the ``truth``."""

    config: FighterConfig
    log: pd.DataFrame
    thrust: pd.Series
    truth: pd.DataFrame

    def polar_truth(self) -> dict[str, float]:
        """The simulator's polar at the nominal Mach: CD0, k, e_alpha2, CL0, CLalpha."""
        c = self.config.aero.coefficients(self.config.mach)
        return {"cd0": float(c["cd0"]), "k": float(c["k"]), "e_alpha2": self.config.aero.e_alpha2,
                "cl0": float(c["cl0"]), "cl_alpha": float(c["cl_alpha"])}

    def hidden_truth(self) -> dict[str, float]:
        """Every secret of the run, for errors and interval coverage (flat, JSON-friendly).

        Keys: :meth:`polar_truth`'s; the lift model ``CL = CL0 + CLalpha alpha + CL_q q c/(2V)
        + CL_de de`` (``cl_q``, ``cl_de``: 0 for the point mass, whose lift has neither);
        ``k_apparent = k + e_alpha2 / CLalpha^2`` (the k a fit of ``CD0 + k CL^2`` alone sees
        when ``alpha ~ (CL - CL0) / CLalpha``); the sensor errors of
        :meth:`FighterSensors.truth` (accelerometer scales and biases, vane scale, bias and
        boom ``x_vane_m``, ``thrust_bias_frac``, ``elevator_sigma_rad``); the wind
        ``wind_n_m_s, wind_e_m_s, wind_d_m_s``; ``mach``, ``altitude_m``, ``seed``.
        """
        c = self.config
        out = self.polar_truth()
        rigid = c.dynamics == "rigid"
        out["cl_q"] = c.airframe.cl_q if rigid else 0.0
        out["cl_de"] = c.airframe.cl_de if rigid else 0.0
        out["k_apparent"] = out["k"] + out["e_alpha2"] / out["cl_alpha"] ** 2
        out.update(c.sensors.truth())
        out.update({f"wind_{ax}_m_s": float(w)
                    for ax, w in zip("ned", c.wind_ned_m_s, strict=True)})
        out.update({"mach": c.mach, "altitude_m": c.altitude_m, "seed": float(c.seed)})
        return out

    def terms_present(self, rel_tol: float = 0.01) -> dict[str, bool]:
        """Which model terms the truth holds, for a stepwise-selection test.

        Drag ``CD = CD0(M) + k(M) CL^2 + e alpha^2``: ``"CL^2"`` (k != 0), ``"alpha^2"``
        (e != 0), ``"Mach"`` (CD0 or k changes by more than ``rel_tol`` of its nominal value
        over the flown Mach range, ``min..max`` of the truth's Mach). Lift ``CL = CL0(M) +
        CLalpha(M) alpha + CL_q qhat + CL_de de``: ``"CL_alpha"``, ``"CL_q"``, ``"CL_de"``
        (non-zero; the point mass has neither of the last two) and ``"CL_Mach"`` (CL0 or
        CLalpha changes by more than ``rel_tol`` over the Mach range).
        """
        c = self.config
        m = self.truth["mach"].to_numpy()
        lo, hi = c.aero.coefficients(float(m.min())), c.aero.coefficients(float(m.max()))
        nom = c.aero.coefficients(c.mach)

        def varies(*names: str) -> bool:
            return any(abs(float(hi[n] - lo[n])) > rel_tol * abs(float(nom[n])) for n in names)

        h = self.hidden_truth()
        return {"CL^2": h["k"] != 0.0, "alpha^2": h["e_alpha2"] != 0.0,
                "Mach": varies("cd0", "k"), "CL_alpha": h["cl_alpha"] != 0.0,
                "CL_q": h["cl_q"] != 0.0, "CL_de": h["cl_de"] != 0.0,
                "CL_Mach": varies("cl0", "cl_alpha")}


def wind_columns(cfg: FighterConfig, vn: np.ndarray, ve: np.ndarray,
                 vd: np.ndarray) -> dict[str, np.ndarray]:
    """Truth columns of the wind: ground velocity ``vn, ve, vd = v_air,ned + W``, the air
    velocity ``vn_air, ve_air, vd_air`` and ``wind_n_m_s, wind_e_m_s, wind_d_m_s`` (= W)."""
    v_air = {"vn_air": np.asarray(vn, float), "ve_air": np.asarray(ve, float),
             "vd_air": np.asarray(vd, float)}
    out = {c: v_air[f"{c}_air"] + w
           for c, w in zip(("vn", "ve", "vd"), cfg.wind_ned_m_s, strict=True)}
    out.update(v_air)
    out.update({f"wind_{ax}_m_s": np.full(v_air["vn_air"].shape, float(w))
                for ax, w in zip("ned", cfg.wind_ned_m_s, strict=True)})
    return out
