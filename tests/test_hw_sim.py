"""The simulator's physics and plumbing against independent solutions."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import serial
from scipy.optimize import brentq

from benchctl.protocols.bdaq import command
from hw_sim.clock import BoardClock
from hw_sim.daq_board import DaqBoardEmulator, DaqConfig
from hw_sim.faults import FaultSet
from hw_sim.physics import BenchConfig, BenchPhysics
from hw_sim.ptyport import PtyPort
from models.drivetrain import electrical_state


def test_rotor_settles_at_the_torque_balance() -> None:
    """Integrated steady state == root of Q_motor(omega) - Q_prop(omega) (brentq)."""
    p = BenchPhysics()
    p.set_airspeed(12.0)
    p.set_duty_command(0.7)
    for _ in range(8000):
        p.step()
    c = p.config

    def balance(w: float) -> float:
        q_m = electrical_state(0.7, w, c.motor, c.esc, c.supply).motor_torque_nm
        return q_m - c.propeller.torque_nm(p.density, w / (2 * math.pi), p.airspeed)

    w_star = brentq(balance, 10.0, 3000.0, xtol=1e-9)
    assert p.omega == pytest.approx(w_star, rel=1e-4)
    n = w_star / (2 * math.pi)
    assert p.state.thrust_n == pytest.approx(
        c.propeller.thrust_n(p.density, n, p.airspeed), rel=1e-3)
    assert p.state.torque_nm == pytest.approx(
        c.propeller.torque_nm(p.density, n, p.airspeed), rel=1e-3)


def test_tunnel_is_first_order_and_esc_slews() -> None:
    cfg = BenchConfig(tunnel_time_constant_s=1.0, tunnel_max_accel_m_s2=100.0)
    p = BenchPhysics(cfg)
    p.set_airspeed(2.0)
    p.set_duty_command(1.0)
    for _ in range(100):  # 0.1 s
        p.step()
    assert p.duty == pytest.approx(0.1 * cfg.esc.slew_per_s, rel=1e-6)  # 4 /s slew
    for _ in range(900):
        p.step()
    assert p.airspeed == pytest.approx(2.0 * (1 - math.exp(-1.0)), rel=2e-3)


def test_bad_bench_settings() -> None:
    with pytest.raises(ValueError, match="dt_s"):
        BenchConfig(dt_s=0.002)
    with pytest.raises(ValueError, match="tunnel airspeed"):
        BenchPhysics().set_airspeed(-1.0)


def test_board_clock_drift_wrap_and_inverse() -> None:
    c = BoardClock(start_us=2**32 - 10, drift_ppm=100.0)
    assert c.ticks(1.0) == 2**32 - 10 + 1_000_100
    assert c.wire(1.0) == 1_000_090
    assert c.sim_time(c.ticks(12.345)) == pytest.approx(12.345, abs=1e-6)


def test_pty_fifo_overflow_is_counted(tmp_path) -> None:
    port = PtyPort(tmp_path / "dev", tx_fifo_bytes=4096)
    port.open()
    try:
        line = b"x" * 99 + b"\n"
        for _ in range(2000):  # nobody reads: the pty fills, then the FIFO, then drops
            port.write(line)
            port.flush()
        assert port.overflow_drops > 0
        assert port.bytes_written + 4096 >= (2000 - port.overflow_drops) * 100 - 100
        assert (tmp_path / "dev").is_symlink()
    finally:
        port.close()
    assert not (tmp_path / "dev").exists()


@pytest.mark.parametrize("clock_s", [None, 1.25])
def test_host_commands_are_dated_when_read(tmp_path, clock_s: float | None) -> None:
    """A command read by ``service(t_s)`` is dated by the emulator's clock read after the
    read (1.25 s), not by the ``t_s`` taken before it (1.0 s): a command the host wrote
    while the simulator thread was between the two must not look older than it is (the
    idle command of a trip seen 1-2 ms before the trip, in CI). Without a clock: ``t_s``."""
    port = PtyPort(tmp_path / "daq")
    port.open()
    emu = DaqBoardEmulator(DaqConfig(rate_hz=80), None, port, FaultSet(),
                           np.random.default_rng(0))
    emu._deaf_until = float("-inf")
    emu.on_input(command("ARM") + command("PWM", 1400), 0.5)
    emu.read_clock = None if clock_s is None else (lambda: clock_s)
    host = serial.Serial(str(tmp_path / "daq"), timeout=0)
    try:
        host.write(command("DISARM"))
        host.flush()
        deadline = time.monotonic() + 2.0
        while emu.idle_commanded_t is None and time.monotonic() < deadline:
            emu.service(1.0)
            time.sleep(0.001)
    finally:
        host.close()
        port.close()
    assert (emu.armed, emu.last_host_t) == (False, 1.0 if clock_s is None else clock_s)
    assert emu.idle_commanded_t == (1.0 if clock_s is None else clock_s)
