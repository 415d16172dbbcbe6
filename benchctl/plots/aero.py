"""Plots of an aerodynamic identification (:class:`estimation.aero.AeroResult`).

One figure, four panels: the lift line CL vs alpha, the drag polar CD vs CL^2 with the points
of each method and their fits (the field study's figures 11 and 12), the sink polar (sink rate
vs airspeed at the aircraft's mass and the flight's density, with best glide and minimum
sink), and L/D vs airspeed. matplotlib with the Agg backend; error bars are 1 sigma.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from benchctl.plots.figfile import save_figure
from estimation.aero import AeroResult
from estimation.aero.performance import glide_state

METHOD_STYLE = {"1": ("o", "tab:blue", "method 1: theta - alpha"),
                "2": ("s", "tab:orange", "method 2: glide ratio (still air)"),
                "3": ("^", "tab:green", "method 3: air path, energy"),
                "cruise": ("D", "tab:red", "cruise: thrust")}
KIND_STYLE = {"glide": ("o", "tab:blue"), "cruise": ("D", "tab:red"), "turn": ("v", "tab:purple")}


def _lift_panel(ax, res: AeroResult) -> None:
    t = res.table
    if not t.empty:
        lp = t[t["lift_point"]]
        for kind, (marker, colour) in KIND_STYLE.items():
            p = lp[lp["kind"] == kind]
            if not p.empty:
                ax.errorbar(np.degrees(p["alpha_rad"]), p["cl"], yerr=p["cl_std"],
                            xerr=np.degrees(p["alpha_std_rad"]), fmt=marker, color=colour,
                            ms=5, capsize=2, label=f"{kind} ({len(p)})")
    if res.lift.available:
        cl0, cla = res.lift.params
        lo, hi = res.lift.line.x_range  # type: ignore[union-attr]
        a = np.linspace(lo - 0.02, hi + 0.02, 50)
        (s0, s1) = res.lift.std
        ax.plot(np.degrees(a), cl0 + cla * a, "k-", lw=1,
                label=f"CL = {cl0:.4f} + {math.radians(cla):.5f} alpha_deg\n"
                      f"(+- {s0:.4f}, +- {math.radians(s1):.5f})")
    else:
        ax.text(0.5, 0.5, f"no lift line:\n{res.lift.reason}", ha="center", va="center",
                transform=ax.transAxes, fontsize=8, wrap=True)
    ax.set_xlabel("alpha (deg)")
    ax.set_ylabel("CL")
    ax.set_title("lift")


def _drag_panel(ax, res: AeroResult) -> None:
    t = res.table
    cl2_max = 0.0
    for m, (marker, colour, label) in METHOD_STYLE.items():
        col = f"cd_{m}"
        if t.empty or col not in t or not t[col].notna().any():
            continue
        p = t[t[col].notna()]
        cl2_max = max(cl2_max, float((p["cl_sq"]).max()))
        ax.errorbar(p["cl_sq"], p[col], yerr=p[f"{col}_std"], fmt=marker, color=colour,
                    ms=5, capsize=2, alpha=0.85, label=label)
        f = res.methods[m]
        if f.available:
            x = np.linspace(0.0, cl2_max * 1.05, 20)
            ax.plot(x, f.params[0] + f.params[1] * x, "-", color=colour, lw=0.8)
    comb = res.methods["combined"]
    if comb.available:
        x = np.linspace(0.0, max(cl2_max, 0.05) * 1.05, 20)
        (cd0, k), (s0, s1) = comb.params, comb.std
        ax.plot(x, cd0 + k * x, "k-", lw=1.6,
                label=f"combined (method {res.glide_method} + cruise):\nCD = {cd0:.5f} + "
                      f"{k:.4f} CL^2 (+- {s0:.5f}, +- {s1:.4f})")
    ax.set_xlabel("CL^2")
    ax.set_ylabel("CD")
    ax.set_title("drag polar")


def _performance_panels(ax_sink, ax_ld, res: AeroResult) -> None:
    perf = res.performance
    ax_sink.set_xlabel("airspeed (m/s)")
    ax_sink.set_ylabel("sink rate (m/s)")
    ax_ld.set_xlabel("airspeed (m/s)")
    ax_ld.set_ylabel("L/D")
    if perf is None:
        for ax in (ax_sink, ax_ld):
            ax.text(0.5, 0.5, "no drag polar", ha="center", va="center", transform=ax.transAxes)
        return
    cd0, k = res.drag.params
    w = perf.mass_kg * 9.80665 / (perf.rho_kg_m3 * res.aircraft.wing_area_m2)
    cl = np.linspace(0.08, 1.2, 200)
    vs = np.array([glide_state(c, cd0, k, w) for c in cl])
    ax_sink.plot(vs[:, 0], vs[:, 1], "k-", lw=1.2, label="polar (combined)")
    ax_sink.plot(perf.best_ld_airspeed_m_s, perf.best_ld_airspeed_m_s / perf.best_ld, "k*",
                 ms=10, label=f"best L/D {perf.best_ld:.2f} at {perf.best_ld_airspeed_m_s:.1f} "
                 "m/s")
    ax_sink.plot(perf.min_sink_airspeed_m_s, perf.min_sink_m_s, "kP", ms=9,
                 label=f"min sink {perf.min_sink_m_s:.2f} m/s at "
                       f"{perf.min_sink_airspeed_m_s:.1f} m/s")
    ax_ld.plot(vs[:, 0], cl / (cd0 + k * cl**2), "k-", lw=1.2, label="polar (combined)")
    t = res.table
    for m, (marker, colour, label) in METHOD_STYLE.items():
        col = f"cd_{m}"
        if t.empty or col not in t or not t[col].notna().any():
            continue
        p = t[t[col].notna()]
        ld = p["cl"] / p[col]
        ax_ld.plot(p["airspeed_m_s"], ld, marker, color=colour, ms=5, label=label)
        if m != "cruise":
            ax_sink.plot(p["airspeed_m_s"], p["airspeed_m_s"] / ld, marker, color=colour,
                         ms=5, label=label)
    ax_sink.invert_yaxis()
    ax_sink.set_title(f"sink polar ({perf.mass_kg:g} kg, rho {perf.rho_kg_m3:.3f} kg/m^3)")
    ax_ld.set_title("lift-to-drag ratio")


def plot_polar(res: AeroResult, path: str | Path, title: str = "") -> Path:
    """Write the four-panel figure of ``res`` to ``path`` (PNG or any matplotlib format)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(13, 9.5), layout="constrained")
    _lift_panel(axes[0, 0], res)
    _drag_panel(axes[0, 1], res)
    _performance_panels(axes[1, 0], axes[1, 1], res)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)
