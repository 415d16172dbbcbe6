"""A campaign as data: its flights (log, aircraft, start time), the aircraft files, and the
analyses and their options, from a TOML manifest or a list of logs.

::

    [campaign]
    name = "cloud campaign 2026-07"
    analyses = ["info", "wind", "aero"]      # any of these; aero needs an aircraft file
    [wind]                                   # WindOptions fields (benchctl flight wind --set)
    smooth = true
    [[aircraft]]
    name = "glider-a"
    aircraft = "aircraft/glider-a.toml"      # paths relative to the manifest
    propulsion = "models/glider-a.json"      # optional: aero's cruise method
    [[flight]]
    log = "logs/f000.csv"
    aircraft = "glider-a"
    start_s = 0                              # optional: campaign time of the take-off
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchctl.errors import BenchctlError

ANALYSES = ("info", "wind", "aero")
_TOP = {"campaign", "wind", "aircraft", "flight"}


@dataclass(frozen=True)
class AircraftFiles:
    """An aircraft of the campaign: its aircraft TOML and, optionally, propulsion model."""

    name: str
    aircraft: Path
    propulsion: Path | None = None


@dataclass(frozen=True)
class FlightEntry:
    """One flight: its log, its aircraft's name (or None) and its campaign start time."""

    log: Path
    aircraft: str | None = None
    start_s: float | None = None


@dataclass(frozen=True)
class Manifest:
    name: str
    analyses: tuple[str, ...]
    flights: tuple[FlightEntry, ...]
    aircraft: dict[str, AircraftFiles] = field(default_factory=dict)
    wind_options: dict[str, Any] = field(default_factory=dict)
    smooth: bool = True

    def __post_init__(self) -> None:
        bad = [a for a in self.analyses if a not in ANALYSES]
        if bad or not self.analyses:
            raise BenchctlError(f"analyses: {bad or 'none'}: give one or more of "
                                f"{', '.join(ANALYSES)}")
        if not self.flights:
            raise BenchctlError("the campaign has no flight")
        for f in self.flights:
            if f.aircraft is not None and f.aircraft not in self.aircraft:
                raise BenchctlError(f"flight {f.log}: aircraft {f.aircraft!r} is not one of "
                                    f"the [[aircraft]] ({', '.join(self.aircraft) or 'none'})")


def _table(data: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise BenchctlError(f"{where}: [{key}] must be a table")
    return value


def _entries(data: dict[str, Any], key: str, where: str, allowed: set[str],
             required: set[str]) -> list[dict[str, Any]]:
    rows = data.get(key, [])
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise BenchctlError(f"{where}: [[{key}]] must be an array of tables")
    for i, r in enumerate(rows):
        unknown = sorted(set(r) - allowed)
        if unknown:
            raise BenchctlError(f"{where}: {key}[{i}]: unknown key {unknown[0]!r} (one of "
                                f"{', '.join(sorted(allowed))})")
        missing = sorted(required - set(r))
        if missing:
            raise BenchctlError(f"{where}: {key}[{i}]: missing {missing[0]!r}")
    return rows


def _aircraft(rows: list[dict[str, Any]], base: Path, where: str) -> dict[str, AircraftFiles]:
    out: dict[str, AircraftFiles] = {}
    for i, r in enumerate(rows):
        name = str(r["name"])
        if name in out:
            raise BenchctlError(f"{where}: aircraft[{i}]: name {name!r} given twice")
        paths = {k: base / str(r[k]) for k in ("aircraft", "propulsion") if k in r}
        for k, p in paths.items():
            if not p.is_file():
                raise BenchctlError(f"{where}: aircraft[{i}].{k}: {p}: no such file")
        out[name] = AircraftFiles(name, paths["aircraft"], paths.get("propulsion"))
    return out


def load_manifest(path: str | Path) -> Manifest:
    """The manifest at ``path``; a mistake is one :class:`BenchctlError` naming the file and
    the key."""
    where = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise BenchctlError(f"{where}: cannot read the manifest ({exc.strerror or exc})"
                            ) from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise BenchctlError(f"{where}: not a TOML manifest ({exc})") from None
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise BenchctlError(f"{where}: unknown table {unknown[0]!r} (one of "
                            f"{', '.join(sorted(_TOP))})")
    base = Path(path).resolve().parent
    camp = _table(data, "campaign", where)
    wind = dict(_table(data, "wind", where))
    aircraft = _aircraft(_entries(data, "aircraft", where, {"name", "aircraft", "propulsion"},
                                  {"name", "aircraft"}), base, where)
    flights = []
    for i, r in enumerate(_entries(data, "flight", where, {"log", "aircraft", "start_s"},
                                   {"log"})):
        log = base / str(r["log"])
        if not log.is_file():
            raise BenchctlError(f"{where}: flight[{i}].log: {log}: no such file")
        start = r.get("start_s")
        if start is not None and not isinstance(start, int | float):
            raise BenchctlError(f"{where}: flight[{i}].start_s: must be a number")
        flights.append(FlightEntry(log, r.get("aircraft"), None if start is None
                                   else float(start)))
    smooth = wind.pop("smooth", True)
    try:
        return Manifest(str(camp.get("name", Path(path).stem)),
                        tuple(camp.get("analyses", ("info", "wind"))), tuple(flights),
                        aircraft, wind, bool(smooth))
    except BenchctlError as exc:
        raise BenchctlError(f"{where}: {exc}") from None


def from_logs(logs: list[str], analyses: tuple[str, ...], aircraft: str | None = None,
              smooth: bool = True) -> Manifest:
    """A manifest of ``logs`` (each an existing file), all of one aircraft file or none."""
    missing = [p for p in logs if not Path(p).is_file()]
    if missing:
        raise BenchctlError(f"{missing[0]}: no such log file")
    planes = {}
    if aircraft is not None:
        if not Path(aircraft).is_file():
            raise BenchctlError(f"--aircraft {aircraft}: no such file")
        planes = {"aircraft": AircraftFiles("aircraft", Path(aircraft))}
    return Manifest("campaign", analyses, tuple(
        FlightEntry(Path(p), "aircraft" if planes else None) for p in logs), planes,
        smooth=smooth)
