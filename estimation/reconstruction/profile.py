"""The reconstructed atmosphere as a table of pressure against altitude, beside a reference.

The EDL reconstructions compare the free-stream pressure they estimate along the trajectory
with an independent profile: a meteorological balloon or, on a ballistic range, the range's
weather station (Karlgaard et al., J. Spacecr. Rockets 51(4), 2014). The smoothed samples are
grouped in altitude bands of ``step_m``; in each band the table gives the mean reconstructed
pressure, its 1-sigma (the mean of the samples' sigmas: the errors along a short trajectory
are correlated, so averaging does not reduce them), and, with a reference profile (altitude
and pressure columns), the reference interpolated linearly at the band's mean altitude and
the difference in Pa and in sigmas.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

PROFILE_COLUMNS = ("alt_m", "samples", "pressure_pa", "pressure_pa_sigma", "reference_pa",
                   "difference_pa", "difference_sigma")


def pressure_profile(frame: pd.DataFrame, reference: pd.DataFrame | None = None,
                     step_m: float | None = None, rows: int = 10) -> pd.DataFrame:
    """The table of the module docstring.

    Parameters
    ----------
    frame : pandas.DataFrame
        ``Reconstruction.to_frame()``: ``alt_m``, ``pressure_pa``, ``pressure_pa_sigma``.
    reference : pandas.DataFrame, optional
        ``alt_m`` and ``pressure_pa`` of the reference profile (any order of rows).
    step_m : float, optional
        Height of a band (m); by default the altitude range over ``rows``.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`PROFILE_COLUMNS` (the reference columns NaN without a reference, and
        outside its altitude range), lowest band first.

    Raises
    ------
    ValueError
        A missing column, a reference with fewer than 2 finite rows, or ``step_m`` <= 0.
    """
    for col in ("alt_m", "pressure_pa", "pressure_pa_sigma"):
        if col not in frame.columns:
            raise ValueError(f"reconstruction frame: no column {col!r}")
    alt = frame["alt_m"].to_numpy(dtype=float)
    p = frame["pressure_pa"].to_numpy(dtype=float)
    sig = frame["pressure_pa_sigma"].to_numpy(dtype=float)
    ok = np.isfinite(alt) & np.isfinite(p) & np.isfinite(sig)
    alt, p, sig = alt[ok], p[ok], sig[ok]
    if alt.size == 0:
        raise ValueError("reconstruction frame: no finite altitude and pressure")
    lo, hi = float(alt.min()), float(alt.max())
    if step_m is None:
        step_m = max((hi - lo) / max(rows, 1), 1e-6)
    if not (isinstance(step_m, int | float) and math.isfinite(step_m) and step_m > 0):
        raise ValueError(f"step_m: must be a number > 0, got {step_m!r}")
    bands = max(math.ceil((hi - lo) / step_m - 1e-9), 1)
    band = np.minimum(((alt - lo) / step_m).astype(int), bands - 1)
    ref_alt = ref_p = None
    if reference is not None:
        for col in ("alt_m", "pressure_pa"):
            if col not in reference.columns:
                raise ValueError(f"reference: no column {col!r}")
        ra = reference["alt_m"].to_numpy(dtype=float)
        rp = reference["pressure_pa"].to_numpy(dtype=float)
        good = np.isfinite(ra) & np.isfinite(rp)
        if good.sum() < 2:
            raise ValueError("reference: fewer than 2 rows with a finite alt_m and pressure_pa")
        order = np.argsort(ra[good])
        ref_alt, ref_p = ra[good][order], rp[good][order]
    out = []
    for b in np.unique(band):
        m = band == b
        a, pm, sm = float(alt[m].mean()), float(p[m].mean()), float(sig[m].mean())
        ref = diff = z = math.nan
        if ref_alt is not None and ref_p is not None and ref_alt[0] <= a <= ref_alt[-1]:
            ref = float(np.interp(a, ref_alt, ref_p))
            diff = pm - ref
            z = diff / sm if sm > 0 else math.nan
        out.append((a, int(m.sum()), pm, sm, ref, diff, z))
    return pd.DataFrame(out, columns=list(PROFILE_COLUMNS))
