"""The propulsion model file (JSON, schema ``benchctl.propulsion/1``): read and write.

The document is :meth:`models.propulsion.PropulsionModel.to_dict` (fields: ARCHITECTURE.md,
"Propulsion model file"); :meth:`~models.propulsion.PropulsionModel.from_dict` checks it.
Here rather than in ``benchctl`` (the flight analysis in ``estimation`` reads model files
too, and may not import ``benchctl``); the parsing is :meth:`PropulsionModel.from_json`.
``PropulsionModel.load(path)`` and ``.save(path)``, the API ARCHITECTURE.md names, do the same.
"""

from __future__ import annotations

from pathlib import Path

from models.propulsion import PropulsionModel


def save(model: PropulsionModel, path: str | Path) -> None:
    """Write ``model`` as the JSON model file (:meth:`PropulsionModel.save`)."""
    model.save(path)


def load(path: str | Path) -> PropulsionModel:
    """Read a JSON model file (:meth:`PropulsionModel.load`); ValueError naming the file (and
    the key) if malformed."""
    return PropulsionModel.load(path)
