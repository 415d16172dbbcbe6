"""Plots a person would rather look at than read. matplotlib with the Agg backend (files only)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from benchctl.plots.figfile import save_figure
from benchctl.store.write import RunStore


def _with_power(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with the electrical power ``p`` = voltage * current (W)."""
    return df.assign(p=df["voltage_v"] * df["current_a"]) if len(df) else df


def plot_run(store: RunStore, run_id: int, path: str | Path) -> Path:
    """A run against time: thrust, torque, rpm, electrical power, ESC pulse and airspeed,
    the raw samples as lines and each steady point's dwell mean as a dot."""
    lc, rpm, pwr = (store.samples(run_id, k) for k in ("lc", "rpm", "pwr"))
    out, air, pts = store.samples(run_id, "out"), store.samples(run_id, "air"), \
        store.points(run_id)
    t0 = float(lc["t"].min()) if len(lc) else 0.0
    mid = (pts["t_start"] + pts["t_end"]) / 2 - t0 if len(pts) else pd.Series(dtype=float)
    pwr, pts = _with_power(pwr), _with_power(pts)
    panels = [
        ("thrust (N)", lc, "thrust_n", "thrust_n"),
        ("torque (N*m)", lc, "torque_nm", "torque_nm"),
        ("rpm (rev/min)", rpm[rpm["period_us"] > 0] if len(rpm) else rpm, "rpm", "rpm"),
        ("electrical power (W)", pwr, "p", "p"),
        ("ESC pulse (us)", out, "pulse_us", "pwm_us"),
        ("airspeed (m/s)", air, "airspeed_m_s", "airspeed_m_s"),
    ]
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(10, 11), layout="constrained")
    for ax, (label, df, col, pcol) in zip(axes, panels, strict=True):
        if len(df):
            ax.plot(df["t"] - t0, df[col], lw=0.5, color="tab:blue",
                    drawstyle="steps-post" if col == "pulse_us" else "default")
        if len(pts):
            ax.plot(mid, pts[pcol], "o", ms=4, color="tab:red", label="steady point")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if len(pts):
        axes[0].legend(loc="upper left")
    axes[-1].set_xlabel("time since the first sample (s)")
    runs = store.runs()
    name = runs.loc[runs["id"] == run_id, "plan"].iloc[0] if len(runs) else ""
    axes[0].set_title(f"run {run_id}: {name}, {store.status(run_id)}, {len(pts)} steady points")
    return save_figure(fig, path)


def plot_model(model, sources: list, path: str | Path) -> Path:
    """CT, CP and eta against J: each source's points coloured by rpm, the model's curves at
    its reference rpm with the 95 % band of the mean (CT, CP). A static model (J = 0) is
    drawn against rpm, with the motor+ESC efficiency in the third panel; a thrust-only
    model has no CP or eta curve."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
    static = model.static
    rpms = np.concatenate([s.table.rpm for s in sources])
    rpm_ref = model.ct_fit.rpm_ref
    at: dict[str, np.ndarray | None]
    if static:
        x = np.linspace(np.nanmin(rpms), np.nanmax(rpms), 200)
        at = {"j": np.zeros_like(x), "rpm": x}
    else:
        j_lo, j_hi = model.j_range
        x = np.linspace(j_lo, j_hi, 200)
        at = {"j": x, "rpm": None}
    markers = "os^vD"
    sc = None
    third = "eta_motor_esc" if static else "eta_prop"
    for k, src in enumerate(sources):
        t = src.table
        rpm = np.where(np.isfinite(t.rpm), t.rpm, np.nan)
        for ax, y in zip(axes, (t.ct, t.cp, getattr(t, third)), strict=True):
            sc = ax.scatter(t.rpm if static else t.j, y, c=rpm, s=14, cmap="viridis",
                            marker=markers[k % 5], label=Path(src.name).name[:40])
    fit_label = "fit" if static else f"fit at {rpm_ref or 0:.0f} rpm"
    for ax, fit, label in ((axes[0], model.ct_fit, "CT"), (axes[1], model.cp_fit, "CP")):
        ax.set_ylabel(label + ("0 (static)" if static else ""))
        if fit is None:
            ax.text(0.5, 0.5, "no torque in the data", transform=ax.transAxes, ha="center")
            continue
        lo, hi = fit.predict_band(at["j"], at["rpm"])
        ax.plot(x, fit.predict(at["j"], at["rpm"]), "k-", lw=1.2, label=fit_label)
        ax.fill_between(x, lo, hi, color="k", alpha=0.2, label="95 % band")
    if not static and model.cp_fit is not None:
        axes[2].plot(x, model.eta(x), "k-", lw=1.2, label="J CT/CP of the fits")
    axes[2].set_ylabel(third)
    axes[2].set_ylim(0, 1)
    for ax in axes:
        ax.set_xlabel("rpm" if static else "advance ratio J = V/(nD)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    if axes[2].get_legend_handles_labels()[0]:
        axes[2].legend(fontsize=8)
    if sc is not None:
        fig.colorbar(sc, ax=axes, label="rpm", shrink=0.8)
    kind = "static " if static else ""
    fig.suptitle(f"{kind}propulsion model, D = {model.prop_diameter_m:.4g} m")
    return save_figure(fig, path)
