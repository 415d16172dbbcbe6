"""`benchctl fit` on implausible input (issue 16, item 3): every case of the issue's list is
one line and exit 2, or a result with the warning named in the output and the model file.

The points are those of a known propeller (the simulator's APC 10x7 polynomials, 23 rows at
6000 rpm, J 0.1-0.7), damaged one way per test; the CLI runs in process
(:func:`benchctl.cli.app.main`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from benchctl import cli
from estimation.propulsion.plausibility import (
    CT_CEILING,
    OUTLIER_Z,
    RowLedger,
    outliers,
    screen,
)
from models.propeller import APCE_10X7
from models.propulsion import CoefficientTable, PropulsionModel

N_ROWS, RPM, D_M, RHO = 23, 6000.0, 0.254, 1.2
HEADER = "airspeed_m_s,rho_kg_m3,rpm,thrust_n,torque_nm,prop_diameter_m\n"


def _columns() -> dict[str, np.ndarray]:
    j = np.linspace(0.1, 0.7, N_ROWS)
    n = RPM / 60.0
    return {"airspeed_m_s": j * n * D_M, "rho_kg_m3": np.full(N_ROWS, RHO),
            "rpm": np.full(N_ROWS, RPM),
            "thrust_n": APCE_10X7.ct_of(j) * RHO * n**2 * D_M**4,
            "torque_nm": APCE_10X7.cp_of(j) * RHO * n**2 * D_M**5 / (2 * np.pi),
            "prop_diameter_m": np.full(N_ROWS, D_M)}


def _write(path: Path, cols: dict[str, np.ndarray]) -> Path:
    names = HEADER.strip().split(",")
    path.write_text(HEADER + "".join(
        ",".join("" if np.isnan(cols[c][k]) else repr(float(cols[c][k])) for c in names) + "\n"
        for k in range(N_ROWS)))
    return path


def fit(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    code = cli.main(["fit", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def refused(code: int, err: str, *needles: str) -> None:
    """Exit 2 and one line on stderr, no traceback, with every needle."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]


def test_dropped_rows_are_counted_and_named(tmp_path: Path, capsys) -> None:
    """NaN thrust (4 rows), negative rpm (4) and zero thrust and torque (3): 12 of 23 rows
    fitted, and the output line and the model file say which were dropped and why."""
    cols = _columns()
    cols["thrust_n"][[1, 4, 7, 10]] = np.nan
    cols["rpm"][[2, 5, 8, 11]] = -RPM
    cols["thrust_n"][[13, 16, 19]] = 0.0
    cols["torque_nm"][[13, 16, 19]] = 0.0
    out = tmp_path / "m.json"
    code, stdout, err = fit(capsys, _write(tmp_path / "drops.csv", cols), "-o", out)
    assert code == 0, err
    note = next(ln for ln in stdout.splitlines() if "rows dropped" in ln)
    assert note.startswith("note: rows dropped: 11 of 23: thrust_n missing: 4 (drops.csv "
                           "line 3, 6, 9, 12); rpm <= 0: 4 (drops.csv line 4, 7, 10, 13)")
    assert "thrust_n and torque_nm both 0 (rotor not loaded): 3 (drops.csv line 15, 18, 21)" \
        in note
    d = json.loads(out.read_text())
    dropped = d["provenance"]["rows_dropped"]
    assert dropped["total"] == 11 and dropped["of"] == 23
    assert {r: v["count"] for r, v in dropped["reasons"].items()} == {
        "thrust_n missing": 4, "rpm <= 0": 4,
        "thrust_n and torque_nm both 0 (rotor not loaded)": 3}
    assert dropped["reasons"]["rpm <= 0"]["rows"][0] == "drops.csv line 4"
    assert d["ct"]["statistics"]["n"] == 12
    m = PropulsionModel.load(out)  # the 12 rows left are exact: the curve is the prop's
    assert float(m.ct(0.4)) == pytest.approx(float(APCE_10X7.ct_of(0.4)), abs=1e-3)
    code, stdout, err = fit(capsys, tmp_path / "drops.csv", "-o", out, "--json")
    assert code == 0 and json.loads(stdout)["provenance"]["rows_dropped"] == dropped
    assert "note: rows dropped: 11 of 23" in err  # --json: stdout holds only the model


