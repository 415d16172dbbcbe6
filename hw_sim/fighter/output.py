"""Files of a fighter run: the canonical log CSV, the truth CSV and the aircraft TOML."""

from __future__ import annotations

from pathlib import Path

from hw_sim.fighter.config import FighterRun

FLOAT_FORMAT = "%.10g"


def aircraft_toml(run: FighterRun) -> str:
    """Aircraft TOML (ARCHITECTURE keys) with the simulator's hidden truths as comments."""
    c = run.config
    lines = ["# Aircraft data of a benchctl simulated fighter run (hw_sim.fighter).",
             f"mass_kg = {c.mass_kg!r}", f"wing_area_m2 = {c.wing_area_m2!r}",
             f"span_m = {c.span_m!r}", f"chord_m = {c.airframe.chord_m!r}",
             "aoa_offset_rad = 0.0",
             f"# truth: manoeuvre {c.manoeuvre}, Mach {c.mach}, altitude {c.altitude_m} m"]
    lines += [f"# truth: {k} = {v!r}" for k, v in run.hidden_truth().items()
              if k not in ("mach", "altitude_m", "seed")]
    return "\n".join(lines) + "\n"


def write(run: FighterRun, log_path: str | Path, thrust_path: str | Path,
          truth_path: str | Path | None = None,
          aircraft_path: str | Path | None = None) -> None:
    """Write the log (canonical CSV), the thrust CSV (``time_s, thrust_n``), and optionally
    the truth CSV and the aircraft TOML."""
    run.log.to_csv(log_path, float_format=FLOAT_FORMAT)
    run.thrust.to_frame().to_csv(thrust_path, float_format=FLOAT_FORMAT)
    if truth_path is not None:
        run.truth.to_csv(truth_path, index=False, float_format=FLOAT_FORMAT)
    if aircraft_path is not None:
        Path(aircraft_path).write_text(aircraft_toml(run), encoding="utf-8")
