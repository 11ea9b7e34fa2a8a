"""The files a run writes, checked before the work starts.

``output_path`` refuses an output that is one of the run's inputs, a folder
where a file is meant, or a place that cannot be written, and makes its
folder; ``write_safely`` turns a failed write (a full disk) into one clear
line and leaves no half-written file behind.
"""

from __future__ import annotations

import os
from pathlib import Path

from fleet.envs.errors import FleetError

__all__ = ["output_path", "same_file", "write_safely"]


def same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def output_path(text: str, option: str, inputs: dict[str, Path] | None = None, folder: bool = False) -> Path:
    """The path of an output file (or ``folder``), checked before the work
    starts: not one of the run's ``inputs`` (option -> file), not a folder
    where a file is meant (nor a file where a folder is), and its parent folder
    made if it is missing. A ``FleetError`` names the option and the path."""
    path = Path(text)
    for given, source in (inputs or {}).items():
        if source is not None and same_file(path, Path(source)):
            raise FleetError(f"{option} {text}: that is the {given} file of this run; write to another file")
    if folder:
        if path.exists() and not path.is_dir():
            raise FleetError(f"{option} {text}: a file, not a folder")
    elif path.is_dir():
        raise FleetError(f"{option} {text}: a folder, not a file")
    parent = path if folder else path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FleetError(f"{option} {text}: cannot make the folder {parent} ({exc.strerror or exc})") from None
    if not os.access(parent, os.W_OK):
        raise FleetError(f"{option} {text}: the folder {parent} is not writable")
    if not folder and not path.exists():  # can a file be made here? (root passes os.access everywhere)
        try:
            path.open("ab").close()
        except OSError as exc:
            raise FleetError(f"{option} {text}: cannot write there ({exc.strerror or exc})") from None
        path.unlink(missing_ok=True)
    return path


def write_safely(path: Path, option: str, what: str, write):
    """``write(path)`` and what it returns, with an ``OSError`` (a full disk) as a
    ``FleetError`` and no half-written file left behind where there was none before."""
    existed = path.exists()
    try:
        return write(path)
    except OSError as exc:
        if not existed and path.is_file():
            path.unlink(missing_ok=True)
        raise FleetError(f"{option} {path}: cannot write {what} ({exc.strerror or exc})") from None
