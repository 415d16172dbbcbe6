"""`benchctl fit` on real data (UIUC), on a sweep of the simulator, and its bad inputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from models.propulsion import PropulsionModel
from tests.test_cli import bc, one_line_error


def test_fit_uiuc_writes_the_model_and_plot(uiuc_dir: Path, tmp_path: Path) -> None:
    files = sorted(str(p) for p in uiuc_dir.glob("apce_10x7_*.txt"))
    out, png = tmp_path / "m.json", tmp_path / "eta.png"
    r = bc("fit", *files, "-o", str(out), "--plot", str(png), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["schema"] == "benchctl.propulsion/1" and d["prop_diameter_m"] == 0.254
    assert d["ct"]["statistics"]["rmse"] < 0.004 and d["cp"]["statistics"]["rmse"] < 0.004
    m = PropulsionModel.load(out)
    assert m.j_range[0] == pytest.approx(0.084, abs=0.01)
    assert float(m.eta(0.6)) == pytest.approx(0.70, abs=0.03)  # UIUC max eta 0.714
    assert png.stat().st_size > 20_000
    assert "static file skipped" in r.stderr


def test_fit_a_steady_point_csv(tmp_path: Path) -> None:
    """Points of a known propeller (the simulator's APC 10x7 polynomials): the fit gives
    them back."""
    import numpy as np

    from models.propeller import APCE_10X7

    j = np.linspace(0.1, 0.7, 30)
    rpm = np.full(30, 6000.0)
    n, d, rho = rpm / 60, 0.254, 1.2
    v = j * n * d
    thrust = APCE_10X7.ct_of(j) * rho * n**2 * d**4
    torque = APCE_10X7.cp_of(j) * rho * n**2 * d**5 / (2 * np.pi)
    csv = tmp_path / "points.csv"
    csv.write_text("airspeed_m_s,rho_kg_m3,rpm,thrust_n,torque_nm,prop_diameter_m\n" + "".join(
        f"{a},{rho},{b},{c},{e},{d}\n" for a, b, c, e in zip(v, rpm, thrust, torque,
                                                             strict=True)))
    r = bc("fit", str(csv), "-o", str(tmp_path / "m.json"))
    assert r.returncode == 0, r.stderr
    m = PropulsionModel.load(tmp_path / "m.json")
    assert float(m.ct(0.4)) == pytest.approx(float(APCE_10X7.ct_of(0.4)), abs=1e-5)
    assert float(m.cp(0.4)) == pytest.approx(float(APCE_10X7.cp_of(0.4)), abs=1e-5)


def test_bad_fit_inputs(tmp_path: Path) -> None:
    one_line_error(bc("fit", str(tmp_path / "nope.csv")), "no such file")
    weird = tmp_path / "data.xyz"
    weird.write_text("1,2,3\n")
    one_line_error(bc("fit", str(weird)), "unknown format")
    csv = tmp_path / "p.csv"
    csv.write_text("airspeed_m_s,rho_kg_m3,rpm,thrust_n,torque_nm\n5,1.2,6000,3,0.1\n"
                   "6,1.2,6000,2.8,0.1\n")
    one_line_error(bc("fit", str(csv)), "no propeller diameter", "--diameter-m")
    csv.write_text("airspeed_m_s,rho_kg_m3,rpm,thrust_n,torque_nm\n5,1.2,6000,3,0.1\n"
                   "6,1.2,six,2.8,0.1\n")
    one_line_error(bc("fit", str(csv), "--diameter-m", "0.254"), "'rpm'", "non-numeric")
    csv.write_text("airspeed_m_s,rho_kg_m3,rpm,thrust_n,torque_nm\n5,1.2,6000,3,0.1\n")
    one_line_error(bc("fit", str(csv), "--diameter-m", "0.254"), "at least 2")
    one_line_error(bc("fit", str(csv), "--diameter-m", "-1"), "--diameter-m must be > 0")


def test_static_thrust_stand_gives_a_static_model_with_the_motor(tyto_dir: Path,
                                                                 tmp_path: Path) -> None:
    """Tyto step test (J = 0): CT0, CP0 against rpm, the motor constants, and a model that
    refuses J > 0. CT0 = T / (rho n^2 D^4) at the middle step checked by hand from the file:
    row 11 has 3.3567 kgf at 3393 rpm -> 32.918 N / (1.225 * 56.55^2 * 0.4064^4) = 0.0613."""
    f = tyto_dir / "T-Motor_U7_280kV_with_T-Motor_P16x54_-_Alex_Cresswell.csv"
    out = tmp_path / "static.json"
    r = bc("fit", str(f), "--diameter-m", "0.4064", "--rho", "1.225", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "static (J = 0)" in r.stdout and "missing: eta_total" in r.stdout
    m = PropulsionModel.load(out)
    assert m.static and m.j_range == (0.0, 0.0) and m.missing == ["eta_total"]
    assert float(m.ct(0.0, 3394.0)) == pytest.approx(0.0613, abs=0.002)
    assert float(m.cp(0.0)) == pytest.approx(0.0209, abs=0.001)
    with pytest.raises(ValueError, match="outside the fitted range"):
        m.ct(0.3)
    assert m.motor["kv_rpm_per_v"] == pytest.approx(280.0, abs=10.0)


def test_thrust_only_data_give_a_thrust_model_and_say_what_is_missing(tmp_path: Path) -> None:
    import numpy as np

    from models.propeller import APCE_10X7

    j = np.linspace(0.1, 0.7, 30)
    n, d, rho = 100.0, 0.254, 1.2
    thrust = APCE_10X7.ct_of(j) * rho * n**2 * d**4
    csv = tmp_path / "thrust.csv"
    csv.write_text("airspeed_m_s,rho_kg_m3,rpm,thrust_n\n" + "".join(
        f"{a},{rho},{n * 60},{t}\n" for a, t in zip(j * n * d, thrust, strict=True)))
    out = tmp_path / "m.json"
    r = bc("fit", str(csv), "--diameter-m", "0.254", "-o", str(out), "--plot",
           str(tmp_path / "t.png"))
    assert r.returncode == 0, r.stderr
    assert "CP and eta_prop are missing" in r.stdout and "missing: cp, eta" in r.stdout
    m = PropulsionModel.load(out)
    assert float(m.ct(0.4)) == pytest.approx(float(APCE_10X7.ct_of(0.4)), abs=1e-5)
    with pytest.raises(ValueError, match="no torque"):
        m.cp(0.4)
    assert (tmp_path / "t.png").stat().st_size > 10_000


def test_compare_reports_each_source_against_the_model(uiuc_dir: Path, tmp_path: Path) -> None:
    """The APC 10x7 model reproduces its own UIUC points (RMSE of the fit) and misses the
    11x7's (another prop, about 20x worse)."""
    uiuc = uiuc_dir
    own = sorted(str(p) for p in uiuc.glob("apce_10x7_pg*.txt"))
    other = sorted(str(p) for p in uiuc.glob("apce_11x7_kt*.txt"))
    model = tmp_path / "m.json"
    assert bc("fit", *own, "-o", str(model)).returncode == 0
    r = bc("fit", "--compare", str(model), *own, "--json")
    assert r.returncode == 0, r.stderr
    (row,) = json.loads(r.stdout)
    assert row["n"] > 100 and row["ct_rmse"] < 0.004 and row["cp_rmse"] < 0.004
    (far,) = json.loads(bc("fit", "--compare", str(model), *other, "--json").stdout)
    assert far["ct_rmse"] > 5 * row["ct_rmse"] and far["cp_rmse"] > 5 * row["cp_rmse"]


#: the model ``golden_run`` fitted to with the dict points (see the test below)
GOLDEN_MODEL_SHA = "00227e5880e553c91dd619a7727d13e5ee2cd84661fdd7a8d540323ace972d62"


def _rounded(obj: object) -> object:
    """``obj`` with floats to 10 significant digits (the fit's last bits depend on BLAS)."""
    if isinstance(obj, float):
        return float(f"{obj:.10g}")
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_rounded(v) for v in obj]
    return obj