def test_a_csv_cut_mid_row_is_refused(tmp_path: Path, capsys) -> None:
    good = _write(tmp_path / "good.csv", _columns()).read_text()
    cut = tmp_path / "cut.csv"
    cut.write_text(good[:300])  # inside line 5, in its fourth value (a thrust)
    refused(*fit(capsys, cut)[::2], "cut.csv: line 5: 4 values, the header has 6",
            "cut short")
    cut.write_text(good[:300] + "\n" + good[300:])  # a row broken in two in the middle
    refused(*fit(capsys, cut)[::2], "cut.csv: line 5:")


def test_a_csv_cut_in_its_last_number_drops_that_line_with_a_warning(tmp_path: Path,
                                                                    capsys) -> None:
    """Cut inside the last value of the last line: the field count is complete, so only the
    missing line end shows it. That line is not fitted, and the model file says so."""
    text = _write(tmp_path / "good.csv", _columns()).read_text()
    cut = tmp_path / "cut.csv"
    cut.write_text(text[:-4])  # 0.254 -> 0.2, no line end
    out = tmp_path / "m.json"
    code, stdout, err = fit(capsys, cut, "-o", out)
    assert code == 0, err
    assert "warning: " in stdout and "line 24, the last, has no line end" in stdout
    d = json.loads(out.read_text())
    assert d["ct"]["statistics"]["n"] == 22
    (w,) = d["provenance"]["warnings"]
    assert "may be cut short" in w
    assert d["provenance"]["rows_dropped"]["reasons"][
        "last line without a line end (the file may be cut short)"]["rows"] == ["cut.csv line 24"]


def test_one_absurd_row_refuses_the_fit(tmp_path: Path, capsys) -> None:
    """One thrust of 1e300 N gave CT coefficients of 1e297: now the row is named."""
    cols = _columns()
    cols["thrust_n"][5] = 1e300
    refused(*fit(capsys, _write(tmp_path / "huge.csv", cols))[::2],
            "huge.csv line 7: CT = ", f"is above {CT_CEILING:g}")
    cols["thrust_n"][5] = np.inf
    refused(*fit(capsys, _write(tmp_path / "inf.csv", cols))[::2],
            "inf.csv line 7: thrust_n = inf")


def test_thrust_in_millinewton_is_refused(tmp_path: Path, capsys) -> None:
    """Thrust in mN makes CT about 100 (1000 x the prop's 0.1)."""
    cols = _columns()
    cols["thrust_n"] *= 1000.0
    refused(*fit(capsys, _write(tmp_path / "mN.csv", cols))[::2],
            "mN.csv line 2: CT = 1", "not mN or gf", f"({N_ROWS} row(s) above)")


def test_torque_too_small_gives_efficiency_above_one(tmp_path: Path, capsys) -> None:
    """Torque in N m read 5x too small: eta_prop = J CT / CP above 1 (more power out than
    the shaft gives) cannot be right."""
    cols = _columns()
    cols["torque_nm"] /= 5.0
    refused(*fit(capsys, _write(tmp_path / "q.csv", cols))[::2], "q.csv line",
            "eta_prop = ", "is above 1", "more power out than in")


