"""The command line's one place for user files and numeric options.

Every reader and writer here turns a user's mistake (a missing file, a directory, a file
that is not UTF-8, TOML or JSON, an unknown key, an output that cannot be written, a NaN or
a negative number) into one :class:`~benchctl.errors.BenchctlError` line naming the file,
the key or the option; :func:`benchctl.cli.app.main` prints it and exits with code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from benchctl.errors import BenchctlError, reading_error
from benchctl.plots.figfile import check_plot_path


def read_text(path: str | Path, what: str = "file") -> str:
    """The UTF-8 text of ``path``; a missing file, a directory, an unreadable or non-UTF-8
    file is a one-line error naming it and ``what`` it should be."""
    try:
        return Path(path).read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise reading_error(path, what, exc) from None


def load_toml(path: str | Path, what: str = "TOML file") -> dict[str, Any]:
    """The parsed TOML of ``path`` (:func:`read_text` errors, or the syntax error's line)."""
    try:
        return tomllib.loads(read_text(path, what))
    except tomllib.TOMLDecodeError as exc:
        raise BenchctlError(f"{path}: TOML syntax error: {' '.join(str(exc).split())}"
                            ) from None


def load_json(path: str | Path, what: str = "JSON file") -> Any:
    """The parsed JSON of ``path`` (:func:`read_text` errors, or the syntax error's line)."""
    try:
        return json.loads(read_text(path, what))
    except json.JSONDecodeError as exc:
        raise BenchctlError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno} column "
                            f"{exc.colno})") from None


def read_with(path: str | Path, what: str, reader: Callable[[str], Any]) -> Any:
    """``reader(path)`` (a loader of another package, e.g. a model's ``load``) with its
    errors on the file made one line naming it: a missing file, a directory, not UTF-8, and
    its ``ValueError`` (a bad content: prefixed with the path where it does not name it)."""
    try:
        return reader(str(path))
    except (OSError, UnicodeDecodeError) as exc:
        raise reading_error(path, what, exc) from None
    except ValueError as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise BenchctlError(msg if str(path) in msg else f"{path}: {msg}") from None


def refuse_unknown(table: Mapping[str, Any], known: Iterable[str], where: str) -> None:
    """Refuse a key of ``table`` that is not in ``known`` (a misspelt key would otherwise be
    silently ignored); ``where`` starts the message, e.g. ``"case.toml: [gps]"`` or
    ``"aircraft.toml:"``."""
    allowed = tuple(known)
    extra = [k for k in table if k not in allowed]
    if extra:
        raise BenchctlError(f"{where} unknown key {extra[0]!r} (known: {', '.join(allowed)})")


def output_path(path: str | Path, option: str = "-o") -> Path:
    """``path`` as a file to write: a directory is refused, missing parent folders are made
    (as every ``benchctl`` output does); errors name ``option`` and the path."""
    p = Path(path)
    if p.is_dir():
        raise BenchctlError(f"{option} {path}: is a directory; give a file name")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BenchctlError(f"{option} {path}: cannot make its folder "
                            f"({exc.strerror or exc})") from None
    return p


def plot_path(path: str | Path, option: str = "--plot") -> Path:
    """``path`` as a plot to write (:func:`output_path`, and an image format matplotlib
    writes), checked before any work is done."""
    try:
        check_plot_path(path)
    except BenchctlError as exc:
        raise BenchctlError(f"{option} {exc}") from None
    return output_path(path, option)


REPORT_SUFFIXES = (".html", ".htm")


def report_path(path: str | Path, option: str = "--report") -> Path:
    """``path`` as a report to write: an ``.html`` file (a directory, another suffix or a
    folder that cannot be made is a one-line error naming ``option``)."""
    if Path(path).is_dir():
        raise BenchctlError(f"{option} {path}: is a directory; give the report a file name")
    if Path(path).suffix.lower() not in REPORT_SUFFIXES:
        raise BenchctlError(f"{option} {path}: a report is an HTML file: give it a .html name")
    return output_path(path, option)


@contextmanager
def writing(path: str | Path, what: str) -> Iterator[None]:
    """Turn an ``OSError`` of the ``with`` body (writing ``path``) into one line."""
    try:
        yield
    except OSError as exc:
        raise BenchctlError(f"{path}: cannot write the {what} ({exc.strerror or exc})"
                            ) from None


def check_number(option: str, value: float, lo: float | None = None,
                 lo_open: bool = False, hi: float | None = None) -> float:
    """``value`` if finite and within ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``), else a
    one-line error naming ``option``."""
    if not _in_range(value, lo, lo_open, hi):
        raise BenchctlError(f"{option}: must be {_range_text(lo, lo_open, hi)}, "
                            f"got {value:g}")
    return value


def _in_range(value: float, lo: float | None, lo_open: bool, hi: float | None) -> bool:
    return math.isfinite(value) and (lo is None or (value > lo if lo_open else value >= lo)) \
        and (hi is None or value <= hi)


def _range_text(lo: float | None, lo_open: bool, hi: float | None) -> str:
    parts = [] if lo is None else [f"{'>' if lo_open else '>='} {lo:g}"]
    if hi is not None:
        parts.append(f"<= {hi:g}")
    return "a finite number" + (" " + " and ".join(parts) if parts else "")


def number(lo: float | None = None, lo_open: bool = False,
           hi: float | None = None) -> Callable[[str], float]:
    """An argparse ``type=``: a finite float within the bounds (NaN, inf, out of range are
    argparse's one-line usage error, exit 2, naming the option)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not _in_range(value, lo, lo_open, hi):
            raise argparse.ArgumentTypeError(
                f"must be {_range_text(lo, lo_open, hi)}, got {text!r}")
        return value

    parse.__name__ = "number"
    return parse


#: ``type=`` of an option that must be finite, > 0, >= 0.
finite = number()
positive = number(0.0, lo_open=True)
nonnegative = number(0.0)


def integer(lo: int = 1, hi: int | None = None) -> Callable[[str], int]:
    """argparse ``type=``: a decimal integer >= ``lo`` (and <= ``hi``); the error says which
    ("must be > 0" for the default, "must be lo..hi" with a ``hi``)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if hi is None and value < lo:
            bound = "> 0" if lo == 1 else f">= {lo}"
            raise argparse.ArgumentTypeError(f"must be {bound}, got {value}")
        if hi is not None and not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be {lo}..{hi}, got {value}")
        return value

    return parse
