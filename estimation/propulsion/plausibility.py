"""Plausibility of bench coefficients for the propulsion fit (issue 16, item 3).

Two kinds of finding:

- *cannot be right*: the fit is refused with a ValueError naming the row (file and line) and
  the field: a CT or CP above a ceiling no propeller reaches (a unit error: thrust in mN or
  gf, torque in N mm), a propeller, motor or total efficiency above 1 (more power out than
  in), an infinite coefficient.
- *unusual*: the fit goes on and a warning names the rows; the CLI prints it and writes it
  into the model file (``provenance.warnings``).

Rows that are not fitted are kept in a :class:`RowLedger` with one reason each (first reason
wins); its :meth:`~RowLedger.to_dict` is the model file's ``provenance.rows_dropped``.

The bounds, and where they come from (UIUC: Brandt, Deters, Ananda, Dantsker & Selig, "UIUC
Propeller Database, Vols 1-4", University of Illinois at Urbana-Champaign; the figures are
of the volume-1 subset carried in ``benchctl/data/reference/uiuc-vol1``, 8 props 5-14 in,
901 points, J 0-0.96: CT at most 0.161 (apcsf_10x7 static), CP at most 0.097, eta at most
0.748):

``CT_CEILING``, ``CP_CEILING`` (1.0)
    Six and ten times the highest UIUC CT and CP; a unit error lands far above them (thrust
    in mN gives CT about 100, in gf about 10).
``CT_HIGH`` (0.25), ``CP_HIGH`` (0.15)
    About 1.5 times the highest UIUC CT and CP: above them a prop is unlike any measured.
``CT_LOW`` (0.03)
    Every fitted CT below it: UIUC static CT0 are 0.087-0.161, so thrust in kgf or lbf read
    as N, or a diameter in inches, is likelier than such a prop.
``ETA_HIGH`` (0.85)
    Above the UIUC maximum 0.748 by 0.1; a propeller efficiency of 0.85 is the best of full
    size propellers, not of small ones. ``ETA_CEILING`` (1.0): energy conservation.
``J_HIGH`` (1.5), ``J_NEGATIVE`` (-0.05)
    UIUC J reach 0.96 (zero thrust near J = P/D for these props; P/D of small props is at
    most about 1.2); a J below -0.05 is a negative airspeed beyond a pitot's zero noise.
``OUTLIER_Z`` (3.5), ``OUTLIER_MIN_RESIDUAL`` (0.002)
    Modified z-score of a fit residual, 0.6745 (r - median) / MAD > 3.5 (B. Iglewicz and
    D. C. Hoaglin, "How to Detect and Handle Outliers", ASQC 1993); a residual must also
    exceed 0.002 (2 % of a typical CT, above the UIUC files' 4-digit rounding) so that the
    noise-free residuals of exact data are not called outliers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from models.curvefit import CurveFit
from models.propulsion import CoefficientTable, PropulsionModel

CT_CEILING = 1.0
CP_CEILING = 1.0
ETA_CEILING = 1.0
CT_HIGH = 0.25
CT_LOW = 0.03
CP_HIGH = 0.15
ETA_HIGH = 0.85
J_HIGH = 1.5
J_NEGATIVE = -0.05
OUTLIER_Z = 3.5
OUTLIER_MIN_RESIDUAL = 0.002
MAX_NAMED = 10
"""Rows named per reason or warning (the count is always exact)."""


def named(labels: Sequence[str], limit: int = MAX_NAMED) -> str:
    """At most ``limit`` labels, a run of one prefix written once: ``["a.csv line 3",
    "a.csv line 5", "b.csv line 2"]`` -> ``"a.csv line 3, 5, b.csv line 2"``; then
    ``", ... (N in all)"`` when there are more."""
    parts, prefix = [], None
    for label in labels[:limit]:
        head, _, tail = str(label).rpartition(" ")
        parts.append(tail if head and head == prefix else str(label))
        prefix = head
    more = f", ... ({len(labels)} in all)" if len(labels) > limit else ""
    return ", ".join(parts) + more


@dataclass
class RowLedger:
    """Each row's label (file and line) and why it is not fitted (``""``: fitted).

    ``before`` holds rows a reader dropped before they became coefficients (a thrust stand's
    idle or repeated rows): reason -> labels; they count among the dropped rows.
    """

    labels: NDArray[np.object_]
    reasons: NDArray[np.object_]
    before: dict[str, list[str]] = field(default_factory=dict)

    @classmethod
    def of(cls, labels: Sequence[str], before: dict[str, list[str]] | None = None
           ) -> RowLedger:
        """A ledger of rows all kept (and ``before``, rows dropped by the reader)."""
        lab = np.asarray(list(labels), dtype=object)
        return cls(lab, np.full(lab.size, "", dtype=object), dict(before or {}))

    @classmethod
    def concat(cls, ledgers: Sequence[RowLedger]) -> RowLedger:
        """The rows of several ledgers, in order."""
        if not ledgers:
            return cls.of([])
        before: dict[str, list[str]] = {}
        for x in ledgers:
            for r, rows in x.before.items():
                before.setdefault(r, []).extend(rows)
        return cls(np.concatenate([x.labels for x in ledgers]),
                   np.concatenate([x.reasons for x in ledgers]), before)

    def drop(self, reason: str, mask: NDArray[np.bool_]) -> None:
        """Mark the rows of ``mask`` not yet dropped as dropped for ``reason``."""
        self.reasons[np.asarray(mask, dtype=bool) & (self.reasons == "")] = reason

    @property
    def keep(self) -> NDArray[np.bool_]:
        """True for the rows still fitted."""
        return np.asarray(self.reasons == "", dtype=bool)

    def _by_reason(self) -> dict[str, list[str]]:
        out = {r: list(rows) for r, rows in self.before.items()}
        for r in dict.fromkeys(x for x in self.reasons if x):
            out.setdefault(str(r), []).extend(str(x) for x in self.labels[self.reasons == r])
        return out

    @property
    def total(self) -> int:
        """Rows dropped, the reader's included."""
        return int((~self.keep).sum()) + sum(len(v) for v in self.before.values())

    def to_dict(self) -> dict[str, object]:
        """``{"total", "of", "reasons": {reason: {"count", "rows"}}}`` (rows: the first
        ``MAX_NAMED`` labels; ``of`` counts the reader's dropped rows too)."""
        reasons = {r: {"count": len(rows), "rows": rows[:MAX_NAMED]}
                   for r, rows in self._by_reason().items()}
        return {"total": self.total,
                "of": int(self.labels.size) + sum(len(v) for v in self.before.values()),
                "reasons": reasons}

    def summary(self) -> str | None:
        """One line: ``rows dropped: 11 of 23: reason: 4 (rows); ...``; None if none is."""
        if not self.total:
            return None
        d = self.to_dict()
        parts = [f"{r}: {len(rows)} ({named(rows, 5)})" for r, rows in self._by_reason().items()]
        return f"rows dropped: {d['total']} of {d['of']}: " + "; ".join(parts)


