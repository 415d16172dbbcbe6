"""A sweep plan as data (Bluesky-style): load it from TOML, print it, dry-run and limit-check
it before anything spins.

- :mod:`~benchctl.plan.spec`: :class:`Plan`, :class:`Step`, :class:`SettleSpec` and
  :func:`load_plan` (the TOML schema, every key validated with its path);
- :mod:`~benchctl.plan.limits`: :class:`Quantity`, :class:`Limit`, :class:`Limits`;
- :mod:`~benchctl.plan.preview`: the predicted steady operating point of every step;
- :mod:`~benchctl.plan.check`: :func:`check_plan` and :func:`format_dry_run`;
- :mod:`~benchctl.plan.validators`: the one set of validators every options object uses.
"""

from benchctl.plan.check import Finding, check_plan, format_dry_run
from benchctl.plan.limits import DEFAULT_LIMITS, LIMIT_UNITS, STREAMS, Limit, Limits, Quantity
from benchctl.plan.preview import PredictedPoint, predict_point, predict_steps
from benchctl.plan.spec import Plan, SettleSpec, Step, load_plan

__all__ = ["DEFAULT_LIMITS", "LIMIT_UNITS", "STREAMS", "Finding", "Limit", "Limits", "Plan",
           "PredictedPoint", "Quantity", "SettleSpec", "Step", "check_plan", "format_dry_run",
           "load_plan", "predict_point", "predict_steps"]
