"""Opening a recording, and decoding its messages: what the reader, ``inspect``
and ``recover`` share.

Every way a file can fail to open says the same thing wherever it is opened:
no such file, a folder, a file that cannot be read, not an MCAP file (no
magic at its start), or one cut off (no magic at its end: ``fleet inspect
--recover`` reads it back).
"""

from __future__ import annotations

import io
import json
import os
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.exceptions import McapError
from mcap.reader import make_reader

from fleet.envs.files import file_errors
from fleet.envs.maps import Cell, Warehouse
from fleet.logs._types import FLEET_WIDE, METADATA_NAME, NS, Event, RecordingError, RobotState

__all__ = [
    "MAGIC",
    "Recording",
    "cell_of",
    "decode_event",
    "decode_robots",
    "decode_routes",
    "file_ends",
    "grid_warehouse",
    "stamp",
]

MAGIC = b"\x89MCAP0\r\n"
_LEVELS = {Log.Level.INFO: "info", Log.Level.WARNING: "warning", Log.Level.ERROR: "error"}
# what mcap's reader raises on damaged bytes (CRC mismatches are ValueErrors)
_CORRUPT = (McapError, struct.error, ValueError, KeyError, EOFError, zstandard.ZstdError)


def file_ends(path: str | Path) -> tuple[int, bytes, bytes]:
    """``(size, the first bytes, the last bytes)`` of a file, as many as the
    MCAP magic has; a ``RecordingError`` naming the file where it cannot be read."""
    with file_errors(path, "recording", RecordingError):
        size = os.path.getsize(path)
        with open(path, "rb") as fp:
            head = fp.read(len(MAGIC))
            if size >= 2 * len(MAGIC):
                fp.seek(-len(MAGIC), io.SEEK_END)
            tail = fp.read(len(MAGIC))
    return size, head, tail


def _check_file(path: str | Path) -> int:
    """Size of an MCAP file that has its magic at both ends; a ``RecordingError`` otherwise."""
    size, head, tail = file_ends(path)
    if size == 0:
        raise RecordingError(f"{path}: not an MCAP file (it is empty)")
    if head != MAGIC[: len(head)]:
        raise RecordingError(f"{path}: not an MCAP file")
    if len(head) < len(MAGIC) or size < 2 * len(MAGIC) or tail != MAGIC:
        raise RecordingError(f"{path}: truncated at byte {size}; run fleet inspect --recover")
    return size


def _int_or_none(text: str | None) -> int | None:
    try:
        return int(text) if text is not None else None
    except ValueError:
        return None


class Recording:
    """An open, complete recording: the mcap reader, its summary and metadata;
    a context manager.

    Raises:
        RecordingError: for a missing, truncated, corrupt or non-MCAP file.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        _check_file(path)
        self.fp: IO[bytes] = open(path, "rb")  # closed by close()
        try:
            self.reader = make_reader(self.fp, validate_crcs=True)
            self.summary = self.reader.get_summary()
            if self.summary is None:
                raise RecordingError(f"{path}: the file has no summary; run fleet inspect --recover")
            self.metadata: dict[str, str] = {}
            for record in self.reader.iter_metadata():
                if record.name == METADATA_NAME:
                    self.metadata.update(record.metadata)
        except RecordingError:
            self.fp.close()
            raise
        except _CORRUPT as exc:
            self.fp.close()
            raise RecordingError(f"{path}: corrupt MCAP file ({exc}); run fleet inspect --recover") from None
        self.step_ns = _int_or_none(self.metadata.get("step_ns"))

    def close(self) -> None:
        self.fp.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def messages(self, topics: Sequence[str] | None = None, log_time_order: bool = True) -> Iterator[Any]:
        """mcap's ``(schema, channel, message)`` of the ``topics`` (all by default)."""
        try:
            yield from self.reader.iter_messages(topics=topics, log_time_order=log_time_order)
        except _CORRUPT as exc:
            raise RecordingError(f"{self.path}: corrupt MCAP file ({exc}); run fleet inspect --recover") from None


# ---------------------------------------------------------------- decoders
def stamp(ts: Any) -> int:
    """A protobuf ``Timestamp`` in nanoseconds."""
    return ts.seconds * NS + ts.nanos


def cell_of(x: float, y: float) -> Cell:
    """The cell whose centre is ``(x, y)`` in the ``warehouse`` frame (the
    inverse of ``fleet.logs._scene.cell_xy``).

    >>> cell_of(9.5, -3.5)
    (3, 9)
    """
    return (int(round(-y - 0.5)), int(round(x - 0.5)))


def decode_robots(data: bytes) -> tuple[int, tuple[RobotState, ...]]:
    """A ``/fleet/robots`` message: its step and the robots' states."""
    msg = json.loads(data)
    robots = tuple(
        RobotState(r["id"], r["row"], r["col"], r["phase"], tuple(r["goal"]) if r["goal"] is not None else None,
                   r.get("heading"), tuple(r["errand"]) if "errand" in r else None)
        for r in msg["robots"]
    )
    return msg["step"], robots


def decode_event(data: bytes) -> Event:
    """A ``/fleet/events`` message as the ``Event`` the recorder was handed."""
    log = Log.FromString(data)
    kind, _, text = log.message.partition(": ")
    return Event(_LEVELS.get(log.level, "info"), "" if log.name == FLEET_WIDE else log.name, kind, text)


def decode_routes(data: bytes) -> dict[str, tuple[Cell, ...]]:
    """A ``/routes`` message: each robot's route, ``()`` for a route removed."""
    msg = SceneUpdate.FromString(data)
    out: dict[str, tuple[Cell, ...]] = {d.id: () for d in msg.deletions}
    for e in msg.entities:
        out[e.id] = tuple(cell_of(p.x, p.y) for line in e.lines for p in line.points)
    return out


def grid_warehouse(grid: Grid, name: str) -> Warehouse:
    """The map held in a ``/map`` grid's ``kind`` field."""
    field_ = next((f for f in grid.fields if f.name == "kind"), None)
    if field_ is None or grid.cell_stride <= 0 or grid.column_count <= 0 or grid.row_stride <= 0:
        raise RecordingError(f"{name}: the /map grid has no kind field")
    width, rows = grid.column_count, len(grid.data) // grid.row_stride
    raw = np.frombuffer(grid.data, dtype=np.uint8)[: rows * grid.row_stride].reshape(rows, grid.row_stride)
    kinds = raw[:, field_.offset : field_.offset + width * grid.cell_stride : grid.cell_stride][::-1]
    return Warehouse(np.ascontiguousarray(kinds), name=name)
