"""The compiled wind filter and smoother against numbers recorded from the kernels before
they were split into modules with named parameters (issue 15): the same log, the same options,
the same results to 1e-12.

The log is a 30-s slice of the simulated circling flight of ``tests/test_wind.py`` (PLAN,
seed 1) stored in ``tests/data/wind_kernel_reference.npz`` as float32 (read back as float64,
so that the inputs do not depend on the simulator), with an airspeed spike and a GPS spike
for the gates and a 1-s hole in the time base for the gap noise. Three option sets cover the
kernels' branches: the defaults with the vane (pitot gain, heading offset, polar reset,
inflating gates, model-noise adaptation), every optional state with the walk adaptation, the
Gauss-Markov vertical wind, rejecting gates and the weighted mean, and the benchmark's
6-state filter without gates.

    python tests/test_wind_kernel_reference.py --record   # rewrite the reference file
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from estimation import wind

DATA = Path(__file__).parent / "data" / "wind_kernel_reference.npz"
COLUMNS = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "roll", "pitch",
           "yaw", "vn", "ve", "vd", "airspeed_m_s", "aoa")
ROWS = 3000
EVERY = 10
"""The stored rows of the records: every 10th and the last (every 50th for the square roots)."""
CASES: dict[str, dict[str, Any]] = {
    "defaults_aoa": {"aoa": True, "gps_latency_s": 0.1, "aoa_offset_rad": 0.035},
    "all_states_adaptive": {"aoa": True, "gps_latency_s": 0.1, "aoa_offset_rad": 0.035,
                            "estimate_scale": True, "estimate_heading": True,
                            "estimate_bias": True, "adapt_wind_walk": True,
                            "wind_d_tau_s": 5.0, "gate_mode": "reject", "mean_state": False},
    "six_states_no_gate": {"aoa": False, "estimate_scale": False, "estimate_heading": False,
                           "estimate_bias": False, "sideslip": False, "gate_prob": None,
                           "mean_state": False, "gps_latency_s": 0.1},
}
TOL = 1e-12


def _simulated_log() -> pd.DataFrame:
    """The slice of the simulated flight, with the spikes and the hole (float32 values)."""
    from hw_sim.flight import simulate

    sys.path.insert(0, str(Path(__file__).parent))
    from test_wind import PLAN

    log = simulate(PLAN, seed=1).log.iloc[:ROWS][list(COLUMNS)].copy()
    log.iloc[900, log.columns.get_loc("airspeed_m_s")] += 20.0
    i = int(np.flatnonzero(np.isfinite(log["vn"].to_numpy()))[60])
    log.iloc[i, log.columns.get_loc("vn")] += 8.0
    t = log.index.to_numpy().copy()
    t[2000:] += 1.0
    log.index = pd.Index(t, name="time_s")
    return log.astype(np.float32)


def _log_from(data: Any) -> pd.DataFrame:
    log = pd.DataFrame(np.asarray(data["log"], dtype=np.float64), columns=list(COLUMNS),
                       index=pd.Index(np.asarray(data["t"], dtype=np.float64), name="time_s"))
    return log


def _records(log: pd.DataFrame) -> dict[str, np.ndarray]:
    """The numbers each case is compared on."""
    out: dict[str, np.ndarray] = {}
    for name, kw in CASES.items():
        opts = dict(kw)
        aoa = opts.pop("aoa")
        est = wind.estimate(log, smooth=True, aoa=aoa, engine="numba", **opts)
        f, s = est.filtered, est.smoothed_result
        rows = np.r_[np.arange(0, f.t.size, EVERY), f.t.size - 1]
        sparse = rows[::5]
        out[f"{name}/fx"] = f.x[rows]
        out[f"{name}/fs"] = f.s[sparse]
        out[f"{name}/nis"] = f.nis[rows]
        out[f"{name}/inn"] = f.innovations[rows]
        out[f"{name}/counts"] = f.counts
        out[f"{name}/repairs"] = np.array([f.repairs, s.repairs, est.filter_passes])
        out[f"{name}/sx"] = s.x[rows]
        out[f"{name}/ss"] = s.s[sparse]
        out[f"{name}/walk"] = est.wind_walk[rows]
    return out


def record() -> None:
    """Write the reference file from the current code."""
    log = _simulated_log()
    recs = _records(_log_from({"log": log.to_numpy(), "t": log.index.to_numpy()}))
    np.savez_compressed(DATA, log=log.to_numpy(), t=log.index.to_numpy(dtype=np.float64),
                        **recs)


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(DATA) as data:
        return {k: data[k] for k in data.files}


@pytest.fixture(scope="module")
def now(reference) -> dict[str, np.ndarray]:
    return _records(_log_from(reference))


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_kernels_give_the_recorded_numbers(case, reference, now):
    keys = [k for k in reference if k.startswith(case + "/")]
    assert len(keys) == 9
    for key in keys:
        np.testing.assert_allclose(now[key], reference[key], rtol=TOL, atol=TOL, err_msg=key)


def test_the_reference_exercises_the_branches(reference):
    # a gate that inflated (defaults) and one that rejected, a walk that moved, a gap
    c = reference["defaults_aoa/counts"]
    assert c[:, 4].sum() >= 1
    r = reference["all_states_adaptive/counts"]
    assert r[:, 2].sum() >= 1
    walk = reference["all_states_adaptive/walk"]
    assert np.nanmax(walk[:, 0]) > 1.01 * np.nanmin(walk[:, 0])
    assert np.max(np.diff(reference["t"])) > 0.5
    assert reference["all_states_adaptive/fx"].shape[1] == 11


if __name__ == "__main__" and "--record" in sys.argv:
    record()
