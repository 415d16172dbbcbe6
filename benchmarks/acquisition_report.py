"""What :mod:`acquisition_rates` measured, as tables, and the pass/fail checks on it.

The results of one acquisition pass (:class:`PassResult`) and of the naive ``readline()``
reference (:class:`NaiveResult`); the per-stream table, the CPU lines, the drop accounting
and the summary ratios that benchmarks/acquisition_rates.py prints.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field

from benchctl.bench.devices.base import DeviceStats
from benchctl.samples import LinkEvent

SEQUENCED = ("lc", "pwr", "rpm", "air")
TICK_STEP_US = {"lc": 1000, "pwr": 1000, "air": 10_000}
EXPECTED_HZ: dict[tuple[str, str], str] = {
    ("daq", "lc"): "1000",
    ("daq", "pwr"): "1000",
    ("daq", "rpm"): "1/rev<=500",
    ("daq", "air"): "100",
    ("daq", "out"): "10+chg",
    ("daq", "stat"): "10",
    ("daq", "err"): "-",
    ("kiss", "esc"): "50",
    ("can", "esc"): "50",
}


@dataclass
class PassResult:
    name: str
    wall_s: float
    cpu_process_s: float
    cpu_readers_s: float
    cpu_main_s: float
    cpu_threads_s: dict[str, float]
    stats: dict[str, DeviceStats]
    drained: dict[tuple[str, str], int]
    tick_lost: dict[str, int]
    tick_backwards: dict[str, int]
    link_events: list[LinkEvent]
    errors: dict[str, str]
    clock_resets: int
    sim_dropped: dict[str, int] | None = None
    sim_garbled: dict[str, int] | None = None
    sim_overflow: dict[str, int] | None = None
    drop_rate: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def host_cpu_s(self) -> float:
        return self.cpu_readers_s + self.cpu_main_s


@dataclass
class NaiveResult:
    wall_s: float
    lines: int
    bytes_: int
    cpu_thread_s: float
    cpu_process_s: float
    cpu_main_s: float
    sim_overflow: int | None = None


def pct(cpu_s: float, wall_s: float) -> float:
    return 100.0 * cpu_s / wall_s if wall_s > 0 else math.nan


def print_pass(r: PassResult, in_process: bool) -> None:
    print(f"\n== pass '{r.name}': {r.wall_s:.2f} s window ==")
    _print_streams(r, in_process)
    _print_notes(r, in_process)
    _print_cpu(r, in_process)
    if r.name == "drop" and not in_process:
        _print_drop_check(r)


def _print_streams(r: PassResult, sim_col: bool) -> None:
    """The per-stream table: expected and measured rates, counts, losses, bad frames."""
    st = r.stats
    dropped = r.sim_dropped or {}
    head = f"{'stream':11s} {'exp Hz':>11s} {'meas Hz':>9s} {'received':>9s} {'drained':>8s}"
    head += f" {'lost':>6s} {'bad':>5s}"
    if sim_col:
        head += f" {'sim dropped':>11s}"
    print(head)
    keys = sorted({(d, k) for d, s in st.items() for k in s.received} | set(r.drained),
                  key=lambda dk: (["daq", "kiss", "can"].index(dk[0])
                                  if dk[0] in ("daq", "kiss", "can") else 9, dk[1]))
    for dev, kind in keys:
        n = st[dev].received.get(kind, 0) if dev in st else 0
        if kind == "link" or (n == 0 and not r.drained.get((dev, kind))
                              and (dev, kind) not in EXPECTED_HZ):
            continue
        lost, bad = _lost_bad(r, dev, kind)
        line = (f"{dev + '.' + kind:11s} {EXPECTED_HZ.get((dev, kind), '?'):>11s} "
                f"{n / r.wall_s:9.2f} {n:9d} {r.drained.get((dev, kind), 0):8d} "
                f"{lost:>6s} {bad:>5s}")
        if sim_col:
            line += f" {dropped.get(f'{dev}.{kind}', 0):11d}"
        print(line)
    d = st["daq"]
    line = (f"{'daq (all)':11s} {'':>11s} {d.frames_ok / r.wall_s:9.2f} {d.frames_ok:9d} "
            f"{'':8s} {d.lost:6d} {d.frames_bad:5d}")
    if sim_col:
        line += f" {sum(dropped.get('daq.' + k, 0) for k in SEQUENCED):11d}"
    print(line)
    print("  lost: daq.lc/pwr/air from board-tick gaps of the drained samples; 'daq (all)' is "
          "the driver's seq-gap count (lc+pwr+rpm+air); *rpm = daq (all) - lc - pwr - air; "
          "kiss from the 50 Hz period; can from transfer ids. bad: driver frames_bad.")


def _lost_bad(r: PassResult, dev: str, kind: str) -> tuple[str, str]:
    """The 'lost' and 'bad' cells of one stream's row ('-' where not counted)."""
    st = r.stats
    if dev == "daq" and kind in TICK_STEP_US:
        return f"{r.tick_lost[kind]}", "-"
    if dev == "daq" and kind == "rpm":
        return f"{st['daq'].lost - sum(r.tick_lost.values())}*", "-"
    if dev in ("kiss", "can"):
        return f"{st[dev].lost}", f"{st[dev].frames_bad}"
    return "-", "-"


