"""The aerodynamic database error as constant states (issue 13): model, smoother, Monte Carlo.

The truth's port Cp is ``s Cp_table + c_i`` with ``s`` and ``c_i`` drawn per shot from the
prior the filter assumes (:func:`hw_sim.ballistic.draw_cp_error`); the filter reads the
nominal table and estimates ``s`` and the ``c_i`` (``benchmarks/recon_coverage.py
--cp-mismatch``, whose 48-shot figures are in the README).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from estimation.filters.two_filter import fraser_potter
from estimation.reconstruction import PortTable, Sigmas, StateLayout, initial_state, port_model
from estimation.reconstruction import reconstruct as run_reconstruction
from estimation.reconstruction.reconstruct import state_difference
from estimation.reconstruction.state import normalize
from hw_sim.ballistic import ShotConfig, cp_table, draw_cp_error, simulate_shot

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import recon_coverage as rc

PORTS = rc.PORTS
MC_SHOTS = 6
NOISE = {"pressure_walk": 3.0, "density_walk": 0.0, "density_walk_per_m": 3e-4}
"""The atmosphere's random walks of the README figures (recon_coverage.py options)."""


def _table(cfg: ShotConfig) -> PortTable:
    tab = cp_table(cfg.capsule)
    return PortTable(tab.alpha_total_rad, tab.mach, tab.wind_clock_rad, tab.values)


def test_port_model_with_cp_states_reads_the_mismatched_truth() -> None:
    """``p + (s Cp_table + c_i) qbar`` at the true state and true ``s, c`` is the
    simulator's port pressure of a shot flown with that Cp law (to the table's
    interpolation, ~3e-4 of qbar)."""
    cp = {"cp_scale": 1.03, "cp_offset": (0.01, -0.02, 0.0, 0.015, -0.005)}
    shot = simulate_shot(ShotConfig(seed=2, imu_rate_hz=100.0, duration_s=0.5, **cp))
    layout = StateLayout(cp_scale=True, cp_offsets=5)
    model = port_model(_table(shot.config), 1.0, layout=layout)
    for k in (0, 20, 45):
        r = shot.truth.iloc[k]
        x = initial_state([r.north_m, r.east_m, r.down_m], [r.vn, r.ve, r.vd],
                          [r.qw, r.qx, r.qy, r.qz], r.pressure_pa, r.density_kg_m3,
                          layout=layout, cp_scale=cp["cp_scale"], cp_offset=cp["cp_offset"])
        got = model.h(x, 0.0)
        want = r[list(PORTS)].to_numpy(dtype=float)
        assert np.max(np.abs(got - want)) < 6e-4 * r.dynamic_pressure_pa
    assert layout.names[12:] == ("cp_scale", *(f"cp_offset_{i}" for i in range(1, 6)))
    with pytest.raises(ValueError, match="layout has 4 Cp offsets, the table 5 ports"):
        port_model(_table(shot.config), 1.0, layout=StateLayout(cp_offsets=4))
    with pytest.raises(ValueError, match="cp_offsets must be an int >= 0"):
        StateLayout(cp_offsets=-1)


def test_draws_follow_the_prior() -> None:
    rng = np.random.default_rng(0)
    d = [draw_cp_error(rng, 0.02, 0.01, 5) for _ in range(4000)]
    s = np.array([x["cp_scale"] for x in d])
    c = np.array([x["cp_offset"] for x in d])
    assert abs(s.mean() - 1.0) < 4 * 0.02 / np.sqrt(4000) and abs(s.std() - 0.02) < 1e-3
    assert c.shape == (4000, 5) and abs(c.std() - 0.01) < 5e-4


@pytest.fixture(scope="module")
def mc():
    """``MC_SHOTS`` mismatched shots (seeds 1..N, 2 s at 100 Hz), each reconstructed with
    the Cp states and with the old white-noise treatment (no Cp states, ``sigma_cp`` 1e-3)."""
    out = {}
    for model in ("states", "white"):
        case = rc.Case(cp_mismatch=True, cp_model=model, **NOISE)
        out[model] = rc.run(MC_SHOTS if model == "states" else 3, case)
    return out


