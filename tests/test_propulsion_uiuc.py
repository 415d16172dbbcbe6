"""models.propulsion and the UIUC importer, checked against hand values, synthetic data and
the UIUC Propeller Database vol. 1 (J.B. Brandt, R.W. Deters, G.K. Ananda, O.D. Dantsker,
M.S. Selig, "UIUC Propeller Database, Vols 1-4", University of Illinois at Urbana-Champaign),
carried in the package (``benchctl/data/reference/uiuc-vol1``, conftest's ``uiuc_dir``).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from benchctl.errors import BenchctlError
from benchctl.io import list_uiuc_props, read_uiuc_file, read_uiuc_prop
from estimation.propulsion import fit_coefficient, fit_propulsion, load_model, save_model
from models.propulsion import CoefficientTable, PropulsionModel, coefficients

UIUC_PROPS = [
    "apce_10x7", "apce_11x7", "apce_14x12", "apce_9x6",
    "apcsf_10x7", "apcsf_9x4.7", "da4002_5x3.75", "gwssf_9x4.7",
]
CT_MIN = 0.01


def _rmse(a: object, b: object) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, float) - np.asarray(b, float)) ** 2)))


# --- UIUC vol. 1 -------------------------------------------------------------------------

def test_uiuc_lists_the_eight_vol1_props(uiuc_dir: Path) -> None:
    assert list_uiuc_props(uiuc_dir) == UIUC_PROPS


@pytest.mark.parametrize("prop", UIUC_PROPS)
def test_uiuc_fit_reproduces_measured_points(uiuc_dir: Path, prop: str) -> None:
    """All sweep RPMs merged, form poly_j_rpm, degree by BIC. Over the measured points with
    CT > 0.01: RMSE(CT) and RMSE(CP) of the fit < 0.004, and RMSE of the fitted
    eta = J CT_fit / CP_fit against the file's eta column < 0.015."""
    u = read_uiuc_prop(uiuc_dir, prop)
    s = u.sweeps
    table = CoefficientTable.from_nondimensional(s.j, s.ct, s.cp, s.rpm)
    model = fit_propulsion(table, u.diameter_m, rpm=s.rpm, provenance={"uiuc": prop})
    keep = (s.ct > CT_MIN).to_numpy()
    j, rpm = s.j.to_numpy()[keep], s.rpm.to_numpy()[keep]
    assert model.j_range == (j.min(), j.max())
    assert _rmse(model.ct(j, rpm), s.ct[keep]) < 0.004
    assert _rmse(model.cp(j, rpm), s.cp[keep]) < 0.004
    assert _rmse(model.eta(j, rpm), s.eta[keep]) < 0.015
    assert all(v > 0 for v in model.ct_fit.stderr + model.cp_fit.stderr)


def test_uiuc_file_kinds(uiuc_dir: Path) -> None:
    sweep = read_uiuc_file(uiuc_dir / "apce_10x7_pg0812_4007.txt")
    assert list(sweep.columns) == ["j", "ct", "cp", "eta", "rpm", "source"]
    assert sweep.iloc[0][["j", "ct", "cp", "eta"]].tolist() == [0.144, 0.1041, 0.0521, 0.287]
    assert (sweep.rpm == 4007).all() and (sweep.source == "apce_10x7_pg0812_4007.txt").all()
    static = read_uiuc_file(uiuc_dir / "apce_10x7_static_pg0811.txt")
    assert (static.j == 0).all() and static.rpm.iloc[0] == 1975
    u = read_uiuc_prop(uiuc_dir, "apce_10x7")
    assert u.diameter_m == pytest.approx(0.254) and u.pitch_in == 7
    assert u.geometry is not None and u.geometry.beta_rad.max() < math.pi / 2
    # the two ~5000 rpm tunnel-speed ranges stay apart, tagged with their own nominal RPM
    assert {5018.0, 5001.0} <= set(u.sweeps.rpm) and u.sweeps.source.nunique() == 7


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("", "line 1: empty"),
        ("0.1 0.1 0.05 0.2\n", "line 1: header"),
        ("J CT CP eta\n0.1 0.1 0.05 0.2\n0.2 x 0.05 0.3\n", "line 3: non-numeric"),
        ("J CT CP eta\n0.1 0.1 0.05\n", "line 2: 3 values"),
        ("J CT CP eta\n\n", "no data rows"),
        ("J CT CP eta\n0.1 0.1 0.05 0.2\n0.2 0.09 0.05 0.3", "line 3, the last, has no line "
         "end: the file is cut short"),
    ],
)
def test_uiuc_malformed_files(tmp_path: Path, text: str, where: str) -> None:
    f = tmp_path / "apce_10x7_zz0001_4000.txt"
    f.write_text(text)
    with pytest.raises(BenchctlError, match=where) as info:
        read_uiuc_file(f)
    assert f.name in str(info.value)


