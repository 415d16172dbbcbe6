"""A flight campaign for tests and benchmarks: N simulated flights of several aircraft in a
known wind field that varies with the time of day and the altitude (issue 22).

The mean wind of the campaign (NED, m/s), at campaign time ``t`` (s) and altitude above
ground ``h`` (m)::

    w_h(t, h) = R(veer * t) (w0 + shear (h - h0)),   R(a) the rotation by a (clockwise,
                                                       seen from above: the wind veers)

a linear shear with height and a steady veer with time: the simplest field with both
dependences, so that a campaign's per-altitude and per-time estimates have a truth to meet.
Each flight (:func:`campaign_flights`) flies the default plan's manoeuvres (glides, level legs,
climbs, circles; :data:`hw_sim.flight.DEFAULT_PLAN`, without its thermal, with a climb before
and after the circles) repeated to its duration, from its own start altitude, in the field of
its middle time: ``w_h(t_mid, h)`` at every height ``h`` it flies through (a 10-minute flight
climbs 150-460 m; the simulator's wind shear, :class:`hw_sim.flight.WindSpec`), the veer
within the flight left out (under 2 degrees either side of its middle).
Aircraft differ in mass and polar (:data:`AIRCRAFT`). :func:`write_campaign` writes each log
(canonical CSV), each aircraft's TOML, the truth table and a campaign manifest
(:func:`write_manifest`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hw_sim.flight import DEFAULT_PLAN, Phase, Plan, SimConfig, WindSpec, simulate
from hw_sim.flight.aircraft import Airframe
from hw_sim.flight.output import aircraft_toml
from models.aero import Polar


@dataclass(frozen=True)
class WindFieldTruth:
    """The campaign's mean wind ``w_h(t, h)`` (module docstring)."""

    north0_m_s: float = -1.5
    east0_m_s: float = 2.5
    shear_n_per_m: float = 0.004
    shear_e_per_m: float = 0.008
    h0_m: float = 100.0
    veer_deg_per_h: float = 20.0

    def at(self, t_s: float, h_m: float) -> tuple[float, float]:
        """The horizontal wind (north, east; m/s) at campaign time ``t_s`` and height
        ``h_m``."""
        n = self.north0_m_s + self.shear_n_per_m * (h_m - self.h0_m)
        e = self.east0_m_s + self.shear_e_per_m * (h_m - self.h0_m)
        return self._rotated(t_s, n, e)

    def shear_at(self, t_s: float) -> tuple[float, float]:
        """The shear ``d w_h / dh`` (north, east; (m/s)/m) at campaign time ``t_s``: the
        height gradient, veered with the wind."""
        return self._rotated(t_s, self.shear_n_per_m, self.shear_e_per_m)

    def _rotated(self, t_s: float, n: float, e: float) -> tuple[float, float]:
        a = math.radians(self.veer_deg_per_h * t_s / 3600.0)
        return n * math.cos(a) - e * math.sin(a), n * math.sin(a) + e * math.cos(a)


#: the campaign's aircraft: the field study's 1.5 kg glider and two variants
AIRCRAFT: dict[str, Airframe] = {
    "glider-a": Airframe(),
    "glider-b": Airframe(mass_kg=1.8, polar=Polar.from_degrees(cl0=0.30, cla_per_deg=0.042,
                                                               cd0=0.022, k=0.19)),
    "glider-c": Airframe(mass_kg=1.3, polar=Polar.from_degrees(cl0=0.26, cla_per_deg=0.040,
                                                               cd0=0.016, k=0.22)),
}


@dataclass(frozen=True)
class FlightSpec:
    """One flight of the campaign: its name, aircraft, seed, campaign start time (s),
    start altitude (m above ground), duration (s), and the wind it flies in (the truth): the
    field's at its middle time, ``wind`` at the start altitude and the shear with height
    there (:meth:`wind_at`; the veer within one flight, under 2 degrees either side of its
    middle for 10 minutes, is left out)."""

    name: str
    aircraft: str
    seed: int
    start_s: float
    altitude_m: float
    duration_s: float
    wind_n_m_s: float
    wind_e_m_s: float
    shear_n_per_s: float = 0.0
    shear_e_per_s: float = 0.0

    def wind_at(self, height_m: float) -> tuple[float, float]:
        """The flight's horizontal wind (north, east; m/s) at a height above ground."""
        dh = height_m - self.altitude_m
        return self.wind_n_m_s + self.shear_n_per_s * dh, self.wind_e_m_s + self.shear_e_per_s * dh

    def plan(self) -> Plan:
        """The default plan's manoeuvres, without the thermal and with a climb before and
        after the circles, repeated to the duration."""
        block = [dataclasses.replace(p, thermal=None) for p in DEFAULT_PLAN.phases]
        # without the thermal the circles sink: climb before and after them
        climb = Phase("climb", 30.0, "climb 3", airspeed_m_s=13.0, throttle=0.9,
                      heading_deg=0.0)
        block.insert(-3, climb)
        block.insert(-2, climb)
        phases: list[Phase] = []
        total = 0.0
        while total < self.duration_s - 1e-9:
            p = block[len(phases) % len(block)]
            d = min(p.duration_s, self.duration_s - total)
            phases.append(dataclasses.replace(p, duration_s=d))
            total += d
        return dataclasses.replace(
            DEFAULT_PLAN, name=f"campaign flight {self.name}",
            start_altitude_agl_m=self.altitude_m, phases=tuple(phases),
            wind=WindSpec(north_m_s=self.wind_n_m_s, east_m_s=self.wind_e_m_s,
                          shear_n_per_s=self.shear_n_per_s, shear_e_per_s=self.shear_e_per_s))