def test_smoothed_pressure_and_density_cover_68_percent(mc) -> None:
    """Smoothed 1-sigma coverage of p and rho over 6 mismatched shots (seeds 1-6).

    150 shots (README: ``recon_coverage.py --shots 150 --cp-mismatch --cp-model states
    --pressure-walk 3 --density-walk 0 --density-walk-per-m 3e-4``): p 0.713 +- 0.033,
    rho 0.641 +- 0.032. One shot's error is nearly constant in time, so a shot covers close
    to 0 or 1: the per-shot coverage has a std of 0.40 (0.033 sqrt(150)), and the mean of
    6 shots a standard error of 0.16. The band 0.68 +- 0.3 is 1.8 standard errors (a
    consistent filter fails it ~7 % of the time over a fresh set of seeds; these seeds are
    fixed, so the test is deterministic). It is a coarse test: it separates the Cp states
    from the white-noise treatment (next test: 0.07-0.08 over 48 shots, ~4 standard errors
    outside), not 0.68 from 0.6; the 150-shot benchmark is the fine one. 6 + 3 shots take
    ~10 s on an idle 2-core machine, ~22 s beside two busy benchmark processes.
    """
    for key in ("p", "rho"):
        cover = np.asarray(mc["states"]["smoothed"][key])
        assert abs(cover.mean() - 0.68) < 0.3, (key, cover)
    assert mc["states"]["max_pressure_error_pa"] < 500.0


def test_white_noise_database_error_is_over_confident(mc) -> None:
    """The old treatment (Cp error as white noise on every sample) on the same mismatched
    truth: the database error averages down as 1/sqrt(N) in the filter but not in the data,
    so p and rho are many sigma off (48 shots: smoothed coverage 0.0 of p, NEES of 8 states
    in the hundreds; README)."""
    sm = mc["white"]["smoothed"]
    assert np.mean(sm["p"]) < 0.3 and np.mean(sm["rho"]) < 0.3
    assert np.concatenate(sm["nees8"]).mean() > 50.0


def test_constant_states_are_not_counted_twice() -> None:
    """A constant seen by both passes: the backward pass carries the Cp prior (not
    ``kappa^2 P_f(N)``, which made that pass over-confident) and the smoother takes it out
    again (``remove_constant_prior``), so the smoothed sigma of the offsets is the forward
    end's at every sample, as for any constant (linear theory: both are the posterior
    given all the data), within 2 % (measured: 0.4 %); without the removal they are 3-8 %
    small. The scale ``s`` is not as exact: the ports see the product ``s rho qbar`` and the
    two EKF passes linearise it at different estimates (the backward pass's sigma of ``s``
    at the first sample is 0.9 of the forward's at the last, over nearly the same data),
    so its smoothed sigma dips to 0.70 of the forward end's mid-shot (seed 3); the bound
    is 0.35. This is the one place where the smoothed Cp states are over-confident."""
    case = rc.Case(cp_mismatch=True, cp_model="states", **NOISE)
    shot = rc.shot_for(3, case)
    rec = run_reconstruction(shot.log,
                             rc.setup_for(shot, True, np.random.default_rng(1003), case))
    idx = rec.layout.cp_indices
    ratio = rec.smoothed.sigma[:, idx] / rec.forward.sigma[-1, idx]
    offsets = ratio[:, 1:]
    assert np.all(np.abs(offsets - 1.0) < 0.02), (offsets.min(), offsets.max())
    assert np.all(np.abs(ratio[:, 0] - 1.0) < 0.35), (ratio[:, 0].min(), ratio[:, 0].max())
    # without taking it out, the prior is counted twice: sigma_c ~ 0.4 of the prior's, so
    # the prior is ~1/6 of the information and the offsets' sigma comes out ~7 % small
    raw = fraser_potter(rec.forward, rec.backward, difference=state_difference,
                        normalize=normalize)
    assert np.all(raw.sigma[:, idx[1:]] / rec.forward.sigma[-1, idx[1:]] < 0.97)
    assert np.all(rec.forward.sigma[-1, idx[1:]] < Sigmas(1, 1, 1, 1, 1).cp_offset)
