"""The real reference data sets: which ones the project carries and where to find the others.

Two sets are installed with the package, under ``benchctl/data/reference/`` (their licences
allow copies): the UIUC Propeller Data Site vol. 1 subset (free to use, cite the database) and
the RCbenchmark 1585 PhotoFoil export (MIT, its LICENSE travels with it). The other two have no
licence that allows a copy, so they stay outside the project: :func:`path` finds them under
``$BENCHCTL_REFDATA/<name>`` (e.g. ``BENCHCTL_REFDATA=../shared/data``). Every set carries a
``SHA256SUMS`` that :func:`verify` checks. See ``benchctl/data/reference/README.md``.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

from benchctl.errors import BenchctlError

#: the environment variable naming a folder that holds the sets kept outside the project
ENV = "BENCHCTL_REFDATA"
#: where the carried sets are installed (inside the package)
PACKAGED = Path(__file__).resolve().parent / "data" / "reference"
SUMS = "SHA256SUMS"


@dataclass(frozen=True)
class RefSet:
    """One reference data set.

    Attributes
    ----------
    name : str
        The folder name, the same in the project and in ``$BENCHCTL_REFDATA``.
    carried : bool
        Whether the project holds a copy (under :data:`PACKAGED`).
    licence : str
        Its licence or its lack of one: why it is carried or not.
    """

    name: str
    carried: bool
    licence: str


_SETS = (
    RefSet("uiuc-vol1", True,
           "UIUC Propeller Data Site: free to use, citing Brandt, Deters, Ananda, Dantsker & "
           "Selig, \"UIUC Propeller Database, Vols 1-4\", UIUC"),
    RefSet("rcbenchmark-1585-photofoil", True,
           "MIT licence, (c) 2022 ellandetang (ellandetang/PhotoFoil); LICENSE kept with it"),
    RefSet("tyto-16x5.4", False, "no licence to redistribute"),
    RefSet("enac-flight-a", False, "no licence to redistribute"),
)
SETS: dict[str, RefSet] = {s.name: s for s in _SETS}
#: the set names, carried first
NAMES: tuple[str, ...] = tuple(SETS)


class ReferenceDataMissing(BenchctlError):
    """A reference set that is neither in the project nor under ``$BENCHCTL_REFDATA``."""


class ReferenceDataCorrupt(BenchctlError):
    """A reference file missing from its set or whose SHA-256 is not its ``SHA256SUMS``'s."""


def _set(name: str) -> RefSet:
    try:
        return SETS[name]
    except KeyError:
        raise ValueError(f"unknown reference data set {name!r} (known: "
                         f"{', '.join(NAMES)})") from None


def carried(name: str) -> bool:
    """Whether the project carries a copy of the set.

    Parameters
    ----------
    name : str
        One of :data:`NAMES`.

    Returns
    -------
    bool
        True for a set installed with the package, False for one kept outside it.

    Raises
    ------
    ValueError
        For a name that is not one of :data:`NAMES`.
    """
    return _set(name).carried


def path(name: str) -> Path:
    """The folder of a reference set.

    Parameters
    ----------
    name : str
        One of :data:`NAMES`.

    Returns
    -------
    pathlib.Path
        The packaged folder for a carried set (whatever ``$BENCHCTL_REFDATA`` says); else
        ``$BENCHCTL_REFDATA/<name>``.

    Raises
    ------
    ReferenceDataMissing
        For a set kept outside the project when ``$BENCHCTL_REFDATA`` is unset or has no
        folder of that name; the message names the set, its licence and how to get it.
    ValueError
        For a name that is not one of :data:`NAMES`.
    """
    s = _set(name)
    if s.carried:
        return PACKAGED / name
    root = os.environ.get(ENV)
    if root and (Path(root) / name).is_dir():
        return Path(root) / name
    where = f"{ENV} is not set" if not root else f"{ENV}={root} has no {name}/"
    raise ReferenceDataMissing(
        f"{name} is not in the project ({s.licence}): set {ENV} to a folder holding it, "
        f"e.g. ../shared/data ({where})")


def _read_sums(folder: Path) -> list[tuple[str, str]]:
    """``(sha256, file name)`` pairs of ``folder/SHA256SUMS`` (``sha256sum``'s format)."""
    sums = folder / SUMS
    try:
        lines = sums.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ReferenceDataCorrupt(f"{sums}: cannot read it ({exc.strerror or exc})") from exc
    pairs = []
    for k, line in enumerate(lines, 1):
        if not line.strip():
            continue
        digest, sep, fname = line.partition(" ")
        if not sep or len(digest) != 64:
            raise ReferenceDataCorrupt(f"{sums} line {k}: not '<sha256>  <file>'")
        pairs.append((digest.lower(), fname.strip().lstrip("*")))
    return pairs


def verify(name: str, folder: Path | None = None) -> list[str]:
    """Check a set's files against its ``SHA256SUMS`` (hashlib's SHA-256).

    Parameters
    ----------
    name : str
        One of :data:`NAMES`.
    folder : pathlib.Path, optional
        The folder to check; by default :func:`path` of the set.

    Returns
    -------
    list of str
        The names of the files checked, in the order of ``SHA256SUMS``.

    Raises
    ------
    ReferenceDataCorrupt
        Naming the first file that is missing or whose digest differs (or a ``SHA256SUMS``
        that cannot be read or is empty).
    ReferenceDataMissing
        As :func:`path`, when ``folder`` is not given.
    """
    _set(name)
    folder = path(name) if folder is None else Path(folder)
    pairs = _read_sums(folder)
    if not pairs:
        raise ReferenceDataCorrupt(f"{folder / SUMS}: lists no file")
    for digest, fname in pairs:
        f = folder / fname
        try:
            actual = hashlib.sha256(f.read_bytes()).hexdigest()
        except OSError as exc:
            raise ReferenceDataCorrupt(f"{f}: {name} file missing or unreadable "
                                       f"({exc.strerror or exc})") from exc
        if actual != digest:
            raise ReferenceDataCorrupt(f"{f}: SHA-256 {actual} is not {digest} of {name}'s "
                                       f"{SUMS} (the file was changed)")
    return [fname for _, fname in pairs]
