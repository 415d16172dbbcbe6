"""The propulsion model file (JSON, schema ``benchctl.propulsion/1``): read and write.

The document is :meth:`models.propulsion.PropulsionModel.to_dict` (fields: ARCHITECTURE.md,
"Propulsion model file"); :meth:`~models.propulsion.PropulsionModel.from_dict` checks it.
Here rather than in ``models`` (no I/O there) or ``benchctl`` (the flight analysis in
``estimation`` reads model files too, and may not import ``benchctl``). Replaces
``PropulsionModel.save(path)`` and ``PropulsionModel.load(path)`` (issue 15).
"""

from __future__ import annotations

import json
from pathlib import Path

from models.propulsion import PropulsionModel


def save(model: PropulsionModel, path: str | Path) -> None:
    """Write ``model`` as the JSON model file (2-space indent, UTF-8, final newline)."""
    Path(path).write_text(json.dumps(model.to_dict(), indent=2) + "\n", encoding="utf-8")


def load(path: str | Path) -> PropulsionModel:
    """Read a JSON model file; ValueError naming the file (and the key) if malformed."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from exc
    return PropulsionModel.from_dict(data, source=str(path))
