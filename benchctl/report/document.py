"""A report as data (sections of tables, key values, figures and text) and its one-file HTML.

A :class:`Report` is built by :mod:`benchctl.report.run_report` (a sweep run) or
:mod:`benchctl.report.flight_report` (a flight analysis) and written by :func:`write_report`
as one self-contained HTML file: the styles in a ``<style>`` element, every figure a PNG in a
``data:`` URI, no script and no link to anything outside the file, so it opens offline and
prints to A4 (``@page`` size A4, figures never split across pages). Every table and key-value
block is also in the page as JSON (``<script type="application/json"
id="benchctl-report-data">``, schema ``benchctl.report/1``, see :func:`report_data`), the same
numbers unformatted, and :func:`read_report_data` takes them back out.
"""

from __future__ import annotations

import base64
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

from benchctl.errors import BenchctlError
from benchctl.store.read import jsonable

SCHEMA = "benchctl.report/1"
DATA_ID = "benchctl-report-data"
_DATA_RE = re.compile(r'<script type="application/json" id="' + DATA_ID + r'">(.*?)</script>',
                      re.S)


@dataclass(frozen=True)
class Column:
    """A table column: its name (the JSON key), SI unit and display format (a
    :func:`format` spec for numbers)."""

    name: str
    unit: str = ""
    fmt: str = ""


@dataclass(frozen=True)
class Table:
    """Rows of values under named columns; ``key`` names it in the JSON block."""

    key: str
    title: str
    columns: tuple[Column, ...]
    rows: tuple[tuple[Any, ...], ...]
    note: str = ""

    def __post_init__(self) -> None:
        bad = [i for i, r in enumerate(self.rows) if len(r) != len(self.columns)]
        if bad:
            raise ValueError(f"table {self.key}: row {bad[0]} has {len(self.rows[bad[0]])} "
                             f"values for {len(self.columns)} columns")


@dataclass(frozen=True)
class Item:
    """One named value of a :class:`Values` block."""

    label: str
    value: Any
    unit: str = ""
    fmt: str = ""


@dataclass(frozen=True)
class Values:
    """Named values (a two-column table on the page, a mapping in the JSON block)."""

    key: str
    title: str
    items: tuple[Item, ...]


@dataclass(frozen=True)
class Figure:
    """A PNG image with its title and caption."""

    key: str
    title: str
    png: bytes
    caption: str = ""

    def __post_init__(self) -> None:
        if not self.png.startswith(b"\x89PNG\r\n\x1a\n"):
            raise ValueError(f"figure {self.key}: not a PNG image")

    @property
    def data_uri(self) -> str:
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass(frozen=True)
class Text:
    """A paragraph; ``kind`` ``"warning"`` is shown as a warning, ``"pre"`` as preformatted
    text (a plan snapshot), ``"ok"`` as a good outcome."""

    text: str
    kind: str = "p"


Block = Table | Values | Figure | Text


@dataclass(frozen=True)
class Section:
    title: str
    blocks: tuple[Block, ...]


@dataclass(frozen=True)
class Report:
    """A whole report: ``kind`` is ``"sweep run"``, ``"propulsion model"`` or ``"flight
    analysis"``; ``source`` the file (and run) it was made from."""

    title: str
    kind: str
    source: str
    created_utc: str
    software_version: str
    sections: tuple[Section, ...]
    headline: tuple[Item, ...] = field(default=())

    def blocks(self) -> list[Block]:
        return [b for s in self.sections for b in s.blocks]


def shown(value: Any, fmt: str = "") -> str:
    """``value`` as the page shows it: ``-`` for None or NaN, numbers by ``fmt``."""
    value = jsonable(value)
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if fmt and isinstance(value, int | float):
        return format(value, fmt)
    if isinstance(value, float):
        return format(value, ".6g")
    return str(value)


