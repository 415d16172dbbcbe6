"""One error path for the whole command line (issue 16 item 4): every user mistake that used
to end in a traceback (or in a silent wrong answer) is one line on stderr naming the file,
the option or the key, and exit code 2. Each case runs the real entry point,
:func:`benchctl.cli.main`, on real files; two run it as a process to see the traceback-free
stderr a user sees."""

from __future__ import annotations

import argparse
import json
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchctl.bench.calibration import BenchCalibration
from benchctl.cli import EXIT_BAD_INPUT, main
from benchctl.cli.app import _given_path
from benchctl.errors import BenchctlError
from benchctl.plots.figfile import check_plot_path
from benchctl.samples import LoadCellSample
from benchctl.store.write import RunStore
from estimation.logs import write_csv
from hw_sim.ballistic import ShotConfig, simulate_shot
from hw_sim.ballistic.files import write_shot
from hw_sim.flight import Phase, Plan, WindSpec, aircraft_toml, simulate

NOT_UTF8 = b"\xff\xfe\x00 latin-1 bytes: caf\xe9\n"
PLAN = Plan(name="errors", start_altitude_agl_m=100.0, start_airspeed_m_s=12.0,
            wind=WindSpec(north_m_s=-2.0, east_m_s=3.0),
            phases=(Phase("cruise", 4.0, airspeed_m_s=12.0, heading_deg=0.0),
                    Phase("circle", 12.0, airspeed_m_s=12.0, bank_deg=30.0, throttle=0.5)))


def cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``benchctl ARGV`` in process: exit code (argparse's own exits included), stdout,
    stderr."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def one_line(result: tuple[int, str, str], *needles: str) -> str:
    """The single stderr line of an exit-2 result, checked to hold every needle."""
    code, _, err = result
    assert code == EXIT_BAD_INPUT, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 16 s simulated flight with its aircraft file, a simulated shot with its case file,
    a directory, a non-UTF-8 file and a file that is not JSON."""
    d = tmp_path_factory.mktemp("errors")
    run = simulate(PLAN, seed=5)
    paths = {"log": write_csv(run.log, d / "flight.csv"), "aircraft": d / "aircraft.toml",
             "dir": d / "a_directory", "latin": d / "latin.bin", "garbage": d / "garbage.json"}
    paths["aircraft"].write_text(aircraft_toml(run), encoding="utf-8")
    paths["dir"].mkdir()
    paths["latin"].write_bytes(NOT_UTF8)
    paths["garbage"].write_text('{"thrust": {"scale": 1.0,, }', encoding="utf-8")
    shot = write_shot(simulate_shot(ShotConfig(seed=2, imu_rate_hz=100.0, duration_s=0.5)),
                      d / "shot")
    paths.update(shot_log=shot["log"], case=shot["case"])
    return paths


def _case(files: dict[str, Path], text: str, name: str = "bad_case.toml") -> Path:
    path = files["case"].parent / name  # beside the Cp table the case names
    path.write_text(text, encoding="utf-8")
    return path


def _reconstruct(files: dict[str, Path], case: Path, out: Path, *extra: str) -> list[str]:
    return ["flight", "reconstruct", str(files["shot_log"]), "--config", str(case), "-o",
            str(out), *extra]


# --- the tracebacks of the issue --------------------------------------------------------


def test_a_directory_as_input_names_it(files, capsys, tmp_path) -> None:
    d = str(files["dir"])
    one_line(cli(["flight", "info", d], capsys), d, "directory")
    one_line(cli(_reconstruct(files, files["dir"], tmp_path / "r.csv"), capsys), d,
             "is a directory (the case file must be a file)")
    one_line(cli(["operating-point", d, "--voltage", "12", "--throttle", "1500"], capsys),
             d, "is a directory")
    one_line(cli(["runs", "list", "--db", d], capsys), f"--db {d}", "is a directory")
    one_line(cli(["flight", "drag-polar", str(files["log"]), "--aircraft", d, "--thrust",
                  str(files["latin"])], capsys), d, "is a directory")


def test_output_onto_a_directory_or_into_a_missing_folder(files, capsys, tmp_path) -> None:
    d = str(files["dir"])
    one_line(cli(_reconstruct(files, files["case"], files["dir"]), capsys), f"-o {d}",
             "is a directory")
    one_line(cli(["flight", "wind", str(files["log"]), "-o", d], capsys), f"-o {d}")
    one_line(cli(["operating-point", str(files["latin"]), "--voltage", "12", "--throttle",
                  "1500", "-o", d], capsys), f"-o {d}")  # before the model is read
    deep = tmp_path / "new" / "folder" / "recon.csv"  # a missing folder is made, as by -o
    code, out, err = cli(_reconstruct(files, files["case"], deep), capsys)  # everywhere
    assert code == 0, err
    assert deep.stat().st_size > 1000 and f"-> {deep}" in out
    blocked = tmp_path / "a_file"
    blocked.write_text("x")
    one_line(cli(_reconstruct(files, files["case"], blocked / "r.csv"), capsys),
             str(blocked / "r.csv"), "cannot make its folder")


def test_an_unknown_plot_extension_is_refused_before_the_work(files, capsys, tmp_path) -> None:
    for argv in (["flight", "info", files["log"]],
                 _reconstruct(files, files["case"], tmp_path / "r.csv"),
                 ["flight", "wind", files["log"], "-o", tmp_path / "w.csv"]):
        line = one_line(cli([*argv, "--plot", tmp_path / "p.xyz"], capsys), "--plot",
                        "p.xyz", "png")
        assert ".xyz" in line
    assert not (tmp_path / "r.csv").exists() and not (tmp_path / "w.csv").exists()
    one_line(cli(["flight", "info", files["log"], "--plot", files["dir"]], capsys),
             "--plot", "is a directory")


def test_plot_path_without_suffix_is_the_png_matplotlib_writes(tmp_path) -> None:
    assert check_plot_path(tmp_path / "flight") == tmp_path / "flight.png"
    assert check_plot_path(tmp_path / "f.PDF") == tmp_path / "f.PDF"
    with pytest.raises(BenchctlError, match=r"\.docx"):
        check_plot_path(tmp_path / "f.docx")


def test_non_utf8_and_ill_typed_case_files(files, capsys, tmp_path) -> None:
    latin = files["case"].parent / "latin.toml"
    latin.write_bytes(NOT_UTF8)
    one_line(cli(_reconstruct(files, latin, tmp_path / "r.csv"), capsys), str(latin),
             "not UTF-8")
    text = files["case"].read_text()
    for old, new, needle in (
            ("pressure_pa = ", 'pressure_pa = "1 atm"  # ', "[prior] pressure_pa must be a "
             "positive number, got '1 atm'"),
            ("position_ned_m = [", 'position_ned_m = ["a", ', "[prior] position_ned_m must be "
             "a list of 3 numbers"),
            ('table = "cp_table.npz"', "table = 5", "[ports] table must be a text"),
            ("sigma_range_m = 1.0", "sigma_range_m = true", "[radar] sigma_range_m must be"),
            ("# benchctl", "baro = 101325.0\n#", "[baro] must be a table")):
        assert old in text, old
        case = _case(files, text.replace(old, new, 1))
        one_line(cli(_reconstruct(files, case, tmp_path / "r.csv"), capsys), str(case), needle)


def test_misspelt_case_sections_and_keys_are_refused(files, capsys, tmp_path) -> None:
    """``[radr]`` used to drop the radar without a word; now it names the known sections."""
    text = files["case"].read_text()
    for old, new, needle in (
            ("[radar]", "[radr]", "unknown section [radr] (known: states, prior"),
            ("sigma_range_m =", "sigma_rnage_m =", "[radar] unknown key 'sigma_rnage_m'"),
            ("[imu]", "[imu_sensor]", "missing section [imu] (unknown section "
             "[imu_sensor]: misspelt?)")):
        case = _case(files, text.replace(old, new, 1))
        one_line(cli(_reconstruct(files, case, tmp_path / "r.csv"), capsys), needle)
    assert not (tmp_path / "r.csv").exists()


def _store(path: Path) -> Path:
    with RunStore(path) as s:
        run = s.start_run({"plan": "errors", "prop": "10x7"})
        t0 = s.run_info(run)["t0"]
        s.add_samples(run, [LoadCellSample(t0 + i / 100, "daq", 0.01 * i, 0.001, 1000 + i, i,
                                           10_000 * i, t0 + i / 100) for i in range(6000)])
        s.finish_run(run, "completed")
    for side in ("-wal", "-shm"):
        assert not Path(f"{path}{side}").exists() or Path(f"{path}{side}").stat().st_size == 0
    return path


def test_a_bit_flipped_store_exports_nothing(capsys, tmp_path) -> None:
    db = _store(tmp_path / "runs.db")
    sound = tmp_path / "sound"
    assert cli(["runs", "export", "1", "--raw", "--db", db, "-o", sound], capsys)[0] == 0
    assert (sound / "run-1-lc.csv").exists()
    data = bytearray(db.read_bytes())
    page = (len(data) // 2) // 4096 * 4096  # a b-tree page of the samples table
    data[page:page + 16] = bytes(b ^ 0xFF for b in data[page:page + 16])
    db.write_bytes(bytes(data))
    out = tmp_path / "out"
    one_line(cli(["runs", "export", "1", "--raw", "--db", db, "-o", out], capsys), str(db),
             "damaged", "nothing exported")
    assert not out.exists() or not any(out.iterdir())


def _damage_table(db: Path, table: str) -> None:
    """Overwrite the root page of ``table`` (from sqlite_master) with 0xFF."""
    with sqlite3.connect(db) as c:
        (root,) = c.execute("SELECT rootpage FROM sqlite_master WHERE name = ?",
                            (table,)).fetchone()
        page = c.execute("PRAGMA page_size").fetchone()[0]
    c.close()
    data = bytearray(db.read_bytes())
    data[(root - 1) * page : root * page] = b"\xff" * page
    db.write_bytes(bytes(data))


@pytest.mark.parametrize("table", ["schema_version", "runs", "events_run_t"])
def test_a_store_damaged_where_it_is_read_gives_one_line(capsys, tmp_path, table) -> None:
    """A damaged page found on opening (schema_version, the runs a dead writer left) or on
    reading (the index the events are read through) is the user's file: `benchctl report`
    and `runs show` name it in one line with exit 2, and the API raises BenchctlError (it
    was sqlite3's traceback)."""
    db = _store(tmp_path / "runs.db")
    _damage_table(db, table)
    for argv in (["report", f"{db}:1", "-o", tmp_path / "r.html"],
                 ["runs", "show", "1", "--db", db]):
        one_line(cli(argv, capsys), str(db), "cannot read the run store", "integrity_check")
    with pytest.raises(BenchctlError, match="cannot read the run store"):
        with RunStore(db, create=False) as s:
            s.events(1)
    assert not (tmp_path / "r.html").exists()


def test_a_report_of_a_run_recorded_with_names_only(capsys, tmp_path) -> None:
    """``RunStore.start_run`` takes the plan and the prop as names: the report of such a run
    (the Python API's, not the sweep CLI's dicts) renders them, without a calibration
    (it raised AttributeError on ``plan.get``)."""
    db = _store(tmp_path / "runs.db")
    code, _, err = cli(["report", f"{db}:1", "-o", tmp_path / "r.html", "--no-fit"], capsys)
    assert code == 0, err
    page = (tmp_path / "r.html").read_text(encoding="utf-8")
    assert "errors" in page and "10x7" in page
    assert "No calibration recorded with this run." in page


def test_garbage_calibration_json_names_the_file(files, capsys, tmp_path) -> None:
    for bad, needle in ((files["garbage"], "not valid JSON"), (files["latin"], "not UTF-8"),
                        (files["dir"], "is a directory")):
        one_line(cli(["monitor", "--sim", "--calibration", bad, "--duration", "0.2"],
                     capsys), str(bad), needle)
        one_line(cli(["tare", "--sim", "--calibration", bad, "-o", tmp_path / "c.json"],
                     capsys), str(bad), needle)
    assert not (tmp_path / "c.json").exists()


def test_misspelt_calibration_key_is_refused(capsys, tmp_path) -> None:
    doc = BenchCalibration.datasheet().to_dict()
    doc["provenence"] = doc.pop("provenance")
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps(doc), encoding="utf-8")
    one_line(cli(["monitor", "--sim", "--calibration", cal, "--duration", "0.2"], capsys),
             str(cal), "unknown key 'provenence'", "provenance")


def test_sim_flight_onto_a_directory_is_refused_before_the_flight(files, capsys,
                                                                  tmp_path) -> None:
    one_line(cli(["sim", "flight", "-o", files["dir"], "--truth", tmp_path / "t.csv"],
                 capsys), str(files["dir"]), "is a directory")
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize(("argv", "needle"), [
    (["calibrate", "thrust", "--sim", "--yes", "--mass-kg", "nan"], "argument --mass-kg"),
    (["calibrate", "torque", "--sim", "--yes", "--mass-kg", "1", "--arm-m", "-0.1"],
     "argument --arm-m"),
    (["calibrate", "thrust", "--sim", "--yes", "--mass-kg", "1", "--g", "inf"], "argument --g"),
    (["monitor", "--sim", "--latency-ms", "-5", "--duration", "0.2"], "--latency-ms"),
    (["monitor", "--sim", "--drift-ppm", "nan", "--duration", "0.2"], "--drift-ppm"),
    (["monitor", "--sim", "--duration", "-1"], "argument --duration"),
    (["sim", "bench", "--latency-ms", "-1", "--duration", "0.1"], "--latency-ms"),
    (["sim", "bench", "--airspeed", "nan"], "argument --airspeed"),
    (["flight", "wind", "LOG", "-o", "w.csv", "--gps-latency", "nan"], "--gps-latency"),
    (["flight", "reconstruct", "LOG", "--config", "c.toml", "-o", "r.csv", "--table-step",
      "-2"], "--table-step"),
])
def test_nan_inf_and_negative_numbers_are_one_line(argv, needle, capsys) -> None:
    """Before any file is read or the simulator starts (its thread crashed on a NaN mass)."""
    one_line(cli(argv, capsys), needle)


def test_wind_from_no_gps_at_all_is_refused(files, capsys, tmp_path) -> None:
    out = tmp_path / "w.csv"
    one_line(cli(["flight", "wind", files["log"], "--gps-latency", "1e6", "-o", out], capsys),
             str(files["log"]), "no GPS velocity used", "--gps-latency 1e+06")
    assert not out.exists()
    code, _, err = cli(["flight", "wind", files["log"], "--gps-latency", "0.2", "-o", out,
                        "--json"], capsys)
    assert code == 0, err
    assert out.stat().st_size > 1000


def test_bad_model_json_and_thrust_csv_name_the_file(files, capsys, tmp_path) -> None:
    bad = tmp_path / "model.json"
    bad.write_text('{"schema": "benchctl.propulsion/1",', encoding="utf-8")
    for model in (bad, files["latin"]):
        one_line(cli(["operating-point", model, "--voltage", "12", "--throttle", "1500"],
                     capsys), str(model))
        one_line(cli(["flight", "aero", files["log"], "--aircraft", files["aircraft"],
                      "--propulsion", model, "-o", tmp_path / "a.json"], capsys), str(model))
    ac = tmp_path / "fighter.toml"
    ac.write_text("mass_kg = 8500.0\nwing_area_m2 = 38.4\n", encoding="utf-8")
    one_line(cli(["flight", "drag-polar", files["log"], "--aircraft", ac, "--thrust",
                  files["latin"]], capsys), str(files["latin"]), "thrust file")


def test_misspelt_aircraft_keys_are_refused(files, capsys, tmp_path) -> None:
    ac = tmp_path / "aircraft.toml"
    ac.write_text(files["aircraft"].read_text().replace("aoa_offset_rad", "aoa_ofset_rad"),
                  encoding="utf-8")
    one_line(cli(["flight", "wind", files["log"], "--aoa", "--aircraft", ac, "-o",
                  tmp_path / "w.csv"], capsys), str(ac), "aoa_ofset_rad")
    ac.write_text("mass_kg = 8500.0\nwing_area_m2 = 38.4\nchrod_m = 6.2\n", encoding="utf-8")
    one_line(cli(["flight", "drag-polar", files["log"], "--aircraft", ac, "--thrust",
                  files["latin"]], capsys), str(ac), "unknown key 'chrod_m'", "chord_m")


# --- the last resort and what it leaves alone -------------------------------------------


def test_os_errors_are_one_line_only_on_paths_the_user_gave(tmp_path) -> None:
    args = argparse.Namespace(command="x", output=str(tmp_path / "out"), n=3,
                              logs=[str(tmp_path / "a.csv")])
    assert _given_path(str(tmp_path / "out"), args)
    assert _given_path(str(tmp_path / "out" / "run-1-lc.csv"), args)  # inside a given dir
    assert _given_path(str(tmp_path / "a.csv"), args)
    assert not _given_path(str(tmp_path / "outside.csv"), args)
    assert not _given_path(str(tmp_path / "out_of_it"), args)  # a prefix is not a parent
    assert not _given_path("/usr/lib/benchctl-internal.json", args)


def test_as_a_process_stderr_is_one_line_and_no_traceback(files, tmp_path) -> None:
    db = tmp_path / "runs.db"
    shutil.copy(files["latin"], db)
    for argv, needle in ((["runs", "list", "--db", db], "not a benchctl run store"),
                         (_reconstruct(files, files["latin"], tmp_path / "r.csv"),
                          "not UTF-8")):
        r = subprocess.run([sys.executable, "-m", "benchctl", *map(str, argv)],
                           capture_output=True, text=True, timeout=120)
        one_line((r.returncode, r.stdout, r.stderr), needle)


def test_json_of_a_sound_export_round_trips(capsys, tmp_path) -> None:
    """The quick check does not refuse a sound store: export and list agree."""
    db = _store(tmp_path / "runs.db")
    code, out, err = cli(["runs", "list", "--db", db, "--json"], capsys)
    assert code == 0, err
    runs = json.loads(out)
    assert [r["n_samples"] for r in runs] == [6000]
    assert cli(["runs", "export", "1", "--raw", "--db", db, "-o", tmp_path / "x"], capsys)[0] == 0
    lc = np.loadtxt(tmp_path / "x" / "run-1-lc.csv", delimiter=",", skiprows=1,
                    usecols=(2,))
    np.testing.assert_allclose(lc, 0.01 * np.arange(6000), atol=1e-9)
