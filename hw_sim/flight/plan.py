"""Flight plans: a start condition, the wind, and a sequence of timed phases (TOML-loadable).

Phase kinds and what the autopilot (:mod:`hw_sim.flight.control`) holds in each:

=========  ==========================================  ====================================
kind       required keys                               control
=========  ==========================================  ====================================
glide      airspeed_m_s                                prop folded; airspeed by pitch
climb      airspeed_m_s, throttle                      fixed throttle; airspeed by pitch
cruise     throttle *or* airspeed_m_s                  level: altitude by pitch at fixed
                                                       throttle, or altitude by throttle
                                                       and airspeed by pitch
circle     airspeed_m_s, bank_deg (+ throttle,         constant bank (> 0 right turn);
           thermal)                                    airspeed by pitch
=========  ==========================================  ====================================

Every phase has ``duration_s`` and an optional ``name``; straight phases take an optional
``heading_deg`` (default: keep the heading they start on). A circle may carry a
``thermal = {updraft_m_s = 2.5, radius_m = 60, rise_s = 5}``: a Gaussian updraft (core
strength, 1/e radius, fade-in time) centred on the circle the aircraft flies (a pilot who has
found the thermal; the autopilot then centres it), drifting with the wind.

TOML form::

    name = "my test card"
    start_altitude_agl_m = 120.0
    start_heading_deg = 0.0
    start_airspeed_m_s = 12.0

    [wind]                      # all optional; NED components of the constant wind
    north_m_s = -1.5
    east_m_s = 2.6
    turbulence = "light"        # none | light | moderate | severe (MIL-F-8785C), or
    # turbulence_w20_m_s = 5.0  # the wind speed at 20 ft that sets the intensity

    [[phase]]
    name = "glide 12"
    kind = "glide"
    airspeed_m_s = 12.0
    duration_s = 30.0
    heading_deg = 180.0

Every error is a :class:`PlanError` (a ``ValueError``) with one line naming the file and key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hw_sim.flight.wind import W20_BY_NAME_M_S

KINDS = ("glide", "climb", "cruise", "circle")
AIRSPEED_RANGE_M_S = (6.0, 35.0)
BANK_LIMIT_DEG = 60.0
MAX_DURATION_S = 7200.0


class PlanError(ValueError):
    """A flight plan that cannot be flown; the message is one line naming file and key."""


@dataclass(frozen=True)
class ThermalSpec:
    """Strength (core updraft, m/s, > 0 up) and Gaussian radius (m) of a circle's thermal."""

    updraft_m_s: float
    radius_m: float = 60.0
    rise_s: float = 5.0


@dataclass(frozen=True)
class Phase:
    """One timed segment of the flight."""

    kind: str
    duration_s: float
    name: str = ""
    airspeed_m_s: float | None = None
    throttle: float | None = None
    bank_deg: float = 0.0
    heading_deg: float | None = None
    thermal: ThermalSpec | None = None

    def __post_init__(self) -> None:
        _check_phase(self)

    @property
    def label(self) -> str:
        return self.name or self.kind


@dataclass(frozen=True)
class WindSpec:
    """Wind (NED, m/s) at the plan's start altitude, the Dryden intensity W20 (m/s; 0 = no
    turbulence), and the horizontal wind's linear shear with height ((m/s)/m, default 0):
    ``w_h(h) = (north, east) + (shear_n, shear_e) (h - start_altitude_agl_m)``."""

    north_m_s: float = 0.0
    east_m_s: float = 0.0
    down_m_s: float = 0.0
    turbulence_w20_m_s: float = 0.0
    shear_n_per_s: float = 0.0
    shear_e_per_s: float = 0.0


