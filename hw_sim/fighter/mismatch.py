"""The model-mismatch preset: a fighter run whose model forms differ from the estimators'.

:func:`mismatch_config` draws, reproducibly from the seed alone (``SeedSequence([13, seed])``,
a stream apart from the sensor noise's ``default_rng(seed)``), uniformly within
:class:`MismatchRanges`:

- accelerometer scale factors ``s_i = 1 + U(-0.02, 0.02)`` and biases ``U(-0.2, 0.2)`` m/s^2
  (x, y, z);
- the vane: scale ``1 + U(-0.03, 0.03)``, bias ``U(-0.5, 0.5)`` deg and a boom
  ``x_vane = U(4, 8)`` m ahead of the CG, so it reads ``atan2(w - q x_vane, u)``
  (:mod:`hw_sim.fighter.sensors`);
- an engine-deck error ``thrust_bias_frac = U(-0.03, 0.03)``: ``T_m = T (1 + b_T)``;
- a constant horizontal wind of speed ``U(0, 10)`` m/s from the direction ``psi_w = U(0, 2 pi)``
  (blowing towards ``psi_w + pi``): ``W = -|W| (cos(psi_w), sin(psi_w), 0)``;
- a larger alpha^2 drag term ``e = U(0.05, 0.1) /rad^2`` (the default is 0.01): with
  ``alpha ~ (CL - CL0) / CLalpha``, ``e alpha^2 = (e / CLalpha^2) (CL^2 - 2 CL0 CL + CL0^2)``,
  so a fit of ``CD0 + k CL^2`` sees ``k + e / CLalpha^2`` (Mach 0.6: CLalpha = 3.30, k = 0.170;
  e = 0.05..0.1 adds 0.0046..0.0092, i.e. +2.7..5.4 %, against 0.0009, +0.5 %, by default;
  ``FighterRun.hidden_truth()["k_apparent"]``; a least-squares ``CD0 + k CL^2`` fit to the
  truth of RC, WUT and PO at Mach 0.6 gives k within 0.2 % of it, CD0 0-0.6 % low; PO at
  Mach 0.8: 0.8 % below it);
- stronger pitch-rate and elevator lift, ``CL_q = U(5, 8)`` and ``CL_de = U(0.35, 0.45) /rad``
  (defaults 2 and 0.2), so that ``CL = CL0 + CLalpha alpha + CL_q q c/(2V) + CL_de de`` is not
  ``CL(alpha)``.

The other settings are :class:`~hw_sim.fighter.sim.FighterConfig`'s defaults (rigid body,
8 km, 50 Hz); the drawn values are in ``FighterRun.hidden_truth()``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hw_sim.fighter.config import FighterConfig
from hw_sim.fighter.sensors import FighterSensors

STREAM = 13  # the SeedSequence key of the preset's draws (issue 13)


@dataclass(frozen=True)
class MismatchRanges:
    """Half-widths and intervals of the uniform draws (module doc; SI, rad)."""

    accel_scale_frac: float = 0.02
    accel_bias_m_s2: float = 0.2
    aoa_scale_frac: float = 0.03
    aoa_bias_rad: float = math.radians(0.5)
    x_vane_m: tuple[float, float] = (4.0, 8.0)
    thrust_bias_frac: float = 0.03
    wind_max_m_s: float = 10.0
    e_alpha2: tuple[float, float] = (0.05, 0.1)
    cl_q: tuple[float, float] = (5.0, 8.0)
    cl_de: tuple[float, float] = (0.35, 0.45)


def draw_mismatch(seed: int, ranges: MismatchRanges | None = None) -> dict[str, Any]:
    """The preset's secret values for ``seed`` (module doc), in a fixed draw order."""
    r = ranges or MismatchRanges()
    rng = np.random.default_rng(np.random.SeedSequence([STREAM, int(seed)]))

    def sym(half: float, size: int | None = None) -> Any:
        x = rng.uniform(-half, half, size)
        return tuple(float(v) for v in x) if size else float(x)

    def within(lo_hi: tuple[float, float]) -> float:
        return float(rng.uniform(*lo_hi))

    out: dict[str, Any] = {
        "accel_scale": tuple(1.0 + v for v in sym(r.accel_scale_frac, 3)),
        "accel_bias_m_s2": sym(r.accel_bias_m_s2, 3),
        "aoa_scale": 1.0 + sym(r.aoa_scale_frac),
        "aoa_bias_rad": sym(r.aoa_bias_rad),
        "x_vane_m": within(r.x_vane_m),
        "thrust_bias_frac": sym(r.thrust_bias_frac),
    }
    speed, psi_w = within((0.0, r.wind_max_m_s)), within((0.0, 2.0 * math.pi))
    out["wind_ned_m_s"] = (-speed * math.cos(psi_w), -speed * math.sin(psi_w), 0.0)
    out["e_alpha2"] = within(r.e_alpha2)
    out["cl_q"] = within(r.cl_q)
    out["cl_de"] = within(r.cl_de)
    return out


def mismatch_config(manoeuvre: str = "rc", mach: float = 0.6, seed: int = 1,
                    ranges: MismatchRanges | None = None, **overrides: Any) -> FighterConfig:
    """A :class:`FighterConfig` with the secrets of :func:`draw_mismatch` for ``seed`` (the
    same for every manoeuvre and Mach: one aircraft and one day per seed); ``seed`` also
    seeds the sensor noise. ``overrides``: other FighterConfig fields (e.g. ``rate_hz``)."""
    d = draw_mismatch(seed, ranges)
    base = FighterConfig()
    sensors = dataclasses.replace(
        FighterSensors(), accel_scale=d["accel_scale"], accel_bias_m_s2=d["accel_bias_m_s2"],
        aoa_scale=d["aoa_scale"], aoa_bias_rad=d["aoa_bias_rad"], x_vane_m=d["x_vane_m"],
        thrust_bias_frac=d["thrust_bias_frac"])
    return FighterConfig(**{
        "manoeuvre": manoeuvre, "mach": mach, "seed": seed, "sensors": sensors,
        "aero": dataclasses.replace(base.aero, e_alpha2=d["e_alpha2"]),
        "airframe": dataclasses.replace(base.airframe, cl_q=d["cl_q"], cl_de=d["cl_de"]),
        "wind_ned_m_s": d["wind_ned_m_s"], **overrides})
