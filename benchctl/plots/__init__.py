"""Figures, one module per subject; every one saves through :mod:`~benchctl.plots.figfile`
(the format from the file's suffix, a clear error for an unknown one).

:mod:`~benchctl.plots.bench` (a run's samples and the fitted propulsion model),
:mod:`~benchctl.plots.operating_point`, :mod:`~benchctl.plots.aero` (lift and drag polars),
:mod:`~benchctl.plots.flight` (a flight and its phases),
:mod:`~benchctl.plots.wind`, :mod:`~benchctl.plots.reconstruction`.
"""
