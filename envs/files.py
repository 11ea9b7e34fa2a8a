"""Reading a user's text file: one set of clear errors for every kind of file.

Maps, scenarios, LoRR problems, configurations, regression scenarios and
baselines are all read through ``read_text`` (JSON objects through ``read_json_object``), so each says the same thing
for the same mistake: no such file, a folder where a file was expected, a
FIFO or device (which would block or never end: ``/dev/zero``), a file
larger than ``MAX_BYTES``, a file that cannot be read, a byte that is not
UTF-8 (with its line), or JSON nested too deeply to decode. A byte-order
mark at the start is dropped, as editors on Windows write one.
"""

from __future__ import annotations

import contextlib
import json
import stat
from collections.abc import Iterator
from pathlib import Path

__all__ = ["MAX_BYTES", "file_errors", "read_json_object", "read_text"]

#: The largest input file read (1 GiB): the LoRR Test Rounds' largest problem files are a few MB.
MAX_BYTES = 1 << 30

_KINDS = {stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a character device", stat.S_IFBLK: "a block device",
          stat.S_IFSOCK: "a socket"}


@contextlib.contextmanager
def file_errors(path: str | Path, what: str, error: type[Exception]) -> Iterator[None]:
    """Reading the ``what`` file at ``path`` in this block: a missing file, a
    folder or a file that cannot be read becomes ``error``, naming the file.

    >>> with file_errors("nowhere.mcap", "recording", ValueError):
    ...     open("nowhere.mcap", "rb")
    Traceback (most recent call last):
    ...
    ValueError: nowhere.mcap: no such recording file
    """
    try:
        yield
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise error(f"{path}: a folder, not a {what} file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} file ({exc.strerror or exc})") from None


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
    with file_errors(path, what, error):
        mode, size = _kind_and_size(path)
        if stat.S_ISDIR(mode):
            raise IsADirectoryError
        if not stat.S_ISREG(mode):
            raise error(f"{path}: {_KINDS.get(stat.S_IFMT(mode), 'not a regular file')}, not a {what} file")
        if size > MAX_BYTES:
            raise error(f"{path}: {size / 2**30:.1f} GiB, larger than any {what} file read here "
                        f"({MAX_BYTES / 2**30:.0f} GiB at most)")
        try:
            raw = path.read_bytes()
        except MemoryError:
            raise error(f"{path}: {size / 2**20:.0f} MiB, more than this machine's memory holds") from None
    try:
        return raw.decode("utf-8").removeprefix("\ufeff")  # a byte-order mark is not part of the text
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise error(f"{path}: line {line}: not a {kind} text file (byte {exc.start} is not UTF-8)") from None


def _kind_and_size(path: Path) -> tuple[int, int]:
    """The file's type bits and size, from ``os.stat`` (following links)."""
    st = path.stat()
    return st.st_mode, st.st_size


def read_json_object(path: str | Path, what: str, holding: str, error: type[Exception]) -> tuple[dict, str]:
    """The JSON object in the ``what`` file at ``path`` (an object of ``holding``,
    for messages), and the file's text (to find a key's line). Raises ``error``
    as ``read_text`` does, and naming the line and column of bad JSON, or what
    the file holds when it is not a JSON object.

    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "p.json"
    >>> _ = path.write_text("[1, 2]")
    >>> try:
    ...     read_json_object(path, "problem", "problem keys", ValueError)
    ... except ValueError as exc:
    ...     print(str(exc).removeprefix(f"{path}: "))
    expected a JSON object of problem keys, got a list
    """
    text = read_text(path, what, "JSON", error)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{path}: line {exc.lineno}, column {exc.colno}: bad JSON ({exc.msg})") from None
    except RecursionError:
        raise error(f"{path}: JSON nested too deeply to read (arrays or objects thousands deep)") from None
    if not isinstance(data, dict):
        raise error(f"{path}: expected a JSON object of {holding}, got a {type(data).__name__}")
    return data, text
