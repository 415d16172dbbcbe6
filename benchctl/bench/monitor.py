"""Live terminal view of a bench: readings, stream rates and error counters.

On a terminal it is a table refreshed 4 times a second (``rich``); when stdout is not a
terminal (a pipe, CI, a log file) it prints one plain line per second instead.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table

from benchctl.bench.acquisition import Acquisition
from benchctl.bench.devices.daq import DaqBoard
from benchctl.bench.hardware import Devices
from benchctl.bench.live import LiveReadings
from benchctl.bench.timesync import ClockFit
from benchctl.samples import Sample

ROWS: tuple[tuple[str, str, str, str], ...] = (
    ("thrust", "thrust_n", "N", "{:8.3f}"),
    ("torque", "torque_nm", "N*m", "{:8.4f}"),
    ("rpm (optical)", "rpm", "rev/min", "{:8.0f}"),
    ("bus voltage", "voltage_v", "V", "{:8.3f}"),
    ("bus current", "current_a", "A", "{:8.3f}"),
    ("electrical power", "power_elec_w", "W", "{:8.1f}"),
    ("mechanical power", "power_mech_w", "W", "{:8.1f}"),
    ("airspeed", "airspeed_m_s", "m/s", "{:8.2f}"),
    ("air density", "rho_kg_m3", "kg/m^3", "{:8.4f}"),
    ("air temperature", "air_temperature_k", "K", "{:8.2f}"),
)
ESC_ROWS: tuple[tuple[str, str, str, str], ...] = (
    ("voltage", "voltage_v", "V", "{:8.2f}"),
    ("current", "current_a", "A", "{:8.2f}"),
    ("rpm", "rpm", "rev/min", "{:8.0f}"),
    ("temperature", "temperature_k", "K", "{:8.1f}"),
)

Tick = Callable[[float, LiveReadings], None]


def _fmt(fmt: str, v: float | None) -> str:
    return "       -" if v is None else fmt.format(v)


def _value(live: LiveReadings, key: str) -> float | None:
    return live.mechanical_power_w() if key == "power_mech_w" else live.value(key)


def render(live: LiveReadings, devices: Devices, title: str) -> Group:
    """The readings table and the streams table."""
    t = Table(title=title, title_justify="left", expand=False)
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("unit")
    for label, key, unit, fmt in ROWS:
        t.add_row(label, _fmt(fmt, _value(live, key)), unit)
    for dev in devices.readers:
        if "esc" not in dev.sample_kinds:
            continue
        for label, key, unit, fmt in ESC_ROWS:
            t.add_row(f"ESC ({dev.name}) {label}", _fmt(fmt, live.value(f"{dev.name}.{key}")), unit)
    st = live.state
    if st:
        t.add_row("ESC output", f"{st.get('pulse_us', '-')} us",
                  "armed" if st.get("armed") else "disarmed")
        t.add_row("board failsafe", "yes" if st.get("failsafe") else "no", "")
    s = Table(title="streams", title_justify="left")
    for col in ("device", "link", "rates (Hz)", "ok", "bad", "lost", "reconnects"):
        s.add_column(col, justify="left" if col in ("device", "link", "rates (Hz)") else "right")
    for dev in devices.readers:
        rates = " ".join(
            f"{k.split('.', 1)[1]} {live.rate(k):.0f}"
            for k in live.streams() if k.startswith(dev.name + ".")
        )
        d = dev.stats
        s.add_row(dev.name, "up" if dev.connected else "DOWN", rates, str(d.frames_ok),
                  str(d.frames_bad), str(d.lost), str(d.reconnects))
    parts: list[Table | str] = [t, s]
    if devices.find("daq") is not None:
        parts.append(clock_line(devices))
    return Group(*parts)


def daq_clock_fit(devices: Devices) -> ClockFit | None:
    """The DAQ board's clock map, if the bench has the board and it is fitted yet."""
    daq = devices.find("daq")
    return daq.sync.fit if isinstance(daq, DaqBoard) else None


def clock_line(devices: Devices) -> str:
    """The DAQ clock map: drift and the residual alignment error of the envelope fit."""
    fit = daq_clock_fit(devices)
    if fit is None:
        return "DAQ clock: not fitted yet"
    return (f"DAQ clock: drift {fit.drift_ppm:+.1f} ppm, residual alignment "
            f"{fit.residual_s * 1e3:.3f} ms over {fit.span_s:.0f} s ({fit.n_points} bins)")


def plain_line(live: LiveReadings, elapsed: float) -> str:
    """One line of the main readings, for logs and pipes."""
    parts = [f"t={elapsed:5.1f}s"]
    for _label, key, _unit, fmt in ROWS[:8]:
        v = _value(live, key)
        if v is not None:
            parts.append(f"{key}={fmt.format(v).strip()}")
    return " ".join(parts)


def run_monitor(
    devices: Devices,
    acq: Acquisition,
    duration_s: float | None,
    console: Console,
    title: str = "benchctl monitor",
    on_tick: Tick | None = None,
    tick_period_s: float = 0.05,
    record: list[Sample] | None = None,
) -> LiveReadings:
    """Show the live view until ``duration_s`` (or Ctrl-C); ``on_tick`` runs every tick.

    ``on_tick(elapsed_s, live)`` is where a caller drives the bench (throttle, heartbeat);
    it runs in this thread, so a hung caller stops the heartbeat and the board's own
    failsafe idles the ESC. Every sample is also appended to ``record`` when given."""
    live = LiveReadings()
    t0 = time.monotonic()
    next_plain = 1.0
    interactive = console.is_terminal

    def loop(update: Callable[[], None] | None) -> None:
        nonlocal next_plain
        while duration_s is None or time.monotonic() - t0 < duration_s:
            batch = acq.drain(timeout=tick_period_s)
            live.update(batch)
            if record is not None:
                record.extend(batch)
            elapsed = time.monotonic() - t0
            if on_tick is not None:
                on_tick(elapsed, live)
            if acq.errors:
                name, exc = next(iter(acq.errors.items()))
                raise RuntimeError(f"reader {name} failed: {exc}") from exc
            if update is not None:
                update()
            elif elapsed >= next_plain:
                next_plain += 1.0
                console.print(plain_line(live, elapsed), highlight=False, soft_wrap=True)

    if interactive:
        with Live(render(live, devices, title), console=console, refresh_per_second=4) as view:
            loop(lambda: view.update(render(live, devices, title)))
    else:
        loop(None)
    return live
