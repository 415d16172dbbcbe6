"""Reader for thrust-stand CSV exports: RCbenchmark (Series 1580/1585/1780) and Tyto Robotics.

Both exports are comma-separated with one header row of ``Name (unit)`` cells. The format is
detected from the header content, never from the file name:

* ``rcbenchmark``: ``ESC signal (µs)`` and ``Motor Electrical Speed (RPM)`` and/or
  ``Motor Optical Speed (RPM)``; UTF-8 with BOM, a trailing empty column, torque logged as
  the (negative) reaction torque, thrust unit per the user's settings (N, kgf, gf, lbf).
* ``tyto``: ``Throttle (µs)`` and ``Rotation speed (rpm)``; quoted cells, one row per throttle
  step (steady-state average), torque header ``Torque (N⋅m)`` with U+22C5.

Headers are mapped by quantity (the name, case and spacing ignored) and by unit, after the
unit signs are normalised: micro U+00B5 / U+03BC -> ``u``, the products U+00B7 / U+22C5 /
``.`` / ``*`` / space are dropped (``N·m``, ``N⋅m``, ``N.m``, ``N m``, ``Nm`` are one unit).
Values are converted to SI with g0 = 9.80665 m/s^2 and 1 lbf = 4.4482216152605 N. A unit that
is not known for its quantity is refused, naming the column.

Speed: the RCbenchmark ``Motor Electrical Speed (RPM)`` is already the mechanical shaft speed
(the software divides the electrical speed by the motor pole pairs set by the user; see
``benchctl/data/reference/rcbenchmark-1585-photofoil/PROVENANCE.md``), so it is used as is.
The optical speed is used instead when the file has it and it is non-zero in some row (a probe
is fitted); it is 0 throughout when no probe is fitted.

Signs: ``thrust_n`` is positive for a pulling prop and ``torque_nm`` is the magnitude of the
torque the prop absorbs (positive when driven). Each is negated when its median over the kept
(powered) rows is negative, which turns the RCbenchmark reaction torque positive; each flip is
reported in :attr:`StandImport.notes`.

Rows that are not steady points are dropped and counted: blank rows, idle rows (rpm below
``min_rpm``) and repeated records of one step (time not later than the previous row's and the
same ESC signal). A time that merely fails to increase with a new ESC signal is kept: the
RCbenchmark time is an averaged sample time and need not increase strictly.
"""

from __future__ import annotations

import csv
import math
import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from benchctl.errors import BenchctlError

G0 = 9.80665
LBF_N = 4.4482216152605
OZF_N = LBF_N / 16.0
INCH_M = 0.0254
COLUMNS = ["airspeed_m_s", "rpm", "thrust_n", "torque_nm", "voltage_v", "current_a", "pwm_us",
           "n_samples"]

# normalised unit -> factor to SI, per quantity
_UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3},
    "pwm": {"us": 1.0},
    "rpm": {"rpm": 1.0, "rad/s": 60.0 / (2.0 * math.pi)},
    "thrust": {"n": 1.0, "kgf": G0, "gf": G0 / 1000.0, "lbf": LBF_N, "ozf": OZF_N},
    "torque": {"nm": 1.0, "nmm": 1e-3, "ncm": 1e-2, "kgfm": G0, "kgfcm": G0 / 100.0,
               "gfcm": G0 / 1e5, "ozfin": OZF_N * INCH_M, "lbfin": LBF_N * INCH_M,
               "lbfft": LBF_N * 0.3048},
    "voltage": {"v": 1.0, "mv": 1e-3},
    "current": {"a": 1.0, "ma": 1e-3},
}
# format -> target -> header names (normalised) in order of preference
_FORMATS: dict[str, dict[str, tuple[str, ...]]] = {
    "rcbenchmark": {
        "time": ("time",), "pwm": ("esc signal",),
        "rpm_optical": ("motor optical speed",), "rpm": ("motor electrical speed",),
        "thrust": ("thrust",), "torque": ("torque",),
        "voltage": ("voltage",), "current": ("current",),
    },
    "tyto": {
        "time": ("time",), "pwm": ("throttle",), "rpm": ("rotation speed",),
        "thrust": ("thrust",), "torque": ("torque",),
        "voltage": ("voltage",), "current": ("current",),
    },
}
_SIGNATURES = {
    "rcbenchmark": ("esc signal", ("motor electrical speed", "motor optical speed")),
    "tyto": ("throttle", ("rotation speed",)),
}
_OPTIONAL = {"torque": "torque_nm", "voltage": "voltage_v", "current": "current_a",
             "pwm": "pwm_us"}
