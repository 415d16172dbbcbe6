"""The one exception type of :mod:`estimation.logs`."""

from __future__ import annotations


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
