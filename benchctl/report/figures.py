"""PNG images for a report: a plot function of :mod:`benchctl.plots` drawn into a temporary
file, and the steady points against the throttle pulse with their sample scatter."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd


def png_of(draw: Callable[[Path], Path]) -> bytes:
    """The bytes of the PNG that ``draw(path)`` writes (a plot function of
    :mod:`benchctl.plots` with its data bound), drawn into a temporary folder."""
    with tempfile.TemporaryDirectory(prefix="benchctl-report-") as tmp:
        written = draw(Path(tmp) / "figure.png")
        return Path(written).read_bytes()


#: the steady-point panels: column, axis label
POINT_PANELS = (("thrust_n", "thrust (N)"), ("torque_nm", "torque (N*m)"),
                ("rpm", "rpm (rev/min)"), ("power_w", "electrical power (W)"))


def plot_points(points: pd.DataFrame, path: Path, title: str = "") -> Path:
    """Each steady point's dwell mean against its throttle pulse, one colour per tunnel
    set point, with a bar of +- 2 sample standard deviations (the scatter of the samples
    averaged: a wide bar is a point that was not steady)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchctl.plots.figfile import save_figure

    fig, axes = plt.subplots(2, 2, figsize=(10, 6.4), layout="constrained")
    by = "airspeed_setpoint_m_s" if "airspeed_setpoint_m_s" in points else "airspeed_m_s"
    groups = points.groupby(points[by].round(2)) if len(points) else []
    for ax, (col, label) in zip(axes.flat, POINT_PANELS, strict=True):
        for v, g in groups:
            if col not in g or not g[col].notna().any():
                continue
            std = g.get(f"{col}_std", pd.Series(np.nan, index=g.index)).fillna(0.0)
            ax.errorbar(g["pwm_us"], g[col], yerr=2 * std, fmt="o-", ms=3, lw=0.8,
                        capsize=2, label=f"{v:g} m/s")
        ax.set_xlabel("ESC pulse (us)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if len(points):
        axes[0, 0].legend(title="tunnel set point", fontsize=8)
    fig.suptitle(title or "steady points (bars: +- 2 sample std)")
    return save_figure(fig, path)