_HEADER = re.compile(r"^(?P<name>.*?)\s*\((?P<unit>[^()]*)\)\s*$")


@dataclass(frozen=True)
class StandImport:
    """Steady points of one thrust-stand export, in SI.

    Attributes
    ----------
    source : str
        The file name.
    format : str
        ``"rcbenchmark"`` or ``"tyto"``.
    points : pandas.DataFrame
        Columns ``airspeed_m_s`` (0: static stand), ``rpm``, ``thrust_n``, ``torque_nm``,
        ``voltage_v``, ``current_a``, ``pwm_us`` (NaN where the file lacks the column) and
        ``n_samples`` (1 per row), one row per kept steady point, in file order.
    missing : tuple of str
        Point columns the file does not have, e.g. ``("torque_nm",)``: CP and eta_prop
        cannot be computed.
    dropped_rows : int
        Rows that are not steady points (see the module docstring); why is in ``notes``.
    notes : tuple of str
        Human-readable remarks: dropped rows, sign flips, the speed column used.
    lines : tuple of int
        The file line of each kept point (``points`` row k is line ``lines[k]``).
    dropped : tuple of (str, tuple of int)
        Why rows were dropped: (reason, file lines) per reason, e.g.
        ``("idle (rpm < 100)", (2, 23))``; the lines add up to ``dropped_rows``.
    """

    source: str
    format: str
    points: pd.DataFrame
    missing: tuple[str, ...]
    dropped_rows: int
    notes: tuple[str, ...]
    lines: tuple[int, ...] = ()
    dropped: tuple[tuple[str, tuple[int, ...]], ...] = ()


def normalise_unit(unit: str) -> str:
    """Canonical spelling of a unit: lower case, ``u`` for micro, no product signs/spaces.

    Examples: ``"µs"`` and ``"μs"`` -> ``"us"``; ``"N·m"``, ``"N⋅m"``, ``"N.m"``, ``"N m"``
    -> ``"nm"``; ``"RPM"`` -> ``"rpm"``.
    """
    u = unicodedata.normalize("NFKC", unit).replace("\u03bc", "u")  # NFKC maps U+00B5 to μ
    for sign in ("\u00b7", "\u22c5", "\u2219", "\u2022", ".", "*", "\u00d7", " "):
        u = u.replace(sign, "")
    return u.lower()


def parse_header(cell: str) -> tuple[str, str | None]:
    """``"Thrust (kgf)"`` -> ``("thrust", "kgf")``; name lower-cased with single spaces and the
    unit normalised (:func:`normalise_unit`); ``None`` unit when there are no parentheses."""
    text = unicodedata.normalize("NFKC", cell.replace("\ufeff", "")).strip()
    m = _HEADER.match(text)
    name, unit = (m["name"], normalise_unit(m["unit"])) if m else (text, None)
    return " ".join(name.lower().split()), unit


def _detect(path: Path, names: list[str]) -> str:
    present = set(names)
    for fmt, (pwm, speeds) in _SIGNATURES.items():
        if pwm in present and any(s in present for s in speeds):
            return fmt
    shown = ", ".join(repr(n) for n in names[:6] if n) + (", ..." if len(names) > 6 else "")
    raise BenchctlError(
        f"{path}: line 1: unknown thrust-stand format (header {shown}); expected RCbenchmark "
        "('ESC signal (µs)', 'Motor Electrical Speed (RPM)') or Tyto ('Throttle (µs)', "
        "'Rotation speed (rpm)') columns")


