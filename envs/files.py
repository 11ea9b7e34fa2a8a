"""Reading a user's text file: one set of clear errors for every kind of file.

Maps, scenarios, LoRR problems, configurations, regression scenarios and
baselines are all read through ``read_text``, so each says the same thing
for the same mistake: no such file, a folder where a file was expected, a
file that cannot be read, or a byte that is not UTF-8 (with its line). A
byte-order mark at the start is dropped, as editors on Windows write one.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["read_text"]


def read_text(path: str | Path, what: str, kind: str, error: type[Exception]) -> str:
    """The text of the ``what`` file (map, scenario, problem, configuration...)
    at ``path``, in UTF-8, without a byte-order mark. Raises ``error`` naming
    the file, and the line of a byte that is not UTF-8, where it cannot be
    read as ``kind`` text (map, JSON, TOML...).

    >>> read_text("nowhere.map", "map", "map", ValueError)
    Traceback (most recent call last):
    ...
    ValueError: nowhere.map: no such map file
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise error(f"{path}: a folder, not a {what} file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} file ({exc.strerror or exc})") from None
    try:
        return raw.decode("utf-8").removeprefix("\ufeff")  # a byte-order mark is not part of the text
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise error(f"{path}: line {line}: not a {kind} text file (byte {exc.start} is not UTF-8)") from None
