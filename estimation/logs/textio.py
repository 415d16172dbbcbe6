"""Delimited text tables (the canonical CSV, Paparazzi exports): load, check, locate errors.

Shared by :mod:`estimation.logs.canonical` and :mod:`estimation.logs.paparazzi`. The parse is
``pandas.read_csv`` (C engine, float64). Around it, vectorised numpy passes over the bytes
map data rows to file lines (for the error messages) and make sure every line has the
header's number of fields: the parser alone would pad a short line with NaN. A last line
without its newline is taken as a write cut short: it is dropped and documented as a
``"truncated"`` gap (a cut inside a number would otherwise give a wrong value silently).
A non-numeric cell is located (line, column) by re-reading the columns as text.
"""

from __future__ import annotations

import csv
import difflib
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from estimation.logs.errors import LogError, log_error, open_log

NA_VALUES = ("", "nan", "NaN", "NAN", "-nan", "NA", "N/A")
"""Cells read as "no sample"; anything else that is not a number is an error."""

_BOM = b"\xef\xbb\xbf"


@dataclass(frozen=True)
class Table:
    """A numeric table read from text.

    Attributes
    ----------
    header : tuple of str
        All column names of the file, stripped.
    data : pandas.DataFrame
        The requested columns as float64 (NaN = empty cell), default RangeIndex.
    lines : ndarray of int
        1-based file line of each data row.
    gaps : list of dict
        ``"truncated"`` entry when the last line was dropped.
    """

    header: tuple[str, ...]
    data: pd.DataFrame
    lines: np.ndarray
    gaps: list[dict]


def read_bytes(path: str | Path) -> bytes:
    """The file's bytes; :class:`LogError` for a missing, unreadable or empty file."""
    with open_log(path) as fh:
        data = fh.read()
    if not data:
        raise log_error(path, "empty file")
    return data


def header_line(data: bytes, path: object) -> str:
    """The first line decoded as UTF-8 (BOM and line end removed)."""
    if data.startswith(_BOM):
        data = data[len(_BOM):]
    end = data.find(b"\n")
    raw = data if end < 0 else data[:end]
    try:
        return raw.rstrip(b"\r").decode("utf-8")
    except UnicodeDecodeError:
        raise log_error(path, "line 1 (header) is not UTF-8 text: not a text log") from None


def split_header(line: str, sep: str, path: object) -> tuple[str, ...]:
    """Column names of a header line; :class:`LogError` for an empty or repeated name."""
    names = tuple(n.strip() for n in line.split(sep))
    for i, n in enumerate(names):
        if not n:
            raise log_error(path, f"line 1 (header): column {i + 1} has no name")
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise log_error(path, f"line 1 (header): column {n!r} appears twice")
        seen.add(n)
    return names


def suggest(name: str, known: Sequence[str]) -> str:
    """``" (did you mean 'x'?)"`` for a near miss of ``name`` among ``known``, else ``""``."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.75)
    return f" (did you mean {close[0]!r}?)" if close else ""


@dataclass(frozen=True)
class _Lines:
    """Line layout of the bytes: starts/ends (newline excluded), blank flags, 1-based numbers,
    and the number of bytes to hand to the parser."""

    starts: np.ndarray
    ends: np.ndarray
    blank: np.ndarray
    number: np.ndarray
    parse_len: int
    gaps: list


def _lines(buf: np.ndarray, sep: int, n_fields: int) -> _Lines:
    nl = np.flatnonzero(buf == 10)
    size = buf.size
    complete = size > 0 and buf[-1] == 10
    ends = nl if complete else np.append(nl, size)
    starts = np.concatenate(([0], nl + 1))[: ends.size]
    length = ends - starts
    has_cr = np.zeros(ends.size, dtype=bool)
    nz = length > 0
    has_cr[nz] = buf[ends[nz] - 1] == 13
    blank = (length - has_cr) == 0
    number = np.arange(1, ends.size + 1)
    gaps: list[dict] = []
    parse_len = size
    if not complete and ends.size > 1 and not blank[-1]:
        # the last line lacks its newline: a cut write (dropped, documented)
        k = int(np.count_nonzero(buf[starts[-1]:] == sep)) + 1
        gaps.append({"kind": "truncated", "column": None, "start_s": float("nan"),
                     "end_s": float("nan"),
                     "detail": f"the file does not end with a newline: its last line "
                               f"{int(number[-1])} ({k} of {n_fields} fields) may be cut short "
                               "and was dropped"})
        parse_len = int(starts[-1])
        starts, ends, blank, number = starts[:-1], ends[:-1], blank[:-1], number[:-1]
    return _Lines(starts, ends, blank, number, parse_len, gaps)


def _check_fields(buf: np.ndarray, sep: int, n_fields: int, lines: _Lines,
                  path: object) -> None:
    """Raise naming the first non-blank line whose field count differs from the header's."""
    seps = np.flatnonzero(buf[: lines.parse_len] == sep)
    counts = np.searchsorted(seps, lines.ends) - np.searchsorted(seps, lines.starts)
    wrong = np.flatnonzero(~lines.blank & (counts != n_fields - 1))
    if wrong.size:
        i = wrong[0]
        raise log_error(path, f"line {int(lines.number[i])} has {int(counts[i]) + 1} fields, "
                        f"the header has {n_fields}")


