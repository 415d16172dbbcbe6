"""The operating point of each fitted Tyto drive against its own logged steps.

For every step-test export in ``$BENCHCTL_REFDATA/tyto-16x5.4`` (Tyto Robotics, 16x5.4 prop,
see its PROVENANCE.md; not in the project, no licence to redistribute: by default the folder
``BENCHCTL_REFDATA`` names, else ``../shared/data``): ``benchctl fit`` (D = 0.4064 m,
rho = 1.2 kg/m^3: the exports carry neither), then
:func:`models.operating_point.operating_point` at every logged step from its throttle pulse
and logged bus voltage (static: V = 0). Printed per file: the steps inside the fitted range,
the median relative error of rpm, bus current and thrust, and the fraction within 2 sigma
(with the lack-of-fit terms, the default, and without them). In-sample: the fit saw these
steps, so this checks the solve and its bounds, not the fit's generality (the
simulator test in tests/test_operating_point.py predicts points the fit never saw).

    python benchmarks/operating_point_tyto.py [--data $BENCHCTL_REFDATA/tyto-16x5.4]
"""

from __future__ import annotations

import argparse
import io
import sys
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchctl import reference_data
from benchctl.cli.fit import fit_sources
from benchctl.io.fit_inputs import load_sources
from models.operating_point import operating_point

DIAMETER_M, RHO = 0.4064, 1.2
G = 9.80665


def one(path: Path) -> str:
    with redirect_stdout(io.StringIO()):
        model = fit_sources(load_sources([str(path)], DIAMETER_M, RHO), DIAMETER_M, True,
                            sys.stdout)
    name = path.stem[:44]
    if model.motor_fit is None:
        return f"{name:44s}  no motor constants (the fit left them out)"
    d = pd.read_csv(path)
    d = d[d["Rotation speed (rpm)"] > 100]
    args = (d["Throttle (µs)"].to_numpy(float), 0.0, RHO, d["Voltage (V)"].to_numpy(float))
    try:
        op = operating_point(model, *args)
        bare = operating_point(model, *args, lack_of_fit=False)
    except ValueError as exc:
        return f"{name:44s}  refused: {exc}"
    ok = op.in_range
    meas = {"rpm": d["Rotation speed (rpm)"].to_numpy(float),
            "bus_current_a": d["Current (A)"].to_numpy(float),
            "thrust_n": d["Thrust (kgf)"].to_numpy(float) * G}
    std = {"rpm": "rpm_std", "bus_current_a": "bus_current_std_a", "thrust_n": "thrust_std_n"}
    cells = []
    for k, y in meas.items():
        rel = np.median(np.abs(getattr(op, k)[ok] / y[ok] - 1))
        z = np.abs(getattr(op, k)[ok] - y[ok]) / getattr(op, std[k])[ok]
        zb = np.abs(getattr(bare, k)[ok] - y[ok]) / getattr(bare, std[k])[ok]
        cells.append(f"{100 * rel:5.1f} % {np.mean(z < 2):4.2f}/{np.mean(zb < 2):4.2f}")
    return f"{name:44s} {ok.sum():2d}/{ok.size:2d}  " + "  ".join(cells)


def default_data(name: str) -> Path:
    """``reference_data.path(name)``, else the shared data next to the repository; exits
    with the reason (the set, its licence, ``BENCHCTL_REFDATA``) where neither holds it."""
    try:
        return reference_data.path(name)
    except reference_data.ReferenceDataMissing as exc:
        shared = Path(__file__).resolve().parents[2] / "shared" / "data" / name
        if shared.is_dir():
            return shared
        sys.exit(str(exc))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help="the Tyto folder (default: $BENCHCTL_REFDATA/tyto-16x5.4, "
                                   "else ../shared/data/tyto-16x5.4)")
    a = ap.parse_args()
    if a.data is None:
        a.data = default_data("tyto-16x5.4")
    files = sorted(Path(a.data).glob("*.csv"))
    if not files:
        sys.exit(f"{a.data}: no CSV files")
    print("each of rpm, bus current, thrust: median |error|, fraction within 2 sigma with the "
          "lack-of-fit terms / without")
    print(f"{'file':44s} {'in':>5s}  {'rpm':^21s}  {'current':^21s}  {'thrust':^21s}")
    for f in files:
        print(one(f))


if __name__ == "__main__":
    main()
