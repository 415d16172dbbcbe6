"""Time to write a run's HTML report (issue 21: the demo's report in under 5 s).

    python benchmarks/report_time.py [--db out/demo.db] [--repeat 5] [--screenshot PNG]

On the demo's run store (``make demo`` first), in one process with the modules imported:

- ``as the demo``: what ``benchctl demo`` does after its fit: the run's and the model's plots
  are the files the demo already drew, the steady-point plot is drawn, the page rendered and
  written (:func:`benchctl.cli.report.write_run_report`); ``first`` is the first such call
  in the process (jinja2 imported, the template compiled, matplotlib's first figure of the
  process drawn after the run's plot): the demo's own case;
- ``benchctl report``: the whole command's work on a stored run: the fit again, every plot
  drawn, the page written.

Each is repeated ``--repeat`` times; the median and the worst are printed beside the 5 s goal.
``--screenshot`` also writes the first screen of the report as Chromium shows it (the README's
picture; needs Debian's chromium and playwright).
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

GOAL_S = 5.0


def _times(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def screenshot(html: Path, png: Path) -> None:
    """The first 1000 x 1400 px of the page in headless Chromium."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1000, "height": 1400})
        page.goto(html.resolve().as_uri())
        page.screenshot(path=str(png))
        browser.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", default="out/demo.db", help="run store (the demo's: make demo)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--screenshot", metavar="PNG", help="also the report's first screen")
    args = ap.parse_args()
    db = Path(args.db)
    if not db.is_file():
        print(f"{db}: no such run store (run `make demo` first)", file=sys.stderr)
        return 2
    from benchctl.cli.fit import fit_sources
    from benchctl.cli.report import write_run_report
    from benchctl.io.fit_inputs import load_sources
    from benchctl.plots.bench import plot_model, plot_run
    from benchctl.store.write import RunStore

    with RunStore(db, create=False) as store:
        run_id = int(store.runs()["id"].iloc[-1])
    sources = load_sources([f"{db}:{run_id}"])
    model = fit_sources(sources, None, True, io.StringIO())
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.html"
        with RunStore(db, create=False) as store:
            run_png = plot_run(store, run_id, Path(tmp) / "run.png").read_bytes()
        model_png = plot_model(model, sources, Path(tmp) / "eta.png").read_bytes()

        def as_demo() -> None:
            write_run_report(str(db), run_id, out, model=model, sources=sources,
                             run_png=run_png, model_png=model_png)

        def whole() -> None:
            src = load_sources([f"{db}:{run_id}"])
            write_run_report(str(db), run_id, out, model=fit_sources(src, None, True,
                                                                      io.StringIO()),
                             sources=src)

        cold = _times(as_demo, 1)[0]  # the demo's own case: jinja2 imported, first figure
        print(f"run {run_id} of {db}: report {out.stat().st_size / 1e3:.0f} kB; "
              f"{args.repeat} repeats")
        print(f"{'':20} {'median s':>9} {'worst s':>8} {'goal s':>7} {'median/goal':>12}")
        print(f"{'first (as the demo)':20} {cold:9.2f} {cold:8.2f} {GOAL_S:7.1f} "
              f"{cold / GOAL_S:12.2f}")
        for name, fn in (("as the demo", as_demo), ("benchctl report", whole)):
            t = _times(fn, args.repeat)
            print(f"{name:20} {statistics.median(t):9.2f} {max(t):8.2f} {GOAL_S:7.1f} "
                  f"{statistics.median(t) / GOAL_S:12.2f}")
        if args.screenshot:
            screenshot(out, Path(args.screenshot))
            print(f"screenshot: {args.screenshot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