def read_table(path: object, data: bytes, sep: str, usecols: Sequence[str]) -> Table:
    """Parse ``data`` as a ``sep``-delimited table with a header line.

    Every line must have the header's number of fields. When all columns are wanted this is
    checked cheaply: the separator total must equal ``lines x (fields - 1)`` and the parser
    rejects any longer line, so no line can be short either; otherwise (or on a mismatch) the
    count is checked line by line.

    Parameters
    ----------
    path : object
        For error messages.
    data : bytes
        The whole file.
    sep : str
        One-character delimiter.
    usecols : sequence of str
        Columns to convert to float64 (must exist in the header; checked by the caller).

    Returns
    -------
    Table

    Raises
    ------
    LogError
        Header not text, wrong number of fields on a line (named), no data rows, or a
        non-numeric cell (line and column named).
    """
    if data.startswith(_BOM):
        data = data[len(_BOM):]
    header = split_header(header_line(data, path), sep, path)
    n = len(header)
    code = ord(sep)
    buf = np.frombuffer(data, dtype=np.uint8)
    lines = _lines(buf, code, n)
    body = ~lines.blank
    body[0] = False  # the header
    rows = lines.number[body]
    if rows.size == 0:
        raise log_error(path, "no data rows after the header"
                        + (" (the only data line was cut short)" if lines.gaps else ""))
    cols = list(usecols)
    everything = set(cols) == set(header)
    total = int(np.count_nonzero(buf[: lines.parse_len] == code))
    if not everything or total != (rows.size + 1) * (n - 1):
        _check_fields(buf, code, n, lines, path)
    src = io.BytesIO(data[: lines.parse_len] if lines.parse_len < len(data) else data)
    try:
        df = pd.read_csv(src, sep=sep, header=0, names=list(header),
                         usecols=None if everything else cols, index_col=False,
                         dtype=dict.fromkeys(cols, np.float64), na_values=list(NA_VALUES),
                         keep_default_na=False, quoting=csv.QUOTE_NONE, engine="c",
                         skip_blank_lines=True, encoding="utf-8")
    except pd.errors.ParserError:
        _check_fields(buf, code, n, lines, path)  # names the line; else a generic message
        raise log_error(path, "cannot be parsed as a table") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise _locate_bad_cell(path, data[: lines.parse_len], sep, header, cols, rows,
                               exc) from None
    if len(df) != rows.size:  # cannot happen after the checks; never return misaligned rows
        raise log_error(path, f"parsed {len(df)} rows but the file has {rows.size} data lines")
    first_inf: tuple[int, str] | None = None
    for c in cols:
        bad = np.flatnonzero(np.isinf(df[c].to_numpy()))
        if bad.size and (first_inf is None or bad[0] < first_inf[0]):
            first_inf = (int(bad[0]), c)
    if first_inf is not None:
        r, c = first_inf
        raise log_error(path, f"line {int(rows[r])}, column {c}: infinite value "
                        f"({df[c].iat[r]}); use an empty cell for no sample")
    return Table(header=header, data=df[cols], lines=rows, gaps=lines.gaps)


def _locate_bad_cell(path: object, data: bytes, sep: str, header: tuple[str, ...],
                     cols: list[str], lines: np.ndarray, exc: Exception) -> LogError:
    """Find the first non-numeric cell of ``cols`` (re-read as text) for the error."""
    try:
        text = pd.read_csv(io.BytesIO(data), sep=sep, header=0, names=list(header),
                           usecols=cols, dtype=str, keep_default_na=False,
                           quoting=csv.QUOTE_NONE, engine="c", skip_blank_lines=True,
                           encoding="utf-8", encoding_errors="replace")
    except (ValueError, pd.errors.ParserError):
        return log_error(path, f"cannot be parsed as a table: {exc}")
    first: tuple[int, str, str] | None = None
    for name in cols:
        s = text[name].astype(str).str.strip()
        num = pd.to_numeric(s, errors="coerce")
        bad = np.flatnonzero(num.isna().to_numpy() & ~s.isin(NA_VALUES).to_numpy())
        if bad.size and (first is None or bad[0] < first[0]):
            first = (int(bad[0]), name, s.iat[bad[0]])
    if first is None:
        return log_error(path, f"cannot be parsed as a table: {exc}")
    row, name, cell = first
    line = int(lines[row]) if row < lines.size else row + 2
    shown = cell if len(cell) <= 40 else cell[:37] + "..."
    return log_error(path, f"line {line}, column {name}: {shown!r} is not a number")


__all__ = ["NA_VALUES", "LogError", "Table", "header_line", "read_bytes", "read_table",
           "split_header", "suggest"]