def test_uiuc_bad_names(tmp_path: Path) -> None:
    f = tmp_path / "notaprop.txt"
    f.write_text("J CT CP eta\n0.1 0.1 0.05 0.2\n")
    with pytest.raises(BenchctlError, match="notaprop.txt"):
        read_uiuc_file(f)
    with pytest.raises(BenchctlError, match="no UIUC sweep"):
        read_uiuc_prop(tmp_path, "apce_10x7")


# --- coefficients() ----------------------------------------------------------------------

def test_coefficients_against_hand_values() -> None:
    # n = 100 rev/s, D = 0.25 m, rho = 1.2: rho n^2 D^4 = 46.875, rho n^2 D^5 = 11.71875
    rho, d = 1.2, 0.25
    t, q = 0.1 * 46.875, 0.01 * 11.71875  # CT = 0.1, CQ = 0.01
    tab = coefficients([0.0, 10.0], rho, 6000.0, t, q, d, voltage_v=12.0, current_a=10.0)
    np.testing.assert_allclose(tab.j, [0.0, 0.4])
    np.testing.assert_allclose(tab.ct, 0.1)
    np.testing.assert_allclose(tab.cq, 0.01)
    np.testing.assert_allclose(tab.cp, 2 * math.pi * 0.01)
    np.testing.assert_allclose(tab.eta_prop, [0.0, 0.4 * 0.1 / (2 * math.pi * 0.01)])
    shaft_w = q * 2 * math.pi * 100.0
    np.testing.assert_allclose(tab.eta_motor_esc, shaft_w / 120.0)
    np.testing.assert_allclose(tab.eta_total, [0.0, t * 10.0 / 120.0])
    np.testing.assert_allclose(tab.eta_total, tab.eta_prop * tab.eta_motor_esc)


def test_coefficients_undefined_and_bad_inputs() -> None:
    tab = coefficients([5.0, 5.0, 5.0], 1.2, [0.0, 3000.0, 3000.0], 1.0, [0.1, 0.0, -0.1], 0.2)
    assert np.isnan(tab.j[0]) and np.isnan(tab.ct[0]) and np.isnan(tab.eta_prop[0])
    assert np.isnan(tab.eta_prop[1:]).all()  # P = Q omega <= 0
    assert np.isnan(tab.eta_total).all()  # no electrical data
    with pytest.raises(ValueError, match="thrust_n"):
        coefficients([1.0, 2.0], 1.2, [3000.0, 4000.0], [1.0, 2.0, 3.0], 0.1, 0.2)
    with pytest.raises(ValueError, match="diameter_m"):
        coefficients(1.0, 1.2, 3000.0, 1.0, 0.1, 0.0)


# --- fit_coefficient() on synthetic data -------------------------------------------------

TRUE = np.array([0.12, -0.05, -0.2, 0.08])  # a0 + a1 J + a2 J^2 + a3 J^3


def _synthetic(n: int, seed: int, sigma: float = 0.002) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    j = rng.uniform(0.0, 0.8, n)
    return j, np.polynomial.polynomial.polyval(j, TRUE) + rng.normal(0.0, sigma, n)


