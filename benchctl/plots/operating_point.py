"""The operating-point map: thrust, bus current and rpm of a fitted drive, with 1-sigma bands."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from benchctl.plots.figfile import save_figure

PANELS = (("thrust_n", "thrust_std_n", "thrust, N"), ("bus_current_a", "bus_current_std_a",
          "bus current, A"), ("rpm", "rpm_std", "rpm"))


def plot_operating_points(df: pd.DataFrame, path: str | Path, voltage_v: float) -> Path:
    """One curve per throttle against airspeed (against throttle when there is one airspeed),
    each with its 1-sigma band; points outside the model's range are gaps."""
    by_speed = df["airspeed_m_s"].nunique() > 1
    x, group, label = (("airspeed_m_s", "pwm_us", "{:.0f} us") if by_speed
                       else ("pwm_us", "airspeed_m_s", "{:.1f} m/s"))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), constrained_layout=True)
    for ax, (col, std, title) in zip(axes, PANELS, strict=True):
        for key, g in df[df["in_range"]].groupby(group):
            g = g.sort_values(x)
            line, = ax.plot(g[x], g[col], marker="o", ms=3, label=label.format(key))
            ax.fill_between(g[x], g[col] - g[std], g[col] + g[std], color=line.get_color(),
                            alpha=0.25, lw=0)
        ax.set_xlabel("airspeed, m/s" if by_speed else "throttle pulse, us")
        ax.set_ylabel(title)
        ax.grid(alpha=0.3)
    axes[0].legend(title="throttle" if by_speed else "airspeed", fontsize=8)
    fig.suptitle(f"operating points at {voltage_v:g} V (bands: 1 sigma of the fitted model)")
    return save_figure(fig, path)