def report_data(report: Report) -> dict[str, Any]:
    """The JSON block: ``tables`` (key -> title, columns, units, rows) and ``values`` (key ->
    label -> value, unit) of every section, with the report's kind, title and source."""
    tables: dict[str, Any] = {}
    values: dict[str, Any] = {"headline": {i.label: {"value": jsonable(i.value), "unit": i.unit}
                                           for i in report.headline}}
    for b in report.blocks():
        if isinstance(b, Table):
            tables[b.key] = {"title": b.title, "columns": [c.name for c in b.columns],
                             "units": [c.unit for c in b.columns],
                             "rows": [jsonable(list(r)) for r in b.rows]}
        elif isinstance(b, Values):
            values[b.key] = {i.label: {"value": jsonable(i.value), "unit": i.unit}
                             for i in b.items}
    return {"schema": SCHEMA, "kind": report.kind, "title": report.title,
            "source": report.source, "created_utc": report.created_utc,
            "software_version": report.software_version, "tables": tables, "values": values}


def _template() -> Any:
    import jinja2

    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters["shown"] = shown
    env.tests["table"] = lambda b: isinstance(b, Table)
    env.tests["values"] = lambda b: isinstance(b, Values)
    env.tests["figure"] = lambda b: isinstance(b, Figure)
    source = (files("benchctl.report") / "report.html.j2").read_text(encoding="utf-8")
    return env.from_string(source)


def render_html(report: Report) -> str:
    """The report as one self-contained HTML page (see the module docstring)."""
    data = json.dumps(report_data(report), allow_nan=False, separators=(",", ":"))
    # inside <script> only "</" could end the element early; "<\/" is the same JSON string
    data = data.replace("</", "<\\/")
    css = (files("benchctl.report") / "report.css").read_text(encoding="utf-8")
    return str(_template().render(report=report, css=css, data=data, data_id=DATA_ID))


def write_report(report: Report, path: str | Path) -> Path:
    """Write :func:`render_html` of ``report`` to ``path`` (parent folders made); a file that
    cannot be written is a one-line :class:`BenchctlError` naming it."""
    dest = Path(path)
    if dest.is_dir():
        raise BenchctlError(f"{path}: is a directory; give the report a file name")
    text = render_html(report)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise BenchctlError(f"{path}: cannot write the report ({exc.strerror or exc})") from None
    return dest


def read_report_data(path: str | Path) -> dict[str, Any]:
    """The JSON block of a report written by :func:`write_report`; a file that is not such a
    report is a one-line :class:`BenchctlError` naming it."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BenchctlError(f"{path}: cannot read the report ({exc})") from None
    m = _DATA_RE.search(text)
    if m is None:
        raise BenchctlError(f"{path}: not a benchctl report (no {DATA_ID} block)")
    try:
        data = json.loads(m.group(1))
    except json.JSONDecodeError as exc:
        raise BenchctlError(f"{path}: the {DATA_ID} block is not JSON ({exc})") from None
    if data.get("schema") != SCHEMA:
        raise BenchctlError(f"{path}: report schema {data.get('schema')!r}, expected {SCHEMA}")
    return data


def table_frame(data: dict[str, Any], key: str) -> Any:
    """A table of :func:`read_report_data`'s result as a pandas DataFrame, its columns named
    as in the JSON block and their units in ``frame.attrs["units"]``."""
    import pandas as pd

    try:
        t = data["tables"][key]
    except KeyError:
        raise BenchctlError(f"report has no table {key!r} (has: "
                            f"{', '.join(data.get('tables', {}))})") from None
    frame = pd.DataFrame(t["rows"], columns=t["columns"])
    frame.attrs["units"] = dict(zip(t["columns"], t["units"], strict=True))
    return frame


def items(*entries: Sequence[Any]) -> tuple[Item, ...]:
    """``Item``s from ``(label, value[, unit[, fmt]])`` tuples."""
    return tuple(Item(*e) for e in entries)
