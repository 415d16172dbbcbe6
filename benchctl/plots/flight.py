"""``benchctl flight info --plot``: altitude, airspeed and the ground track of a flight with
its phases marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchctl.plots.figfile import label_track, save_figure

COLOURS = {"glide": "tab:blue", "cruise": "tab:green", "turn": "tab:orange"}


def plot_flight(seg, path: str | Path, title: str = "") -> Path:
    """Altitude and airspeed against time with the phases shaded by kind (airborne in grey),
    and the ground track coloured by phase. matplotlib, Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    tr = seg.track
    t = tr.index.to_numpy()
    fig = plt.figure(figsize=(13, 7), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.6, 1))
    ax_alt = fig.add_subplot(grid[0, 0])
    ax_v = fig.add_subplot(grid[1, 0], sharex=ax_alt)
    ax_map = fig.add_subplot(grid[:, 1])
    ax_alt.plot(t, tr["altitude_m"], lw=0.8, color="k")
    ax_alt.set_ylabel(f"altitude (m, {seg.sources.get('altitude_m', 'not logged')})")
    ax_v.plot(t, tr["airspeed_m_s"], lw=0.6, color="k", label="airspeed")
    ax_v.plot(t, tr["ground_speed_m_s"], lw=0.6, color="tab:purple", alpha=0.6,
              label="ground speed")
    ax_v.set_ylabel("speed (m/s)")
    ax_v.set_xlabel("time (s)")
    for ax in (ax_alt, ax_v):
        for p in seg.phases:
            colour = COLOURS.get(p.kind, "0.85")
            ax.axvspan(p.t_start_s, p.t_end_s, color=colour,
                       alpha=0.35 if p.kind != "airborne" else 0.5, lw=0,
                       zorder=0 if p.kind == "airborne" else 1)
        ax.grid(alpha=0.3)
    handles = [Patch(color="0.85", label="airborne")] + \
        [Patch(color=c, alpha=0.5, label=k) for k, c in COLOURS.items()]
    ax_alt.legend(handles=handles, loc="upper right", fontsize=8)
    ax_v.legend(loc="upper right", fontsize=8)
    east, north = tr["east_m"].to_numpy(), tr["north_m"].to_numpy()
    has_track = bool(np.isfinite(east).any())
    if has_track:
        phase, air = tr["phase"].to_numpy(), tr["airborne"].to_numpy()
        ax_map.plot(east[~air], north[~air], ".", ms=1, color="0.75", label="on the ground")
        ax_map.plot(east[air & (phase == "")], north[air & (phase == "")], ".", ms=1.5,
                    color="0.4", label="airborne, other")
        for kind, colour in COLOURS.items():
            m = phase == kind
            ax_map.plot(east[m], north[m], ".", ms=2, color=colour, label=kind)
        ax_map.set_aspect("equal", adjustable="datalim")
        ax_map.legend(loc="best", fontsize=8, markerscale=4)
    label_track(ax_map, has_track)
    ax_alt.set_title(title)
    return save_figure(fig, path)
