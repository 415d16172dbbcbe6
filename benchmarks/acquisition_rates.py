"""Acquisition throughput, losses and host CPU on the simulated bench (real ptys, real drivers).

Requirement under test: with the DAQ at 1000 Hz LC and 1000 Hz PWR, ESC status at 50 Hz and
KISS at 50 Hz, a ``--seconds`` (60 s) acquisition loses no sentence that the simulator did
not drop on purpose, and the host side uses under 30 % of one core.

How it is measured
------------------
* Default mode: the simulator runs in a SEPARATE process (``python -m benchctl sim bench
  --json``; its first stdout line gives the pty paths), so that this process's CPU is the
  host's only. The host opens ``DaqBoard`` (DAQ pty), ``KissTelemetry`` (KISS pty,
  ``expected_rate_hz=50``) and ``DroneCanEsc`` through python-can's ``slcan`` interface on
  the simulated SLCAN adapter's pty, runs a :class:`benchctl.bench.acquisition.Acquisition` over
  the three, and the main thread drains the samples, sends ``HB`` every ``--hb-ms`` and a
  PWM step every ``--pwm-step-s`` (so the motor turns and RPM sentences flow).
* Host CPU over the window: ``resource.getrusage(RUSAGE_SELF)`` user+sys of this process
  (subprocess mode only: in-process it would include the simulator), the reader threads'
  own CPU clocks (``Acquisition.reader_cpu_s()``, and per thread) and the main thread's
  ``time.thread_time()``. Reported as % of one core (CPU s / wall s).
* Losses, host side: ``stats.lost`` (DAQ: sequence gaps; KISS: frames missing from the
  50 Hz period; DroneCAN: transfer-id gaps), ``stats.frames_bad`` and ``stats.received``
  per kind, all as deltas over the window. For LC, PWR and AIR the gaps in the board ticks
  of the drained samples (steps of exactly 1000 / 1000 / 10000 board us) give an
  independent per-stream loss count.
* Pass 1 "faultless": no fault; must show lost == 0 and bad == 0 on every device.
  Pass 2 "drop": the simulator drops DAQ sentences on purpose with probability
  ``--drop-rate``. In subprocess mode (``--fault drop:daq:rate=R``, whole run) the
  simulator's counters are in the other process, so the DAQ loss is compared with its
  expectation R * (received + lost) of the sequenced streams (LC, PWR, RPM, AIR), with the
  binomial sigma. With ``--in-process`` the SimBench runs in this process and the drop
  fault is injected for the window minus ``--margin-s`` at each end (so that every dropped
  sentence lies between two received ones); ``daq.stats.lost`` must then equal exactly the
  sum of ``sim.faults.dropped`` for daq.lc/daq.pwr/daq.rpm/daq.air (per stream too), and
  the CPU figure is the reader threads' clocks plus the main thread's ``thread_time``.
* Every pass first acquires for ``--warmup-s`` (1 s) so that what queued up in the ptys
  while the drivers were being opened one after the other is drained before the window.
* Reference: pyserial's ``readline()`` loop on the same DAQ pty for the same duration,
  parsing nothing (one reader thread; the main thread keeps the board armed and stepping
  PWM as above, so the byte stream is the same). Printed: driver CPU / naive CPU, for the
  DAQ reader thread alone and for the whole host side.

Exit code 1 if the faultless pass lost anything or saw a bad frame, a link event or a
reader error, if any pass used >= ``--cpu-limit`` % (30) of one core, or (``--in-process``)
if the drop pass's host loss differs from the simulator's deliberate drops.

Run: ``python benchmarks/acquisition_rates.py --seconds 60`` (about 3.5 min) and
``python benchmarks/acquisition_rates.py --seconds 60 --in-process``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress

import serial
from acquisition_report import (
    TICK_STEP_US,
    NaiveResult,
    PassResult,
    clean_failures,
    exact_drop_check,
    pass_failures,
    print_naive,
    print_pass,
    print_summary,
)
from sim_handles import (
    SimHandle,
    SimInProcess,
    SimProcess,
    process_cpu_s,
    read_clocks,
    thread_clocks,
)

from benchctl.bench.acquisition import Acquisition
from benchctl.bench.devices.base import Device, DeviceStats
from benchctl.bench.devices.daq import BAUDRATE as DAQ_BAUDRATE
from benchctl.bench.devices.daq import DaqBoard
from benchctl.bench.devices.dronecan import DroneCanEsc
from benchctl.bench.devices.kiss import KissTelemetry
from benchctl.errors import BenchctlError
from benchctl.protocols import bdaq
from benchctl.samples import LinkEvent, Sample

PULSES_US = (1300, 1500, 1700, 1450, 1600)


def _delta(after: DeviceStats, before: DeviceStats) -> DeviceStats:
    d = DeviceStats(
        frames_ok=after.frames_ok - before.frames_ok,
        frames_bad=after.frames_bad - before.frames_bad,
        lost=after.lost - before.lost,
        reconnects=after.reconnects - before.reconnects,
        bytes_rx=after.bytes_rx - before.bytes_rx,
    )
    for k, v in after.received.items():
        d.received[k] = v - before.received.get(k, 0)
    for k, v in after.bad_reasons.items():
        if v - before.bad_reasons.get(k, 0):
            d.bad_reasons[k] = v - before.bad_reasons.get(k, 0)
    return d


def _copy(s: DeviceStats) -> DeviceStats:
    """Snapshot of counters another thread is updating (retry if a dict grows meanwhile)."""
    while True:
        try:
            return DeviceStats(s.frames_ok, s.frames_bad, s.lost, s.reconnects, s.bytes_rx,
                               dict(s.bad_reasons), dict(s.received))
        except RuntimeError:
            continue


@contextmanager
def opened(devices: list[Device]) -> Iterator[list[Device]]:
    done: list[Device] = []
    try:
        for d in devices:
            d.open()
            done.append(d)
        yield done
    finally:
        for d in reversed(done):
            with suppress(Exception):
                d.close()


def _sim_counters(sim: SimHandle) -> tuple[dict[str, int], dict[str, int], dict[str, int]]:
    b = sim.bench
    ports = {"daq": b.daq_port, "kiss": b.kiss_port, "slcan": b.slcan_port}
    over = {k: p.overflow_drops for k, p in ports.items() if p is not None}
    return dict(b.faults.dropped), dict(b.faults.garbled), over


def _count_tick(s: Sample, step: int, last_tick: dict[str, int], tick_lost: dict[str, int],
                tick_back: dict[str, int]) -> None:
    """Count the board ticks lost (a gap of more than one step) or going backwards."""
    tk = s.t_board_us  # type: ignore[union-attr]
    prev = last_tick.get(s.kind)
    if prev is not None:
        gap = tk - prev
        if gap <= 0:
            tick_back[s.kind] += 1
        else:
            tick_lost[s.kind] += max(round(gap / step) - 1, 0)
    last_tick[s.kind] = max(tk, prev) if prev is not None else tk


def acquisition_pass(
    name: str, sim: SimHandle, args: argparse.Namespace, inject_drop: float = 0.0
) -> PassResult:
    """Open the three drivers on ``sim``, acquire for ``args.seconds`` and count everything."""
    ports = sim.ports
    daq = DaqBoard(ports["daq"])
    kiss = KissTelemetry(ports["kiss"], expected_rate_hz=args.kiss_rate_hz)
    can_esc = DroneCanEsc("slcan", ports["slcan"], sleep_after_open=0.2)
    drained: dict[tuple[str, str], int] = {}
    last_tick: dict[str, int] = {}
    tick_lost = {k: 0 for k in TICK_STEP_US}
    tick_back = {k: 0 for k in TICK_STEP_US}
    links: list[LinkEvent] = []

    def take(batch: list[Sample]) -> None:
        for s in batch:
            key = (s.source, s.kind)
            drained[key] = drained.get(key, 0) + 1
            if isinstance(s, LinkEvent):
                links.append(s)
                continue
            step = TICK_STEP_US.get(s.kind) if s.source == "daq" else None
            if step is not None:
                _count_tick(s, step, last_tick, tick_lost, tick_back)

    with opened([daq, kiss, can_esc]) as devs:
        acq = Acquisition(devs)
        armed = False
        try:
            daq.arm()
            armed = True
            daq.set_pulse(PULSES_US[0])
            acq.start()
            clocks = thread_clocks("benchctl-")
            hb_s = args.hb_ms * 1e-3
            t_warm = time.monotonic() + args.warmup_s
            while time.monotonic() < t_warm:  # flush what queued up while opening
                daq.heartbeat()
                take(acq.drain(timeout=hb_s))
            take(acq.drain())
            drained.clear()
            for k in TICK_STEP_US:
                tick_lost[k] = tick_back[k] = 0
            before = {d.name: _copy(d.stats) for d in devs}
            sim0 = _sim_counters(sim) if sim.bench is not None else None
            resets0 = daq.sync.n_auto_resets
            cpu0, main0, t0 = process_cpu_s(), time.thread_time(), time.monotonic()
            readers0, threads0 = acq.reader_cpu_s(), read_clocks(clocks)
            if inject_drop > 0:
                _inject_drop(sim, args, inject_drop)
            _drive_window(daq, acq, take, args, t0)
            wall = time.monotonic() - t0
            cpu = process_cpu_s() - cpu0
            main = time.thread_time() - main0
            readers = acq.reader_cpu_s() - readers0  # before stop(): ended threads have no clock
            per_thread = {k: v - threads0[k] for k, v in read_clocks(clocks).items()}
            sim1 = _sim_counters(sim) if sim.bench is not None else None
        finally:
            acq.stop()
            if armed:
                with suppress(Exception):
                    daq.disarm()
        take(acq.drain())
        stats = {d.name: _delta(d.stats, before[d.name]) for d in devs}
        res = PassResult(
            name=name, wall_s=wall, cpu_process_s=cpu, cpu_readers_s=readers, cpu_main_s=main,
            cpu_threads_s=per_thread, stats=stats, drained=drained, tick_lost=tick_lost,
            tick_backwards=tick_back, link_events=links,
            errors={k: repr(v) for k, v in acq.errors.items()},
            clock_resets=daq.sync.n_auto_resets - resets0, drop_rate=inject_drop,
        )
        if sim0 is not None and sim1 is not None:
            res.sim_dropped = {k: v - sim0[0].get(k, 0) for k, v in sim1[0].items()}
            res.sim_garbled = {k: v - sim0[1].get(k, 0) for k, v in sim1[1].items()}
            res.sim_overflow = {k: v - sim0[2].get(k, 0) for k, v in sim1[2].items()}
        return res


def _inject_drop(sim: SimHandle, args: argparse.Namespace, rate: float) -> None:
    """The in-process simulator drops DAQ sentences at ``rate`` inside the window (margins
    of ``args.margin_s`` at both ends, so the drops are all counted)."""
    from hw_sim.faults import Fault

    assert sim.bench is not None  # in-process only
    sim.bench.inject(Fault("drop", "daq", rate=rate, duration_s=args.seconds - 2 * args.margin_s),
                     delay_s=args.margin_s)


def _drive_window(daq: DaqBoard, acq: Acquisition, take: Callable[[list[Sample]], None],
                  args: argparse.Namespace, t0: float) -> None:
    """The measured window: a heartbeat every ``hb_ms`` (no burst after a late one), the
    next pulse of :data:`PULSES_US` every ``pwm_step_s``, the queue drained between."""
    hb_s, step_s = args.hb_ms * 1e-3, args.pwm_step_s
    pulse_i = 0
    next_hb, next_step, t_end = t0 + hb_s, t0 + step_s, t0 + args.seconds
    while (now := time.monotonic()) < t_end:
        if now >= next_hb:
            daq.heartbeat()
            next_hb += hb_s
            if next_hb < now:  # we were late: do not send a burst
                next_hb = now + hb_s
        if now >= next_step:
            pulse_i = (pulse_i + 1) % len(PULSES_US)
            daq.set_pulse(PULSES_US[pulse_i])
            next_step += step_s
        take(acq.drain(timeout=min(0.01, max(next_hb - time.monotonic(), 0.0))))


# ---- the naive reference -----------------------------------------------------------------
def naive_pass(sim: SimHandle, args: argparse.Namespace) -> NaiveResult:
    """pyserial ``readline()`` in a thread on the DAQ pty for ``args.seconds``, no parsing."""
    ser = serial.Serial(sim.ports["daq"], DAQ_BAUDRATE, timeout=0.05, write_timeout=0.5)
    ser.reset_input_buffer()
    stop = threading.Event()
    counts = [0, 0]
    clock: list[int] = []
    ready = threading.Event()

    def reader() -> None:
        clock.append(time.pthread_getcpuclockid(threading.get_ident()))
        ready.set()
        n = b = 0
        readline = ser.readline
        while not stop.is_set():
            line = readline()
            if line:
                n += 1
                b += len(line)
        counts[0], counts[1] = n, b

    wlock = threading.Lock()

    def send(cmd: str, *a: int) -> None:
        with wlock:
            ser.write(bdaq.command(cmd, *a))

    th = threading.Thread(target=reader, name="naive-readline", daemon=True)
    try:
        send("ARM")
        pulse_i = 0
        send("PWM", PULSES_US[pulse_i])
        over0 = sim.bench.daq_port.overflow_drops if sim.bench is not None else None
        cpu0, main0, t0 = process_cpu_s(), time.thread_time(), time.monotonic()
        th.start()
        ready.wait(2.0)
        hb_s, step_s = args.hb_ms * 1e-3, args.pwm_step_s
        next_hb, next_step, t_end = t0 + hb_s, t0 + step_s, t0 + args.seconds
        while (now := time.monotonic()) < t_end:
            if now >= next_hb:
                send("HB")
                next_hb = max(next_hb + hb_s, now)
            if now >= next_step:
                pulse_i = (pulse_i + 1) % len(PULSES_US)
                send("PWM", PULSES_US[pulse_i])
                next_step += step_s
            time.sleep(max(min(next_hb, t_end) - time.monotonic(), 0.0))
        wall = time.monotonic() - t0
        cpu_thread = time.clock_gettime(clock[0]) if clock else math.nan
        cpu = process_cpu_s() - cpu0
        main = time.thread_time() - main0
        over = sim.bench.daq_port.overflow_drops - over0 if over0 is not None else None
    finally:
        stop.set()
        th.join(timeout=2.0)
        with suppress(Exception):
            send("DISARM")
        ser.close()
    return NaiveResult(wall, counts[0], counts[1], cpu_thread, cpu, main, over)


# ---- report ------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="acquisition window per pass")
    ap.add_argument("--in-process", action="store_true",
                    help="run SimBench in this process (exact drop accounting)")
    ap.add_argument("--seed", type=int, default=0, help="simulator seed")
    ap.add_argument("--drift-ppm", type=float, default=40.0, help="DAQ board clock drift")
    ap.add_argument("--clock-start-us", type=int, default=4_290_000_000,
                    help="DAQ board clock at power-up (default wraps after ~5 s)")
    ap.add_argument("--latency-ms", type=float, default=0.0, help="sim USB latency U(0,X) ms")
    ap.add_argument("--drop-rate", type=float, default=0.001,
                    help="probability of a deliberate DAQ sentence drop in the drop pass")
    ap.add_argument("--warmup-s", type=float, default=1.0,
                    help="acquire this long before the window (drains the open-time backlog)")
    ap.add_argument("--margin-s", type=float, default=1.0,
                    help="--in-process: drop fault off this long at each end of the window")
    ap.add_argument("--kiss-rate-hz", type=float, default=50.0, help="KISS expected rate")
    ap.add_argument("--hb-ms", type=float, default=50.0, help="host heartbeat period")
    ap.add_argument("--pwm-step-s", type=float, default=5.0, help="PWM step period")
    ap.add_argument("--cpu-limit", type=float, default=30.0, help="%% of one core")
    ap.add_argument("--no-naive", action="store_true", help="skip the readline() reference")
    args = ap.parse_args(argv)
    if args.in_process and args.seconds <= 2 * args.margin_s:
        ap.error("--seconds must exceed 2 * --margin-s")

    def make_sim(drop: float) -> SimHandle:
        if args.in_process:
            return SimInProcess(args.seed, args.drift_ppm, args.clock_start_us, args.latency_ms)
        sim_args = ["--seed", str(args.seed), "--drift-ppm", str(args.drift_ppm),
                    "--clock-start-us", str(args.clock_start_us),
                    "--latency-ms", str(args.latency_ms)]
        if drop > 0:
            sim_args += ["--fault", f"drop:daq:rate={drop:g}"]
        return SimProcess(sim_args)

    print(f"acquisition_rates: {args.seconds:g} s per pass, "
          f"{'in-process' if args.in_process else 'simulator in a subprocess'}; "
          f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
          f"load avg {os.getloadavg()[0]:.2f}")
    results: list[PassResult] = []
    naive: NaiveResult | None = None
    sim = make_sim(0.0)
    try:
        print(f"faultless pass simulator: {sim.description}")
        results.append(acquisition_pass("faultless", sim, args))
        if not args.no_naive:
            naive = naive_pass(sim, args)
    finally:
        sim.stop()
    sim = make_sim(args.drop_rate)
    try:
        how = (f"drop fault injected in-window, rate {args.drop_rate:g}" if args.in_process
               else "")
        print(f"drop pass simulator: {sim.description} {how}".rstrip())
        results.append(acquisition_pass(
            "drop", sim, args, inject_drop=args.drop_rate if args.in_process else 0.0))
        if not args.in_process:
            results[-1].drop_rate = args.drop_rate
    finally:
        sim.stop()

    failures: list[str] = []
    for r in results:
        print_pass(r, args.in_process)
        failures += pass_failures(r, args)
    clean = results[0]
    failures += clean_failures(clean)
    if args.in_process:
        failures += exact_drop_check(results[1])
    print_summary(results, args)
    if naive is not None:
        print_naive(naive, clean, args)
    if failures:
        print("\nFAIL:\n  " + "\n  ".join(failures))
        return 1
    print(f"\nPASS: faultless pass lost nothing, no bad frame; host CPU < {args.cpu_limit:g}% "
          "of one core in every pass" + ("; drop pass losses == simulator's deliberate drops"
                                         if args.in_process else ""))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BenchctlError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
