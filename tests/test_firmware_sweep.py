"""The host code, unchanged, against the real AVR firmware in the loop (issue 18, Must hold):
a static 8-point sweep whose steady points agree with hw_sim's truth within the HX711 noise,
and 10,000 malformed host lines that neither reset the board nor move its ESC output.

The board is ``firmware/build/bdaq.elf`` under simavr (:mod:`hw_sim.firmware_daq`): its
HX711s, INA226 and tach input are modelled from hw_sim's physics and its ESC pin is measured
back into it, so every number here went through the firmware's own sampling, arithmetic and
wire format.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import serial

from benchctl.protocols import bdaq
from benchctl.protocols.nmea import FrameError, LineSplitter
from hw_sim.bench import SimBench, SimConfig
from hw_sim.daq_board import _host_body
from tests.sweep_bench import (
    CAL_THRUST_N,
    CAL_TORQUE_NM,
    cell_se,
    close_bench,
    open_bench,
    small_plan,
)

pytestmark = pytest.mark.realtime

#: INA226 resolution (SBOS547, 7.6.2/7.6.3): 1.25 mV bus LSB; 2.5 uV shunt LSB on 1 mOhm
BUS_LSB_V = 1.25e-3
CURRENT_LSB_A = 2.5e-3


def _fil(firmware_elf: Path, **kw: object) -> SimBench:
    return SimBench(SimConfig(seed=11, firmware=str(firmware_elf), **kw))  # type: ignore[arg-type]


def test_a_static_8_point_sweep_runs_unchanged_on_the_firmware(firmware_elf: Path,
                                                                 tmp_path: Path) -> None:
    """Every steady point within the noise of the truth: thrust and torque within 4 standard
    errors of the cells' noise (the point's, the tare's and the known load's: at 80 Hz the
    calibration is 2 s + 3 s, as an operator of this board would take it), rpm within 0.1 %,
    voltage and current within the INA226's LSB plus 4 standard errors of the simulated
    supply noise; no sentence lost or bad."""
    sim = _fil(firmware_elf, kiss=False, dronecan=False, slcan=False)
    sim.daq.lines = []  # what the firmware sent: tells a loss on the board from one in transit
    sim.start()
    try:
        b = open_bench(sim, str(tmp_path / "runs.db"), tare_s=2.0, load_s=3.0)
        try:
            plan = small_plan(pulses_us=tuple(range(1150, 1781, 90)), dwell_s=1.0)
            assert len(plan.pulses_us) == 8
            res = b.sweep(plan)
            summary = b.store.run_info(res.run_id)["summary"]
            assert res.status == "completed" and len(res.points) == 8, summary
            daq = b.devices.find("daq")
            stats, cal = daq.stats, daq.calibration
        finally:
            close_bench(b)
        cfg = sim.config.daq
        for p in res.points:
            tr = sim.truth().loc[p["t_start"]:p["t_end"]].mean()
            n = p["n_samples"]
            assert 0.8 * 80 <= n <= 1.2 * 80  # 1 s at the board's stated 80 Hz
            se_t = cell_se(tr["thrust_n"], cfg.thrust_cell.noise, n, cal.thrust.reference,
                           CAL_THRUST_N)
            se_q = cell_se(tr["torque_nm"], cfg.torque_cell.noise, n, cal.torque.reference,
                           CAL_TORQUE_NM)
            assert p["thrust_n"] == pytest.approx(tr["thrust_n"], abs=4 * se_t)
            assert p["torque_nm"] == pytest.approx(tr["torque_nm"], abs=4 * se_q)
            assert p["rpm"] == pytest.approx(tr["rpm"], rel=1e-3)
            assert p["voltage_v"] == pytest.approx(
                tr["voltage_v"], abs=BUS_LSB_V + 4 * cfg.voltage_noise_v / n**0.5)
            assert p["current_a"] == pytest.approx(
                tr["current_a"], abs=CURRENT_LSB_A + 4 * cfg.current_noise_a / n**0.5)
        assert summary["lost"] == {"daq": 0}, (
            summary, sim.daq_port.overflow_drops, _sent_gaps(sim.daq.lines),
            sim.daq.harness.counters(), sim.daq.harness.hx_counters())
        assert stats.lost == 0 and stats.frames_bad == 0, stats.bad_reasons
        # simavr stamps a pin edge at an instruction boundary: +-1 cycle (62.5 ns)
        assert not sim.daq.armed and sim.daq.driven_pulse_us == pytest.approx(1000, abs=0.5)
    finally:
        sim.stop()
    assert sim.error is None


def _sent_gaps(lines: list[tuple[float, bytes]] | None) -> dict[str, list[tuple[float, int]]]:
    """(sim time, missing count) of every sequence gap in what the firmware itself sent, per
    sentence kind: gaps here are the board's (a full transmit ring, a failed INA226 or pitot
    read); a host-side loss with none here was lost between the board and the host."""
    last: dict[str, int] = {}
    gaps: dict[str, list[tuple[float, int]]] = {}
    for t_s, line in lines or []:
        try:
            s = bdaq.parse_line(line)
        except (FrameError, bdaq.SentenceError):
            continue
        seq = getattr(s, "seq", None)
        if seq is None:
            continue
        kind = type(s).__name__
        if kind in last and (seq - last[kind]) % 65536 > 1:
            gaps.setdefault(kind, []).append((t_s, (seq - last[kind]) % 65536 - 1))
        last[kind] = seq
    return gaps


def _random_bad_lines(n: int, rng: np.random.Generator) -> list[bytes]:
    """``n`` host lines, each one the protocol drops: random bytes (any value but LF, up to
    300 long), damaged good commands (a flipped byte, a cut, a doubled field) and empties.
    Each is checked against the Python emulator's receiver to be invalid."""
    good = [bdaq.command(c) for c in ("HB", "PING", "TARE")] + [bdaq.command("PWM", 1500)]
    out: list[bytes] = []
    while len(out) < n:
        kind = rng.integers(4)
        if kind == 0:
            body = rng.integers(0, 256, rng.integers(0, 300), dtype=np.uint8).tobytes()
            line = body.replace(b"\n", b"") + b"\n"
        elif kind == 1:
            g = bytearray(good[rng.integers(len(good))])
            i = int(rng.integers(1, len(g) - 2))
            g[i] ^= 1 << int(rng.integers(7))
            line = bytes(g)
        elif kind == 2:
            g = good[rng.integers(len(good))]
            line = g[: int(rng.integers(1, len(g) - 2))] + b"\r\n"
        else:
            line = b"\r\n" if rng.random() < 0.5 else b"$BDAQ,HB,1,2*00\r\n"
        if line.endswith(b"\n") and line.count(b"\n") == 1 and _host_body(line) is None:
            out.append(line)
    return out


