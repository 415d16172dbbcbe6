"""The full-turn wind reference of a Paparazzi flight, and the onboard estimate against it.

Finds every full turn of the log (:func:`estimation.wind.turn_reference`), prints the
accepted turns (GPS circle centre = reference wind, its sigma, the pitot-predicted centre
shift, airspeed variation, pitot scale, heading offset), the rejected ones with their reasons,
and, per accepted turn, the onboard Paparazzi wind (``WIND_INFO_RET``) and the SR-UKF's
(smoothed and filtered, with and without the heading-offset state) averaged over the turn
minus the reference, with the RMS and median of ``|difference|`` and the 95 % ellipse test
(:func:`estimation.wind.compare`; the onboard estimate has no covariance, so the ellipse is
the reference's alone). ``--all`` keeps every turn whatever its airspeed variation and fit
RMS (the screening is then only the fix count, duration and coverage).

Usage: ``python benchmarks/wind_turns.py [PATH] [--all] [--gps-latency-s 0] [--set NAME=VALUE]``;
PATH defaults
to the ENAC flight, ``$BENCHCTL_REFDATA/enac-flight-a/export_wind_est.csv``, else
``../shared/data/enac-flight-a/export_wind_est.csv`` relative to the repository (the set is
not in the project: no licence to redistribute).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from benchctl import reference_data
from benchctl.cli.flight.wind import option_value
from estimation import logs, wind

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
ENAC_FILE = "export_wind_est.csv"
TABLE = ["t_start_s", "duration_s", "n_fixes", "direction", "wind_n", "wind_e", "wind_n_std",
         "wind_e_std", "airspeed_shift_n", "airspeed_shift_e", "fit_rms_m_s", "airspeed_cv",
         "pitot_scale", "heading_offset_rad", "reasons"]


NO_VANE = {"wind_d_tau_s": 5.0, "wind_walk_d_m_s_sqrt_s": 0.02, "wind_prior_std_d_m_s": 0.1}
"""The ENAC flight has no vane: the vertical wind held near zero (README, Wind estimation)."""


def estimates(path: Path, log: pd.DataFrame, latency: float, options: dict | None = None
              ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """The wind estimates to compare: name -> (t, wind (N, 3), covariance (N, 3, 3) or
    None): the onboard Paparazzi estimator of the file and the SR-UKF, smoothed and
    filtered, with the defaults (the heading offset estimated where observable) and without
    the heading-offset state; ``options``: more wind options for all of them."""
    t, w = wind.onboard_paparazzi_wind(path)
    out: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray | None]] = {
        "onboard Paparazzi": (t, w, None)}
    for label, extra in (("SR-UKF", {}), ("SR-UKF without heading offset",
                                          {"estimate_heading": False})):
        for smooth in (True, False):
            est = wind.estimate(log, smooth=smooth, gps_latency_s=latency,
                                **{**NO_VANE, **(options or {}), **extra})
            out[f"{label}, {'smoothed' if smooth else 'filtered'}"] = (
                est.t, est.wind, est.wind_cov)
    return out


def default_path() -> Path:
    """The ENAC export: ``reference_data.path("enac-flight-a")``, else the shared data next
    to the repository; exits with the reason (the set, its licence, ``BENCHCTL_REFDATA``)
    where neither holds it."""
    try:
        return reference_data.path("enac-flight-a") / ENAC_FILE
    except reference_data.ReferenceDataMissing as exc:
        if (SHARED / "enac-flight-a").is_dir():
            return SHARED / "enac-flight-a" / ENAC_FILE
        sys.exit(str(exc))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("path", nargs="?", type=Path,
                    help="Paparazzi export (default: the ENAC flight in $BENCHCTL_REFDATA, "
                         "else ../shared/data)")
    ap.add_argument("--all", action="store_true",
                    help="keep turns whatever their airspeed CV and fit RMS")
    ap.add_argument("--gps-latency-s", type=float, default=0.0,
                    help="GPS velocity latency, s (yaw and pitot are taken that much earlier)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a wind option for the SR-UKF runs, e.g. air_data_rows=5 (repeatable)")
    args = ap.parse_args(argv)
    options = {k: option_value(v) for k, v in (item.split("=", 1) for item in args.set)}
    if args.path is None:
        args.path = default_path()
    try:
        log = logs.read(args.path)
    except logs.LogError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    relax = {"max_airspeed_cv": np.inf, "max_fit_rms_m_s": np.inf} if args.all else {}
    ref = wind.turn_reference(log, gps_latency_s=args.gps_latency_s, **relax)
    s = ref.summary()
    print(f"{args.path}: {ref.n_found} full turns, {ref.n_accepted} accepted, rejected "
          f"{s['rejected'] or 'none'}")
    with pd.option_context("display.width", 220, "display.max_columns", 30):
        print("\naccepted turns (m/s, rad)\n" + ref.to_frame()[TABLE].round(3).to_string())
        if ref.n_rejected:
            print("\nrejected turns\n" + ref.to_frame(rejected=True)[TABLE].round(3).to_string())
    if ref.n_accepted:
        corr = np.median(ref.wind - [[t.airspeed_shift_n, t.airspeed_shift_e]
                                     for t in ref.turns], axis=0)
        print(f"\nmedian reference wind N {s['median_wind_n_m_s']:+.2f} E "
              f"{s['median_wind_e_m_s']:+.2f} m/s (pitot-shape corrected N {corr[0]:+.2f} "
              f"E {corr[1]:+.2f}); pitot scale {s['pitot_scale']:.3f}; heading offset "
              f"{np.degrees(s['heading_offset_rad']):+.1f} deg")
    verdicts = []
    for name, (t, w, cov) in estimates(args.path, log, args.gps_latency_s, options).items():
        cmp = wind.compare(ref, t, w, cov)
        print(f"\n{name} - reference per turn (m/s)")
        print(cmp.to_frame()[["t_start_s", "est_n", "est_e", "diff_n", "diff_e", "diff_m_s",
                              "mahalanobis2", "passed"]].round(2).to_string())
        verdicts.append(f"{name}: {cmp.verdict}")
    print("\n" + "\n".join(verdicts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