def test_stderr_positive_and_shrinks_like_one_over_sqrt_n() -> None:
    small = fit_coefficient(*_synthetic(200, 1), degree=3)
    large = fit_coefficient(*_synthetic(3200, 1), degree=3)
    assert all(s > 0 for s in small.stderr)
    ratio = np.array(small.stderr) / np.array(large.stderr)
    np.testing.assert_allclose(ratio, 4.0, rtol=0.15)  # sqrt(3200 / 200)
    assert small.form == "poly_j" and small.dof == 196 and small.n == 200
    assert small.rmse == pytest.approx(0.002, rel=0.15) and 0.99 < small.r2 <= 1


def test_two_sigma_coverage_of_true_coefficients() -> None:
    inside = []
    for seed in range(100):
        fit = fit_coefficient(*_synthetic(50, 1000 + seed), degree=3)
        inside.extend(np.abs(np.array(fit.coefficients) - TRUE) < 2 * np.array(fit.stderr))
    assert 0.88 <= np.mean(inside) <= 0.99


def test_predict_refuses_outside_range_and_band() -> None:
    fit = fit_coefficient(*_synthetic(400, 3), degree=3)
    lo, hi = fit.j_range
    with pytest.raises(ValueError, match="outside the fitted range"):
        fit.predict(hi + 0.05)
    with pytest.raises(ValueError, match="outside the fitted range"):
        fit.predict([lo, lo - 0.01])
    assert np.isfinite(fit.predict(hi + 0.05, extrapolate=True))
    jj = np.linspace(lo, hi, 9)
    b_lo, b_hi = fit.predict_band(jj)
    mean = fit.predict(jj)
    assert np.all(b_lo < mean) and np.all(mean < b_hi)
    true = np.polynomial.polynomial.polyval(jj, TRUE)
    assert np.mean((b_lo < true) & (true < b_hi)) >= 0.75
    assert np.all(b_hi - b_lo < 0.002)  # mean is known far better than one point's noise


def test_bic_degree_and_rpm_term() -> None:
    rng = np.random.default_rng(5)
    j = rng.uniform(0.1, 0.8, 600)
    rpm = rng.choice([3000.0, 4000.0, 5000.0], 600)
    c = 0.1 - 0.12 * j**2 + 0.004 * (rpm - 4000.0) / 1000.0 * j + rng.normal(0, 5e-4, 600)
    fit = fit_coefficient(j, c, rpm=rpm)
    assert fit.form == "poly_j_rpm" and fit.rpm_ref == 4000.0 and fit.degree == 2
    assert fit.predict(0.5, 5000.0) == pytest.approx(0.1 - 0.03 + 0.002, abs=3e-4)
    with pytest.raises(ValueError, match="rpm outside"):
        fit.predict(0.5, 6000.0)
    assert fit_coefficient(j, c, rpm=np.full(600, 4000.0)).form == "poly_j"
    with pytest.raises(ValueError, match="c must be finite"):
        fit_coefficient([0.1, 0.2, 0.3, 0.4, 0.5], [1.0, np.nan, 1.0, 1.0, 1.0], degree=1)
    with pytest.raises(ValueError, match="shape"):
        fit_coefficient([0.1, 0.2, 0.3], [1.0, 2.0], degree=1)
    with pytest.raises(ValueError, match="degree=3"):
        fit_coefficient([0.1, 0.2, 0.3], [1.0, 2.0, 3.0], degree=3)


# --- PropulsionModel ---------------------------------------------------------------------