def _print_notes(r: PassResult, in_process: bool) -> None:
    """Bad-frame reasons, reconnects, backward ticks, link events, errors, clock resets."""
    for dev, s in r.stats.items():
        if s.bad_reasons:
            print(f"  {dev} bad reasons: {s.bad_reasons}")
        if s.reconnects:
            print(f"  {dev} reconnects: {s.reconnects}")
    back = {k: v for k, v in r.tick_backwards.items() if v}
    if back:
        print(f"  board ticks going backwards (duplicates/reorder): {back}")
    if r.link_events:
        print(f"  link events: {[(e.source, e.connected, e.reason) for e in r.link_events]}")
    if r.errors:
        print(f"  reader errors: {r.errors}")
    if r.clock_resets:
        print(f"  DAQ ClockSync auto-resets (seq tracking restarted): {r.clock_resets}")
    if in_process:
        print(f"  simulator: dropped on purpose {r.sim_dropped}, garbled {r.sim_garbled}, "
              f"pty tx-FIFO overflow drops {r.sim_overflow}")


def _print_cpu(r: PassResult, in_process: bool) -> None:
    """Host CPU of the pass, per reader thread and main thread."""
    threads = ", ".join(f"{k} {pct(v, r.wall_s):.1f}%" for k, v in sorted(r.cpu_threads_s.items()))
    host = pct(r.host_cpu_s, r.wall_s)
    if in_process:
        print(f"  host CPU (reader threads + main thread): {host:.1f}% of one core "
              f"[readers {pct(r.cpu_readers_s, r.wall_s):.1f}% ({threads}); main "
              f"{pct(r.cpu_main_s, r.wall_s):.1f}%]; whole process incl. simulator "
              f"{pct(r.cpu_process_s, r.wall_s):.1f}%")
    else:
        print(f"  host CPU (process, getrusage user+sys): {pct(r.cpu_process_s, r.wall_s):.1f}% "
              f"of one core; reader threads {pct(r.cpu_readers_s, r.wall_s):.1f}% ({threads}); "
              f"main thread {pct(r.cpu_main_s, r.wall_s):.1f}%")


def _print_drop_check(r: PassResult) -> None:
    """The subprocess drop pass: the DAQ losses against the binomial expectation."""
    d = r.stats["daq"]
    seq_rx = sum(d.received.get(k, 0) for k in SEQUENCED)
    n = seq_rx + d.lost
    p = r.drop_rate
    exp, sig = p * n, math.sqrt(n * p * (1 - p))
    z = (d.lost - exp) / sig if sig > 0 else math.nan
    print(f"  drop check: DAQ seq-gap lost {d.lost} vs expected rate*count = {p:g} * {n} = "
          f"{exp:.1f} +- {sig:.1f} (z = {z:+.2f}); the simulator's own counters are in "
          "the other process (use --in-process for the exact comparison)")


def host_cpu_pct(r: PassResult, in_process: bool) -> float:
    return pct(r.host_cpu_s if in_process else r.cpu_process_s, r.wall_s)


def pass_failures(r: PassResult, args: argparse.Namespace) -> list[str]:
    """A pass over the CPU limit or with reader errors / link events."""
    failures = []
    cpu = host_cpu_pct(r, args.in_process)
    if cpu >= args.cpu_limit:
        failures.append(f"pass '{r.name}': host CPU {cpu:.1f}% >= {args.cpu_limit:g}%")
    if r.errors or r.link_events:
        failures.append(f"pass '{r.name}': reader errors {r.errors} / link events "
                        f"{len(r.link_events)}")
    return failures


def clean_failures(clean: PassResult) -> list[str]:
    """Anything lost or bad in the faultless pass."""
    failures = []
    for dev, s in clean.stats.items():
        if s.lost or s.frames_bad:
            failures.append(f"faultless pass: {dev} lost {s.lost}, bad {s.frames_bad}")
    if any(clean.tick_lost.values()):
        failures.append(f"faultless pass: board-tick gaps {clean.tick_lost}")
    if clean.sim_overflow and any(clean.sim_overflow.values()):
        failures.append(f"faultless pass: simulator pty overflow drops {clean.sim_overflow}")
    return failures