@dataclass(frozen=True)
class Plan:
    """A flight plan: start condition, wind and phases."""

    phases: tuple[Phase, ...]
    wind: WindSpec = field(default_factory=WindSpec)
    name: str = "plan"
    start_altitude_agl_m: float = 120.0
    start_heading_deg: float = 0.0
    start_airspeed_m_s: float = 12.0

    def __post_init__(self) -> None:
        if not self.phases:
            raise PlanError("phase: a plan needs at least one [[phase]]")
        if not 10.0 <= self.start_altitude_agl_m <= 2000.0:
            raise PlanError("start_altitude_agl_m: must be within [10, 2000] m")
        lo, hi = AIRSPEED_RANGE_M_S
        if not lo <= self.start_airspeed_m_s <= hi:
            raise PlanError(f"start_airspeed_m_s: must be within [{lo}, {hi}] m/s")

    @property
    def duration_s(self) -> float:
        return sum(p.duration_s for p in self.phases)


def _check_phase(p: Phase) -> None:
    """Raise ``PlanError`` (message 'key: reason') for an inconsistent phase."""
    if p.kind not in KINDS:
        raise PlanError(f"kind: must be one of {', '.join(KINDS)}, got {p.kind!r}")
    if not 0.0 < p.duration_s <= MAX_DURATION_S:
        raise PlanError(f"duration_s: must be within (0, {MAX_DURATION_S:g}] s")
    lo, hi = AIRSPEED_RANGE_M_S
    if p.airspeed_m_s is not None and not lo <= p.airspeed_m_s <= hi:
        raise PlanError(f"airspeed_m_s: must be within [{lo}, {hi}] m/s, got {p.airspeed_m_s}")
    if p.throttle is not None and not 0.0 <= p.throttle <= 1.0:
        raise PlanError(f"throttle: must be within [0, 1], got {p.throttle}")
    if abs(p.bank_deg) > BANK_LIMIT_DEG:
        raise PlanError(f"bank_deg: must be within +-{BANK_LIMIT_DEG:g} deg, got {p.bank_deg}")
    _check_kind(p)
    if p.thermal is not None:
        _check_thermal(p.kind, p.thermal)


def _check_kind(p: Phase) -> None:
    """The settings each kind of phase requires or forbids."""
    needs = {"glide": ("airspeed_m_s",), "climb": ("airspeed_m_s", "throttle"),
             "circle": ("airspeed_m_s",), "cruise": ()}[p.kind]
    for key in needs:
        if getattr(p, key) is None:
            raise PlanError(f"{key}: required for a {p.kind} phase")
    if p.kind == "cruise" and (p.throttle is None) == (p.airspeed_m_s is None):
        raise PlanError("throttle: a cruise phase takes exactly one of throttle, airspeed_m_s")
    if p.kind == "glide" and p.throttle not in (None, 0.0):
        raise PlanError("throttle: a glide is flown with the propeller folded (throttle 0)")
    if p.kind == "circle":
        if p.bank_deg == 0.0:
            raise PlanError("bank_deg: a circle needs a non-zero bank (> 0 turns right)")
        if p.heading_deg is not None:
            raise PlanError("heading_deg: a circle has no heading")
    elif p.bank_deg != 0.0:
        raise PlanError(f"bank_deg: only circle phases bank, not {p.kind}")


def _check_thermal(kind: str, thermal: ThermalSpec) -> None:
    """A thermal rides only on a circle, with a positive updraft and radius."""
    if kind != "circle":
        raise PlanError("thermal: only a circle phase can carry a thermal")
    if not thermal.updraft_m_s > 0 or not thermal.radius_m > 0:
        raise PlanError("thermal: updraft_m_s and radius_m must be > 0")
    if not thermal.rise_s >= 0:
        raise PlanError("thermal: rise_s must be >= 0")


# --------------------------------------------------------------------------- TOML loading

_TOP_KEYS = {"name", "start_altitude_agl_m", "start_heading_deg", "start_airspeed_m_s",
             "wind", "phase"}
_WIND_KEYS = {"north_m_s", "east_m_s", "down_m_s", "turbulence", "turbulence_w20_m_s",
              "shear_n_per_s", "shear_e_per_s"}