def campaign_flights(n: int, field: WindFieldTruth | None = None, duration_s: float = 600.0,
                     spacing_s: float = 900.0,
                     altitudes_m: tuple[float, float] = (120.0, 400.0),
                     aircraft: tuple[str, ...] = tuple(AIRCRAFT), seed: int = 0
                     ) -> list[FlightSpec]:
    """``n`` flights, one every ``spacing_s`` of campaign time, the aircraft in turn, start
    altitudes drawn uniformly in ``altitudes_m`` (seeded; from 120 m, since the heavy
    ``glider-b`` sinks to about 30 m above ground from an 80 m start), each in the field's
    wind at its middle time, sheared with height as the field is."""
    if n < 1 or duration_s <= 0 or spacing_s <= 0:
        raise ValueError("n must be >= 1, duration_s and spacing_s > 0")
    unknown = [a for a in aircraft if a not in AIRCRAFT]
    if unknown:
        raise ValueError(f"unknown aircraft {unknown} (known: {', '.join(AIRCRAFT)})")
    f = field or WindFieldTruth()
    rng = np.random.default_rng(seed)
    heights = rng.uniform(*altitudes_m, size=n)
    out = []
    for k in range(n):
        t0, h = k * spacing_s, round(float(heights[k]), 1)
        wn, we = f.at(t0 + duration_s / 2, h)
        sn, se = f.shear_at(t0 + duration_s / 2)
        out.append(FlightSpec(f"f{k:03d}", aircraft[k % len(aircraft)], seed * 100_000 + k, t0,
                              h, duration_s, wn, we, sn, se))
    return out


def write_flight(spec: FlightSpec, folder: Path) -> Path:
    """Simulate one flight and write its canonical log CSV (``<name>.csv``)."""
    run = simulate(spec.plan(), SimConfig(airframe=AIRCRAFT[spec.aircraft]), seed=spec.seed)
    path = folder / f"{spec.name}.csv"
    run.log.to_csv(path, float_format="%.9g", index_label="time_s")
    return path


def write_manifest(folder: str | Path, flights: list[FlightSpec],
                   field: WindFieldTruth | None = None) -> Path:
    """Each aircraft's TOML (``aircraft/``), the truth (``truth.json``: the field, every
    flight's spec, and each aircraft's polar and the pitot's true airspeed scale) and
    ``campaign.toml``, the manifest ``benchctl campaign run --manifest`` reads (with the
    receiver's GPS latency as its wind option), for flights whose logs are (or will be) in
    ``logs/``; returns the manifest."""
    root = Path(folder)
    (root / "aircraft").mkdir(parents=True, exist_ok=True)
    planes = sorted({f.aircraft for f in flights})
    sensors = SimConfig().sensors
    # the receiver's velocity latency, as a user states it from the receiver's data sheet:
    # left at the filter's 0 s, the 0.1 s lag biased every flight's pitot scale by 1.2 %
    # (3 sigma; 0.9734 against 1 / 1.04 = 0.9615 on f000) and its polar by about 2.5 %
    lines = ['[campaign]', 'name = "simulated campaign (hw_sim.campaign)"',
             'analyses = ["info", "wind", "aero"]', '', '[wind]',
             f'gps_latency_s = {sensors.gps_latency_s:g}', '']
    for name in planes:
        (root / "aircraft" / f"{name}.toml").write_text(
            aircraft_toml(SimConfig(airframe=AIRCRAFT[name])), encoding="utf-8")
        lines += ['[[aircraft]]', f'name = "{name}"', f'aircraft = "aircraft/{name}.toml"', '']
    for f in flights:
        lines += ['[[flight]]', f'log = "logs/{f.name}.csv"', f'aircraft = "{f.aircraft}"',
                  f'start_s = {f.start_s:g}', '']
    truth = {"field": dataclasses.asdict(field or WindFieldTruth()),
             "home_alt_m": SimConfig().home_alt_m,  # altitudes above are above this ground
             "aircraft": {name: {**dataclasses.asdict(AIRCRAFT[name].polar),
                                 "mass_kg": AIRCRAFT[name].mass_kg,
                                 "airspeed_scale": 1.0 / sensors.pitot_scale}
                          for name in planes},
             "flights": [dataclasses.asdict(f) for f in flights]}
    (root / "truth.json").write_text(json.dumps(truth, indent=1), encoding="utf-8")
    manifest = root / "campaign.toml"
    manifest.write_text("\n".join(lines), encoding="utf-8")
    return manifest


def write_campaign(folder: str | Path, flights: list[FlightSpec],
                   field: WindFieldTruth | None = None) -> Path:
    """Simulate and write every flight's log (``logs/``), then :func:`write_manifest`."""
    (Path(folder) / "logs").mkdir(parents=True, exist_ok=True)
    for f in flights:
        write_flight(f, Path(folder) / "logs")
    return write_manifest(folder, flights, field)