def _map_columns(path: Path, fmt: str, header: list[str]) -> dict[str, tuple[int, float, str]]:
    """target -> (column index, factor to SI, header text); unknown units refused."""
    parsed = [parse_header(h) for h in header]
    found: dict[str, tuple[int, float, str]] = {}
    for target, names in _FORMATS[fmt].items():
        quantity = "rpm" if target.startswith("rpm") else target
        for name in names:
            idx = next((i for i, (n, _) in enumerate(parsed) if n == name), None)
            if idx is None:
                continue
            unit = parsed[idx][1]
            factor = _UNITS[quantity].get(unit or "")
            if factor is None:
                raise BenchctlError(
                    f"{path}: column {header[idx].strip()!r}: unknown {quantity} unit "
                    f"{unit!r}; expected one of {', '.join(_UNITS[quantity])}")
            found[target] = (idx, factor, header[idx].strip())
            break
    if "thrust" not in found:
        raise BenchctlError(f"{path}: line 1: no thrust column (e.g. 'Thrust (N)')")
    return found


def _read_rows(path: Path) -> list[tuple[int, list[str]]]:
    try:
        with path.open(encoding="utf-8-sig", newline="") as fh:
            reader = csv.reader(fh)
            rows = [(reader.line_num, [c.strip() for c in row]) for row in reader]
    except OSError as exc:
        raise BenchctlError(f"{path}: cannot read ({exc.strerror})") from exc
    except (UnicodeDecodeError, csv.Error) as exc:
        raise BenchctlError(f"{path}: not a UTF-8 CSV file ({exc})") from exc
    return rows


