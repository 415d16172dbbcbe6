"""The one exception type of :mod:`estimation.logs`, and opening a log file with it."""

from __future__ import annotations

from io import BufferedReader
from pathlib import Path


class LogError(ValueError):
    """A flight log that cannot be read as asked: missing, empty, truncated, wrong format,
    a needed field absent, a non-numeric cell, time not increasing.

    The message is one line that names the file and the field, line or row at fault, e.g.
    ``flight.csv: line 12, column vn: 'abc' is not a number``.
    """


def log_error(path: object, message: str) -> LogError:
    """Build a :class:`LogError` whose one-line message starts with the file name.

    ``path`` is whatever names the source (a ``str``, a ``Path``, a label such as
    ``"FlightLog"``) and is shown with ``str()``; ``None`` leaves the name out.
    """
    text = " ".join(str(message).split())  # one line, whatever the cause's message was
    return LogError(f"{path}: {text}" if path is not None else text)


def open_log(path: str | Path) -> BufferedReader:
    """``open(path, "rb")``; a missing file, a directory or an unreadable file is a
    :class:`LogError` naming it (the caller closes the file)."""
    try:
        return open(path, "rb")
    except FileNotFoundError:
        raise log_error(path, "no such file") from None
    except IsADirectoryError:
        raise log_error(path, "is a directory, not a log file") from None
    except OSError as exc:
        raise log_error(path, f"cannot be read: {exc.strerror or exc}") from None
