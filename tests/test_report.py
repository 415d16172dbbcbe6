"""`benchctl report`, `demo`, `fit --report`, `flight aero|wind --report`: the numbers in the
page and its JSON block against the run store, the model file and the analyses' own output;
the document's escaping and refusals; the command line's errors. The rendering in a browser
is tests/test_report_browser.py."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchctl.errors import BenchctlError
from benchctl.report import (
    Column,
    Figure,
    Report,
    Section,
    Table,
    Text,
    read_report_data,
    render_html,
    table_frame,
    write_report,
)
from benchctl.store.write import RunStore
from tests.test_cli import bc, one_line_error

EXAMPLES = Path(__file__).resolve().parent.parent / "benchctl" / "examples"
UIUC = Path(__file__).resolve().parent.parent / "benchctl" / "data" / "reference" / "uiuc-vol1"
PNG = b"\x89PNG\r\n\x1a\n" + b"\0" * 16


def small_demo_plan(tmp: Path) -> Path:
    """The packaged demo plan cut to 2 airspeeds x 4 pulses with short dwells (about 20 s on
    the simulator), so the run fits a CT(J) model and the motor constants; its stream
    watchdog 0.5 s."""
    text = (EXAMPLES / "sweep_sim.toml").read_text()
    for old, new in (("airspeeds_m_s = [0.0, 6.0, 12.0]", "airspeeds_m_s = [0.0, 8.0]"),
                     ("{ from = 1150, to = 1850, steps = 8 }", "[1300, 1450, 1600, 1750]"),
                     ("seconds = 1.0 ", "seconds = 0.5 "), ("seconds = 3.0", "seconds = 1.0"),
                     ("steady_s = 2.0", "steady_s = 1.0"),
                     # the 0.5 s stream watchdog of every sweep test (tests/sweep_bench): a
                     # busy machine must not decide the run
                     ("watchdog_s = 0.2", "watchdog_s = 0.5")):
        assert old in text, old
        text = text.replace(old, new)
    p = tmp / "plan.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """`benchctl demo` on the small plan: its store, model and report."""
    tmp = tmp_path_factory.mktemp("demo")
    out = {"db": tmp / "demo.db", "plot": tmp / "demo.png",
           "report": tmp / "demo_report.html", "model": tmp / "demo_model.json"}
    r = bc("demo", "--plan", str(small_demo_plan(tmp)), "--db", str(out["db"]), "--plot",
           str(out["plot"]), "--report", str(out["report"]), timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"report: {out['report']}" in r.stdout
    return out


@pytest.mark.timeout(300)
def test_demo_report_holds_the_stored_points_and_the_model_file(demo: dict[str, Path]) -> None:
    """Every steady point of the store is in the report's JSON exactly (floats round-trip),
    the model's coefficients are the model file's, and the run's end is the store's."""
    data = read_report_data(demo["report"])
    assert data["kind"] == "sweep run" and data["schema"] == "benchctl.report/1"
    pts = table_frame(data, "points")
    with RunStore(demo["db"], create=False) as s:
        stored = s.points(1)
        info = s.run_info(1)
    assert len(pts) == len(stored) == 8
    for col in ("thrust_n", "thrust_n_std", "thrust_n_se", "torque_nm", "rpm", "pwm_us"):
        assert pts[col].tolist() == stored[col].tolist(), col
    assert pts.attrs["units"]["thrust_n"] == "N"
    model = json.loads(demo["model"].read_text())
    coef = table_frame(data, "model_coefficients")
    ct = coef[coef["curve"] == "CT"]["value"].tolist()
    assert ct == model["ct"]["coefficients"]
    assert data["values"]["run"]["status"]["value"] == info["status"] == "completed"
    kv = data["values"]["motor"]["Kv"]["value"]
    assert kv == pytest.approx(1000.0, rel=0.01)  # the simulator's motor: 1000 rpm/V
    end = data["values"]["end"]
    assert end["zero check passed"]["value"] is True
    html = demo["report"].read_text()
    assert "http://" not in html and "https://" not in html and "<link" not in html
    assert html.count("data:image/png;base64,") == 3  # points, run, model


def test_report_of_a_stored_run_matches_the_demo_and_refits(demo: dict[str, Path],
                                                            tmp_path: Path) -> None:
    """`benchctl report DB` (last run, fitted again) gives the same tables as the demo's
    own report; `--model` shows the given file; `--no-fit` says there is none."""
    out = tmp_path / "r.html"
    r = bc("report", str(demo["db"]), "-o", str(out))
    assert r.returncode == 0, r.stderr
    a, b = read_report_data(out), read_report_data(demo["report"])
    assert a["tables"]["points"] == b["tables"]["points"]
    assert a["tables"]["model_coefficients"] == b["tables"]["model_coefficients"]
    r = bc("report", f"{demo['db']}:1", "-o", str(out), "--no-fit")
    assert r.returncode == 0, r.stderr
    assert "model_coefficients" not in read_report_data(out)["tables"]
    assert "No propulsion model: --no-fit" in out.read_text()


def _tripped_store(db: Path) -> None:
    """A run that tripped on over-current after 2 points, with no calibration recorded."""
    from tests.test_store_points import golden_run

    golden_run(db)
    with RunStore(db) as s:
        run = s.start_run({"plan": {"name": "trip <b>test</b>"}, "prop": {"diameter_m": 0.254}})
        for p in s.steady_points(1)[:2]:
            s.add_point(run, p)
        s.add_event(run, 5.0, "trip", {"reason": "current_a", "detail": "46.1 A > 45 A"})
        s.finish_run(run, "tripped", {"points": 2, "trip": {
            "reason": "current_a", "t": 5.0, "detail": "46.1 A > 45 A for 0.1 s",
            "values": {"current_a": 46.1}}, "lost": {"daq": 3}, "bad": {"daq": 1}})


def test_a_tripped_run_says_why_and_escapes_what_the_plan_holds(tmp_path: Path) -> None:
    db, out = tmp_path / "t.db", tmp_path / "t.html"
    _tripped_store(db)
    r = bc("report", f"{db}:2", "-o", str(out))
    assert r.returncode == 0, r.stderr
    html = out.read_text()
    assert "TRIPPED: current_a: 46.1 A &gt; 45 A for 0.1 s" in html
    assert "<b>test</b>" not in html and "trip &lt;b&gt;test&lt;/b&gt;" in html
    assert "No calibration recorded with this run." in html
    data = read_report_data(out)
    assert data["values"]["trip_values"]["current_a"]["value"] == 46.1
    dev = table_frame(data, "devices").set_index("device")
    assert dev.loc["daq", "lost"] == 3 and dev.loc["daq", "bad"] == 1
    assert len(table_frame(data, "points")) == 2
    # two points at one airspeed: no CT(J) fit, and the page says why
    assert "No propulsion model:" in html


def test_fit_report_is_the_model_file(tmp_path: Path) -> None:
    """`benchctl fit UIUC... --report`: the page's fit statistics and coefficients are the
    model file's (UIUC APC 10x7E, Brandt et al., UIUC Propeller Database vol. 1)."""
    model, out = tmp_path / "m.json", tmp_path / "fit.html"
    files = sorted(str(p) for p in UIUC.glob("apce_10x7_pg*.txt"))
    assert files
    r = bc("fit", *files, "-o", str(model), "--report", str(out))
    assert r.returncode == 0, r.stderr
    m = json.loads(model.read_text())
    data = read_report_data(out)
    fits = table_frame(data, "model_fits").set_index("curve")
    assert fits.loc["CT", "rmse"] == m["ct"]["statistics"]["rmse"]
    assert fits.loc["CP", "n"] == m["cp"]["statistics"]["n"]
    assert data["values"]["headline"]["CT RMSE"]["value"] == m["ct"]["statistics"]["rmse"]
    inputs = table_frame(data, "inputs")
    assert inputs["points"].sum() == sum(s["points"] for s in m["provenance"]["sources"])


