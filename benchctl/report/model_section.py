"""The report sections of a propulsion model (:class:`models.propulsion.PropulsionModel`):
its fits with their coefficients and standard errors, the plot with the 95 % bands, the
motor constants, and what the fit left out or warned about."""

from __future__ import annotations

from typing import Any

from benchctl import __version__
from benchctl.report.document import Column, Figure, Report, Section, Table, Text, Values, items
from benchctl.store.read import utc_iso
from models.curvefit import CurveFit
from models.propulsion import PropulsionModel

FIT_COLUMNS = (Column("curve"), Column("form"), Column("degree"), Column("n"),
               Column("rmse", fmt=".5f"), Column("r2", fmt=".5f"),
               Column("j_min", fmt=".3f"), Column("j_max", fmt=".3f"),
               Column("rpm_ref", "rev/min", ".0f"))
COEF_COLUMNS = (Column("curve"), Column("coefficient"), Column("value", fmt=".6g"),
                Column("stderr", fmt=".3g"))


def _names(fit: CurveFit) -> list[str]:
    a = [f"a{k}" for k in range(fit.degree + 1)]
    return a + [f"b{k}" for k in range(fit.degree + 1)] if fit.form == "poly_j_rpm" else a


def _fits(model: PropulsionModel) -> list[tuple[str, CurveFit]]:
    return [(n, f) for n, f in (("CT", model.ct_fit), ("CP", model.cp_fit),
                                ("eta_total", model.eta_total_fit)) if f is not None]


def fit_tables(model: PropulsionModel) -> list[Table]:
    """The fits' statistics and their coefficients with standard errors."""
    fits = _fits(model)
    stats = Table("model_fits", "Fitted curves", FIT_COLUMNS, tuple(
        (n, f.form, f.degree, f.n, f.rmse, f.r2, f.j_range[0], f.j_range[1], f.rpm_ref)
        for n, f in fits),
        note="poly_j: c = sum a_k J^k; poly_j_rpm: c = sum (a_k + b_k (rpm - rpm_ref)/1000) "
             "J^k (estimation.propulsion.fit_propulsion). Predictions outside [j_min, j_max] "
             "are refused.")
    coef = Table("model_coefficients", "Coefficients (standard errors from the fit's "
                 "covariance)", COEF_COLUMNS, tuple(
                     (n, c, v, s) for n, f in fits
                     for c, v, s in zip(_names(f), f.coefficients, f.stderr, strict=True)))
    return [stats, coef]


def motor_block(model: PropulsionModel) -> list[Values | Text]:
    """The motor constants (Drela's first-order model) with their standard errors and
    warnings, or why there are none."""
    m = model.motor_fit
    if m is None:
        return [Text("No motor constants: the data lack voltage, current, rpm, torque or "
                     "throttle pulse, or the fit was unphysical (see the warnings).")]
    block: list[Values | Text] = [Values("motor", "Motor constants", items(
        ("Kv", m.kv_rpm_per_v, "rpm/V", ".2f"), ("Kv stderr", m.kv_stderr_rpm_per_v, "rpm/V",
                                                 ".3g"),
        ("R", m.r_ohm, "ohm", ".5f"), ("R stderr", m.r_stderr_ohm, "ohm", ".3g"),
        ("I0", m.i0_a, "A", ".4f"), ("I0 stderr", m.i0_stderr_a, "A", ".3g"),
        ("Kt", m.kt_nm_per_a, "N*m/A", ".5f"), ("Kt Kv - 1", m.kt_kv_minus_1, "", "+.4f"),
        ("voltage RMSE", m.voltage_rmse_v, "V", ".4f"), ("points", m.n, ""),
        ("ESC pulse range", f"{m.esc.pulse_min_us:g}-{m.esc.pulse_max_us:g}", "us"),
        ("ESC efficiency assumed", m.esc.efficiency, ""),
    ))]
    block += [Text(f"motor fit: {w}", "warning") for w in m.warnings]
    return block


def provenance_texts(model: PropulsionModel) -> list[Text]:
    """The rows the fit left out (per reason) and its warnings, one paragraph each."""
    prov: dict[str, Any] = model.provenance or {}
    out = [Text(f"missing from the model: {', '.join(model.missing)}", "warning")] \
        if model.missing else []
    dropped = prov.get("rows_dropped") or {}
    reasons = dropped.get("reasons") if isinstance(dropped, dict) else None
    if reasons:
        out.append(Text(f"rows left out of the fit: {dropped.get('total')} of "
                        f"{dropped.get('of')}: " + "; ".join(
                            f"{k}: {v.get('count')} ({', '.join(map(str, v.get('rows', [])))})"
                            for k, v in reasons.items())))
    out += [Text(str(w), "warning") for w in prov.get("warnings", [])]
    return out


def model_sections(model: PropulsionModel, plot_png: bytes | None,
                   sources: list[str]) -> list[Section]:
    """The "Propulsion model" and "Motor constants" sections."""
    kind = "static (J = 0): CT0 and CP0 against rpm" if model.static else \
        f"J {model.j_range[0]:.3f}..{model.j_range[1]:.3f}"
    blocks: list[Any] = [Values("model", "Model", items(
        ("prop diameter", model.prop_diameter_m, "m", ".4f"), ("range", kind, ""),
        ("sources", ", ".join(sources), "")))]
    blocks += fit_tables(model)
    if plot_png is not None:
        blocks.append(Figure("model_plot", "CT, CP and eta against J", plot_png,
                             "Points coloured by rpm; the curves at the reference rpm with "
                             "the 95 % band of the mean (CT, CP)."))
    blocks += provenance_texts(model)
    return [Section("Propulsion model", tuple(blocks)),
            Section("Motor constants", tuple(motor_block(model)))]


def model_report(model: PropulsionModel, plot_png: bytes | None, title: str) -> Report:
    """The report of a ``benchctl fit``: its inputs (name, kind, points) and
    :func:`model_sections`."""
    srcs = (model.provenance or {}).get("sources") or []
    inputs = Table("inputs", "Inputs", (Column("source"), Column("kind"),
                                         Column("points", fmt="d")),
                   tuple((s.get("name"), s.get("kind"), s.get("points")) for s in srcs))
    names = [str(s.get("name")) for s in srcs]
    headline = items(("CT RMSE", model.ct_fit.rmse, "", ".5f"),
                     ("points fitted", model.ct_fit.n),
                     ("J range", f"{model.j_range[0]:.2f}..{model.j_range[1]:.2f}"))
    if model.motor_fit is not None:
        headline += items(("Kv", model.motor_fit.kv_rpm_per_v, "rpm/V", ".1f"))
    return Report(title=title, kind="propulsion model", source=", ".join(names),
                  created_utc=utc_iso(), software_version=__version__,
                  sections=(Section("Inputs", (inputs,)),
                            *model_sections(model, plot_png, names)),
                  headline=headline)
