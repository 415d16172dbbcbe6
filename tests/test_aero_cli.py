"""``benchctl flight aero``: arguments, outputs and one-line errors, on the synthetic glides of
test_aero_units (a simulated flight end to end is in test_aero)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from benchctl import cli
from models.aero import FIELD_STUDY_POLAR as POLAR
from tests.test_aero_units import AIRCRAFT, synthetic_glides

AIRCRAFT_TOML = (f"mass_kg = {AIRCRAFT.mass_kg}\nwing_area_m2 = {AIRCRAFT.wing_area_m2}\n"
                 f"span_m = {AIRCRAFT.span_m}\naoa_offset_rad = {AIRCRAFT.aoa_offset_rad}\n")


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("aero")
    log, _ = synthetic_glides(wind=(2.0, 0.0))
    paths = {"log": d / "glides.csv", "aircraft": d / "aircraft.toml", "wind": d / "wind.csv",
             "dir": d}
    log.to_csv(paths["log"])
    paths["aircraft"].write_text(AIRCRAFT_TOML)
    t = log.index.to_numpy()
    pd.DataFrame({"time_s": t, "wind_n": 2.0, "wind_e": 0.0, "wind_d": 0.0,
                  "airspeed_scale": 1.0, "airspeed_scale_std": 0.004}).to_csv(paths["wind"],
                                                                            index=False)
    return paths


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(["flight", "aero", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_output_with_a_wind_series(files, capsys) -> None:
    out = files["dir"] / "polar.json"
    code, stdout, err = run(capsys, files["log"], "--aircraft", files["aircraft"], "--wind",
                            files["wind"], "-o", out, "--json")
    assert code == 0, err
    d = json.loads(stdout)
    assert d == json.loads(out.read_text())
    for key in ("cl0", "cla_per_rad", "cd0", "k"):
        assert d[key] == pytest.approx(getattr(POLAR, key), rel=0.03), key
        assert d[f"{key}_std"] > 0
    assert d["schema"] == "benchctl.aero/1" and d["glide_method"] == "1"
    assert d["airspeed_scale"]["source"] == "the wind series' airspeed_scale"
    assert d["airspeed_scale"]["std"] == pytest.approx(0.004)  # the filter's 1-sigma, carried
    assert {"methods", "phases", "covariance", "derived", "notes"} <= set(d)
    assert d["covariance"]["names"] == ["cl0", "cla_per_rad", "cd0", "k"]
    assert d["methods"]["3"]["k"] == pytest.approx(POLAR.k, rel=0.03)


def test_text_output_and_options(files, capsys) -> None:
    out = files["dir"] / "p2.json"
    code, stdout, err = run(capsys, files["log"], "--aircraft", files["aircraft"], "--wind-n",
                            "2", "--wind-e", "0", "--glide-method", "3", "--airspeed-scale",
                            "1.0", "--no-energy-correction", "-o", out)
    assert code == 0, err
    lines = stdout.splitlines()
    assert lines[0].startswith("lift      CL0 0.28")
    assert "(combined: method 3 glides + cruise)" in lines[1]
    assert sum(ln.split()[:1] == ["glide"] for ln in lines) == 5
    assert lines[-1] == f"written: {out}"
    d = json.loads(out.read_text())
    assert d["glide_method"] == "3" and d["airspeed_scale"]["source"] == "given"
    assert d["wind"]["source"].startswith("constant (north 2")


@pytest.mark.parametrize("extra, message", [
    (["--wind-n", "2"], "--wind-n and --wind-e go together"),
    (["--wind-d", "0.5"], "--wind-d goes with --wind-n and --wind-e"),
    (["--wind-n", "1", "--wind-e", "1", "--wind", "w.csv"], "give one or the other"),
    (["--wind", "missing.csv"], "missing.csv: no such wind file"),
    (["--propulsion", "missing.json"], "missing.json: no such propulsion model file"),
    (["--set", "bank_limit=0.3"], "--set 'bank_limit=0.3'"),
    (["--airspeed-scale", "-1"], "airspeed_scale: must be > 0"),
])
def test_bad_arguments(files, capsys, extra, message) -> None:
    code, out, err = run(capsys, files["log"], "--aircraft", files["aircraft"], "-o",
                         files["dir"] / "x.json", *extra)
    assert code == 2 and out == ""
    assert message in err and len(err.strip().splitlines()) == 1


def test_bad_files(files, capsys, tmp_path: Path) -> None:
    bad_ac = tmp_path / "ac.toml"
    bad_ac.write_text("mass_kg = 1.5\nwing_area_m2 = 0.42\n")
    bad_model = tmp_path / "m.json"
    bad_model.write_text("{not json")
    bad_wind = tmp_path / "w.csv"
    bad_wind.write_text("t,wind_n\n0,1\n")
    cases = [
        ([files["log"], "--aircraft", bad_ac], f"{bad_ac}: span_m: required"),
        ([files["log"], "--aircraft", tmp_path / "none.toml"], "no such aircraft file"),
        ([files["log"], "--aircraft", files["aircraft"], "--propulsion", bad_model],
         f"{bad_model}: not JSON"),
        ([files["log"], "--aircraft", files["aircraft"], "--wind", bad_wind],
         "no time_s column"),
        ([tmp_path / "none.csv", "--aircraft", files["aircraft"]], "none.csv"),
    ]
    for argv, message in cases:
        code, out, err = run(capsys, *argv, "-o", tmp_path / "x.json")
        assert code == 2 and out == "", argv
        assert message in err and len(err.strip().splitlines()) == 1, err


def test_nothing_identified_is_exit_2_with_the_reason(files, capsys, tmp_path: Path) -> None:
    log, _ = synthetic_glides(speeds=(12.0, 14.0))
    path = tmp_path / "powered.csv"
    log.assign(throttle=0.5, current_a=6.0).to_csv(path)
    code, out, err = run(capsys, path, "--aircraft", files["aircraft"], "-o",
                         tmp_path / "x.json")
    assert code == 2 and out == "" and not (tmp_path / "x.json").exists()
    assert "nothing identified" in err and "no steady glide phase found" in err
    assert len(err.strip().splitlines()) == 1


def test_help_lists_aero_and_info_still_works(files, capsys) -> None:
    with pytest.raises(SystemExit) as ex:
        cli.main(["flight", "--help"])
    assert ex.value.code == 0
    text = capsys.readouterr().out
    assert "aero" in text and "info" in text
    assert cli.main(["flight", "info", str(files["log"]), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [p["kind"] for p in info["segmentation"]["phases"]].count("glide") == 5


def test_real_enac_flight_says_what_it_lacks(enac_dir: Path, files, capsys,
                                             tmp_path: Path) -> None:
    """The ENAC Paparazzi flight (no throttle or current: no glide can be told from a climb;
    no altitude or static pressure: no density) ends with the reasons, not numbers."""
    log = enac_dir / "export_wind_est.csv"
    code, out, err = run(capsys, log, "--aircraft", files["aircraft"], "-o",
                         tmp_path / "x.json")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "nothing identified" in err and "give rho_kg_m3 (--rho)" in err
    assert "needs throttle or current_a" in err


def test_aircraft_warnings_are_printed_naming_the_file(files, capsys, tmp_path: Path) -> None:
    """A 30 kg aircraft on the same wing (above the 25 kg of a small UAS): the result is
    written, and stderr names the file and the mass; at its airspeeds the weight also needs
    a lift coefficient above 2 (mass or wing area wrong)."""
    heavy = tmp_path / "heavy.toml"
    heavy.write_text(AIRCRAFT_TOML.replace(f"mass_kg = {AIRCRAFT.mass_kg}", "mass_kg = 30"))
    code, out, err = run(capsys, files["log"], "--aircraft", heavy, "-o", tmp_path / "h.json")
    assert code == 0, err
    lines = err.strip().splitlines()
    assert lines and all(line.startswith(f"warning: {heavy}: ") for line in lines), err
    assert any("mass_kg" in line for line in lines)
    assert any("needs CL = " in line for line in lines)
    code, out, err = run(capsys, files["log"], "--aircraft", files["aircraft"], "-o",
                         tmp_path / "ok.json")
    assert code == 0 and "warning" not in err
