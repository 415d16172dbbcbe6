"""Paparazzi CSV exports (tab separated, ``MESSAGE:field`` columns) to a FlightLog.

The Paparazzi log tools export telemetry as one tab-separated table: a ``Time`` column
(s since boot), then one column per ``MESSAGE:field`` in the message's own wire unit, every
row holding the last received value of each field (sample-and-hold at the export rate).
Units are those of the Paparazzi telemetry definitions [PPRZLINK]_ (``messages.xml``), and the
legacy ``BAT``/``ENERGY`` messages of older Paparazzi releases [PPRZ-OLD]_.

Mapping (first match wins for each canonical column; ``pi/1800`` turns decidegrees to rad):

==================  ======================================  ===============================
canonical           Paparazzi field (unit)                  conversion
==================  ======================================  ===============================
gyro_x/y/z          IMU_GYRO:gp/gq/gr (rad/s)               as is
                    IMU_GYRO_SCALED:gp/gq/gr (2^-12 rad/s)  x / 4096
                    BODY_RATES_ACCEL:p/q/r (rad/s)          as is
accel_x/y/z         IMU_ACCEL:ax/ay/az (m/s^2)              as is (level: az ~ -9.81)
                    IMU_ACCEL_SCALED:ax/ay/az (2^-10 m/s^2) x / 1024
                    BODY_RATES_ACCEL:ax/ay/az (2^-10 m/s^2) x / 1024
roll/pitch/yaw      ATTITUDE:phi/theta/psi (rad)            as is
                    AHRS_EULER:phi/theta/psi (rad)          as is
vn, ve              GPS:speed (cm/s), GPS:course (decideg,  vn = speed/100 cos(course pi/1800)
                    clockwise from north); also GPS_LLA     ve = speed/100 sin(course pi/1800)
vd                  GPS:climb (cm/s, up); also GPS_LLA      vd = -climb / 100
lat_deg, lon_deg    GPS_lat(deg), GPS_long(deg) (export)    as is
                    GPS_INT:lat/lon, GPS_LLA:lat/lon        x * 1e-7
                    (1e-7 deg)
alt_m               GPS:alt (mm; cm before Paparazzi 5)     x / 1000 (``gps_alt_unit="cm"``:
                                                            x / 100)
                    GPS_INT:hmsl, GPS_LLA:hmsl (mm)         x / 1000
airspeed_m_s        AIR_DATA:tas (m/s)                      as is
                    AIR_DATA:airspeed (m/s, EAS) with       EAS sqrt(rho0 / rho),
                    AIR_DATA:pressure (Pa), :temp (degC)    rho = p / (R (T + 273.15))
                    AIR_DATA:airspeed alone                 as is (EAS taken as TAS; noted)
                    AIRSPEED:airspeed (m/s)                 as is
aoa                 AOA:angle (rad)                         as is
baro_alt_m          AIR_DATA:amsl_baro (m)                  as is
static_pressure_pa  AIR_DATA:pressure (Pa)                  as is
air_temp_k          AIR_DATA:temp (degC)                    + 273.15
voltage_v           ENERGY:voltage (V); ENERGY:bat (V, old) as is
                    BAT:voltage (0.1 V)                     x / 10
current_a           ENERGY:current, ENERGY:amp, BAT:amps    as is
                    (A)
rpm                 ESC:rpm (rev/min)                       as is
throttle            ENERGY:throttle (%)                     x / 100
                    BAT:throttle (pprz, MAX_PPRZ = 9600)    x / 9600
==================  ======================================  ===============================

rho0 = 1.225 kg/m^3 and the density come from :mod:`models.atmosphere`. Fields with no
canonical column (``IMU_MAG``, ``WIND_INFO_RET``, ``UTC``...) are listed in
``attrs["unused"]``.

Sample-and-hold: the export repeats the last GPS fix on every row (the ENAC flight: 20 Hz
rows, GPS at ~5 Hz). For each message group named in ``held`` (default ``("gps",)``) a row is
a fresh sample when any of the group's columns differs from the previous row (NaN equal to
NaN); repeated rows become NaN, so the FlightLog carries each GPS sample once. A fix that is
bit-identical to the previous one (standing still) cannot be told from a repeat and is dropped
too; the count is stated in ``attrs["sources"]``.

References
----------
.. [PPRZLINK] Paparazzi UAV, ``pprzlink/message_definitions/v1.0/messages.xml`` (telemetry
   class: GPS id 8, ATTITUDE 6, ENERGY 12, GPS_LLA 59, AOA 69, GPS_INT 155, IMU_GYRO 200,
   IMU_ACCEL 202, AIR_DATA 222, ESC 245), https://github.com/paparazzi/pprzlink
.. [PPRZ-OLD] Paparazzi UAV, ``conf/messages.xml`` of releases before pprzlink 2 (BAT id 12:
   voltage uint8 in 0.1 V, throttle in pprz units; GPS:alt in cm),
   https://github.com/paparazzi/paparazzi
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from estimation.logs.errors import log_error
from estimation.logs.frame import make_frame
from estimation.logs.textio import header_line, read_bytes, read_table, split_header
from models.atmosphere import RHO0_KG_M3, air_density

FORMAT = "paparazzi-csv"
MAX_PPRZ = 9600.0
"""Full scale of a Paparazzi command (``MAX_PPRZ`` in ``sw/include/paparazzi.h``)."""
DECIDEG = np.pi / 1800.0

HOLD_GROUPS: dict[str, tuple[str, ...]] = {
    "gps": ("vn", "ve", "vd", "lat_deg", "lon_deg", "alt_m"),
    "imu": ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"),
    "attitude": ("roll", "pitch", "yaw"),
    "air_data": ("airspeed_m_s", "baro_alt_m", "static_pressure_pa", "air_temp_k"),
    "aoa": ("aoa",),
    "battery": ("voltage_v", "current_a", "throttle"),
    "rpm": ("rpm",),
}
"""Message groups for sample-and-hold detection (``held=``)."""


@dataclass(frozen=True)
class Rule:
    """Canonical ``columns`` from Paparazzi ``fields`` through ``convert`` (arrays in field
    order -> arrays in column order); ``source`` describes it for ``attrs["sources"]``: one
    string for all columns, or one per column."""

    columns: tuple[str, ...]
    fields: tuple[str, ...]
    convert: Callable[..., tuple[np.ndarray, ...]]
    source: str | tuple[str, ...]

    def source_of(self, column: str) -> str:
        """The description of one of :attr:`columns`."""
        if isinstance(self.source, str):
            return self.source
        return self.source[self.columns.index(column)]


def _same(*x: np.ndarray) -> tuple[np.ndarray, ...]:
    return x


def _scale(k: float) -> Callable[..., tuple[np.ndarray, ...]]:
    return lambda *x: tuple(v * k for v in x)


def _course_speed(speed: np.ndarray, course: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = speed / 100.0
    return v * np.cos(course * DECIDEG), v * np.sin(course * DECIDEG)


def _eas_to_tas(eas: np.ndarray, p: np.ndarray, t_c: np.ndarray) -> tuple[np.ndarray]:
    t_k = t_c + 273.15
    ok = np.isfinite(p) & np.isfinite(t_k) & (p > 0) & (t_k > 0)
    rho = np.full(eas.shape, np.nan)
    if ok.any():
        rho[ok] = air_density(p[ok], t_k[ok])
    return (eas * np.sqrt(RHO0_KG_M3 / rho),)


def _xyz(msg: str, names: str, unit: str, k: float | None, cols: tuple[str, ...]) -> Rule:
    fields = tuple(f"{msg}:{n}" for n in names.split())
    conv = _same if k is None else _scale(k)
    how = "as is" if k is None else f"x {k:g}"
    return Rule(cols, fields, conv, tuple(f"{f} ({unit}), {how}" for f in fields))


GYRO = ("gyro_x", "gyro_y", "gyro_z")
ACCEL = ("accel_x", "accel_y", "accel_z")
EULER = ("roll", "pitch", "yaw")


def rules(gps_alt_unit: str = "mm") -> tuple[Rule, ...]:
    """The mapping table of the module docstring, in priority order."""
    alt_k = {"mm": 1e-3, "cm": 1e-2}[gps_alt_unit]
    out: list[Rule] = [
        _xyz("IMU_GYRO", "gp gq gr", "rad/s", None, GYRO),
        _xyz("IMU_GYRO_SCALED", "gp gq gr", "2^-12 rad/s", 1 / 4096, GYRO),
        _xyz("BODY_RATES_ACCEL", "p q r", "rad/s", None, GYRO),
        _xyz("IMU_ACCEL", "ax ay az", "m/s^2", None, ACCEL),
        _xyz("IMU_ACCEL_SCALED", "ax ay az", "2^-10 m/s^2", 1 / 1024, ACCEL),
        _xyz("BODY_RATES_ACCEL", "ax ay az", "2^-10 m/s^2", 1 / 1024, ACCEL),
        _xyz("ATTITUDE", "phi theta psi", "rad", None, EULER),
        _xyz("AHRS_EULER", "phi theta psi", "rad", None, EULER),
    ]
    for msg in ("GPS", "GPS_LLA"):
        out.append(Rule(("vn", "ve"), (f"{msg}:speed", f"{msg}:course"), _course_speed,
                        tuple(f"{msg}:speed (cm/s) with {msg}:course (decideg, clockwise from "
                              f"north): speed/100 {fn}(course pi/1800)" for fn in ("cos", "sin"))))
        out.append(Rule(("vd",), (f"{msg}:climb",), _scale(-0.01),
                        f"{msg}:climb (cm/s, up): -climb/100"))
    out += [
        Rule(("lat_deg", "lon_deg"), ("GPS_lat(deg)", "GPS_long(deg)"), _same,
             ("GPS_lat(deg) (deg, computed by the export), as is",
              "GPS_long(deg) (deg, computed by the export), as is")),
        Rule(("lat_deg", "lon_deg"), ("GPS_INT:lat", "GPS_INT:lon"), _scale(1e-7),
             ("GPS_INT:lat (1e-7 deg), x 1e-7", "GPS_INT:lon (1e-7 deg), x 1e-7")),
        Rule(("lat_deg", "lon_deg"), ("GPS_LLA:lat", "GPS_LLA:lon"), _scale(1e-7),
             ("GPS_LLA:lat (1e-7 deg), x 1e-7", "GPS_LLA:lon (1e-7 deg), x 1e-7")),
        Rule(("alt_m",), ("GPS:alt",), _scale(alt_k),
             f"GPS:alt ({gps_alt_unit}, above MSL), x {alt_k:g}"),
        Rule(("alt_m",), ("GPS_INT:hmsl",), _scale(1e-3), "GPS_INT:hmsl (mm), x 0.001"),
        Rule(("alt_m",), ("GPS_LLA:hmsl",), _scale(1e-3), "GPS_LLA:hmsl (mm), x 0.001"),
        Rule(("airspeed_m_s",), ("AIR_DATA:tas",), _same, "AIR_DATA:tas (m/s, TAS), as is"),
        Rule(("airspeed_m_s",), ("AIR_DATA:airspeed", "AIR_DATA:pressure", "AIR_DATA:temp"),
             _eas_to_tas, "AIR_DATA:airspeed (m/s, EAS) to TAS: EAS sqrt(rho0/rho), rho from "
             "AIR_DATA:pressure (Pa) and AIR_DATA:temp (degC)"),
        Rule(("airspeed_m_s",), ("AIR_DATA:airspeed",), _same,
             "AIR_DATA:airspeed (m/s, EAS per messages.xml) taken as TAS: no AIR_DATA:pressure "
             "and AIR_DATA:temp for the density correction (TAS/EAS = sqrt(rho0/rho), +0.7 % "
             "at 150 m ISA)"),
        Rule(("airspeed_m_s",), ("AIRSPEED:airspeed",), _same, "AIRSPEED:airspeed (m/s), as is"),
        Rule(("aoa",), ("AOA:angle",), _same, "AOA:angle (rad, vane), as is"),
        Rule(("baro_alt_m",), ("AIR_DATA:amsl_baro",), _same, "AIR_DATA:amsl_baro (m), as is"),
        Rule(("static_pressure_pa",), ("AIR_DATA:pressure",), _same,
             "AIR_DATA:pressure (Pa), as is"),
        Rule(("air_temp_k",), ("AIR_DATA:temp",), lambda x: (x + 273.15,),
             "AIR_DATA:temp (degC), + 273.15"),
        Rule(("voltage_v",), ("ENERGY:voltage",), _same, "ENERGY:voltage (V), as is"),
        Rule(("voltage_v",), ("ENERGY:bat",), _same, "ENERGY:bat (V, old ENERGY), as is"),
        Rule(("voltage_v",), ("BAT:voltage",), _scale(0.1), "BAT:voltage (0.1 V), x 0.1"),
        Rule(("current_a",), ("ENERGY:current",), _same, "ENERGY:current (A), as is"),
        Rule(("current_a",), ("ENERGY:amp",), _same, "ENERGY:amp (A, old ENERGY), as is"),
        Rule(("current_a",), ("BAT:amps",), _same, "BAT:amps (A), as is"),
        Rule(("rpm",), ("ESC:rpm",), _same, "ESC:rpm (rev/min), as is"),
        Rule(("throttle",), ("ENERGY:throttle",), _scale(0.01), "ENERGY:throttle (%), x 0.01"),
        Rule(("throttle",), ("BAT:throttle",), _scale(1 / MAX_PPRZ),
             "BAT:throttle (pprz), / 9600 (MAX_PPRZ)"),
    ]
    return tuple(out)


def fresh_rows(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """Rows where any of ``arrays`` differs from the previous row (NaN equals NaN); the
    first row is always fresh. The sample-and-hold test."""
    stack = np.column_stack(arrays)
    a, b = stack[1:], stack[:-1]
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    return np.concatenate(([True], ~same.all(axis=1)))


def is_paparazzi_header(names: Sequence[str]) -> bool:
    """A Paparazzi export header: a ``Time`` column and ``MESSAGE:field`` names."""
    return any(n.lower() == "time" for n in names) and any(":" in n for n in names)


def _choose(table_rules: tuple[Rule, ...], present: set[str]
            ) -> tuple[list[Rule], dict[str, str]]:
    """The first complete rule for each column, and why each other column has none."""
    chosen: list[Rule] = []
    missing: dict[str, str] = {}
    for rule in table_rules:
        if any(c in {c2 for r in chosen for c2 in r.columns} for c in rule.columns):
            continue
        if all(f in present for f in rule.fields):
            chosen.append(rule)
    done = {c for r in chosen for c in r.columns}
    for rule in table_rules:
        for c in rule.columns:
            if c in done or c in missing:
                continue
            looked = [r for r in table_rules if c in r.columns]
            partial = [r for r in looked if any(f in present for f in r.fields)]
            if partial:
                has = [f for f in partial[0].fields if f in present]
                lacks = [f for f in partial[0].fields if f not in present]
                missing[c] = (f"incomplete Paparazzi fields: {', '.join(lacks)} missing "
                              f"(has {', '.join(has)})")
            else:
                wanted = ", ".join(r.fields[0] for r in looked)
                missing[c] = f"no Paparazzi field for it (looked for {wanted})"
    return chosen, missing


def read_paparazzi(path: str | Path, data: bytes | None = None, *,
                   held: Sequence[str] = ("gps",), gps_alt_unit: str = "mm") -> pd.DataFrame:
    """Read a Paparazzi CSV export into a FlightLog.

    Parameters
    ----------
    path : str or Path
        The export (tab separated, header ``Time`` then ``MESSAGE:field`` names).
    data : bytes, optional
        Its content, if already read.
    held : sequence of str, optional
        Message groups (:data:`HOLD_GROUPS`) whose sample-and-hold repeats are turned into
        NaN; default ``("gps",)``.
    gps_alt_unit : {"mm", "cm"}
        Unit of ``GPS:alt`` (mm in current Paparazzi, cm before).

    Returns
    -------
    pandas.DataFrame
        A FlightLog; ``attrs["unused"]`` lists the fields that have no canonical column.

    Raises
    ------
    LogError
        Missing/empty/truncated-header file, no ``Time`` column, no known field, a
        non-numeric cell of a used field, non-increasing time, an unknown ``held`` group.
    """
    if gps_alt_unit not in ("mm", "cm"):
        raise log_error(path, f"gps_alt_unit must be 'mm' or 'cm', got {gps_alt_unit!r}")
    unknown = [g for g in held if g not in HOLD_GROUPS]
    if unknown:
        raise log_error(path, f"unknown held group {unknown[0]!r} (known: "
                        f"{', '.join(HOLD_GROUPS)})")
    raw = read_bytes(path) if data is None else data
    names = split_header(header_line(raw, path), "\t", path)
    time_col = next((n for n in names if n.lower() == "time"), None)
    if time_col is None:
        raise log_error(path, "line 1 (header): no Time column (a Paparazzi export starts "
                        "with Time, then MESSAGE:field columns)")
    chosen, missing = _choose(rules(gps_alt_unit), set(names))
    if not chosen:
        raise log_error(path, "no known Paparazzi message field in the header (looked for "
                        "IMU_GYRO, IMU_ACCEL, ATTITUDE, GPS, AIR_DATA, AOA, ENERGY, ...)")
    used = [time_col] + sorted({f for r in chosen for f in r.fields}, key=names.index)
    table = read_table(path, raw, "\t", used)
    cols: dict[str, np.ndarray] = {}
    sources: dict[str, str] = {}
    for rule in chosen:
        outs = rule.convert(*(table.data[f].to_numpy() for f in rule.fields))
        for c, v in zip(rule.columns, outs, strict=True):
            cols[c] = np.asarray(v, dtype=np.float64)
            sources[c] = rule.source_of(c)
    n = len(table.data)
    for group in held:
        members = [c for c in HOLD_GROUPS[group] if c in cols]
        if not members:
            continue
        fresh = fresh_rows([cols[c] for c in members])
        for c in members:
            cols[c] = np.where(fresh, cols[c], np.nan)
            sources[c] += (f"; sample-and-hold repeats removed ({int(fresh.sum())} fresh "
                           f"{group} samples of {n} rows)")
    df = make_frame(table.data[time_col].to_numpy(), cols, fmt=FORMAT, path=path,
                    sources=sources, gaps=table.gaps, missing=missing, where=table.lines,
                    label="line")
    df.attrs["unused"] = [f for f in names if f not in used]
    return df