def exact_drop_check(drop: PassResult) -> list[str]:
    """In-process drop pass: the host's losses equal the simulator's deliberate drops."""
    failures = []
    dd = drop.sim_dropped or {}
    want = sum(dd.get("daq." + k, 0) for k in SEQUENCED)
    got = drop.stats["daq"].lost
    per = {k: (drop.tick_lost[k], dd.get("daq." + k, 0)) for k in TICK_STEP_US}
    per["rpm"] = (got - sum(drop.tick_lost.values()), dd.get("daq.rpm", 0))
    ok = got == want and all(a == b for a, b in per.values())
    print(f"\ndrop pass exact check: host seq-gap lost {got} vs simulator dropped on purpose "
          f"{want} (lc/pwr/rpm/air); per stream (host tick gaps [rpm: derived], "
          f"sim dropped): {per} -> {'OK' if ok else 'MISMATCH'}")
    if not ok:
        failures.append(f"drop pass: host lost {got} != simulator dropped {want} ({per})")
    for dev in ("kiss", "can"):
        s = drop.stats[dev]
        if s.lost or s.frames_bad:
            failures.append(f"drop pass: {dev} lost {s.lost}, bad {s.frames_bad} "
                            "(no fault on it)")
    return failures


def print_summary(results: list[PassResult], args: argparse.Namespace) -> None:
    """One line per pass: host CPU, reader and main threads, losses and bad frames."""
    print("\n== summary ==")
    print(f"{'pass':10s} {'host CPU % of 1 core':>21s} {'readers %':>10s} {'main %':>7s} "
          f"{'daq thread %':>13s} {'lost d/k/c':>12s} {'bad d/k/c':>10s}")
    for r in results:
        s = r.stats
        print(f"{r.name:10s} {host_cpu_pct(r, args.in_process):21.1f} "
              f"{pct(r.cpu_readers_s, r.wall_s):10.1f} {pct(r.cpu_main_s, r.wall_s):7.1f} "
              f"{pct(r.cpu_threads_s.get('daq', math.nan), r.wall_s):13.1f} "
              f"{s['daq'].lost:>4d}/{s['kiss'].lost}/{s['can'].lost:<4d} "
              f"{s['daq'].frames_bad:>4d}/{s['kiss'].frames_bad}/{s['can'].frames_bad}")


def print_naive(naive: NaiveResult, clean: PassResult, args: argparse.Namespace) -> None:
    """The readline() reference against the driver's faultless pass."""
    rate = naive.lines / naive.wall_s
    nc = pct(naive.cpu_thread_s, naive.wall_s)
    daq_thr = clean.cpu_threads_s.get("daq", math.nan)
    daq_lines = clean.stats["daq"].frames_ok + clean.stats["daq"].frames_bad
    print(f"\nnaive reference: pyserial readline() on the DAQ pty, no parsing, "
          f"{naive.wall_s:.1f} s: {naive.lines} lines ({rate:.0f}/s, "
          f"{naive.bytes_ / naive.wall_s / 1e3:.1f} kB/s); readline thread "
          f"{nc:.1f}% of one core, process {pct(naive.cpu_process_s, naive.wall_s):.1f}%"
          + (" (incl. simulator)" if args.in_process else ""))
    drv_rate = (clean.stats["daq"].frames_ok + clean.stats["daq"].frames_bad) / clean.wall_s
    keep_up = f"naive read {rate:.0f} lines/s vs {drv_rate:.0f}/s by the driver"
    if naive.sim_overflow is not None:
        keep_up += f"; simulator DAQ pty overflow drops during it: {naive.sim_overflow}"
    if rate < 0.99 * drv_rate:
        keep_up += " -> the naive reader did NOT keep up (its CPU is then a lower bound)"
    print("  " + keep_up)
    print(f"driver, faultless pass: DAQ reader thread {pct(daq_thr, clean.wall_s):.1f}% for "
          f"{daq_lines / clean.wall_s:.0f} lines/s parsed, aligned and converted")
    ratio_daq = (daq_thr / clean.wall_s) / (naive.cpu_thread_s / naive.wall_s)
    ratio_host = (host_cpu_pct(clean, args.in_process) / 100) / (
        naive.cpu_thread_s / naive.wall_s)
    us_drv = 1e6 * daq_thr / max(daq_lines, 1)
    us_naive = 1e6 * naive.cpu_thread_s / max(naive.lines, 1)
    print(f"ratio DAQ-driver CPU / naive-readline CPU: {ratio_daq:.3f}  "
          f"(per line: {us_drv:.1f} us vs {us_naive:.1f} us, ratio {us_drv / us_naive:.3f})")
    print(f"ratio whole host side (3 devices + main thread) / naive-readline CPU: "
          f"{ratio_host:.3f}")
