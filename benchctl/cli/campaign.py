"""``benchctl campaign run LOGS... | --manifest campaign.toml -o campaign/``: many flight logs
analysed in parallel on Dask, resumable (:mod:`benchctl.campaign`)."""

from __future__ import annotations

import argparse
import sys

from benchctl.errors import BenchctlError

HELP = "analyse many flight logs in parallel on Dask (info, wind, aero), resumable"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("campaign", help=HELP, description=HELP + ".")
    p.set_defaults(func=lambda a: p.error("give an action: run, report"))
    cs = p.add_subparsers(dest="campaign_command", required=True, metavar="ACTION",
                          parser_class=type(p))
    r = cs.add_parser("run", help="analyse the flights not done yet; write the tables",
                      description="Analyse every flight not already in the folder's cache "
                      "(one task per flight on a Dask cluster: local processes, one per core, "
                      "or --scheduler), then write flights.parquet, phases.parquet, "
                      "flights/*.json and summary.json. A failed log is recorded with its "
                      "reason; a killed run starts again where it stopped.")
    r.add_argument("logs", nargs="*", metavar="LOG", help="flight logs (or --manifest)")
    r.add_argument("--manifest", metavar="TOML", help="campaign manifest: flights, aircraft "
                   "files, analyses (see benchctl/campaign/manifest.py)")
    r.add_argument("-o", "--output", required=True, metavar="DIR", help="campaign folder")
    r.add_argument("--analyses", default="info,wind", metavar="A,B",
                   help="with LOGS: info, wind, aero (aero needs --aircraft); default info,wind")
    r.add_argument("--aircraft", metavar="TOML", help="with LOGS: the aircraft file of all")
    r.add_argument("--no-smooth", action="store_true", help="wind: filter only (faster)")
    r.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing dask.distributed scheduler, e.g. tcp://127.0.0.1:8786")
    r.add_argument("--workers", type=int, metavar="N",
                   help="local cluster: worker processes (default: one per core)")
    r.set_defaults(func=run_campaign_cli)
    rp = cs.add_parser("report", help="the campaign's tables and plots as one HTML page",
                       description="The campaign's flights, the wind by altitude and time, "
                       "the polar per aircraft with its bounds, as one self-contained page; "
                       "with --truth (hw_sim.campaign's truth.json) the wind field's error per "
                       "altitude band.")
    rp.add_argument("folder", metavar="DIR", help="campaign folder (campaign run -o)")
    rp.add_argument("-o", "--output", required=True, metavar="HTML", help="report file")
    rp.add_argument("--truth", metavar="JSON", help="the generator's truth.json")
    rp.set_defaults(func=report_cli)


def _manifest(args: argparse.Namespace):
    from benchctl.campaign.manifest import from_logs, load_manifest

    if args.manifest and args.logs:
        raise BenchctlError("give LOGS or --manifest, not both")
    if args.manifest:
        m = load_manifest(args.manifest)
        if args.no_smooth:
            from dataclasses import replace

            m = replace(m, smooth=False)
        return m
    if not args.logs:
        raise BenchctlError("no flight: give LOGS or --manifest")
    analyses = tuple(a.strip() for a in args.analyses.split(",") if a.strip())
    return from_logs(args.logs, analyses, args.aircraft, not args.no_smooth)


def run_campaign_cli(args: argparse.Namespace) -> int:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    from benchctl.campaign.run import run_campaign
    from benchctl.cli.userio import output_path

    if args.workers is not None and args.workers < 1:
        raise BenchctlError(f"--workers must be >= 1, got {args.workers}")
    manifest = _manifest(args)
    output_path(f"{args.output}/summary.json", "-o")
    columns = (TextColumn("flights"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[failed]} failed, {task.fields[cached]} cached"),
               TimeRemainingColumn())
    with Progress(*columns, transient=False, disable=not sys.stderr.isatty()) as bar:
        task = bar.add_task("campaign", total=len(manifest.flights), failed=0, cached=0)

        def progress(done: int, failed: int, total: int, cached: int) -> None:
            bar.update(task, completed=done, failed=failed, cached=cached)

        res = run_campaign(manifest, args.output, scheduler=args.scheduler,
                           workers=args.workers, progress=progress)
    print(f"campaign {args.output}: {len(manifest.flights)} flights, {res.computed} "
          f"computed, {res.cached} from the cache, {res.failed} failed, {res.seconds:.1f} s"
          + (f" on {res.workers} workers" if res.workers else ""))
    print(f"tables: {args.output}/flights.parquet, {args.output}/phases.parquet")
    return 0


def report_cli(args: argparse.Namespace) -> int:
    import json

    from benchctl.campaign.report import campaign_report, phase_truth, read_campaign
    from benchctl.cli.userio import read_with, report_path
    from benchctl.plots.campaign import plot_polars, plot_wind_field
    from benchctl.report.document import write_report
    from benchctl.report.figures import png_of

    out = report_path(args.output, "-o")
    flights, phases, _ = read_campaign(args.folder)
    truth = None
    if args.truth:
        truth = read_with(args.truth, "truth file", lambda p: json.loads(open(p).read()))
        if not isinstance(truth, dict) or "flights" not in truth:
            raise BenchctlError(f"{args.truth}: not a campaign truth (no 'flights')")
    tf = None if truth is None else phase_truth(phases, truth)
    wind_png = png_of(lambda p: plot_wind_field(phases, p, tf))
    polar_png = png_of(lambda p: plot_polars(flights, p, (truth or {}).get("aircraft")))
    path = write_report(campaign_report(args.folder, wind_png, polar_png, truth), out)
    print(f"report: {path}")
    return 0
