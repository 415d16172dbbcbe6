"""The validators every options object of the plan uses: one clear line naming the key.

Each raises :class:`~benchctl.errors.BenchctlError` with the TOML path (``[limits] rpm.max``)
in the message, so a user's mistake never becomes a traceback or a silent wrong number.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from benchctl.errors import BenchctlError


def _g(v: float) -> str:
    return f"{v:g}"


def _fail(path: str, msg: str) -> BenchctlError:
    return BenchctlError(f"{path} {msg}" if path else msg)


def _unknown(path: str, key: str, allowed: set[str] | list[str]) -> BenchctlError:
    close = difflib.get_close_matches(key, sorted(allowed), n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    path = path if not path or path.endswith("]") else path + ":"
    return _fail(path, f"unknown key '{key}'{hint}; known: {', '.join(sorted(allowed))}")


def _num(value: Any, path: str) -> float:
    """A finite real number (TOML int or float; booleans and strings refused)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise BenchctlError(f"{path} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise BenchctlError(f"{path} = {value} must be a finite number")
    return float(value)


def _positive(value: Any, path: str, strict: bool = True) -> float:
    v = _num(value, path)
    if v < 0.0 or (strict and v == 0.0):
        raise BenchctlError(f"{path} = {_g(v)} must be {'>' if strict else '>='} 0")
    return v


def _table(value: Any, path: str, allowed: set[str] | None) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(path, f"must be a table, got {value!r}")
    if allowed is not None:
        for key in value:
            if key not in allowed:
                raise _unknown(path, key, allowed)
    return dict(value)