@pytest.mark.parametrize(("args", "needle"), [
    (["report", "nothere.db"], "nothere.db: no such run store"),
    (["report", "{db}:x"], "run id must be a number"),
    (["report", "{db}:99"], "no run 99"),
    (["report", "{db}", "-o", "{tmp}/r.pdf"], "give it a .html name"),
    (["report", "{db}", "-o", "{tmp}"], "is a directory"),
    (["report", "{db}", "--model", "{tmp}/none.json"], "none.json"),
    (["fit", "{uiuc}", "--report", "{tmp}/r.txt"], "--report"),
    (["fit", "{uiuc}", "--compare", "{tmp}/m.json", "--report", "{tmp}/r.html"],
     "not with --compare"),
])
def test_bad_report_arguments_are_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    from tests.test_store_points import golden_run

    db = tmp_path / "g.db"
    golden_run(db)
    uiuc = str(next(UIUC.glob("apce_10x7_pg*.txt")))
    one_line_error(bc(*[a.format(db=db, tmp=tmp_path, uiuc=uiuc) for a in args]), needle)


def test_read_report_data_refuses_what_is_not_a_report(tmp_path: Path) -> None:
    p = tmp_path / "x.html"
    p.write_text("<html><body>hello</body></html>")
    with pytest.raises(BenchctlError, match="x.html: not a benchctl report"):
        read_report_data(p)
    with pytest.raises(BenchctlError, match="cannot read the report"):
        read_report_data(tmp_path / "missing.html")