def screen(table: CoefficientTable, ledger: RowLedger, ct_min: float) -> list[str]:
    """Drop the rows the fit cannot use, refuse what cannot be right, warn of the unusual.

    Parameters
    ----------
    table : CoefficientTable
        The merged coefficients, one row per ledger row.
    ledger : RowLedger
        Updated in place: rows without finite J and CT, and rows with CT <= ``ct_min``
        (at or beyond zero thrust; the fit's own rule) are dropped with their reason.
    ct_min : float
        The fit's lower CT bound.

    Returns
    -------
    list of str
        Warnings (module docstring), each naming its rows. ValueError (naming the first row
        and the field) for a value that cannot be right.
    """
    lab = ledger.labels
    for name, c in (("J", table.j), ("CT", table.ct), ("CP", table.cp)):
        bad = ledger.keep & np.isinf(c)
        if bad.any():
            raise ValueError(f"{lab[bad][0]}: {name} is infinite (an overflowing value in "
                             f"the data; {int(bad.sum())} row(s))")
    ledger.drop("J or CT undefined", ~(np.isfinite(table.j) & np.isfinite(table.ct)))
    _ceiling(ledger, table.ct, "CT", CT_CEILING, "is the thrust in N (not mN or gf)?")
    _ceiling(ledger, np.abs(table.cp), "CP", CP_CEILING,
             "is the torque in N m (not N mm or N cm)?")
    ledger.drop(f"CT <= {ct_min:g} (at or beyond zero thrust)",
                np.where(np.isfinite(table.ct), table.ct, -np.inf) <= ct_min)
    for name, eta in (("eta_prop", table.eta_prop), ("eta_motor_esc", table.eta_motor_esc),
                      ("eta_total", table.eta_total)):
        _ceiling(ledger, eta, name, ETA_CEILING, "more power out than in: check the "
                 "thrust, torque, voltage and current units and calibrations")
    return _unusual(table, ledger)


