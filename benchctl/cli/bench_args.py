"""Command-line options that name a bench's devices, and opening that bench for a command."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager

from benchctl.bench.calibration import BenchCalibration
from benchctl.bench.hardware import BenchSpec, Devices, open_devices, tare_daq
from benchctl.bench.simulated import sim_spec, start_sim
from hw_sim.bench import SimBench


def add_device_options(p: argparse.ArgumentParser) -> None:
    """``--sim`` or the transports of a real bench."""
    g = p.add_argument_group("devices (a real bench: any subset; or --sim)")
    g.add_argument("--sim", action="store_true", help="use the built-in simulated bench")
    g.add_argument("--port", help="DAQ board serial port, e.g. /dev/ttyACM0")
    g.add_argument("--kiss-port", help="KISS ESC telemetry serial port")
    g.add_argument("--can-interface", help="python-can interface: socketcan, slcan, pcan, ...")
    g.add_argument("--can-channel", help="python-can channel: can0, /dev/ttyACM1, ...")
    g.add_argument("--can-bitrate", type=int, default=1_000_000, help="CAN bitrate (1000000)")
    g.add_argument("--motor-poles", type=int, default=14, help="motor poles, for KISS eRPM (14)")
    g.add_argument("--calibration", help="load-cell calibration JSON (benchctl calibrate)")
    g.add_argument("--tare", action="store_true",
                   help="tare the load cells at start (motor stopped); implied by --sim")


def spec_from_args(args: argparse.Namespace, calibration: BenchCalibration | None) -> BenchSpec:
    opts: tuple[tuple[str, object], ...] = ()
    if args.can_interface == "slcan":
        opts = (("sleep_after_open", 0.2),)
    return BenchSpec(
        daq_port=args.port, kiss_port=args.kiss_port, can_interface=args.can_interface,
        can_channel=args.can_channel, can_bitrate=args.can_bitrate, calibration=calibration,
        motor_poles=args.motor_poles, can_options=opts,
    )


@contextmanager
def opened_bench(
    args: argparse.Namespace, tare: bool, calibration: BenchCalibration | None = None
) -> Iterator[tuple[SimBench | None, Devices]]:
    """The simulator (with ``--sim``) and the open devices; both closed on exit.

    The calibration is ``calibration``, else the ``--calibration`` file when given; the load
    cells are tared first when ``tare``."""
    cal = calibration
    if cal is None and args.calibration:
        cal = BenchCalibration.load(args.calibration)
    sim = start_sim(args) if args.sim else None
    try:
        spec = sim_spec(sim, cal) if sim is not None else spec_from_args(args, cal)
        devices = open_devices(spec)
        try:
            if tare and devices.daq is not None:
                tare_daq(devices.daq)
            yield sim, devices
        finally:
            devices.close()
    finally:
        if sim is not None:
            sim.stop()
