"""Drag-polar estimators of Girija, Basappa, Raol & Madhuranath, "Estimation methods for
determination of drag characteristics of fly-by-wire aircraft", Defence Science Journal
51(1), 2001, pp. 83-92: EFFRLS-NMBA, EUDF-NMBA, EBM, EUDF-MBA and SOEM.

- NMBA and EBM: :mod:`estimation.dragpolar.nmba` (kinematic consistency with wind, vane
  scale and boom, signed forces; EBM's smoothing and stepwise model structure).
- MBA: :mod:`estimation.dragpolar.mba` (the state model of V, alpha, theta of
  :mod:`estimation.dragpolar.state_model`; EUDF-MBA and SOEM).
- Bounds for every method: :mod:`estimation.dragpolar.bounds` (Morelli-Klein coloured
  residual correction, the sensor calibration's and the thrust model's uncertainty).

Fit error (their Table 2): ``100 ||y - y_hat|| / ||y||`` for y = CL and CD, y from the
sensor-corrected data and y_hat from the identified model.
"""

from __future__ import annotations

from collections.abc import Callable

from estimation.dragpolar.data import PolarData
from estimation.dragpolar.mba import eudf_mba, soem
from estimation.dragpolar.nmba import ebm, effrls_nmba, eudf_nmba, select_structure
from estimation.dragpolar.result import PolarResult

METHODS = ("effrls-nmba", "eudf-nmba", "ebm", "eudf-mba", "soem")
_TABLE: dict[str, Callable[..., PolarResult]] = {
    "effrls-nmba": effrls_nmba, "effrls": effrls_nmba, "eudf-nmba": eudf_nmba,
    "ebm": ebm, "eudf-mba": eudf_mba, "soem": soem}

__all__ = ["METHODS", "estimate", "select_structure"]


def estimate(data: PolarData, method: str, **options) -> PolarResult:
    """Run one of :data:`METHODS` on ``data`` (``options`` go to the method's function:
    ``forgetting_factor`` for EFFRLS-NMBA, ``structure`` for all, e.g. the one EBM selected,
    :func:`select_structure`, to run the selection once for several methods).

    Raises
    ------
    ValueError
        For an unknown method name (naming the valid ones).
    """
    if method not in _TABLE:
        raise ValueError(f"method: {method!r} is not one of {', '.join(METHODS)}")
    return _TABLE[method](data, **options)