def _ceiling(ledger: RowLedger, values: NDArray[np.float64], name: str, ceiling: float,
             hint: str) -> None:
    """ValueError naming the first kept row whose ``values`` exceed ``ceiling``."""
    over = ledger.keep & np.isfinite(values) & (values > ceiling)
    if over.any():
        k = int(np.flatnonzero(over)[0])
        raise ValueError(f"{ledger.labels[k]}: {name} = {values[k]:.4g} is above "
                         f"{ceiling:g}, which no propeller reaches: {hint} "
                         f"({int(over.sum())} row(s) above)")


def _unusual(table: CoefficientTable, ledger: RowLedger) -> list[str]:
    """Warnings for the kept rows' magnitudes (bounds in the module docstring)."""
    keep, lab = ledger.keep, ledger.labels
    out: list[str] = []
    if not keep.any():
        return out

    def rows(mask: NDArray[np.bool_]) -> str:
        return named([str(x) for x in lab[keep & mask]])

    def finite(c: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.where(np.isfinite(c), c, np.nan)

    checks = (
        (finite(table.ct) > CT_HIGH, f"CT above {CT_HIGH:g} (UIUC props reach 0.16)"),
        (finite(table.cp) > CP_HIGH, f"CP above {CP_HIGH:g} (UIUC props reach 0.10)"),
        (finite(table.eta_prop) > ETA_HIGH,
         f"eta_prop above {ETA_HIGH:g} (UIUC props reach 0.75)"),
        (finite(table.j) > J_HIGH, f"J above {J_HIGH:g} (UIUC sweeps end below 1)"),
        (finite(table.j) < J_NEGATIVE, f"J below {J_NEGATIVE:g} (a negative airspeed)"),
    )
    for mask, what in checks:
        if (keep & mask).any():
            out.append(f"{what}: {int((keep & mask).sum())} row(s): {rows(mask)}")
    if np.nanmax(finite(table.ct)[keep]) < CT_LOW:
        out.append(f"every fitted CT is below {CT_LOW:g} (UIUC static CT0 0.09-0.16): thrust "
                   "in kgf or lbf read as N, or the diameter too large (inches as m)?")
    return out


def outliers(model: PropulsionModel, table: CoefficientTable, ledger: RowLedger) -> list[str]:
    """Warnings naming the fitted rows whose CT or CP residual is an outlier.

    The residual of each fitted row from the model's curve at its own J (and rpm); an
    outlier has a modified z-score above ``OUTLIER_Z`` and a residual above
    ``OUTLIER_MIN_RESIDUAL`` (module docstring). The rows stay fitted.
    """
    out: list[str] = []
    for name, fit, c in (("CT", model.ct_fit, table.ct), ("CP", model.cp_fit, table.cp)):
        if fit is None:
            continue
        use = ledger.keep & np.isfinite(c)
        if np.count_nonzero(use) < 8:
            continue
        z, resid = _robust_z(fit, table, c, use)
        bad = (np.abs(z) > OUTLIER_Z) & (np.abs(resid) > OUTLIER_MIN_RESIDUAL)
        if bad.any():
            idx = np.flatnonzero(use)[bad]
            shown = [f"{ledger.labels[i]} (z {z[k]:.1f})" for i, k in
                     zip(idx, np.flatnonzero(bad), strict=True)]
            out.append(f"{name} outliers (robust z of the fit residual > {OUTLIER_Z:g}): "
                       f"{idx.size} row(s): {named(shown)}")
    return out


def _robust_z(fit: CurveFit, table: CoefficientTable, c: NDArray[np.float64],
              use: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Modified z-scores and residuals of the rows ``use`` against ``fit``."""
    rpm = table.rpm[use] if fit.rpm_ref is not None else None
    pred = np.asarray(fit.predict(table.j[use], rpm, extrapolate=True), dtype=np.float64)
    resid = c[use] - pred
    dev = np.abs(resid - np.median(resid))
    mad = float(np.median(dev))
    if mad <= 0.0:
        mad = 0.6745 * 1.253314 * float(np.mean(dev)) or 1.0  # Iglewicz-Hoaglin's MeanAD form
    return 0.6745 * (resid - np.median(resid)) / mad, resid
