"""``benchctl report RUNS.db[:ID] -o run.html``: one self-contained HTML page of a sweep run.

The page (:mod:`benchctl.report`) holds the plan and metadata snapshot, the calibration,
every steady point with its scatter, the trip or completion, the plots, the propulsion model
fitted to the run (or the one given with ``--model``) with its uncertainty bands, and the
motor constants with their warnings; its tables are also in the page as JSON.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

from benchctl.cli.userio import report_path
from benchctl.errors import BenchctlError
from benchctl.report.document import write_report

HELP = "one self-contained HTML report of a sweep run (tables, plots, model), to print or attach"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help=HELP, description=HELP + ". Flight analyses write "
                       "theirs with `benchctl flight aero|wind --report FILE`, a fit with "
                       "`benchctl fit --report FILE`.")
    p.add_argument("run", metavar="RUNS.db[:ID]", help="run store and run id (default: the "
                   "last run of the store)")
    p.add_argument("-o", "--output", metavar="HTML",
                   help="report file (default: run-ID-report.html)")
    p.add_argument("--model", metavar="JSON", help="show this propulsion model file instead "
                   "of fitting one to the run")
    p.add_argument("--no-fit", action="store_true", help="no propulsion model section")
    p.set_defaults(func=run)


def _fitted(db: str, run_id: int) -> tuple[object | None, list, str]:
    """The propulsion model fitted to the run as ``benchctl fit`` would, its sources, or why
    none could be fitted (its notes go into the reason, not to the terminal)."""
    from benchctl.cli.fit import fit_sources
    from benchctl.io.fit_inputs import load_sources

    try:
        sources = load_sources([f"{db}:{run_id}"])
        return fit_sources(sources, None, True, io.StringIO()), sources, ""
    except BenchctlError as exc:
        return None, [], str(exc)


def write_run_report(db: str, run_id: int, out: Path, *, model: object | None = None,
                     sources: list | None = None, model_note: str = "",
                     run_png: bytes | None = None, model_png: bytes | None = None) -> Path:
    """Write the report of run ``run_id`` of the store ``db`` to ``out``; the plots not
    given are drawn (:mod:`benchctl.plots.bench`)."""
    from benchctl.plots.bench import plot_model, plot_run
    from benchctl.report.figures import plot_points, png_of
    from benchctl.report.run_report import run_report
    from benchctl.store.write import RunStore

    with RunStore(db, create=False) as store:
        if run_png is None:
            run_png = png_of(lambda p: plot_run(store, run_id, p))
        points = store.points(run_id)
        points_png = png_of(lambda p: plot_points(points, p, f"run {run_id}: steady points "
                                                  "(bars: +- 2 sample std)"))
        if model is not None and model_png is None and sources:
            model_png = png_of(lambda p: plot_model(model, sources, p))
        report = run_report(store, run_id, source=f"{db} run {run_id}", run_png=run_png,
                            points_png=points_png, model=model,  # type: ignore[arg-type]
                            model_png=model_png, model_note=model_note,
                            model_sources=[s.name for s in sources or []] or None)
    return write_report(report, out)


def run(args: argparse.Namespace) -> int:
    from benchctl.cli.userio import read_with
    from benchctl.store.read import run_id_of
    from benchctl.store.write import RunStore
    from estimation.propulsion import load_model

    db = args.run.split(":", 1)[0]
    if not Path(db).is_file():
        raise BenchctlError(f"{db}: no such run store")
    with RunStore(db, create=False) as store:
        run_id = run_id_of(args.run, [int(i) for i in store.runs()["id"]])
    out = report_path(args.output or f"run-{run_id}-report.html", "-o")
    model, sources, note = None, [], "--no-fit"
    if args.model:
        from benchctl.io.fit_inputs import load_sources

        model = read_with(args.model, "propulsion model file", load_model)
        sources, note = load_sources([f"{db}:{run_id}"]), ""  # the run's points on its plot
    elif not args.no_fit:
        model, sources, note = _fitted(db, run_id)
    path = write_run_report(db, run_id, out, model=model, sources=sources, model_note=note)
    print(f"report: {path}", file=sys.stdout)
    return 0