def test_unusual_magnitudes_are_warnings_in_the_model(tmp_path: Path, capsys) -> None:
    """Thrust and torque 2.6x (CT up to 0.29 > 0.25, eta unchanged) and rho 0.5 kg/m^3 are
    unusual, not impossible: the fit is written with the warnings."""
    cols = _columns()
    cols["thrust_n"] *= 2.6
    cols["torque_nm"] *= 2.6
    cols["rho_kg_m3"][:] = 0.5
    cols["thrust_n"] *= 0.5 / RHO  # the same CT with the thinner air
    cols["torque_nm"] *= 0.5 / RHO
    out = tmp_path / "m.json"
    code, stdout, err = fit(capsys, _write(tmp_path / "odd.csv", cols), "-o", out)
    assert code == 0, err
    warnings = json.loads(out.read_text())["provenance"]["warnings"]
    assert any(w.startswith("CT above 0.25") and "odd.csv line 2" in w for w in warnings)
    assert any("rho_kg_m3 outside 0.7..1.5" in w for w in warnings)
    for w in warnings:
        assert f"warning: {w}" in stdout


def test_thrust_in_kgf_read_as_newton_warns_of_low_ct(tmp_path: Path, capsys) -> None:
    """Thrust 1/5 of the truth (CT 0.005-0.022): the rows below CT 0.01 are dropped with that
    reason and the fit warns that every CT is below UIUC's static range."""
    cols = _columns()
    cols["thrust_n"] /= 5.0
    out = tmp_path / "m.json"
    code, stdout, err = fit(capsys, _write(tmp_path / "kgf.csv", cols), "-o", out)
    assert code == 0, err
    d = json.loads(out.read_text())
    assert "CT <= 0.01 (at or beyond zero thrust)" in d["provenance"]["rows_dropped"]["reasons"]
    assert any("every fitted CT is below 0.03" in w for w in d["provenance"]["warnings"])


def test_an_outlier_row_is_named(tmp_path: Path, capsys) -> None:
    """Noisy points (CT sigma 0.0005) with one CT 0.02 too high: that row, and only it, is
    named as an outlier; the same points without it give no outlier warning."""
    rng = np.random.default_rng(4)
    cols = _columns()
    n = RPM / 60.0
    cols["thrust_n"] += rng.normal(0.0, 0.0005, N_ROWS) * RHO * n**2 * D_M**4
    clean = tmp_path / "m0.json"
    assert fit(capsys, _write(tmp_path / "clean.csv", cols), "-o", clean)[0] == 0
    assert not [w for w in json.loads(clean.read_text())["provenance"]["warnings"]
                if "outlier" in w]
    cols["thrust_n"][9] += 0.02 * RHO * n**2 * D_M**4
    out = tmp_path / "m.json"
    code, stdout, err = fit(capsys, _write(tmp_path / "outlier.csv", cols), "-o", out)
    assert code == 0, err
    (w,) = [w for w in json.loads(out.read_text())["provenance"]["warnings"] if "outlier" in w]
    assert w.startswith(f"CT outliers (robust z of the fit residual > {OUTLIER_Z:g}): 1 row(s):"
                        " outlier.csv line 11 (z ")
    assert f"warning: {w}" in stdout


def test_a_bad_prop_diameter_column_is_one_line(tmp_path: Path, capsys) -> None:
    cols = _columns()
    cols["prop_diameter_m"][:] = -D_M
    refused(*fit(capsys, _write(tmp_path / "negd.csv", cols))[::2],
            "negd.csv line 2: column 'prop_diameter_m': -0.254 is not a diameter")
    cols["prop_diameter_m"][:] = D_M
    cols["prop_diameter_m"][3] = 0.3
    refused(*fit(capsys, _write(tmp_path / "two.csv", cols))[::2],
            "column 'prop_diameter_m' holds 2 diameters", "one prop at a time")


