"""Tests for the RCbenchmark / Tyto thrust-stand CSV importer.

Real exports: the RCbenchmark Series 1585 step test from ``ellandetang/PhotoFoil`` (MIT),
carried in the package (``benchctl/data/reference/rcbenchmark-1585-photofoil``), and the Tyto
Robotics public-database step tests of the T-Motor 16x5.4 prop as kept in
``brightonsmith/Motor-Propeller-Matching``, not in the project (no licence to redistribute),
read from ``$BENCHCTL_REFDATA/tyto-16x5.4`` (see each folder's PROVENANCE.md). The Tyto tests
skip where the variable does not hold it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchctl.errors import BenchctlError
from benchctl.io.thrust_stand import (
    COLUMNS,
    G0,
    LBF_N,
    StandImport,
    normalise_unit,
    parse_header,
    read_thrust_stand_csv,
)
from models.propulsion import coefficients

RCB = "StepsTestV2_2022-01-18_153833.csv"  # in rcbenchmark-1585-photofoil/
TYTO_KDE = "KDE_4012XF-400_with_T-Motor_P16x54_-_Rick.csv"  # in tyto-16x5.4/


def _write(tmp_path: Path, header: list[str], rows: list[list[object]], *, name: str = "t.csv",
           bom: bool = False, trailing_comma: bool = False, quoted: bool = False) -> Path:
    def line(cells: list[object]) -> str:
        text = [f'"{c}"' if quoted else str(c) for c in cells]
        return ",".join(text) + ("," if trailing_comma else "")

    body = "\n".join([line(list(header))] + [line(r) for r in rows]) + "\n"
    path = tmp_path / name
    path.write_bytes(("\ufeff" if bom else "").encode() + body.encode("utf-8"))
    return path


TYTO_HEADER = ["Time (s)", "Throttle (µs)", "Rotation speed (rpm)", "Thrust (kgf)",
               "Torque (N⋅m)", "Voltage (V)", "Current (A)"]
RCB_HEADER = ["Time (s)", "ESC signal (µs)", "Torque (N·m)", "Thrust (gf)", "Voltage (V)",
              "Current (A)", "Motor Electrical Speed (RPM)", "Motor Optical Speed (RPM)"]
RCB_ROWS: list[list[object]] = [
    [1.0, 1000, -0.00006, -0.2, 24.5, 0.04, 0, 0],
    [0.9, 1200, -0.039, 229.0, 24.4, 2.07, 6023, 0],
    [6.2, 1300, -0.089, 508.0, 24.2, 5.7, 8984, 0],
]


# ---------------------------------------------------------------- header parsing


@pytest.mark.parametrize("unit, expected", [
    ("µs", "us"), ("μs", "us"), ("N·m", "nm"), ("N⋅m", "nm"), ("N.m", "nm"), ("N m", "nm"),
    ("Nm", "nm"), ("RPM", "rpm"), ("kgf·m", "kgfm"), ("ozf·in", "ozfin"),
])
def test_normalise_unit(unit: str, expected: str) -> None:
    assert normalise_unit(unit) == expected


def test_parse_header_bom_and_spacing() -> None:
    assert parse_header("\ufeffTime (s)") == ("time", "s")
    assert parse_header("  Motor  Electrical Speed (RPM) ") == ("motor electrical speed", "rpm")
    assert parse_header("App message") == ("app message", None)


# ---------------------------------------------------------------- real files


def test_rcbenchmark_real_file_spot_values(rcbenchmark_dir: Path) -> None:
    imp = read_thrust_stand_csv(rcbenchmark_dir / RCB)
    assert isinstance(imp, StandImport)
    assert imp.format == "rcbenchmark" and imp.source == Path(RCB).name
    assert list(imp.points.columns) == COLUMNS and imp.missing == ()
    # 12 data rows: line 2 is the idle row (ESC 1000 us, 0 rpm) -> dropped, 11 steps kept.
    assert imp.dropped_rows == 1 and len(imp.points) == 11
    assert any("idle" in n and "line 2" in n for n in imp.notes)
    assert any("sign flipped" in n and "torque" in n for n in imp.notes)
    first = imp.points.iloc[0]  # file line 3, ESC 1200 us
    # Thrust (gf) 229.18005487870553 / 1000 * 9.80665 = 2.2474892 N
    assert first.thrust_n == pytest.approx(229.18005487870553 / 1000 * 9.80665, rel=1e-12)
    assert first.thrust_n == pytest.approx(2.2474892, abs=1e-6)
    # Torque (N·m) -0.038997034545108285 (reaction) -> +0.038997 N·m absorbed by the prop
    assert first.torque_nm == pytest.approx(0.038997034545108285, rel=1e-12)
    # Optical speed is 0 (no probe) -> Motor Electrical Speed (already mechanical rpm)
    assert first.rpm == 6023.0 and first.pwm_us == 1200.0
    assert first.voltage_v == pytest.approx(24.474659996032713)
    assert first.current_a == pytest.approx(2.0732329726219176)
    assert first.airspeed_m_s == 0.0 and first.n_samples == 1
    last = imp.points.iloc[-1]  # line 13, ESC 1450 us: 970.94 gf, -0.18096 N·m, 12436 rpm
    assert last.thrust_n == pytest.approx(0.9709411698008381 * G0, rel=1e-12)
    assert last.torque_nm == pytest.approx(0.18096208477237546, rel=1e-12)
    assert last.rpm == 12436.0
    assert (imp.points.torque_nm > 0).all() and (imp.points.thrust_n > 0).all()


def test_rcbenchmark_coefficients(rcbenchmark_dir: Path) -> None:
    # PROVENANCE: D = 0.2032 m (8 in), rho = 1.1648 kg/m^3 -> CT0 about 0.11, CP0 about 0.06.
    p = read_thrust_stand_csv(rcbenchmark_dir / RCB).points
    c = coefficients(p.airspeed_m_s, 1.1648, p.rpm, p.thrust_n, p.torque_nm, 0.2032,
                     p.voltage_v, p.current_a)
    top = int(np.argmax(p.pwm_us.to_numpy()))
    # hand: n = 12436/60 = 207.27 rev/s; CT = 9.5217 / (1.1648 * 207.27^2 * 0.2032^4) = 0.1116
    assert c.ct[top] == pytest.approx(0.11, abs=0.01)
    assert c.cp[top] == pytest.approx(0.06, abs=0.01)
    assert np.all(np.isfinite(c.eta_motor_esc)) and np.all(c.eta_motor_esc < 1.0)


def test_tyto_real_file_spot_values(tyto_dir: Path) -> None:
    imp = read_thrust_stand_csv(tyto_dir / TYTO_KDE)
    assert imp.format == "tyto" and imp.missing == ()
    # 21 data rows: line 2 idle (1000 us, 0 rpm) dropped -> 20 steps
    assert imp.dropped_rows == 1 and len(imp.points) == 20
    first = imp.points.iloc[0]  # line 3: 2000 us, 6942 rpm, 3.211005752970994 kgf, 0.6185 N⋅m
    # 3.211005752970994 kgf * 9.80665 = 31.48921 N
    assert first.thrust_n == pytest.approx(3.211005752970994 * 9.80665, rel=1e-12)
    assert first.thrust_n == pytest.approx(31.48921, abs=1e-4)
    assert first.torque_nm == pytest.approx(0.61849326038828, rel=1e-12)  # not flipped
    assert first.rpm == pytest.approx(6942.0) and first.pwm_us == 2000.0
    assert first.voltage_v == pytest.approx(23.863668640086)
    assert first.current_a == pytest.approx(23.790259726866)
    assert not any("flipped" in n for n in imp.notes)


def _tyto_files(tyto_dir: Path, dual: bool) -> list[Path]:
    files = sorted(tyto_dir.glob("*.csv"))
    return [f for f in files if ("DUAL" in f.name) == dual]


def test_tyto_single_prop_coefficients(tyto_dir: Path) -> None:
    # PROVENANCE: D = 16 in = 0.4064 m, rho = 1.225 -> CT0 about 0.061-0.070, CP0 about
    # 0.020-0.022. At each file's highest-throttle row we find CT0 0.065-0.075 and CP0
    # 0.0204-0.0226 (e.g. KDE 4012XF-400: 31.489 N / (1.225 (6942/60)^2 0.4064^4) = 0.0704),
    # so the bounds below are that "about" range widened by ~0.005 / 0.001.
    files = _tyto_files(tyto_dir, dual=False)
    assert len(files) == 13
    ct0, cp0 = [], []
    for f in files:
        p = read_thrust_stand_csv(f).points
        c = coefficients(p.airspeed_m_s, 1.225, p.rpm, p.thrust_n, p.torque_nm, 0.4064)
        top = int(np.argmax(p.pwm_us.to_numpy()))
        ct0.append(c.ct[top])
        cp0.append(c.cp[top])
    assert min(ct0) > 0.060 and max(ct0) < 0.076, ct0
    assert min(cp0) > 0.019 and max(cp0) < 0.023, cp0
    assert max(ct0) / min(ct0) < 1.2  # consistent across the motors


def test_tyto_dual_files_are_not_single_prop(tyto_dir: Path) -> None:
    # the coaxial pair gives about 1.5x the single-prop CT on one diameter: must not be mixed
    for f in _tyto_files(tyto_dir, dual=True):
        p = read_thrust_stand_csv(f).points
        c = coefficients(p.airspeed_m_s, 1.225, p.rpm, p.thrust_n, p.torque_nm, 0.4064)
        assert c.ct[int(np.argmax(p.pwm_us.to_numpy()))] > 0.09


# ---------------------------------------------------------------- synthesized variants


def test_format_by_content_not_name(tmp_path: Path) -> None:
    rows = [[1.0, 1500, 5000, 1.0, 0.2, 24.0, 10.0]]
    path = _write(tmp_path, TYTO_HEADER, rows, name="rcbenchmark_export.csv", quoted=True)
    assert read_thrust_stand_csv(path).format == "tyto"


def test_no_torque_column(tmp_path: Path) -> None:
    header = [h for h in TYTO_HEADER if not h.startswith("Torque")]
    rows = [[1.0, 1000, 0, 0.0, 24.0, 0.0], [2.0, 1500, 5000, 1.0, 23.9, 10.0],
            [3.0, 1600, 6000, 1.5, 23.8, 14.0]]
    imp = read_thrust_stand_csv(_write(tmp_path, header, rows))
    assert imp.missing == ("torque_nm",)
    assert any("CP" in n and "eta_prop" in n for n in imp.notes)
    assert imp.points.torque_nm.isna().all() and len(imp.points) == 2
    assert imp.points.thrust_n.tolist() == pytest.approx([1.0 * G0, 1.5 * G0])
    c = coefficients(imp.points.airspeed_m_s, 1.225, imp.points.rpm, imp.points.thrust_n,
                     imp.points.torque_nm, 0.4064)
    assert np.all(np.isfinite(c.ct)) and np.all(np.isnan(c.cp)) and np.all(np.isnan(c.eta_prop))


@pytest.mark.parametrize("unit, value, expected_n", [
    ("N", 5.0, 5.0), ("kgf", 0.5, 0.5 * 9.80665), ("gf", 500.0, 0.5 * 9.80665),
    ("lbf", 2.0, 2.0 * 4.4482216152605),
])
def test_thrust_units(tmp_path: Path, unit: str, value: float, expected_n: float) -> None:
    header = [h.replace("(gf)", f"({unit})") for h in RCB_HEADER]
    rows = [[0.1, 1300, -0.05, value, 24.0, 5.0, 9000, 0]]
    imp = read_thrust_stand_csv(_write(tmp_path, header, rows, bom=True, trailing_comma=True))
    assert imp.points.thrust_n.iloc[0] == pytest.approx(expected_n, rel=1e-12)


@pytest.mark.parametrize("bom", [True, False])
@pytest.mark.parametrize("trailing_comma", [True, False])
@pytest.mark.parametrize("micro", ["\u00b5", "\u03bc"])
@pytest.mark.parametrize("torque_unit", ["N\u00b7m", "N\u22c5m", "N.m", "Nm", "N m"])
def test_header_variants(tmp_path: Path, bom: bool, trailing_comma: bool, micro: str,
                         torque_unit: str) -> None:
    header = [h.replace("µ", micro).replace("N·m", torque_unit) for h in RCB_HEADER]
    imp = read_thrust_stand_csv(
        _write(tmp_path, header, RCB_ROWS, bom=bom, trailing_comma=trailing_comma))
    assert imp.format == "rcbenchmark" and imp.missing == () and imp.dropped_rows == 1
    assert imp.points.pwm_us.tolist() == [1200.0, 1300.0]
    assert imp.points.torque_nm.tolist() == pytest.approx([0.039, 0.089])  # sign flipped
    assert imp.points.thrust_n.tolist() == pytest.approx([0.229 * G0, 0.508 * G0])


@pytest.mark.parametrize("unit, factor", [
    ("kgf·m", 9.80665), ("ozf·in", 4.4482216152605 / 16 * 0.0254), ("lbf·in", LBF_N * 0.0254),
])
def test_torque_units(tmp_path: Path, unit: str, factor: float) -> None:
    header = [h.replace("N⋅m", unit) for h in TYTO_HEADER]
    imp = read_thrust_stand_csv(_write(tmp_path, header, [[1.0, 1500, 5000, 1.0, 2.0, 24, 9]]))
    assert imp.points.torque_nm.iloc[0] == pytest.approx(2.0 * factor, rel=1e-12)


def test_negative_thrust_flipped_and_optical_rpm_used(tmp_path: Path) -> None:
    rows = [[0.1, 1200, -0.04, -229.0, 24.4, 2.0, 6000, 6100],
            [5.0, 1300, -0.09, -508.0, 24.2, 5.7, 9000, 9050]]
    imp = read_thrust_stand_csv(_write(tmp_path, RCB_HEADER, rows))
    assert imp.points.thrust_n.tolist() == pytest.approx([0.229 * G0, 0.508 * G0])
    assert imp.points.rpm.tolist() == [6100.0, 9050.0]
    assert any("thrust sign flipped" in n for n in imp.notes)
    assert any("optical" in n for n in imp.notes)


def test_blank_and_repeated_rows_dropped(tmp_path: Path) -> None:
    rows: list[list[object]] = [
        [1.0, 1000, 0, 0.0, 0.0, 24.0, 0.0],    # idle
        [2.0, 1500, 5000, 1.0, 0.2, 24.0, 10.0],
        [2.0, 1500, 5000, 1.0, 0.2, 24.0, 10.0],  # repeated record of the 1500 us step
        ["", "", "", "", "", "", ""],            # blank row
        [1.9, 1600, 6000, 1.5, 0.3, 23.9, 14.0],  # time not later but a new step: kept
    ]
    imp = read_thrust_stand_csv(_write(tmp_path, TYTO_HEADER, rows, quoted=True))
    assert imp.points.pwm_us.tolist() == [1500.0, 1600.0]
    assert imp.dropped_rows == 3
    assert any("blank" in n for n in imp.notes) and any("repeated" in n for n in imp.notes)


def test_single_point_imports(tmp_path: Path) -> None:
    imp = read_thrust_stand_csv(_write(tmp_path, TYTO_HEADER, [[1, 1500, 5000, 1, 0.2, 24, 9]]))
    assert len(imp.points) == 1 and imp.dropped_rows == 0


def test_min_rpm_option(tmp_path: Path) -> None:
    rows = [[1, 1100, 700, 0.02, 0.005, 24, 0.1], [2, 1500, 5000, 1, 0.2, 24, 9]]
    path = _write(tmp_path, TYTO_HEADER, rows)
    assert len(read_thrust_stand_csv(path).points) == 2
    assert len(read_thrust_stand_csv(path, min_rpm=1000).points) == 1


# ---------------------------------------------------------------- malformed input


def _error(path: Path, **kwargs: float) -> str:
    with pytest.raises(BenchctlError) as info:
        read_thrust_stand_csv(path, **kwargs)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg
    return msg


def test_unknown_format(tmp_path: Path) -> None:
    msg = _error(_write(tmp_path, ["J", "CT", "CP"], [[0.1, 0.1, 0.05]]))
    assert "unknown thrust-stand format" in msg and "RCbenchmark" in msg and "Tyto" in msg


def test_non_numeric_cell_names_line_and_column(tmp_path: Path) -> None:
    rows = [[1, 1500, 5000, 1.0, 0.2, 24, 9], [2, 1600, 6000, "1,5", 0.3, 24, 12]]
    msg = _error(_write(tmp_path, TYTO_HEADER, rows, quoted=True))
    assert "line 3" in msg and "'Thrust (kgf)'" in msg and "'1,5'" in msg


def test_empty_cell_in_used_column(tmp_path: Path) -> None:
    rows = [[1, 1500, 5000, 1.0, "", 24, 9]]
    msg = _error(_write(tmp_path, TYTO_HEADER, rows))
    assert "line 2" in msg and "Torque" in msg and "empty cell" in msg


def test_empty_file_and_header_only(tmp_path: Path) -> None:
    empty = tmp_path / "empty.csv"
    empty.write_bytes(b"")
    assert "empty file" in _error(empty)
    assert "no data rows" in _error(_write(tmp_path, TYTO_HEADER, [], name="h.csv"))


def test_unknown_units_name_the_column(tmp_path: Path) -> None:
    header = [h.replace("N⋅m", "ozf") for h in TYTO_HEADER]
    msg = _error(_write(tmp_path, header, [[1, 1500, 5000, 1, 2, 24, 9]]))
    assert "'Torque (ozf)'" in msg and "torque unit" in msg
    header = [h.replace("kgf", "kg") for h in TYTO_HEADER]
    msg = _error(_write(tmp_path, header, [[1, 1500, 5000, 1, 2, 24, 9]], name="k.csv"))
    assert "'Thrust (kg)'" in msg


def test_no_thrust_column(tmp_path: Path) -> None:
    header = [h for h in TYTO_HEADER if not h.startswith("Thrust")]
    assert "no thrust column" in _error(_write(tmp_path, header, [[1, 1500, 5000, 2, 24, 9]]))


def test_only_idle_rows(tmp_path: Path) -> None:
    msg = _error(_write(tmp_path, TYTO_HEADER, [[1, 1000, 0, 0, 0, 24, 0]]))
    assert "no steady points" in msg


def test_missing_file(tmp_path: Path) -> None:
    assert "cannot read" in _error(tmp_path / "nope.csv")


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.csv"
    path.write_bytes(",".join(TYTO_HEADER).encode("utf-8") + b"\n1,1500,5000,1\xb5,0.2,24,9\n")
    assert "UTF-8" in _error(path)


def test_nan_cell_refused(tmp_path: Path) -> None:
    msg = _error(_write(tmp_path, TYTO_HEADER, [[1, 1500, 5000, "nan", 0.2, 24, 9]]))
    assert "non-finite" in msg and "line 2" in msg
