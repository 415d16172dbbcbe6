"""The report of a sweep run: what was planned, how the bench was calibrated, every steady
point with the scatter of its samples, how the run ended, its plots, and the propulsion model
and motor constants fitted to it (:func:`run_report`)."""

from __future__ import annotations

import json
from typing import Any

import pandas as pd

from benchctl import __version__
from benchctl.report.document import (
    Column,
    Figure,
    Item,
    Report,
    Section,
    Table,
    Text,
    Values,
    items,
)
from benchctl.report.model_section import model_sections
from benchctl.store.read import utc_iso
from benchctl.store.write import RunStore
from models.propulsion import PropulsionModel

#: the steady-point table: store column, unit, format
POINT_COLUMNS = (
    ("step", "", "d"), ("airspeed_setpoint_m_s", "m/s", ".1f"), ("airspeed_m_s", "m/s", ".2f"),
    ("pwm_us", "us", ".0f"), ("thrust_n", "N", ".4f"), ("thrust_n_std", "N", ".4f"),
    ("thrust_n_se", "N", ".2g"), ("torque_nm", "N*m", ".5f"), ("torque_nm_std", "N*m", ".5f"),
    ("torque_nm_se", "N*m", ".2g"), ("rpm", "rev/min", ".1f"), ("rpm_std", "rev/min", ".1f"),
    ("voltage_v", "V", ".3f"), ("current_a", "A", ".3f"), ("power_w", "W", ".2f"),
    ("rho_kg_m3", "kg/m^3", ".4f"), ("settle_s", "s", ".2f"), ("dwell_s", "s", ".2f"),
    ("n_samples", "", "d"),
)
LIMIT_COLUMNS = (Column("quantity"), Column("min", fmt="g"), Column("max", fmt="g"),
                 Column("hold_s", "s", "g"), Column("on_silence"))


def _section(meta: dict[str, Any], key: str) -> dict[str, Any]:
    """``meta[key]`` as a dict: a name alone (``RunStore.start_run`` takes ``plan``,
    ``prop``, ... as names or dicts) is ``{"name": name}``; missing or anything else, {}."""
    v = meta.get(key)
    if isinstance(v, dict):
        return v
    return {"name": v} if isinstance(v, str) else {}


def _run_values(info: dict[str, Any], meta: dict[str, Any]) -> Values:
    return Values("run", "Run", items(
        ("run id", info.get("id")), ("plan", info.get("plan")), ("status", info.get("status")),
        ("started (UTC)", info.get("started_utc")), ("ended (UTC)", info.get("ended_utc")),
        ("prop", info.get("prop")), ("prop diameter", info.get("prop_diameter_m"), "m", ".4f"),
        ("motor", _section(meta, "motor").get("name")),
        ("ESC", _section(meta, "esc").get("name")),
        ("air density from", meta.get("air_density_source")),
        ("simulated bench", bool(meta.get("simulated"))), ("host", info.get("host")),
        ("software version", info.get("software_version")),
        ("samples recorded", info.get("n_samples")), ("events", info.get("n_events")),
    ))


def _outcome(info: dict[str, Any]) -> list[Any]:
    """How the run ended: the trip (reason, detail, values) or the completion, the idle,
    the post-sweep zero check and each stream's losses."""
    s = info.get("summary") or {}
    t0 = info.get("t0") or 0.0
    trip = s.get("trip")
    out: list[Any] = []
    if trip:
        out.append(Text(f"TRIPPED: {trip.get('reason')}: {trip.get('detail')} "
                        f"({trip.get('t', t0) - t0:.3f} s after the start)", "warning"))
        vals = trip.get("values") or {}
        if vals:
            out.append(Values("trip_values", "Last values at the trip",
                              tuple(Item(k, v, "") for k, v in vals.items())))
    elif info.get("status") == "completed":
        out.append(Text(f"Completed: {s.get('points', 0)} steady points, no trip.", "ok"))
    else:
        out.append(Text(f"Run status: {info.get('status')} (no summary of its end)", "warning"))
    zc = s.get("zero_check") or {}
    idle = s.get("idle_commanded_t")
    out.append(Values("end", "End of the run", items(
        ("idle commanded", None if idle is None else idle - t0, "s after start", ".3f"),
        ("zero check thrust", zc.get("thrust_n"), "N", ".4f"),
        ("zero check torque", zc.get("torque_nm"), "N*m", ".4f"),
        ("zero check passed", zc.get("ok")),
        ("longest GC pause", (s.get("gc") or {}).get("longest_pause_s"), "s", ".4f"),
    )))
    if zc and not zc.get("ok", True):
        out.append(Text("The post-sweep zero check failed: the load cells drifted during "
                        "the run; a fit of it carries that warning.", "warning"))
    lost, bad = s.get("lost") or {}, s.get("bad") or {}
    devices = sorted(set(lost) | set(bad))
    out.append(Table("devices", "Devices: frames lost and refused", (
        Column("device"), Column("lost", fmt="d"), Column("bad", fmt="d")),
        tuple((n, lost.get(n), bad.get(n)) for n in devices),
        note="lost: sequence gaps counted by the host; bad: frames refused (checksum, "
             "framing, range)."))
    silence = s.get("longest_silence_s") or {}
    out.append(Table("streams", "Streams: the longest time without a sample", (
        Column("stream"), Column("longest_silence_s", "s", ".3f")),
        tuple((n, v) for n, v in sorted(silence.items()))))
    return out