def test_fit_of_a_run_store_reads_steady_points_as_before(tmp_path: Path) -> None:
    """A run of SteadyPoints fits to the model the dict points gave (sha256 of the model
    file, recorded with the dict code, floats to 10 digits, the source's path left out),
    and to the same model as the run's CSV export. Both say which row they dropped and why
    (point 10 has no pitot: no airspeed), each naming the row its own way; the rows dropped
    and the warnings are left out of the hash (they came after it)."""
    import hashlib

    from tests.test_store_points import golden_run

    db = tmp_path / "runs.db"
    golden_run(db)
    models = {}
    csv = tmp_path / "p.csv"
    assert bc("runs", "export", "1", "--db", str(db), "-o", str(csv)).returncode == 0
    for name, src in (("store", str(db)), ("csv", str(csv))):
        out = tmp_path / f"{name}.json"
        r = bc("fit", src, "--rho", "1.2", "-o", str(out))
        assert r.returncode == 0, r.stderr
        d = json.loads(out.read_text())
        assert d["provenance"]["sources"][0]["points"] == 11
        dropped = d["provenance"].pop("rows_dropped")
        assert dropped["total"] == 1 and dropped["of"] == 11
        (row,) = dropped["reasons"]["airspeed_m_s missing"]["rows"]
        assert row.endswith("run 1 step 10" if name == "store" else "p.csv line 12"), row
        assert d["provenance"].pop("warnings") == []
        for s in d["provenance"]["sources"]:
            s.pop("name"), s.pop("kind")
        models[name] = d
    assert models["store"] == models["csv"]
    text = json.dumps(_rounded(models["store"]), sort_keys=True)
    assert hashlib.sha256(text.encode()).hexdigest() == GOLDEN_MODEL_SHA
