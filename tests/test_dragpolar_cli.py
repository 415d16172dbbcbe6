"""``benchctl flight drag-polar`` / ``compare-methods`` (registered on a local parser here)."""

from __future__ import annotations

import argparse
import json

import pytest

from benchctl.cli.flight.dragpolar import add_dragpolar_parsers
from benchctl.errors import BenchctlError
from hw_sim.fighter import FighterConfig, simulate
from hw_sim.fighter.output import write


def _run_cli(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="benchctl")
    fl = p.add_subparsers(dest="command").add_parser("flight")
    add_dragpolar_parsers(fl.add_subparsers(dest="flight_command", required=True))
    args = p.parse_args(argv)
    return int(args.func(args) or 0)


@pytest.fixture(scope="module")
def logdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("fighter")
    run = simulate(FighterConfig(manoeuvre="wut", mach=0.8, rate_hz=25.0))
    write(run, d / "wut.csv", d / "wut.thrust.csv", d / "wut.truth.csv", d / "aircraft.toml")
    return d, run.polar_truth()


def test_drag_polar_writes_result_and_plot(logdir, tmp_path, capsys):
    d, truth = logdir
    out, png = tmp_path / "r.json", tmp_path / "polar.png"
    assert _run_cli(["flight", "drag-polar", str(d / "wut.csv"), "--method", "soem",
                     "-o", str(out), "--plot", str(png), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads(out.read_text())
    assert printed == saved
    assert saved["cd0"] == pytest.approx(truth["cd0"], rel=0.05)
    assert saved["k"] == pytest.approx(truth["k"], rel=0.05)
    assert png.stat().st_size > 5000


def test_drag_polar_reports_the_chosen_forgetting_factor(logdir, capsys):
    d, truth = logdir
    assert _run_cli(["flight", "drag-polar", str(d / "wut.csv"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    f = doc["forgetting"]
    # constant sensor errors: the homogeneity test finds no change, so lambda = 1
    assert f["chosen"] and not f["changes"] and f["forgetting_factor"] == 1.0
    assert f["p_value"] > 1e-3 and f["memory_samples"] is None
    assert doc["k"] == pytest.approx(truth["k"], rel=0.05)
    assert abs(doc["k"] - truth["k"]) < 3 * doc["aero_std"]["k"]
    assert doc["bounds"]["correction"].startswith("Morelli-Klein")
    assert _run_cli(["flight", "drag-polar", str(d / "wut.csv"),
                     "--forgetting-factor", "0.9995"]) == 0
    text = capsys.readouterr().out
    assert "EFFRLS forgetting factor 0.999500 (memory 2000 samples), given" in text
    assert "bounds: Morelli-Klein residual spectrum" in text


def test_compare_methods_prints_table_and_ebm_steps(logdir, capsys):
    d, truth = logdir
    assert _run_cli(["flight", "compare-methods", str(d / "wut.csv"),
                     "--methods", "effrls-nmba,ebm"]) == 0
    text = capsys.readouterr().out
    assert "effrls-nmba" in text and "EBM stepwise regression of CD" in text and "CL^2" in text
    assert "EBM stepwise regression of CL" in text and "left out as collinear" in text
    assert "EFFRLS forgetting factor 1.000000 (memory infinite), chosen: no parameter " \
        "change" in text
    assert _run_cli(["flight", "compare-methods", str(d / "wut.csv"), "--methods", "ebm",
                     "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["rows"][0]["k"] == pytest.approx(truth["k"], rel=0.05)
    steps = doc["ebm_steps"][str(d / "wut.csv")]
    assert steps["cd"][0]["term"] == "CL^2" and steps["cl"][0]["term"] == "alpha"
    assert "CL^2" in steps["structure"]["cd"] and "Mach" not in steps["structure"]["cd"]


def test_user_errors_are_one_line_benchctl_errors(logdir, tmp_path):
    d, _ = logdir
    lone = tmp_path / "lone.csv"
    lone.write_bytes((d / "wut.csv").read_bytes())
    cases = [
        (["flight", "drag-polar", str(lone)], "aircraft.toml: no aircraft file"),
        (["flight", "drag-polar", str(lone), "--aircraft", str(d / "aircraft.toml")],
         "lone.thrust.csv: no thrust file"),
        (["flight", "compare-methods", str(d / "wut.csv"), "--methods", "ekf"],
         "--methods: ekf not among"),
    ]
    cases.append((["flight", "drag-polar", str(d / "wut.csv"), "--method", "soem",
                   "--forgetting-factor", "0.99"], "--forgetting-factor: only for effrls"))
    cases.append((["flight", "drag-polar", str(d / "wut.csv"), "--forgetting-factor", "1.5"],
                  r"--forgetting-factor: must be in \(0, 1\]"))
    bad = tmp_path / "bad.toml"
    bad.write_text("mass_kg = -1\nwing_area_m2 = 38.4\n")
    cases.append((["flight", "drag-polar", str(d / "wut.csv"), "--aircraft", str(bad)],
                  "bad.toml: mass_kg: required"))
    cases.append((["flight", "drag-polar", str(d / "wut.csv"), "--thrust-sigma", "0.7"],
                  r"--thrust-sigma: must be in \[0, 0.5\)"))
    nowind = tmp_path / "wind.csv"
    nowind.write_text("time_s,wind_x\n0,1\n")
    cases.append((["flight", "drag-polar", str(d / "wut.csv"), "--wind", str(nowind)],
                  "wind.csv: no wind_n column"))
    chord = tmp_path / "chord.toml"
    chord.write_text("mass_kg = 8500\nwing_area_m2 = 38.4\nchord_m = 0\n")
    cases.append((["flight", "drag-polar", str(d / "wut.csv"), "--aircraft", str(chord)],
                  "chord.toml: chord_m: a number > 0"))
    for argv, msg in cases:
        with pytest.raises(BenchctlError, match=msg) as exc:
            _run_cli(argv)
        assert "\n" not in str(exc.value)
