"""The result of a drag-polar estimate and the fit-error measure of Girija et al. (2001)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

SCHEMA = "benchctl.dragpolar/2"


def fit_error(y: NDArray[np.float64], y_hat: NDArray[np.float64]) -> float:
    """Percentage fit error ``100 ||y - y_hat||_2 / ||y||_2`` (Girija et al. 2001, Table 2)."""
    y, y_hat = np.asarray(y, dtype=float), np.asarray(y_hat, dtype=float)
    return float(100.0 * np.linalg.norm(y - y_hat) / np.linalg.norm(y))


@dataclass(frozen=True)
class PolarResult:
    """Polar ``CD = CD0 + k CL^2 (+ selected terms)``, lift model, sensor errors, bounds.

    ``aero``: every coefficient of the structure by name (``cd0``, ``k``, ``cl0``,
    ``cl_alpha`` always; ``cd_alpha2``, ``cl_q``, ... where selected), ``aero_std`` their
    1-sigma (coloured-residual corrected, sensor and thrust uncertainty included: ``bounds``
    says how). ``cl``, ``cd``, ``alpha``: the sensor-corrected series; ``cl_hat``, ``cd_hat``:
    the identified model's output on them (what the fit errors compare). ``warnings``: what
    the manoeuvre could not determine.
    """

    method: str
    cd0: float
    k: float
    cl0: float
    cl_alpha: float
    sensor: dict[str, float]
    fit_error_cl_pct: float
    fit_error_cd_pct: float
    n_samples: int
    aero: dict[str, float] = field(default_factory=dict)
    aero_std: dict[str, float] | None = None
    sensor_std: dict[str, float] | None = None
    bounds: dict[str, Any] | None = None
    structure: dict[str, Any] | None = None  # Structure.to_dict(): term lists, VIFs
    steps: list[dict[str, Any]] | None = None  # EBM: the CD step table
    cl_steps: list[dict[str, Any]] | None = None  # EBM: the CL step table
    forgetting: dict[str, Any] | None = None  # EFFRLS: chosen lambda and its evidence
    warnings: tuple[str, ...] = ()
    cl: NDArray[np.float64] = field(default=None, repr=False, compare=False)  # type: ignore
    cd: NDArray[np.float64] = field(default=None, repr=False, compare=False)  # type: ignore
    alpha: NDArray[np.float64] = field(default=None, repr=False, compare=False)  # type: ignore
    cl_hat: NDArray[np.float64] = field(default=None, repr=False, compare=False)  # type: ignore
    cd_hat: NDArray[np.float64] = field(default=None, repr=False, compare=False)  # type: ignore

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (SI, rad; the per-sample series are left out)."""
        d: dict[str, Any] = {"schema": SCHEMA, "method": self.method, "cd0": self.cd0,
                             "k": self.k, "cl0": self.cl0, "cl_alpha_per_rad": self.cl_alpha,
                             "aero": self.aero, "sensor": self.sensor,
                             "fit_error_cl_pct": self.fit_error_cl_pct,
                             "fit_error_cd_pct": self.fit_error_cd_pct,
                             "n_samples": self.n_samples, "warnings": list(self.warnings)}
        for key in ("aero_std", "sensor_std", "bounds", "structure", "steps", "cl_steps",
                    "forgetting"):
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        return d
