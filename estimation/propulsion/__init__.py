"""Fitting the propulsion model to bench data, and its model file (issue 15: out of models).

- :func:`fit_coefficient` (:mod:`.curvefit`): a CT/CP/eta_total curve, statsmodels OLS/WLS.
- :func:`fit_motor` (:mod:`.motor`): Kv, R, I0, Kt, statsmodels WLS.
- :func:`fit_propulsion` (:mod:`.fit`): the whole :class:`models.propulsion.PropulsionModel`.
- :func:`load_model`, :func:`save_model` (:mod:`.model_file`): the JSON model file.

The model itself, its evaluation, the coefficients of steady points and the operating point
stay in :mod:`models` (physics, no I/O).
"""

from estimation.propulsion.curvefit import fit_coefficient
from estimation.propulsion.fit import fit_propulsion
from estimation.propulsion.model_file import load as load_model
from estimation.propulsion.model_file import save as save_model
from estimation.propulsion.motor import fit_motor

__all__ = ["fit_coefficient", "fit_motor", "fit_propulsion", "load_model", "save_model"]
