"""The command line as a user meets it: --help, results, and one-line errors with exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hw_sim.bench import SimBench


def bc(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "benchctl", *args], capture_output=True, text=True,
        timeout=timeout,
    )


def one_line_error(r: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ((), "demo"),
        (("monitor",), "--can-interface"),
        (("sim", "bench"), "--fault"),
        (("demo",), "--plan"),
    ],
)
def test_help(args: tuple[str, ...], needle: str) -> None:
    r = bc(*args, "--help")
    assert r.returncode == 0 and needle in r.stdout


def test_port_that_does_not_exist() -> None:
    one_line_error(bc("monitor", "--port", "/dev/benchctl-nope"),
                   "cannot open DAQ port /dev/benchctl-nope")


def test_device_that_answers_in_the_wrong_protocol(sim: SimBench) -> None:
    one_line_error(bc("monitor", "--port", sim.ports.kiss), sim.ports.kiss, "no BDAQ HELLO")


def test_can_interface_that_cannot_be_opened() -> None:
    one_line_error(bc("monitor", "--can-interface", "socketcan", "--can-channel", "vcan97"),
                   "cannot open CAN interface 'socketcan' channel 'vcan97'")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("monitor",), "no device given"),
        (("monitor", "--can-interface", "virtual"), "--can-channel go together"),
        (("monitor", "--sim", "--fault", "melt:daq"), "fault kind"),
        (("monitor", "--sim", "--fault", "drop:daq:rate=x"), "rate must be a number"),
        (("monitor", "--sim", "--fault", "drop:daq:speed=1"), "unknown key 'speed'"),
        (("monitor", "--calibration", "/nonexistent/cal.json", "--sim"), "cal.json"),
        (("monitor", "--duration", "abc"), "--duration"),
        (("sim", "crash"), "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: tuple[str, ...], needle: str) -> None:
    one_line_error(bc(*args), needle)


def test_monitor_sim_json() -> None:
    r = bc("monitor", "--sim", "--json", "--duration", "3")
    assert r.returncode == 0, r.stderr
    snap = json.loads(r.stdout)
    v = snap["values"]
    assert abs(v["thrust_n"]) < 0.02  # tared, motor stopped
    assert v["voltage_v"] == pytest.approx(16.8, abs=0.05)  # open-circuit supply
    assert v["rho_kg_m3"] == pytest.approx(98000 / (287.05287 * 293.15), rel=1e-3)
    assert snap["rates_hz"]["daq.lc"] == pytest.approx(1000, rel=0.1)
    assert snap["rates_hz"]["kiss.esc"] == pytest.approx(50, rel=0.15)
    assert snap["rates_hz"]["can.esc"] == pytest.approx(50, rel=0.15)
    assert snap["devices"]["daq"]["lost"] == 0
    # the simulator's default board clock is 40 ppm fast; 3 s of data pin that to ~+-30 (the
    # simulator polls every 0.5 ms, so its send times carry up to 0.5 ms of jitter)
    assert -70 < snap["daq_clock"]["drift_ppm"] < -10
    assert 0 < snap["daq_clock"]["residual_s"] < 1e-3


def test_sim_bench_serves_another_process() -> None:
    """`benchctl sim bench` in one process, `benchctl monitor` on its ports in another:
    serial over the ptys, DroneCAN through python-can's slcan interface."""
    sim = subprocess.Popen(
        [sys.executable, "-m", "benchctl", "sim", "bench", "--json", "--duration", "20"],
        stdout=subprocess.PIPE, text=True,
    )
    try:
        assert sim.stdout is not None
        ports = json.loads(sim.stdout.readline())
        r = bc("monitor", "--port", ports["daq"], "--kiss-port", ports["kiss"],
               "--can-interface", "slcan", "--can-channel", ports["slcan"], "--tare",
               "--json", "--duration", "1.5")
        assert r.returncode == 0, r.stderr
        snap = json.loads(r.stdout)
        assert snap["rates_hz"]["daq.pwr"] == pytest.approx(1000, rel=0.1)
        assert snap["values"]["can.voltage_v"] == pytest.approx(16.8, abs=0.05)
        assert snap["values"]["kiss.voltage_v"] == pytest.approx(16.8, abs=0.02)
    finally:
        sim.terminate()
        sim.wait(timeout=10)
    assert sim.returncode == 0


def test_demo_runs_end_to_end(tmp_path) -> None:
    """The demo's path (plan check, tare, sweep, store, plot) on a 2-point plan; `make demo`
    runs the packaged 3 x 8 plan the same way."""
    from tests.test_sweep_cli import _plan

    db, png = tmp_path / "demo.db", tmp_path / "demo.png"
    r = bc("demo", "--plan", str(_plan(tmp_path)), "--db", str(db), "--plot", str(png),
           timeout=120)
    assert r.returncode == 0, r.stderr
    assert "completed, 2 steady points" in r.stdout and str(db) in r.stdout
    assert png.stat().st_size > 20_000
    from benchctl.store.write import RunStore

    with RunStore(db) as store:
        pts = store.points(1)
        assert list(pts["pwm_us"]) == [1300.0, 1450.0]
        assert (pts["thrust_n"] > 0.5).all()
