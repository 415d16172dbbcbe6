"""Plots of a trajectory/atmosphere reconstruction, after the EDL reconstruction papers:
altitude and Mach with 1-sigma bands, forward/backward/smoothed altitude uncertainty, and the
reconstructed pressure against altitude with its band."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from benchctl.plots.figfile import save_figure


def plot_reconstruction(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write a 2x2 figure of ``frame`` (from ``Reconstruction.to_frame``) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = frame.index.to_numpy()
    fig, ax = plt.subplots(2, 2, figsize=(10, 7))
    a = ax[0, 0]
    a.plot(t, frame.alt_m, label="smoothed")
    a.fill_between(t, frame.alt_m - 10 * frame.alt_m_sigma, frame.alt_m + 10 * frame.alt_m_sigma,
                   alpha=0.3, label="10 x 1-sigma (1-sigma is too thin to see)")
    a.set(xlabel="time (s)", ylabel="altitude (m)")
    a.legend()
    a = ax[0, 1]
    a.plot(t, frame.mach)
    a.set(xlabel="time (s)", ylabel="Mach")
    a = ax[1, 0]
    for col, lab in (("alt_m_sigma_forward", "forward"), ("alt_m_sigma_backward", "backward"),
                     ("alt_m_sigma", "smoothed")):
        a.semilogy(t, frame[col], label=lab)
    a.set(xlabel="time (s)", ylabel="altitude 1-sigma (m)")
    a.legend()
    a = ax[1, 1]
    f = frame.sort_values("alt_m")
    p, s = f.pressure_pa / 1e3, f.pressure_pa_sigma / 1e3
    a.plot(p, f.alt_m)
    a.fill_betweenx(f.alt_m, p - s, p + s, alpha=0.3)
    a.set(xlabel="static pressure (kPa)", ylabel="altitude (m)")
    fig.tight_layout()
    return save_figure(fig, path)
