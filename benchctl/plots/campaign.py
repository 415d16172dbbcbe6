"""Plots of a campaign (``benchctl campaign report``): the wind by altitude and by time (each
phase's mean wind with its 1-sigma bound), and the polar parameters per aircraft (each
flight's CD0 and k with their 1-sigma bounds). matplotlib, Agg backend."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from benchctl.plots.figfile import save_figure


def plot_wind_field(phases: pd.DataFrame, path: str | Path,
                    truth: pd.DataFrame | None = None) -> Path:
    """North and east wind of every phase against its altitude (left) and its campaign time
    (right), bars 1 sigma; the generator's wind at every phase where given
    (:func:`benchctl.campaign.report.phase_truth`: ``altitude_m``, ``campaign_t_s``,
    ``wind_n_m_s``, ``wind_e_m_s``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), layout="constrained")
    has_t = "campaign_t_s" in phases and phases["campaign_t_s"].notna().any()
    for row, comp in enumerate(("n", "e")):
        y, e = f"wind_{comp}_m_s", f"wind_{comp}_std_m_s"
        for col, (x, label) in enumerate((("altitude_m", "altitude (m)"),
                                          ("campaign_t_s", "campaign time (h)"))):
            ax = axes[row, col]
            scale = 3600.0 if col == 1 else 1.0
            if y in phases and (col == 0 or has_t):
                ax.errorbar(phases[x] / scale, phases[y], yerr=phases[e], fmt="o", ms=2.5,
                            lw=0.6, alpha=0.6, label="phase mean (1 sigma)")
            if truth is not None and (col == 0 or has_t):
                ax.plot(truth[x] / scale, truth[y], "k.", ms=1.5,
                        label="truth at each phase")
            ax.set_xlabel(label)
            ax.set_ylabel(f"wind {'north' if comp == 'n' else 'east'} (m/s)")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("wind by altitude and by time (towards north / east)")
    return save_figure(fig, path)


def plot_polars(flights: pd.DataFrame, path: str | Path,
                truth: dict[str, dict[str, float]] | None = None) -> Path:
    """CD0 and k of every flight, grouped by aircraft, with their 1-sigma bounds; each
    aircraft's true value (``truth[aircraft]["cd0"]``, the generator's) dashed where given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), layout="constrained")
    ok = flights[flights.get("cd0", pd.Series(dtype=float)).notna()] if "cd0" in flights \
        else flights.iloc[:0]
    planes = sorted(ok["aircraft"].dropna().unique()) if len(ok) else []
    for ax, (p, label) in zip(axes, (("cd0", "CD0"), ("k", "k")), strict=True):
        for i, name in enumerate(planes):
            g = ok[ok["aircraft"] == name]
            x = i + np.linspace(-0.25, 0.25, len(g)) if len(g) > 1 else np.array([i])
            ax.errorbar(x, g[p], yerr=g[f"{p}_std"], fmt="o", ms=4, capsize=2, label=name)
            t = (truth or {}).get(name, {}).get(p)
            if t is not None:
                ax.hlines(t, i - 0.35, i + 0.35, colors="k", linestyles="--", lw=1.5)
        ax.set_xticks(range(len(planes)), planes)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if not planes:
            ax.text(0.5, 0.5, "no polar identified", ha="center", transform=ax.transAxes)
    fig.suptitle("drag polar per aircraft: each flight's estimate (1 sigma)"
                 + ("; dashed: the simulator's value" if truth else ""))
    return save_figure(fig, path)
