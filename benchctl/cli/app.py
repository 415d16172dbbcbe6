"""The ``benchctl`` command line: a thin layer over the Python API.

Every subcommand has ``--help``; bad input ends with one line on stderr naming the file,
field or port, and exit code 2.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from benchctl import __version__
from benchctl.cli import (
    calibrate,
    campaign,
    demo,
    fit,
    flight,
    monitor,
    operating_point,
    report,
    runs,
    sim,
    sweep,
    tunnel,
)
from benchctl.errors import BenchctlError

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="benchctl",
        description="Propeller/motor wind-tunnel bench: drive, record, model. "
        "Try `benchctl demo`.",
    )
    p.add_argument("--version", action="version", version=f"benchctl {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           parser_class=_Parser)
    for mod in (demo, sweep, monitor, runs, report, calibrate, fit, operating_point, flight,
                campaign, sim, tunnel):
        mod.add_parser(sub)
    return p


def _terminate(signum: int, frame: object) -> None:
    # the controller stores the argument as what interrupted the run ("SIGTERM")
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _given_path(name: str, args: argparse.Namespace) -> bool:
    """Whether ``name`` is, or is inside, a path the user gave on the command line."""
    target = os.path.abspath(name)
    for value in vars(args).values():
        for v in value if isinstance(value, list | tuple) else (value,):
            if isinstance(v, str | os.PathLike) and str(v):
                given = os.path.abspath(v)
                if target == given or target.startswith(given.rstrip(os.sep) + os.sep):
                    return True
    return False


def main(argv: list[str] | None = None) -> int:
    """Run ``benchctl`` with ``argv``: 0 done, 1 a run that did not complete, 2 bad input
    (one line on stderr), 130 interrupted.

    A :class:`BenchctlError` is the user's mistake, printed as its one line. So is an
    ``OSError`` on a file the user named (a path given on the command line, or a file
    inside it): the last resort for a reader that let one through. Any other exception is
    a bug in benchctl and keeps its traceback.
    """
    args = build_parser().parse_args(argv)
    # SIGTERM takes the same path as Ctrl-C: every finally runs, the ESC ends idle/disarmed
    signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.func(args) or 0)
    except BenchctlError as exc:
        print(f"benchctl {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        name = exc.filename
        if not isinstance(name, str | bytes) or not _given_path(os.fsdecode(name), args):
            raise
        print(f"benchctl {args.command}: error: {os.fsdecode(name)}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