def test_document_escapes_text_and_keeps_numbers_exact(tmp_path: Path) -> None:
    """A value holding ``</script>`` cannot end the JSON block early, NaN and infinities
    become null, and every float comes back bit for bit."""
    x = [0.1 + 0.2, 1e-300, -2.5e17, math.nan, math.inf, np.float64(1 / 3)]
    doc = Report("t <i>", "sweep run", "s", "now", "0", (Section("s", (
        Table("k", "t", (Column("name"), Column("x", "N", ".3f")),
              tuple((f"</script><b>{i}", v) for i, v in enumerate(x))),
        Text("<script>alert(1)</script>", "warning"),
        Figure("f", "fig", PNG))),))
    html = render_html(doc)
    assert "<script>alert" not in html and "</script><b>" not in html
    path = write_report(doc, tmp_path / "d.html")
    t = table_frame(read_report_data(path), "k")
    assert t["name"][0] == "</script><b>0"
    got = t["x"].tolist()
    assert got[:3] == x[:3] and got[5] == float(x[5])
    assert pd.isna(got[3]) and pd.isna(got[4])
    assert "0.300" in html and ">-<" in html  # formatted; NaN shown as "-"


def test_document_refuses_malformed_blocks() -> None:
    with pytest.raises(ValueError, match="table k: row 0 has 1 values for 2 columns"):
        Table("k", "t", (Column("a"), Column("b")), ((1,),))
    with pytest.raises(ValueError, match="figure f: not a PNG"):
        Figure("f", "t", b"GIF89a")


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A simulated flight (`benchctl sim flight`) with its aircraft file."""
    tmp = tmp_path_factory.mktemp("flight")
    log = tmp / "log.csv"
    r = bc("sim", "flight", "-o", str(log), "--truth", str(tmp / "truth.csv"), timeout=120)
    assert r.returncode == 0, r.stderr
    return {"log": log, "aircraft": tmp / "log.aircraft.toml", "tmp": tmp}


def test_aero_report_is_the_result_json_and_names_what_the_log_lacks(
        flight: dict[str, Path]) -> None:
    """`flight aero --report` on the simulated flight with its vane column removed: the
    polar, its bounds and the figures of merit are those of the result JSON (-o), the
    phases those of `flight info --json`, and the missing vane is listed."""
    tmp = flight["tmp"]
    log = pd.read_csv(flight["log"])
    noaoa = tmp / "noaoa.csv"
    log.drop(columns=["aoa"]).to_csv(noaoa, index=False)
    out, res = tmp / "aero.html", tmp / "aero.json"
    r = bc("flight", "aero", str(noaoa), "--aircraft", str(flight["aircraft"]), "-o", str(res),
           "--report", str(out), timeout=120)
    assert r.returncode == 0, r.stderr
    d = json.loads(res.read_text())
    data = read_report_data(out)
    polar = data["values"]["polar"]
    assert polar["CD0"]["value"] == d["cd0"] and polar["k std"]["value"] == d["k_std"]
    assert data["values"]["merit"]["best L/D"]["value"] == d["derived"]["best_ld"]
    methods = table_frame(data, "methods").set_index("method")
    assert methods.loc["3", "cd0"] == d["methods"]["3"]["cd0"]
    info = json.loads(bc("flight", "info", str(noaoa), "--json").stdout)
    assert len(table_frame(data, "phases")) == len(info["segmentation"]["phases"])
    missing = table_frame(data, "missing")
    assert "aoa" in missing["item"].tolist()


@pytest.fixture(scope="module")
def wind(flight: dict[str, Path]) -> dict:
    """`flight wind --report --json` on the simulated flight: its report, CSV and summary."""
    tmp = flight["tmp"]
    out, csv = tmp / "wind.html", tmp / "wind.csv"
    r = bc("flight", "wind", str(flight["log"]), "-o", str(csv), "--report", str(out),
           "--json", timeout=240)
    assert r.returncode == 0, r.stderr
    return {"report": out, "csv": csv, "summary": json.loads(r.stdout)}


@pytest.mark.timeout(300)
def test_wind_report_track_is_the_wind_csv(wind: dict) -> None:
    """`flight wind --report`: the wind along the track (every 10 s airborne) is the wind
    CSV's at those rows, with its 1-sigma bounds; the mean wind is the summary's."""
    data = read_report_data(wind["report"])
    track = table_frame(data, "wind_track")
    w = pd.read_csv(wind["csv"]).set_index("time_s")
    assert len(track) >= 10
    for row in track.itertuples():
        assert row.wind_n == pytest.approx(w.loc[row.time_s, "wind_n"], rel=1e-12)
        assert row.wind_e_std == pytest.approx(w.loc[row.time_s, "wind_e_std"], rel=1e-12)
    assert np.all(np.diff(track["time_s"]) >= 10.0 - 0.06)  # at least one step apart
    wv = data["values"]["wind"]
    assert wv["mean wind N"]["value"] == wind["summary"]["mean_wind_n_m_s"]
    assert wv["airspeed scale"]["value"] == wind["summary"]["airspeed_scale"]

def _check_rendered(html: Path, tmp: Path, numbers: list[str]) -> None:
    """The page renders in headless Chromium: no console message or script error, every
    image decoded at its PNG size, each of ``numbers`` in the page's text; its A4 print
    has A4 pages, the first two not blank, and every figure drawn whole on one page."""
    from PIL import Image

    from tests.browser import A4_PT, first_pages_png, pdf_image_placements, pdf_pages, render

    r = render(html, tmp / html.stem)
    assert r.console == [] and r.page_errors == []
    n_img = html.read_text().count("<img ")
    assert len(r.images) == n_img >= 1
    assert all(i["complete"] and i["w"] > 300 and i["h"] > 200 for i in r.images), r.images
    for n in numbers:
        assert n in r.text, n
    pages, size = pdf_pages(r.pdf)
    assert size == pytest.approx(A4_PT, abs=0.5)
    placed = pdf_image_placements(r.pdf)
    assert len(placed) == n_img, placed  # one placement per figure: none cut in two
    assert len({obj for _, obj in placed}) == n_img
    for png in first_pages_png(r.pdf, tmp / f"{html.stem}-page"):
        img = Image.open(png).convert("L")
        assert img.height / img.width == pytest.approx(297 / 210, rel=0.01)
        assert np.asarray(img).min() < 64  # ink on the page (text or a figure)
    assert pages >= 2


@pytest.mark.timeout(300)
def test_demo_report_renders_and_prints(demo: dict[str, Path], tmp_path: Path) -> None:
    from tests.browser import require_browser

    require_browser()
    data = read_report_data(demo["report"])
    kv = data["values"]["motor"]["Kv"]["value"]
    rmse = data["values"]["headline"]["CT RMSE"]["value"]
    thrust = table_frame(data, "points")["thrust_n"].iloc[-1]
    _check_rendered(demo["report"], tmp_path, [f"{kv:.2f}", f"{rmse:.5f}", f"{thrust:.4f}",
                                               "Completed: 8 steady points, no trip."])


@pytest.mark.timeout(300)
def test_fit_trip_and_flight_reports_render_and_print(flight: dict[str, Path],
                                                      tmp_path: Path) -> None:
    from tests.browser import require_browser

    require_browser()
    db, trip = tmp_path / "t.db", tmp_path / "trip.html"
    _tripped_store(db)
    assert bc("report", f"{db}:2", "-o", str(trip)).returncode == 0
    _check_rendered(trip, tmp_path, ["TRIPPED: current_a: 46.1 A > 45 A for 0.1 s"])
    fit = tmp_path / "fit.html"
    files = sorted(str(p) for p in UIUC.glob("apce_10x7_pg*.txt"))
    assert bc("fit", *files, "-o", str(tmp_path / "m.json"), "--report", str(fit)
              ).returncode == 0
    rmse = read_report_data(fit)["values"]["headline"]["CT RMSE"]["value"]
    _check_rendered(fit, tmp_path, [f"{rmse:.5f}"])
    aero, res = tmp_path / "aero.html", tmp_path / "aero.json"
    r = bc("flight", "aero", str(flight["log"]), "--aircraft", str(flight["aircraft"]), "-o",
           str(res), "--report", str(aero), timeout=120)
    assert r.returncode == 0, r.stderr
    cd0 = json.loads(res.read_text())["cd0"]
    _check_rendered(aero, tmp_path, [f"{cd0:.5f}"])


@pytest.mark.timeout(300)
def test_wind_report_renders_and_prints(wind: dict, tmp_path: Path) -> None:
    from tests.browser import require_browser

    require_browser()
    speed = wind["summary"]["mean_wind_speed_m_s"]
    _check_rendered(wind["report"], tmp_path, [f"{speed:.2f}", "Wind along the track"])