def _number(path: Path, lineno: int, header: str, cell: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        value = math.nan
        why = "empty cell" if cell == "" else f"non-numeric value {cell!r}"
    else:
        why = f"non-finite value {cell!r}"
    if not math.isfinite(value):
        raise BenchctlError(f"{path}: line {lineno}: column {header!r}: {why}")
    return value


def read_thrust_stand_csv(path: str | Path, *, min_rpm: float = 100.0) -> StandImport:
    """Read an RCbenchmark or Tyto thrust-stand CSV export as SI steady points.

    Parameters
    ----------
    path : str or Path
        The CSV export (format detected from its header).
    min_rpm : float
        Rows below this speed are idle rows, not steady points, and are dropped.

    Returns
    -------
    StandImport
        Points, missing columns, dropped-row count and notes (rules in the module docstring).

    Raises
    ------
    BenchctlError
        One line naming the file and the line/column: unreadable or empty file, unknown
        header set, no thrust or speed column, an unknown unit, a non-numeric or empty cell
        in a used column, or no steady point left after dropping rows.
    """
    p = Path(path)
    rows = _read_rows(p)
    if not rows or not any(rows[0][1]):
        raise BenchctlError(f"{p}: line 1: empty file (no header row)")
    header_line, header = rows[0]
    while header and header[-1] == "":  # trailing comma -> empty last column
        header = header[:-1]
    fmt = _detect(p, [parse_header(h)[0] for h in header])
    cols = _map_columns(p, fmt, header)
    notes: list[str] = []
    blank = [n for n, r in rows[1:] if not any(r)]
    data = [(n, r) for n, r in rows[1:] if any(r)]
    if not data:
        raise BenchctlError(f"{p}: line {header_line + 1}: no data rows after the header")
    arr = _columns(p, cols, data)
    lines = np.asarray([n for n, _ in data])
    rpm = _speed(p, cols, arr, notes)
    dropped: dict[str, list[int]] = {}
    keep = _kept_rows(p, arr, rpm, lines, blank, min_rpm, notes, dropped)
    points = _points(arr, rpm, keep, notes)
    missing = tuple(name for key, name in _OPTIONAL.items() if key not in cols)
    if "torque_nm" in missing:
        notes.append("no torque column: CP, CQ and eta_prop cannot be computed")
    return StandImport(
        source=p.name, format=fmt, points=points[COLUMNS].reset_index(drop=True),
        missing=missing, dropped_rows=int(len(blank) + (~keep).sum()), notes=tuple(notes),
        lines=tuple(int(n) for n in lines[keep]),
        dropped=tuple((r, tuple(v)) for r, v in dropped.items()))


def _columns(p: Path, cols: dict[str, tuple[int, float, str]],
             data: list[tuple[int, list[str]]]) -> dict[str, np.ndarray]:
    """Every used column as SI floats (the unit factor applied); a bad cell names its line."""
    values: dict[str, list[float]] = {t: [] for t in cols}
    for lineno, row in data:
        for target, (idx, factor, text) in cols.items():
            cell = row[idx] if idx < len(row) else ""
            values[target].append(_number(p, lineno, text, cell) * factor)
    return {t: np.asarray(v, dtype=np.float64) for t, v in values.items()}


def _speed(p: Path, cols: dict[str, tuple[int, float, str]], arr: dict[str, np.ndarray],
           notes: list[str]) -> np.ndarray:
    """The rotor speed: the optical probe where it reads, else the ESC's electrical rpm."""
    if "rpm_optical" in arr and np.any(arr["rpm_optical"] != 0.0):
        notes.append(f"speed from {cols['rpm_optical'][2]!r} (optical probe)")
        return arr["rpm_optical"]
    if "rpm" in arr:
        if "rpm_optical" in arr:
            notes.append(f"speed from {cols['rpm'][2]!r}: optical speed is 0 (no probe)")
        return arr["rpm"]
    if "rpm_optical" in arr:
        return arr["rpm_optical"]
    raise BenchctlError(f"{p}: line 1: no speed column")


def _kept_rows(p: Path, arr: dict[str, np.ndarray], rpm: np.ndarray, lines: np.ndarray,
               blank: list[int], min_rpm: float, notes: list[str],
               dropped: dict[str, list[int]]) -> np.ndarray:
    """Rows that are steady points: not idle (rpm >= min_rpm), not a repeated record (time
    not later with the same ESC signal). Each dropped kind gets a note with its lines, and
    its lines in ``dropped`` (reason -> lines)."""
    idle = rpm < min_rpm
    keep = ~idle
    dup = np.zeros(len(lines), dtype=bool)
    if "time" in arr and "pwm" in arr:
        t, pwm = arr["time"], arr["pwm"]
        dup[1:] = (t[1:] <= t[:-1]) & (pwm[1:] == pwm[:-1])
        keep &= ~dup
    for reason, rows in (("blank line", blank),
                         (f"idle (rpm < {min_rpm:g})", lines[idle].tolist()),
                         ("repeated record", lines[dup & ~idle].tolist())):
        if rows:
            dropped[reason] = [int(n) for n in rows]
    if blank:
        notes.append(f"dropped {len(blank)} blank row(s) (line {', '.join(map(str, blank))})")
    if idle.any():
        notes.append(f"dropped {int(idle.sum())} idle row(s) with rpm < {min_rpm:g} "
                     f"(line {', '.join(map(str, lines[idle]))})")
    if (dup & ~idle).any():
        notes.append(f"dropped {int((dup & ~idle).sum())} repeated record(s) (time not later, "
                     f"same ESC signal; line {', '.join(map(str, lines[dup & ~idle]))})")
    if not keep.any():
        raise BenchctlError(
            f"{p}: no steady points: all {len(lines)} data rows have rpm < {min_rpm:g} "
            "or repeat a step")
    return keep


def _points(arr: dict[str, np.ndarray], rpm: np.ndarray, keep: np.ndarray,
            notes: list[str]) -> pd.DataFrame:
    """The kept rows as static steady points (airspeed 0); NaN for a column the file lacks;
    thrust and torque signs flipped where the powered rows' median is negative."""
    n = int(keep.sum())
    nan = np.full(n, np.nan)
    points = pd.DataFrame({
        "airspeed_m_s": np.zeros(n),
        "rpm": rpm[keep],
        "thrust_n": arr["thrust"][keep],
        "torque_nm": arr["torque"][keep] if "torque" in arr else nan,
        "voltage_v": arr["voltage"][keep] if "voltage" in arr else nan.copy(),
        "current_a": arr["current"][keep] if "current" in arr else nan.copy(),
        "pwm_us": arr["pwm"][keep] if "pwm" in arr else nan.copy(),
        "n_samples": np.ones(n, dtype=np.int64),
    })
    for col, what in (("thrust_n", "thrust"), ("torque_nm", "torque (reaction torque logged)")):
        if points[col].notna().any() and float(np.nanmedian(points[col])) < 0.0:
            points[col] = -points[col]
            notes.append(f"{what} sign flipped: median of the powered rows was negative")
    return points
