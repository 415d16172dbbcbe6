"""A run store that SQLite cannot read: the one-line error, and the check that finds it.

A damaged page, a disk error or a locked file is the user's file, not a bug: every reader
and the writer's opening turn SQLite's ``DatabaseError`` into :func:`damaged`'s line through
:func:`file_errors`; a wrong statement (``ProgrammingError``, ``IntegrityError``) keeps its
traceback.
"""

from __future__ import annotations

import contextlib
import sqlite3
from collections.abc import Iterator
from pathlib import Path

from benchctl.errors import BenchctlError


def damaged(path: str | Path, exc: sqlite3.DatabaseError) -> BenchctlError:
    """The one-line error of a store that SQLite cannot read (a damaged file, a disk
    error): a corrupt store is the user's file, not a bug."""
    return BenchctlError(f"{path}: cannot read the run store ({exc}); check it with "
                         f"`sqlite3 {path} 'PRAGMA integrity_check'` or restore a copy")


@contextlib.contextmanager
def file_errors(path: str | Path) -> Iterator[None]:
    """Turn SQLite's errors about the file (damaged, a disk error, locked) into
    :func:`damaged`'s one line; a wrong statement (``ProgrammingError``, an
    ``IntegrityError``) is a bug and keeps its traceback."""
    try:
        yield
    except (sqlite3.ProgrammingError, sqlite3.IntegrityError):
        raise
    except sqlite3.DatabaseError as exc:
        raise damaged(path, exc) from exc


def quick_check(path: str | Path) -> list[str]:
    """SQLite's ``PRAGMA quick_check`` of the store at ``path``, read-only: ``[]`` where the
    file is sound, else its first problems (a bit flip in a page is found here, before any
    export file is written)."""
    uri = Path(path).resolve().as_uri() + "?mode=ro"
    try:
        conn = sqlite3.connect(uri, uri=True)
        try:
            rows = conn.execute("PRAGMA quick_check(5)").fetchall()
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        return [str(exc)]
    problems = [" ".join(str(r[0]).split()) for r in rows]
    return [] if problems == ["ok"] else problems