_PHASE_KEYS = {"name", "kind", "duration_s", "airspeed_m_s", "throttle", "bank_deg",
               "heading_deg", "thermal"}
_THERMAL_KEYS = {"updraft_m_s", "radius_m", "rise_s"}


def _number(table: dict[str, Any], key: str, where: str, default: float | None = None
            ) -> float | None:
    value = table.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise PlanError(f"{where}{key}: must be a finite number, got {value!r}")
    return float(value)


def _unknown(table: dict[str, Any], allowed: set[str], where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise PlanError(f"{where}{extra[0]}: unknown key (allowed: {', '.join(sorted(allowed))})")


def _wind(data: Any) -> WindSpec:
    if not isinstance(data, dict):
        raise PlanError("wind: must be a table [wind]")
    _unknown(data, _WIND_KEYS, "wind.")
    if "turbulence" in data and "turbulence_w20_m_s" in data:
        raise PlanError("wind.turbulence: give turbulence or turbulence_w20_m_s, not both")
    w20 = _number(data, "turbulence_w20_m_s", "wind.", 0.0) or 0.0
    if "turbulence" in data:
        name = data["turbulence"]
        if name not in W20_BY_NAME_M_S:
            raise PlanError(f"wind.turbulence: must be one of {', '.join(W20_BY_NAME_M_S)}, "
                            f"got {name!r}")
        w20 = W20_BY_NAME_M_S[name]
    if not 0.0 <= w20 <= 40.0:
        raise PlanError(f"wind.turbulence_w20_m_s: must be within [0, 40] m/s, got {w20}")
    north, east, down, shear_n, shear_e = (
        _number(data, k, "wind.", 0.0) or 0.0
        for k in ("north_m_s", "east_m_s", "down_m_s", "shear_n_per_s", "shear_e_per_s"))
    for k, v in (("shear_n_per_s", shear_n), ("shear_e_per_s", shear_e)):
        if not abs(v) <= 0.1:  # 10 m/s per 100 m: beyond any boundary layer's mean shear
            raise PlanError(f"wind.{k}: must be within [-0.1, 0.1] (m/s)/m, got {v}")
    return WindSpec(north, east, down, w20, shear_n, shear_e)


def _phase(data: Any, where: str) -> Phase:
    if not isinstance(data, dict):
        raise PlanError(f"{where.rstrip('.')}: must be a table [[phase]]")
    _unknown(data, _PHASE_KEYS, where)
    if "kind" not in data:
        raise PlanError(f"{where}kind: required ({', '.join(KINDS)})")
    if "duration_s" not in data:
        raise PlanError(f"{where}duration_s: required")
    name = data.get("name", "")
    if not isinstance(name, str):
        raise PlanError(f"{where}name: must be a string")
    thermal = None
    if "thermal" in data:
        t = data["thermal"]
        if not isinstance(t, dict):
            raise PlanError(f"{where}thermal: must be a table {{updraft_m_s = .., radius_m = ..}}")
        _unknown(t, _THERMAL_KEYS, f"{where}thermal.")
        if "updraft_m_s" not in t:
            raise PlanError(f"{where}thermal.updraft_m_s: required")
        thermal = ThermalSpec(_number(t, "updraft_m_s", f"{where}thermal."),  # type: ignore[arg-type]
                              _number(t, "radius_m", f"{where}thermal.", 60.0),  # type: ignore[arg-type]
                              _number(t, "rise_s", f"{where}thermal.", 5.0))  # type: ignore[arg-type]
    try:
        return Phase(
            kind=str(data["kind"]),
            duration_s=_number(data, "duration_s", where),  # type: ignore[arg-type]
            name=name,
            airspeed_m_s=_number(data, "airspeed_m_s", where),
            throttle=_number(data, "throttle", where),
            bank_deg=_number(data, "bank_deg", where, 0.0),  # type: ignore[arg-type]
            heading_deg=_number(data, "heading_deg", where),
            thermal=thermal,
        )
    except PlanError as exc:
        raise PlanError(f"{where}{exc}") from None


def plan_from_dict(data: dict[str, Any]) -> Plan:
    """Build a :class:`Plan` from parsed TOML; errors name the key path (``phase[2].kind``)."""
    _unknown(data, _TOP_KEYS, "")
    phases_raw = data.get("phase", [])
    if not isinstance(phases_raw, list):
        raise PlanError("phase: must be an array of tables [[phase]]")
    phases = tuple(_phase(p, f"phase[{i}].") for i, p in enumerate(phases_raw, start=1))
    name = data.get("name", "plan")
    if not isinstance(name, str):
        raise PlanError("name: must be a string")
    return Plan(
        phases=phases,
        wind=_wind(data.get("wind", {})),
        name=name,
        start_altitude_agl_m=_number(data, "start_altitude_agl_m", "", 120.0),  # type: ignore[arg-type]
        start_heading_deg=_number(data, "start_heading_deg", "", 0.0),  # type: ignore[arg-type]
        start_airspeed_m_s=_number(data, "start_airspeed_m_s", "", 12.0),  # type: ignore[arg-type]
    )


def load_plan(path: str | Path) -> Plan:
    """Read and validate a TOML flight plan; every error is one line naming the file."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise PlanError(f"{path}: no such plan file") from None
    except OSError as exc:
        raise PlanError(f"{path}: cannot read the plan: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise PlanError(f"{path}: not a UTF-8 text file ({exc.reason})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PlanError(f"{path}: TOML syntax error: {exc}") from None
    try:
        return plan_from_dict(data)
    except PlanError as exc:
        raise PlanError(f"{path}: {exc}") from None


def _glide(v: float, heading: float) -> Phase:
    return Phase("glide", 30.0, f"glide {v:g} m/s", airspeed_m_s=v, heading_deg=heading)


def _cruise(thr: float, heading: float) -> Phase:
    return Phase("cruise", 30.0, f"cruise throttle {thr:g}", throttle=thr, heading_deg=heading)


DEFAULT_PLAN = Plan(
    name="default: glides 10-16 m/s, cruise at three throttles, thermal circles",
    start_altitude_agl_m=100.0,
    start_heading_deg=0.0,
    start_airspeed_m_s=12.0,
    wind=WindSpec(north_m_s=-1.5, east_m_s=2.6),
    phases=(
        Phase("cruise", 20.0, "cruise 12 m/s", airspeed_m_s=12.0, heading_deg=0.0),
        Phase("climb", 30.0, "climb 1", airspeed_m_s=13.0, throttle=0.9, heading_deg=0.0),
        _glide(10.0, 180.0),
        _glide(12.0, 0.0),
        _glide(14.0, 180.0),
        Phase("climb", 20.0, "climb 2", airspeed_m_s=13.0, throttle=0.9, heading_deg=0.0),
        _glide(16.0, 180.0),
        _cruise(0.55, 0.0),
        _cruise(0.60, 180.0),
        _cruise(0.65, 0.0),
        Phase("circle", 60.0, "thermal circles", airspeed_m_s=11.0, bank_deg=30.0,
              thermal=ThermalSpec(updraft_m_s=2.5, radius_m=60.0)),
        Phase("circle", 30.0, "left circles", airspeed_m_s=12.0, bank_deg=-25.0),
        Phase("cruise", 30.0, "cruise 10 m/s", airspeed_m_s=10.0, heading_deg=180.0),
    ),
)
"""The default plan (400 s, 3 m/s wind from 300 deg, no turbulence): four glides at
10, 12, 14 and 16 m/s on alternating headings, level legs at throttle 0.55, 0.60 and 0.65
(about 14, 16 and 17.5 m/s), two full-power climbs, right circles centred in a 2.5 m/s thermal,
left circles in still air, and airspeed-hold cruise legs at 12 and 10 m/s."""