def _plan_blocks(meta: dict[str, Any]) -> list[Any]:
    plan = _section(meta, "plan")
    tunnel, thr = plan.get("tunnel") or {}, plan.get("throttle") or {}
    settle, dwell = plan.get("settle") or {}, plan.get("dwell") or {}
    limits = {k: v for k, v in (plan.get("limits") or {}).items() if isinstance(v, dict)}
    out: list[Any] = [Values("plan", "Plan", items(
        ("name", plan.get("name")),
        ("tunnel airspeeds", ", ".join(f"{v:g}" for v in tunnel.get("airspeeds_m_s", [])),
         "m/s"),
        ("throttle pulses", ", ".join(f"{v:g}" for v in thr.get("pulses_us", [])), "us"),
        ("throttle order", thr.get("order")), ("slew", thr.get("slew_us_per_s"), "us/s"),
        ("settle", f"{settle.get('mode')} (max {settle.get('max_s')} s)"),
        ("dwell", dwell.get("seconds"), "s"),
        ("stream watchdog", (plan.get("limits") or {}).get("watchdog_s"), "s"),
    ))]
    out.append(Table("limits", "Safety limits", LIMIT_COLUMNS, tuple(
        (k, v.get("min"), v.get("max"), v.get("hold_s"), v.get("on_silence"))
        for k, v in limits.items())))
    out.append(Text("\n".join(f"{k} = {json.dumps(v, default=str)}" for k, v in plan.items()),
                    "pre"))
    return out


def _calibration(meta: dict[str, Any]) -> list[Any]:
    cal = _section(meta, "calibration")
    if not cal.get("thrust") and not cal.get("torque"):
        return [Text("No calibration recorded with this run.", "warning")]
    rows = []
    for ch in ("thrust", "torque"):
        c = cal.get(ch) or {}
        ref = c.get("reference") or {}
        rows.append((ch, c.get("scale"), c.get("offset_counts"), c.get("unit"), c.get("method"),
                     c.get("date"), c.get("tare_date"), ref.get("tare_n_samples"),
                     ref.get("tare_std_counts")))
    cols = (Column("channel"), Column("scale", "unit/count", ".6g"),
            Column("offset_counts", "counts", ".1f"), Column("unit"), Column("method"),
            Column("date"), Column("tare_date"), Column("tare_n", fmt="d"),
            Column("tare_std_counts", "counts", ".1f"))
    return [Table("calibration", "Load-cell calibration", cols, tuple(rows),
                  note=str(cal.get("provenance") or ""))]


def points_table(points: pd.DataFrame) -> Table:
    """Every steady point: its dwell means, the sample scatter (std) and the standard error
    of the mean (se) of thrust, torque and rpm."""
    cols = [(c, u, f) for c, u, f in POINT_COLUMNS if c in points]
    rows = tuple(tuple(r) for r in points[[c for c, _, _ in cols]].itertuples(index=False))
    return Table("points", "Steady points", tuple(Column(c, u, f) for c, u, f in cols), rows,
                 note="std: standard deviation of the samples averaged (their scatter); se: "
                      "standard error of the dwell mean (autocorrelation-aware).")


def _events(events: pd.DataFrame, t0: float) -> Table:
    rows = tuple((r.t - t0, r.kind, None if pd.isna(r.step) else int(r.step),
                  "" if r.detail is None else json.dumps(r.detail))
                 for r in events.itertuples(index=False))
    return Table("events", "Events", (Column("t_s", "s", ".3f"), Column("kind"),
                                      Column("step", fmt="d"), Column("detail")), rows,
                 note="t_s: seconds from the run's start.")


def run_report(store: RunStore, run_id: int, *, source: str, run_png: bytes,
               points_png: bytes, model: PropulsionModel | None = None,
               model_png: bytes | None = None, model_sources: list[str] | None = None,
               model_note: str = "") -> Report:
    """The report of run ``run_id`` of ``store``; the plots are given as PNG bytes
    (:mod:`benchctl.report.figures`), the model (fitted to the run, or given) with its plot,
    or ``model_note`` saying why there is none."""
    info, meta = store.run_info(run_id), store.metadata(run_id)
    points = store.points(run_id)
    if "power_w" not in points and len(points):
        points = points.assign(power_w=points["voltage_v"] * points["current_a"])
    sections = [
        Section("Run", (_run_values(info, meta),)),
        Section("How the run ended", tuple(_outcome(info))),
        Section("Plan (snapshot stored with the run)", tuple(_plan_blocks(meta))),
        Section("Calibration", tuple(_calibration(meta))),
        Section("Steady points", (points_table(points), Figure(
            "points_plot", "Steady points against the throttle pulse", points_png,
            "Dwell means per tunnel set point; bars +- 2 sample standard deviations."))),
        Section("The run against time", (Figure(
            "run_plot", "Thrust, torque, rpm, power, pulse and airspeed", run_png,
            "Raw samples (lines) and each steady point's dwell mean (dots)."),)),
    ]
    if model is not None:
        sections += model_sections(model, model_png, model_sources or [source])
    else:
        sections.append(Section("Propulsion model", (Text(
            f"No propulsion model: {model_note or 'none fitted'}", "warning"),)))
    sections.append(Section("Events", (_events(store.events(run_id), info.get("t0") or 0.0),)))
    headline = items(("status", info.get("status")), ("steady points", len(points)),
                     ("max thrust", points["thrust_n"].max() if len(points) else None, "N",
                      ".2f"))
    if model is not None:
        headline += items(("CT RMSE", model.ct_fit.rmse, "", ".5f"))
        if model.motor_fit is not None:
            headline += items(("Kv", model.motor_fit.kv_rpm_per_v, "rpm/V", ".1f"))
    return Report(title=f"Sweep run {run_id}: {info.get('plan')}", kind="sweep run",
                  source=source, created_utc=utc_iso(),
                  software_version=__version__,
                  sections=tuple(sections), headline=headline)
