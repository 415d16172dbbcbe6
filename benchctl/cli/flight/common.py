"""What every ``benchctl flight`` action shares: reading a log and the segmentation options,
each turning a user's mistake into one :class:`~benchctl.errors.BenchctlError` line."""

from __future__ import annotations

import dataclasses

import pandas as pd

from benchctl.errors import BenchctlError


def read_log(path: str, fmt: str | None) -> pd.DataFrame:
    """``estimation.logs.read``; a bad file becomes a one-line BenchctlError."""
    from estimation.logs import read

    try:
        return read(path, format=fmt)
    except (ValueError, OSError) as exc:  # LogError is a ValueError
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BenchctlError(msg if path in msg else f"{path}: {msg}") from exc


def options_from(settings: list[str]):
    """SegmentOptions with the ``NAME=VALUE`` overrides; BenchctlError naming a bad one."""
    from estimation.phases import SegmentOptions

    names = {f.name for f in dataclasses.fields(SegmentOptions)}
    values: dict[str, float] = {}
    for item in settings:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in names:
            raise BenchctlError(f"--set {item!r}: expected NAME=VALUE with NAME one of "
                                f"{', '.join(sorted(names))}")
        try:
            values[name] = float(value)
        except ValueError:
            raise BenchctlError(f"--set {item!r}: {value!r} is not a number") from None
    try:
        return SegmentOptions(**values)
    except ValueError as exc:
        raise BenchctlError(f"--set: {exc}") from None
