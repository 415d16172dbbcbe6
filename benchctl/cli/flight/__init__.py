"""``benchctl flight ACTION``: flight-log analysis, one module per action.

``info`` (:mod:`~benchctl.cli.flight.info`), ``aero`` (:mod:`~benchctl.cli.flight.aero`),
``wind`` (:mod:`~benchctl.cli.flight.wind`), ``drag-polar`` and ``compare-methods``
(:mod:`~benchctl.cli.flight.dragpolar`), ``reconstruct``
(:mod:`~benchctl.cli.flight.reconstruct`). What they share (reading a log, the segmentation
options) is in :mod:`~benchctl.cli.flight.common`, so no action imports another.
"""

from __future__ import annotations

import argparse

from benchctl.cli.flight import aero, dragpolar, info, reconstruct, wind

HELP = "analyse flight logs (CSV, Paparazzi, ULog, DataFlash)"


def add_parser(sub: argparse._SubParsersAction) -> None:
    """``benchctl flight`` and its actions."""
    p = sub.add_parser("flight", help=HELP, description=HELP + ".")
    fs = p.add_subparsers(dest="flight_command", required=True, metavar="ACTION",
                          parser_class=type(p))
    info.add_info_parser(fs)
    aero.add_parser(fs)
    wind.add_wind_parser(fs)
    dragpolar.add_dragpolar_parsers(fs)
    reconstruct.add_reconstruct_parser(fs)
