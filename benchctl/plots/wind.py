"""Plots of a wind estimate: the components against time with their 1-sigma bounds, and the
horizontal wind along the ground track (arrows, coloured by the vertical wind: the layout of
the wind map in Condomines et al., "Experimental wind field estimation and aircraft
identification", IMAV 2015, fig. 9). matplotlib with the Agg backend (files only)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from benchctl.plots.figfile import label_track, save_figure
from estimation.wind import TurnComparison, WindEstimate
from models.geo import east_north_m

ARROW_SPACING_S = 5.0


def _draw_turns(axes: list[Any], turns: TurnComparison | None) -> None:
    """The turn reference on the north and east panels: each accepted turn's centre with its
    2-sigma bar over the turn's window (green: the estimate agrees, red: it does not)."""
    if turns is None or not len(turns.passed):
        return
    mid = 0.5 * (turns.t_start_s + turns.t_end_s)
    half = 0.5 * (turns.t_end_s - turns.t_start_s)
    for i in range(2):
        sd = np.sqrt(turns.reference_cov[:, i, i])
        for ok, colour, label in ((True, "tab:green", "turn reference, agrees"),
                                  (False, "tab:red", "turn reference, differs")):
            m = turns.passed == ok
            if m.any():
                axes[i].errorbar(mid[m], turns.reference[m, i], xerr=half[m], yerr=2 * sd[m],
                                 fmt="o", ms=4, color=colour, lw=1, capsize=2,
                                 label=f"{label} (2 sigma)", zorder=5)


def _draw_heading(ax: Any, result: WindEstimate) -> None:
    """The heading offset with its 1-sigma band (or the value it was held at)."""
    t, h = result.t, result.heading_offset
    if h is None:
        return
    hd = np.degrees(h)
    sd = np.degrees(result.heading_offset_std) if result.heading_offset_std is not None \
        else np.zeros_like(hd)
    ax.fill_between(t, hd - sd, hd + sd, color="tab:purple", alpha=0.25, lw=0)
    state = "estimated" if result.options.estimate_heading else "held (not observable)"
    ax.plot(t, hd, lw=0.8, color="tab:purple", label=f"heading offset, {state}")
    ax.set_ylabel("AHRS heading\noffset (deg)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)


def plot_wind(result: WindEstimate, path: str | Path, title: str = "",
              turns: TurnComparison | None = None) -> Path:
    """Write the plot of ``result`` to ``path`` (PNG) and return the path; with ``turns``
    (:func:`estimation.wind.compare`), the airspeed-free turn reference on it."""
    t, w, std = result.t, result.wind, result.wind_std
    air = result.airborne
    fig = plt.figure(figsize=(14, 10), layout="constrained")
    grid = fig.add_gridspec(4, 2, width_ratios=(1.5, 1))
    names = ("wind north (m/s)", "wind east (m/s)", "wind down (m/s)")
    axes = [fig.add_subplot(grid[i, 0]) for i in range(4)]
    kind = "smoothed" if result.smoothed else "filtered"
    for i, ax in enumerate(axes[:3]):
        if result.smoothed:
            fx = result.filtered
            k0 = t.size - fx.t.size
            ax.plot(t[k0:], fx.x[:, 3 + i], lw=0.5, color="0.6", label="filtered")
        ax.fill_between(t, w[:, i] - std[:, i], w[:, i] + std[:, i], color="tab:blue",
                        alpha=0.25, lw=0, label="1 sigma")
        ax.plot(t, w[:, i], lw=0.8, color="tab:blue", label=kind)
        ax.set_ylabel(names[i])
        ax.grid(alpha=0.3)
        if air.any():
            ax.set_xlim(t[air][0], t[air][-1])
            lo = np.nanpercentile(w[air, i] - 2 * std[air, i], 1)
            hi = np.nanpercentile(w[air, i] + 2 * std[air, i], 99)
            if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                ax.set_ylim(lo, hi)
    _draw_turns(axes, turns)
    _draw_heading(axes[3], result)
    if air.any():
        axes[3].set_xlim(t[air][0], t[air][-1])
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title)
    ax_map = fig.add_subplot(grid[:, 1])
    if result.lat_deg is not None and result.lon_deg is not None:
        east, north = east_north_m(result.lat_deg, result.lon_deg)
    else:
        east = north = np.full(t.shape, np.nan)
    ok = air & np.isfinite(east) & np.isfinite(north) & np.isfinite(w).all(axis=1)
    has_track = bool(ok.any())
    if has_track:
        ax_map.plot(east[ok], north[ok], lw=0.5, color="0.6")
        dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
        idx = np.flatnonzero(ok)[:: max(int(round(ARROW_SPACING_S / dt)), 1)]
        up = -w[idx, 2]
        lim = max(float(np.nanmax(np.abs(up))) if idx.size else 1.0, 0.5)
        q = ax_map.quiver(east[idx], north[idx], w[idx, 1], w[idx, 0], up, cmap="coolwarm",
                          clim=(-lim, lim), angles="xy", scale_units="xy",
                          scale=0.1, width=0.004)
        fig.colorbar(q, ax=ax_map, label="updraft -wind_d (m/s)", shrink=0.6)
        ax_map.set_aspect("equal", adjustable="datalim")
        ax_map.set_title("horizontal wind along the track (1 m/s = 10 m)")
    label_track(ax_map, has_track)
    return save_figure(fig, path)
