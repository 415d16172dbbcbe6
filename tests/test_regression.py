"""Stepwise regression (partial F) and EFFRLS (forgetting factor) against known truths."""

from __future__ import annotations

import numpy as np
import pytest
import statsmodels.api as sm
from scipy.signal import lfilter

from estimation.regression import effrls, ffrls, stepwise
from estimation.regression.effrls import choose_forgetting_factor


def _data(seed: int = 5, n: int = 400):
    rng = np.random.default_rng(seed)
    x = {f"x{i}": rng.normal(size=n) for i in range(1, 6)}
    x["x4"] = 0.6 * x["x1"] + 0.8 * rng.normal(size=n)  # correlated spurious candidate
    y = 2.0 + 3.0 * x["x1"] - 1.5 * x["x3"] + 0.3 * rng.normal(size=n)
    return y, x


def test_stepwise_picks_true_terms_and_rejects_spurious():
    y, x = _data()
    res = stepwise(y, x)
    assert set(res.terms) == {"x1", "x3"}
    assert res.terms[0] == "x1"  # the strongest enters first
    for name, true in (("const", 2.0), ("x1", 3.0), ("x3", -1.5)):
        assert abs(res.params[name] - true) < 4 * res.std_errors[name]
    table = res.table()
    assert list(table["term"]) == ["x1", "x3"]
    assert table["r2"].is_monotonic_increasing
    # partial F of the last entry = t^2 of that term in the final statsmodels fit
    fit = sm.OLS(y, sm.add_constant(np.column_stack([x["x1"], x["x3"]]))).fit()
    assert table["partial_f"].iloc[-1] == pytest.approx(fit.tvalues[2] ** 2, rel=1e-9)
    assert table["rss"].iloc[-1] == pytest.approx(fit.ssr, rel=1e-12)
    assert table["residual_variance"].iloc[-1] == pytest.approx(fit.ssr / (400 - 3), rel=1e-12)
    assert table["overall_f"].iloc[-1] == pytest.approx(fit.fvalue, rel=1e-9)


def test_stepwise_removes_a_term_made_redundant():
    # z1 enters first (it carries both a and b); once a and b are in, z1 adds nothing.
    rng = np.random.default_rng(2)
    n = 300
    a, b = rng.normal(size=n), rng.normal(size=n)
    z1 = a + b + 0.05 * rng.normal(size=n)
    y = 1.4 * a + b + 0.05 * rng.normal(size=n)
    res = stepwise(y, {"z1": z1, "a": a, "b": b})
    assert "remove" in set(res.table()["action"])
    assert set(res.terms) == {"a", "b"}


def test_stepwise_bad_inputs():
    y, x = _data()
    with pytest.raises(ValueError, match="f_remove"):
        stepwise(y, x, f_enter=2.0, f_remove=3.0)
    with pytest.raises(ValueError, match="rows but y has"):
        stepwise(y[:-1], x)
    x["x2"][3] = np.nan
    with pytest.raises(ValueError, match="x2"):
        stepwise(y, x)


def test_colored_stepwise_at_lag_zero_is_the_classical_procedure():
    y, x = _data()
    classic = stepwise(y, x)
    zero = stepwise(y, x, colored=True, max_lag=0)
    assert zero.terms == classic.terms
    a, b = classic.table(), zero.table()
    np.testing.assert_allclose(b["partial_f"], a["partial_f"], rtol=1e-9)
    for k in classic.std_errors:
        assert zero.std_errors[k] == pytest.approx(classic.std_errors[k], rel=1e-9)
    assert list(a["n_effective"]) == [400.0, 400.0] and list(a["lag"]) == [0, 0]
    assert list(b["lag"]) == [0, 0]
    np.testing.assert_allclose(b["n_effective"], 400.0, rtol=1e-9)


def _ar1(rng: np.random.Generator, phi: float, n: int) -> np.ndarray:
    return lfilter([1.0], [1.0, -phi], rng.normal(size=n)) * np.sqrt(1.0 - phi**2)


def _drifting(seed: int, n: int = 3000):
    """y = 1 + 0.3 x1 + v, v AR(1) (phi = 0.95, unit variance), x1 an AR(1) excitation
    (phi = 0.5); "mach" and "alt" are absent, slowly drifting series measured with noise
    (a random walk, an AR(1) with phi = 0.999)."""
    rng = np.random.default_rng(seed)
    x1 = _ar1(rng, 0.5, n)
    mach = 0.6 + 0.05 * np.cumsum(rng.normal(size=n)) / np.sqrt(n) + 0.002 * rng.normal(size=n)
    alt = lfilter([1.0], [1.0, -0.999], rng.normal(size=n)) / 30.0 + 0.01 * rng.normal(size=n)
    return 1.0 + 0.3 * x1 + _ar1(rng, 0.95, n), {"x1": x1, "mach": mach, "alt": alt}