def _pulse_widths_us(edges: list[tuple[float, int]], t0: float, t1: float) -> list[float]:
    """Widths of the high pulses on the ESC pin that rose in [t0, t1] (sim s)."""
    out, rise = [], None
    for t, level in edges:
        if level:
            rise = t
        elif rise is not None:
            if t0 <= rise <= t1:
                out.append((t - rise) * 1e6)
            rise = None
    return out


def test_10000_malformed_host_lines_are_counted_and_change_nothing(firmware_elf: Path) -> None:
    """Armed at 1400 us with a heartbeat every 40 bad lines: after 10,000 bad lines STAT's
    rx_bad rose by exactly 10,000, the board never reset, and every pulse on the ESC pin
    stayed 1400 us."""
    rng = np.random.default_rng(18)
    bad = _random_bad_lines(10_000, rng)
    sim = _fil(firmware_elf, kiss=False, dronecan=False, slcan=False).start()
    ser = serial.Serial(sim.ports.daq, 1_000_000, timeout=0.02)
    split = LineSplitter()
    stats: list[bdaq.Status] = []
    outs: list[bdaq.Output] = []

    def pump(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for line in split.feed(ser.read(ser.in_waiting or 1)):
                try:
                    s = bdaq.parse_line(line)
                except (FrameError, bdaq.SentenceError):
                    continue
                if isinstance(s, bdaq.Status):
                    stats.append(s)
                elif isinstance(s, bdaq.Output):
                    outs.append(s)

    try:
        for _ in range(12):
            ser.write(bdaq.command("PING"))
            pump(0.25)
            if stats:
                break
        ser.write(bdaq.command("ARM") + bdaq.command("PWM", 1400))
        pump(0.15)
        ser.write(bdaq.command("HB"))
        pump(0.1)
        assert outs and (outs[-1].pulse_us, outs[-1].armed) == (1400, 1)
        before, resets0 = stats[-1].rx_bad, sim.daq.resets
        t_start = sim.physics.t_s
        for i in range(0, len(bad), 40):
            ser.write(b"".join(bad[i:i + 40]) + bdaq.command("HB"))
            pump(0.02)
        # 445 kB take 4.5 s of a 1 Mbaud line: heartbeats go on until the board has read all
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and stats[-1].rx_bad < before + len(bad):
            ser.write(bdaq.command("HB"))
            pump(0.1)
        t_end = sim.physics.t_s - 0.1  # the simulated time reached (it may lag the wall)
        ser.write(bdaq.command("DISARM"))
        pump(0.3)
        assert sim.daq.resets == resets0, "the board reset"
        during = [o for o in outs if o.armed == 1 or o.pulse_us != 1000][-5:]
        assert all((o.pulse_us, o.armed) == (1400, 1) for o in during)
        widths = _pulse_widths_us(sim.daq.esc_edges_s(), t_start, t_end)
        assert len(widths) >= 0.9 * 50 * (t_end - t_start)  # 50 Hz, none missing
        assert np.all(np.abs(np.asarray(widths) - 1400) <= 1)
        rises = [s.rx_bad for s in stats if s.rx_bad >= before]
        assert max(rises) - before == 10_000
    finally:
        ser.close()
        sim.stop()
    assert sim.error is None


def test_sim_bench_firmware_serves_monitor_and_sweep_in_other_processes(
        firmware_elf: Path, tmp_path: Path) -> None:
    """`benchctl sim bench --firmware` in one process; `benchctl monitor` and `benchctl sweep
    --port PTY` in others, as against a board on USB: the board's stated 80 Hz, nothing
    lost or bad, and a 3-point static sweep that completes with the ESC idle at the end."""
    import json
    import subprocess
    import sys

    def bc(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "benchctl", *args], capture_output=True,
                              text=True, timeout=120, check=False)

    sim = subprocess.Popen([sys.executable, "-m", "benchctl", "sim", "bench", "--firmware",
                            str(firmware_elf), "--json", "--duration", "90"],
                           stdout=subprocess.PIPE, text=True)
    try:
        assert sim.stdout is not None
        port = json.loads(sim.stdout.readline())["daq"]
        r = bc("monitor", "--port", port, "--daq-baud", "1000000", "--tare", "--json",
               "--duration", "2")
        assert r.returncode == 0, r.stderr
        snap = json.loads(r.stdout)
        assert snap["rates_hz"]["daq.lc"] == pytest.approx(80, rel=0.1)
        assert snap["devices"]["daq"]["frames_bad"] == 0 and snap["devices"]["daq"]["lost"] == 0
        assert snap["values"]["voltage_v"] == pytest.approx(16.8, abs=0.01)
        plan = tmp_path / "plan.toml"
        plan.write_text('[plan]\nname = "fw"\n[prop]\nname = "APC 10x7E"\ndiameter_m = 0.254\n'
                        '[tunnel]\nairspeeds_m_s = [0.0]\n[throttle]\n'
                        'pulses_us = [1200, 1400, 1600]\n[settle]\nmode = "fixed"\n'
                        'fixed_s = 1.0\n[dwell]\nseconds = 1.0\n'
                        # 0.5 s, as tests.sweep_bench.small_plan: the 0.2 s default is tested
                        # where it is the subject; here it must not judge how busy the
                        # machine is (simavr runs in another process)
                        '[limits]\nwatchdog_s = 0.5\n')
        db = tmp_path / "runs.db"
        r = bc("sweep", str(plan), "--port", port, "--daq-baud", "1000000", "--tare",
               "--db", str(db))
        assert r.returncode == 0, r.stdout + r.stderr
        assert "completed, 3 steady points" in r.stdout, r.stdout
    finally:
        sim.terminate()
        sim.wait(timeout=10)
    assert sim.returncode == 0
