"""The ``benchctl`` command line, a thin layer over the Python API: one module per
subcommand (``add_parser(subparsers)`` and ``run(args)``), the flight actions in
:mod:`benchctl.cli.flight`, the parser and the exit codes in :mod:`benchctl.cli.app`.
"""

from benchctl.cli.app import EXIT_BAD_INPUT, build_parser, main

__all__ = ["EXIT_BAD_INPUT", "build_parser", "main"]
