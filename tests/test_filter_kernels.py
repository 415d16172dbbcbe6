"""The compiled filter kernels' named parameters and pieces against the numpy model: the
process-noise square root for every state layout, the sigma points, the parameter tuples
that :func:`estimation.wind.estimate.setup` builds, and the module split (issue 15)."""

from __future__ import annotations

import math
from dataclasses import replace
from itertools import product

import numpy as np
import pytest

from estimation.filters import kernels as nb
from estimation.filters.sigma import merwe_weights, sigma_points
from estimation.wind import model
from estimation.wind.estimate import setup
from estimation.wind.kernel import _sqrt_q
from estimation.wind.options import WindOptions


def _inputs(rows: int = 3, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    euler = rng.uniform(-0.6, 0.6, (rows, 3))
    u = model.inputs(rng.normal(size=(rows, 3)), rng.normal(size=(rows, 3)), euler)
    u[:, 18:21] = rng.uniform(0.1, 1.0, (rows, 3))
    return u


@pytest.mark.parametrize("scale,bias,heading", list(product((False, True), repeat=3)))
def test_compiled_process_noise_equals_the_numpy_model(scale, bias, heading):
    opts = WindOptions(estimate_scale=scale, estimate_bias=bias, estimate_heading=heading,
                       scale_walk_per_sqrt_s=3e-4, heading_walk_rad_sqrt_s=2e-3,
                       accel_bias_walk_m_s2_sqrt_s=0.02)
    cfg = setup(opts)
    u = _inputs()
    assert cfg.params.layout == model.layout(scale, bias, heading)
    for dt in (0.01, 0.3, 2.0):  # 2 s > max_step_s: the gap noise
        g = np.empty((cfg.n, cfg.n))
        _sqrt_q(u, 1, dt, cfg.params, g)
        ref = model.sqrt_q(u[1], dt, cfg.params)
        np.testing.assert_allclose(g, ref, rtol=0, atol=1e-15)
    big = model.sqrt_q(u[1], 2.0, cfg.params)[0, 0]
    assert big == pytest.approx(math.hypot(opts.accel_std_m_s2_sqrt_s * math.sqrt(2.0),
                                           opts.gap_std_m_s))
    if heading:
        ih = cfg.params.layout.heading
        assert g[ih, ih] == pytest.approx(2e-3 * math.sqrt(2.0))


def test_setup_names_every_parameter_with_a_fixed_type():
    opts = WindOptions(estimate_scale=True, estimate_bias=True, estimate_heading=True,
                       adapt_wind_walk=True, wind_d_tau_s=5, wind_walk_min_m_s_sqrt_s=0.02)
    p = setup(opts).params
    assert p.walk.window_s == opts.wind_walk_window_s and p.walk.lo == 0.02
    assert p.noise.tau_d_s == 5.0 and p.reset_speed == opts.reset_speed_m_s
    # a field that is an int one time and a float the next compiles the loops twice
    for tup in (p.noise, p.walk):
        assert all(type(v) is float for v in tup), tup
    assert all(type(v) is int for v in p.layout)
    off = setup(replace(opts, adapt_wind_walk=False, wind_d_tau_s=None)).params
    assert off.walk.window_s == 0.0 and off.noise.tau_d_s == 0.0


def test_compiled_sigma_points_equal_numpy():
    n = 7
    rng = np.random.default_rng(3)
    x = rng.normal(size=n)
    s = np.linalg.cholesky(np.cov(rng.normal(size=(n, 40))))
    w = merwe_weights(n, 1.0, 2.0, 0.0)
    out = np.empty((2 * n + 1, n))
    nb.sigma_nb(x, s, w.gamma, out)
    np.testing.assert_allclose(out, sigma_points(x, s, w.gamma), rtol=0, atol=1e-14)


def test_compiled_predict_equals_the_covariance_of_the_points():
    n = 5
    rng = np.random.default_rng(4)
    w = merwe_weights(n, 1.0, 2.0, 0.0)
    y = rng.normal(size=(2 * n + 1, n))
    sq = np.tril(rng.normal(size=(n, n)))
    ws = nb.workspace(n, n, n)
    for mean_state in (False, True):
        ut = nb.Unscented(w.wm, w.wc, float(w.gamma), mean_state)
        x, s = np.empty(n), np.empty((n, n))
        assert not nb.predict_nb(y, sq, n, ut, x, s, ws)
        xm = y[0] if mean_state else w.wm @ y
        d = y - xm
        p = (w.wc[:, None] * d).T @ d + sq @ sq.T
        np.testing.assert_allclose(x, xm, atol=1e-14)
        np.testing.assert_allclose(s @ s.T, p, atol=1e-12)
        assert np.all(np.diag(s) > 0) and np.allclose(s, np.tril(s))


def test_kernels_are_split_by_job():
    from estimation.filters import kernels_filter, kernels_gate, kernels_linalg, kernels_smoother

    assert nb.update_nb is kernels_filter.update_nb
    assert nb.smooth_nb is kernels_smoother.smooth_nb
    assert nb.gate_nb is kernels_gate.gate_nb
    assert nb.tria_nb is kernels_linalg.tria_nb
    assert nb.Unscented._fields == ("wm", "wc", "gamma", "mean_state")