def test_a_diameter_in_inches_says_so(tmp_path: Path, capsys) -> None:
    """--diameter-m 10 (inches): every CT is 1e-5 of the prop's, no row is left, and the one
    line says why and what is odd."""
    cols = _columns()
    del cols["prop_diameter_m"]
    path = tmp_path / "p.csv"
    path.write_text(",".join(cols) + "\n" + "".join(
        ",".join(repr(float(v[k])) for v in cols.values()) + "\n" for k in range(N_ROWS)))
    refused(*fit(capsys, path, "--diameter-m", "10")[::2],
            "need at least 2 steady points to fit, got 0", "CT <= 0.01",
            "prop diameter 10 m is outside 0.025..1.5 m (is it in m, not inches?)")


def _store_with_zero_check(db: Path, ok: bool) -> None:
    """A run of the 23 points as the controller stores it: its points, then the post-sweep
    zero check (event and summary, the controller's keys)."""
    from benchctl.store.write import RunStore

    cols = _columns()
    zero = {"thrust_n": 2.0 if not ok else 0.01, "torque_nm": 0.004, "ok": ok}
    with RunStore(db) as s:
        run = s.start_run({"plan": "t", "prop": {"name": "APC 10x7E", "diameter_m": D_M}})
        for k in range(N_ROWS):
            s.add_point(run, {c: float(cols[c][k]) for c in cols if c != "prop_diameter_m"}
                        | {"step": k})
        s.add_event(run, 100.0, "zero_check", zero)
        s.finish_run(run, "completed", {"points": N_ROWS, "zero_check": zero})


@pytest.mark.parametrize("ok", [False, True])
def test_a_failed_zero_check_is_a_warning_in_the_model_file(tmp_path: Path, capsys,
                                                             ok: bool) -> None:
    db = tmp_path / "runs.db"
    _store_with_zero_check(db, ok)
    out = tmp_path / "m.json"
    code, stdout, err = fit(capsys, db, "-o", out)
    assert code == 0, err
    warnings = json.loads(out.read_text())["provenance"]["warnings"]
    if ok:
        assert warnings == [] and "warning" not in stdout
        return
    (w,) = warnings
    assert w.startswith(f"{db} run 1: the post-sweep zero check failed: the load cell read "
                        "2 N thrust")
    assert f"warning: {w}" in stdout


@pytest.mark.parametrize(("content", "needle"), [
    (b'{"schema": ', "not JSON"),
    (b"\xff\xfe{}", "not a UTF-8 JSON model file"),
    (b"[1, 2]", "missing key"),
    (b'{"schema": "benchctl.propulsion/1"}', "prop_diameter_m"),
    ("negative diameter", "prop_diameter_m: -0.254 is not a diameter"),
    ("NaN coefficient", "ct: coefficients: not all finite"),
    (None, "is a directory"),
])
def test_a_bad_compare_model_names_the_file(tmp_path: Path, capsys,
                                            content: bytes | str | None, needle: str) -> None:
    good = _write(tmp_path / "good.csv", _columns())
    model = tmp_path / "model.json"
    if content is None:
        model.mkdir()
    elif isinstance(content, str):  # a model fitted to good.csv, then damaged
        assert fit(capsys, good, "-o", model)[0] == 0
        d = json.loads(model.read_text())
        if content == "negative diameter":
            d["prop_diameter_m"] = -D_M
        else:
            d["ct"]["coefficients"][0] = float("nan")
        model.write_text(json.dumps(d))
    else:
        model.write_bytes(content)
    refused(*fit(capsys, "--compare", model, good)[::2], f"{model}: ", needle)
    refused(*fit(capsys, "--compare", tmp_path / "none.json", good)[::2],
            "none.json: no such propulsion model file")