def _bench_model(n: int = 300, seed: int = 2) -> PropulsionModel:
    """Synthetic bench: CT = 0.11 - 0.15 J^2, CP = 0.05 - 0.04 J^2, eta_motor_esc = 0.8."""
    rng = np.random.default_rng(seed)
    d, rho = 0.254, 1.2
    rpm = rng.uniform(3000, 6000, n)
    nn = rpm / 60
    j = rng.uniform(0.0, 0.8, n)
    ct = 0.11 - 0.15 * j**2 + rng.normal(0, 5e-4, n)
    cp = 0.05 - 0.04 * j**2 + rng.normal(0, 3e-4, n)
    thrust, torque = ct * rho * nn**2 * d**4, cp / (2 * np.pi) * rho * nn**2 * d**5
    p_el = torque * 2 * np.pi * nn / 0.8
    tab = coefficients(j * nn * d, rho, rpm, thrust, torque, d, 12.0, p_el / 12.0)
    return fit_propulsion(tab, d, provenance={"source": "synthetic"})


def test_model_json_round_trip(tmp_path: Path) -> None:
    model = _bench_model()
    path = tmp_path / "prop.json"
    save_model(model, path)
    doc = json.loads(path.read_text())
    assert doc["schema"] == "benchctl.propulsion/1"
    assert doc["motor"] == {"kv_rpm_per_v": None, "r_ohm": None, "i0_a": None}
    back = load_model(path)
    assert back == model
    jj = np.linspace(*model.j_range, 7)
    np.testing.assert_array_equal(back.eta(jj), model.eta(jj))
    np.testing.assert_allclose(back.eta_total(jj), 0.8 * back.eta(jj), atol=0.02)
    assert float(model.eta(0.5)) == pytest.approx(
        0.5 * (0.11 - 0.15 * 0.25) / (0.05 - 0.04 * 0.25), abs=0.01)


def test_the_architecture_api_reads_and_writes_the_same_file(tmp_path: Path) -> None:
    """``PropulsionModel.load/save`` (ARCHITECTURE.md's API) and ``load_model/save_model``
    write the same bytes and read each other's files back to an equal model."""
    from models.propulsion import PropulsionModel

    model = _bench_model()
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    model.save(a)
    save_model(model, b)
    assert a.read_bytes() == b.read_bytes()
    assert PropulsionModel.load(b) == model == load_model(a)
    a.write_text("{not json")
    with pytest.raises(ValueError, match="a.json: not JSON"):
        PropulsionModel.load(a)


def test_model_load_errors(tmp_path: Path) -> None:
    doc = _bench_model(100).to_dict()
    bad = tmp_path / "bad.json"
    for mutate, key in [
        (lambda d: d.update(schema="other/9"), "schema"),
        (lambda d: d.pop("j_range"), "j_range"),
        (lambda d: d["cp"].pop("coefficients"), "coefficients"),
        (lambda d: d["ct"]["statistics"].pop("rmse"), "rmse"),
    ]:
        broken = json.loads(json.dumps(doc))
        mutate(broken)
        bad.write_text(json.dumps(broken))
        with pytest.raises(ValueError, match=key) as info:
            load_model(bad)
        assert "bad.json" in str(info.value)
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        load_model(bad)


def test_model_without_electrical_data_and_windmill_points_excluded() -> None:
    j = np.linspace(0.0, 1.0, 60)
    ct, cp = 0.11 - 0.12 * j, 0.05 - 0.04 * j**2  # CT <= 0.01 beyond J = 0.833
    model = fit_propulsion(CoefficientTable.from_nondimensional(j, ct, cp), 0.2)
    assert model.j_range[1] < 0.834 and model.eta_total_fit is None
    with pytest.raises(ValueError, match="eta_total"):
        model.eta_total(0.3)
    with pytest.raises(ValueError, match="outside"):
        model.ct(0.9)


def test_fit_10000_points_with_uncertainties_timing() -> None:
    """Reported figure, no timed assertion (issue 4: 'well under a second')."""
    t0 = time.perf_counter()
    model = _bench_model(10_000, seed=9)
    elapsed = time.perf_counter() - t0
    print(f"\n10,000-point coefficients + fit (CT, CP, eta_total, BIC degree): {elapsed:.3f} s")
    assert model.ct_fit.n == 10_000 and all(s > 0 for s in model.ct_fit.stderr)
