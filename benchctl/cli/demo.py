"""``benchctl demo``: the main job, end to end, on the simulated bench.

A sweep of 3 tunnel airspeeds x 8 throttle steps (``benchctl/examples/sweep_sim.toml``):
dry-run check, tare, the sweep with its safety limits and a progress bar, every sample in
the run store, the steady points, a plot of the run, the propulsion model fitted to it, and
the run's one-page HTML report (``out/demo_report.html``).
"""

from __future__ import annotations

import argparse
import sys
import time
from importlib.resources import files
from pathlib import Path
from typing import Any

from rich.console import Console

from benchctl.bench.simulated import add_sim_options
from benchctl.cli.fit import fit_sources
from benchctl.cli.report import write_run_report
from benchctl.cli.sweep import execute
from benchctl.cli.userio import output_path, plot_path, report_path
from benchctl.errors import BenchctlError
from benchctl.io.fit_inputs import load_sources
from benchctl.plan import check_plan, load_plan
from benchctl.store.write import RunStore
from estimation.propulsion import save_model
from models.motor import DEFAULT_MOTOR
from models.propulsion import PropulsionModel

HELP = "the main job on the simulator: a 3 x 8 sweep, stored, with a plot"
DEMO_PLAN = files("benchctl") / "examples" / "sweep_sim.toml"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help=HELP, description=HELP + ".")
    p.add_argument("--plan", default=str(DEMO_PLAN), help="sweep plan (the packaged demo)")
    p.add_argument("--db", default="out/demo.db", help="run store (out/demo.db)")
    p.add_argument("--plot", default="out/demo.png", help="plot of the run (out/demo.png)")
    p.add_argument("--report", default="out/demo_report.html",
                   help="the run's HTML report (out/demo_report.html)")
    add_sim_options(p)
    p.set_defaults(func=run, sim=True, calibration=None, tare=True)


def _model(args: argparse.Namespace, result: Any, console: Console
           ) -> tuple[PropulsionModel | None, list, str, Path | None]:
    """The propulsion model fitted to a completed run (saved next to the plot, with its own
    plot), its sources and plot; or None and why."""
    from benchctl.plots.bench import plot_model

    if result.status != "completed":
        return None, [], f"the run ended {result.status}", None
    sources = load_sources([f"{args.db}:{result.run_id}"])
    try:
        model = fit_sources(sources, None, True, sys.stdout)
    except BenchctlError as exc:  # e.g. a plan with one airspeed: no CT(J)
        console.print(f"no propulsion model: {exc}", soft_wrap=True)
        return None, sources, str(exc), None
    model_path = Path(args.plot).with_name("demo_model.json")
    save_model(model, model_path)
    eta_path = plot_model(model, sources, Path(args.plot).with_name("demo_eta.png"))
    cp = "no torque" if model.cp_fit is None else f"{model.cp_fit.rmse:.4f}"
    console.print(f"propulsion model: {model_path}  (CT {model.ct_fit.rmse:.4f}, "
                  f"CP {cp} RMSE; J {model.j_range[0]:.2f}.."
                  f"{model.j_range[1]:.2f})", soft_wrap=True)
    m = model.motor_fit
    if m is not None:
        console.print(f"motor: Kv {m.kv_rpm_per_v:.1f} +- {m.kv_stderr_rpm_per_v:.2g} rpm/V, "
                      f"R {m.r_ohm * 1e3:.2f} mOhm, I0 {m.i0_a:.3f} A (simulator: "
                      f"{DEFAULT_MOTOR.kv_rpm_per_v:g} rpm/V, {DEFAULT_MOTOR.r_ohm * 1e3:g} "
                      f"mOhm, {DEFAULT_MOTOR.i0_a:g} A)", soft_wrap=True)
    console.print(f"fit plot: {eta_path}", soft_wrap=True)
    return model, sources, "", eta_path


def run(args: argparse.Namespace) -> int:
    from benchctl.plots.bench import plot_run  # matplotlib only when the demo runs

    console = Console()
    plot_path(args.plot)
    output_path(args.db, "--db")
    report_file = report_path(args.report)
    plan = load_plan(args.plan)
    findings = check_plan(plan)
    if findings:
        raise BenchctlError(f"{plan.source}: the demo plan could break a limit: "
                            f"{findings[0].message}")
    lo, hi = plan.duration_s()
    console.print(f"demo: plan '{plan.name}', {plan.n_points} points, {lo:.0f}-{hi:.0f} s, "
                  "on the simulated bench (DAQ board, KISS ESC, DroneCAN ESC)", soft_wrap=True)
    result = execute(plan, args, console)
    with RunStore(args.db) as store:
        path = plot_run(store, result.run_id, args.plot)
    console.print(f"run {result.run_id}: {result.status}, {len(result.points)} steady points",
                  soft_wrap=True)
    console.print(f"stored in {args.db}  (benchctl runs show {result.run_id} --db {args.db})",
                  soft_wrap=True)
    console.print(f"plot: {path}", soft_wrap=True)
    model, sources, why, eta_path = _model(args, result, console)
    t = time.perf_counter()
    report = write_run_report(args.db, result.run_id, report_file, model=model, sources=sources,
                              model_note=why, run_png=path.read_bytes(),
                              model_png=None if eta_path is None else eta_path.read_bytes())
    console.print(f"report: {report}  ({time.perf_counter() - t:.1f} s to write; open it in "
                  "a browser, print it to A4)", soft_wrap=True)
    if result.trip is not None:
        console.print(f"[red]stopped: {result.trip.reason}: {result.trip.detail}[/]")
    return 0 if result.status == "completed" else 1