def test_screen_keeps_real_uiuc_data_quiet(uiuc_dir: Path) -> None:
    """The UIUC APC 10x7 sweeps (Brandt & Selig, UIUC Propeller Data Site) give no warning
    and no outlier: only their windmilling rows (CT <= 0.01) are dropped."""
    from benchctl.io.fit_inputs import load_sources
    from estimation.propulsion import fit_propulsion

    (src,) = load_sources([str(p) for p in uiuc_dir.glob("apce_10x7_pg*.txt")])
    assert src.ledger is not None
    ledger = src.ledger
    assert screen(src.table, ledger, 0.01) == []
    assert set(ledger.to_dict()["reasons"]) == {"CT <= 0.01 (at or beyond zero thrust)"}
    assert np.all(src.table.ct[~ledger.keep] <= 0.01)
    model = fit_propulsion(src.table, 0.254, src.table.rpm, keep=ledger.keep)
    assert outliers(model, src.table, ledger) == []


def test_screen_refuses_an_infinite_coefficient_and_warns_of_negative_j() -> None:
    j = np.linspace(-0.1, 0.6, 20)
    ct, cp = 0.11 - 0.1 * j, 0.05 - 0.02 * j**2
    ledger = RowLedger.of([f"t row {k}" for k in range(20)])
    warnings = screen(CoefficientTable.from_nondimensional(j, ct, cp), ledger, 0.01)
    assert warnings == ["J below -0.05 (a negative airspeed): 2 row(s): t row 0, 1"]
    ct[4] = np.inf
    with pytest.raises(ValueError, match="t row 4: CT is infinite"):
        screen(CoefficientTable.from_nondimensional(j, ct, cp), RowLedger.of(
            [f"t row {k}" for k in range(20)]), 0.01)


def test_a_thrust_stand_files_dropped_rows_are_in_the_model(tyto_dir: Path, tmp_path: Path,
                                                            capsys) -> None:
    """The Tyto step test's idle first row (rpm < 100, line 2 of the file) is counted in the
    model file with the rows of the table: 1 of 20."""
    f = tyto_dir / "T-Motor_U7_280kV_with_T-Motor_P16x54_-_Alex_Cresswell.csv"
    out = tmp_path / "m.json"
    code, stdout, err = fit(capsys, f, "--diameter-m", "0.4064", "--rho", "1.225", "-o", out)
    assert code == 0, err
    dropped = json.loads(out.read_text())["provenance"]["rows_dropped"]
    assert dropped == {"total": 1, "of": 20, "reasons": {"idle (rpm < 100)": {
        "count": 1, "rows": [f"{f.name} line 2"]}}}
    assert f"note: rows dropped: 1 of 20: idle (rpm < 100): 1 ({f.name} line 2)" in stdout


@pytest.mark.realtime
def test_a_simulated_sweep_with_a_drifting_cell_fits_with_the_warning(make_sim, tmp_path: Path,
                                                                      capsys) -> None:
    """The issue's case end to end: the simulator's thrust cell drifts 0.1 N/s through a
    5-step static sweep (3 steps once failed in CI: "3 points are too few for a degree-2
    fit", the fit taking the J path, which needs more than 4 points with rpm), the
    controller's zero check fails, and `benchctl fit` of the run
    writes the model with the warning."""
    from hw_sim.bench import SimConfig
    from hw_sim.faults import Fault
    from tests.sweep_bench import close_bench, open_bench, small_plan

    db = tmp_path / "runs.db"
    b = open_bench(make_sim(SimConfig(seed=21)), str(db))
    try:
        b.sim.inject(Fault("drift", "daq", sensor="thrust", drift_per_s=0.1, duration_s=60))
        res = b.sweep(small_plan(pulses_us=(1250, 1325, 1400, 1475, 1550)))
        zero = b.store.run_info(res.run_id)["summary"]["zero_check"]
    finally:
        close_bench(b)
    assert res.status == "completed" and zero["ok"] is False, res.trip
    out = tmp_path / "m.json"
    code, stdout, err = fit(capsys, f"{db}:{res.run_id}", "-o", out)
    assert code == 0, err
    (w,) = [w for w in json.loads(out.read_text())["provenance"]["warnings"]
            if "zero check failed" in w]
    assert f"{zero['thrust_n']:.3g} N thrust" in w and f"warning: {w}" in stdout