def test_colored_stepwise_rejects_drifting_noise_terms():
    """Seeds 0-19, N = 3000, f_enter = 4. Measured: the classical procedure enters a noise
    term ("mach" and/or "alt", partial F up to 191) in 18 of 20 seeds; with ``colored=True``
    an absent term enters in 1 of 20 (seed 1, "alt", Wald F 5.6 at n_effective 88), and x1
    enters every time (Wald F 69-133; its n_effective is 845-1349 of 3000, near the AR(1)
    theory N (1 - 0.95 * 0.5) / (1 + 0.95 * 0.5) = 1068). Expected false-entry rate with two
    noise candidates at F > 4: ~9 % per seed; other blocks of 20 seeds gave 17-19 clean.
    """
    classic_noisy = colored_clean = true_in = 0
    for seed in range(20):
        y, cand = _drifting(seed)
        classic = stepwise(y, cand)
        colored = stepwise(y, cand, colored=True)
        classic_noisy += bool(set(classic.terms) - {"x1"})
        colored_clean += not set(colored.terms) - {"x1"}
        true_in += "x1" in colored.terms
        first = colored.steps[0]
        assert first.term == "x1" and first.action == "enter" and first.lag > 0
        assert 500 < first.n_effective < 2000
    assert classic_noisy >= 15
    assert colored_clean >= 18
    assert true_in == 20
    # the coloured standard error of x1 covers the truth and is wider than the classical
    y, cand = _drifting(0)
    colored, classic = stepwise(y, cand, colored=True), stepwise(y, {"x1": cand["x1"]})
    assert colored.std_errors["x1"] > 1.3 * classic.std_errors["x1"]
    assert abs(colored.params["x1"] - 0.3) < 2 * colored.std_errors["x1"]


def test_ffrls_tracks_a_mid_record_change_only_with_forgetting():
    rng = np.random.default_rng(9)
    n = 2000
    X = np.column_stack([np.ones(n), rng.normal(size=n)])
    theta = np.where(np.arange(n)[:, None] < n // 2, [1.0, 2.0], [1.0, 3.0])
    y = np.sum(X * theta, axis=1) + 0.05 * rng.normal(size=n)
    forget = ffrls(y, X, forgetting_factor=0.98)
    plain = ffrls(y, X, forgetting_factor=1.0)
    assert abs(forget.theta[n // 2 - 1, 1] - 2.0) < 0.03
    assert abs(forget.final[1] - 3.0) < 0.03
    # converged to the new value within ~5 memory lengths (1/(1-0.98) = 50 samples)
    assert np.all(np.abs(forget.theta[n // 2 + 250 :, 1] - 3.0) < 0.05)
    assert abs(plain.final[1] - 2.5) < 0.05  # without forgetting it averages the two
    with pytest.raises(ValueError, match="forgetting_factor"):
        ffrls(y, X, forgetting_factor=1.2)
    with pytest.raises(ValueError, match="X: expected shape"):
        ffrls(y, X[:-1])


def test_effrls_nonlinear_measurement():
    rng = np.random.default_rng(4)
    u = rng.uniform(0, 2, size=800)
    y = 1.5 * np.exp(-0.7 * u) + 0.01 * rng.normal(size=u.size)
    res = effrls(y, lambda t, k: t[0] * np.exp(t[1] * u[k]), [1.0, 0.0], 0.999, p0=10.0)
    np.testing.assert_allclose(res.final, [1.5, -0.7], atol=0.02)


def test_effrls_nonlinear_tracks_a_step_in_a_parameter():
    rng = np.random.default_rng(6)
    n = 3000
    u = rng.uniform(0, 2, size=n)
    b = np.where(np.arange(n) < n // 2, -0.7, -0.4)
    y = 1.5 * np.exp(b * u) + 0.01 * rng.normal(size=n)
    res = effrls(y, lambda t, k: t[0] * np.exp(t[1] * u[k]), [1.0, 0.0], 0.99, p0=10.0)
    assert abs(res.theta[n // 2 - 1, 1] + 0.7) < 0.02
    assert np.all(np.abs(res.theta[n // 2 + 500 :, 1] + 0.4) < 0.03)
    assert np.all(np.abs(res.theta[n // 2 + 500 :, 0] - 1.5) < 0.03)


def _linear(seed: int, n: int, sigma: float, rho: float = 0.0):
    rng = np.random.default_rng(seed)
    x1 = rng.normal(size=n)
    x2 = rho * x1 + np.sqrt(1.0 - rho**2) * rng.normal(size=n)
    X = np.column_stack([np.ones(n), x1, x2])
    return X, X @ [1.0, 2.0, -1.0] + sigma * rng.normal(size=n)


def test_chosen_forgetting_factor_follows_the_noise_and_conditioning_rule():
    X, y = _linear(1, 8000, 0.02)
    low = choose_forgetting_factor(X, y, dt=0.02)
    assert low.noise_std == pytest.approx(0.02, rel=0.05)  # block-fit noise estimate
    assert low.column_rank == 3 and low.limited_by == "noise"
    assert low.memory_s == pytest.approx(low.memory_samples * 0.02)
    assert low.forgetting_factor == pytest.approx(1.0 - 1.0 / low.memory_samples)
    # 4x the noise -> N ~ 16x longer (nu ~ noise ratio / sqrt(N)); rms(y) barely changes
    X, y4 = _linear(1, 8000, 0.08)
    high = choose_forgetting_factor(X, y4, dt=0.02)
    ratio = (high.noise_ratio / low.noise_ratio) ** 2
    assert high.memory_samples / low.memory_samples == pytest.approx(ratio, rel=0.25)
    assert ratio == pytest.approx(16.0, rel=0.1)
    # the rule's noise equation is right: at the chosen lambda the RLS estimate scatters
    # (scaled by rms(x_i) / rms(y)) by about the target
    res = ffrls(y, X, low.forgetting_factor)
    settled = res.theta[int(3 * low.memory_samples):]
    scat = np.std(settled, axis=0) * np.sqrt(np.mean(X**2, axis=0)) / np.sqrt(np.mean(y**2))
    assert 0.6 * low.target < np.max(scat) < 1.4 * low.target
    # correlated regressors (VIF = 1 / (1 - 0.9^2) = 5.3) need a longer memory
    Xc, yc = _linear(1, 8000, 0.02, rho=0.9)
    corr = choose_forgetting_factor(Xc, yc)
    assert corr.condition_number > 2.0 * low.condition_number
    assert corr.memory_samples > 3.0 * low.memory_samples


def test_forgetting_choice_rank_deficient_or_too_noisy_data():
    X, y = _linear(2, 2000, 0.02)
    Xd = np.column_stack([X[:, :2], X[:, 0] + 2.0 * X[:, 1]])
    with pytest.raises(ValueError, match=r"column rank 2 < 3 parameters"):
        choose_forgetting_factor(Xd, y)
    X[:, 2] = 0.0
    with pytest.raises(ValueError, match="column 2 is zero"):
        choose_forgetting_factor(X, y)
    X, y = _linear(2, 2000, 0.5)
    loud = choose_forgetting_factor(X, y)  # needs ~600x the low-noise memory: > the record
    assert loud.forgetting_factor == 1.0 and loud.limited_by == "record"
    assert loud.estimate_noise > loud.target and "longest memory" in loud.message
    assert loud.to_dict()["memory_samples"] is None


def test_chosen_forgetting_factor_tracks_a_mid_record_change():
    rng = np.random.default_rng(9)
    n, change = 4000, 2100
    X = np.column_stack([np.ones(n), rng.normal(size=n)])
    theta = np.where(np.arange(n)[:, None] < change, [1.0, 2.0], [1.0, 3.0])
    y = np.sum(X * theta, axis=1) + 0.05 * rng.normal(size=n)
    c = choose_forgetting_factor(X, y)
    assert c.noise_std == pytest.approx(0.05, rel=0.1)  # the step does not inflate it
    assert 0.99 < c.forgetting_factor < 0.999
    forget = ffrls(y, X, c.forgetting_factor)
    plain = ffrls(y, X, 1.0)
    assert abs(forget.theta[change - 1, 1] - 2.0) < 0.01
    after = change + int(6 * c.memory_samples)  # lag error e^-6 of the step
    assert after < n - 500
    assert np.all(np.abs(forget.theta[after:, 1] - 3.0) < 0.01)
    assert abs(plain.final[1] - 3.0) > 0.4  # lambda = 1 averages the two values
