"""``recover``: every complete message of a damaged recording, in a new, valid file.

A file cut off mid-write (the process was killed) has no summary, and
``mcap``'s seeking reader fails on it. ``recover`` walks the file's records
by their framing instead and keeps what each one holds: a chunk that is
damaged (its checksum or its compression fails) costs only its own messages,
and the chunks after it are read on.

Example::

    from fleet.logs.recovery import recover
    kept = recover("cut.mcap", "fixed.mcap")
"""

from __future__ import annotations

import io
import mmap
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from fleet.logs._file import MAGIC, file_ends
from fleet.logs._types import CHUNK_SIZE, RecordingError

__all__ = ["recover"]

_CHUNK, _DATA_END = 0x06, 0x0F  # MCAP opcodes
_CHUNK_OP = bytes([_CHUNK])
_RECORD = struct.Struct("<BQ")  # opcode, body length


def recover(path: str | Path, out_path: str | Path, stats: dict | None = None) -> int:
    """Copy every complete message of a damaged recording into a new file.

    Each complete message, with its schema, channel and the metadata, goes to
    ``out_path`` as a valid, indexed file (see the module docstring). A
    complete file is copied whole. ``stats``, if given, receives
    ``damaged_chunks`` (chunks skipped) and ``cut_off`` (the file ends
    mid-record).

    Returns:
        The number of messages kept.

    Raises:
        RecordingError: for a missing or non-MCAP input, or an ``out_path``
            that is the input or cannot be written (a full disk: the partial
            output is removed).
    """
    src, out = Path(path), Path(out_path)
    if file_ends(src)[1] != MAGIC:
        raise RecordingError(f"{path}: not an MCAP file")
    if out.exists() and out.resolve() == src.resolve():
        raise RecordingError(f"{out_path}: would overwrite the file being recovered; choose another output")
    existed = out.exists()
    try:
        dst = open(out, "wb")  # closed below
    except OSError as exc:
        raise RecordingError(f"{out_path}: cannot write the recovered file ({exc.strerror or exc})") from None
    try:
        with open(src, "rb") as fp, dst, mmap.mmap(fp.fileno(), 0, access=mmap.ACCESS_READ) as data:
            copy = _Copy(Writer(dst, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD,
                                index_types=IndexType.ALL))
            copy.run(data)
    except OSError as exc:  # the output's disk is full: no half file is left where there was none
        if not existed:
            out.unlink(missing_ok=True)
        raise RecordingError(f"{out_path}: cannot write the recovered file ({exc.strerror or exc})") from None
    if stats is not None:
        stats.update(damaged_chunks=copy.damaged, cut_off=copy.cut_off)
    return copy.kept


def _records(data: Any) -> Iterator[tuple[int, bytes | None]]:
    """The top-level records of an MCAP file's bytes, by their framing:
    ``(opcode, record bytes)``; a record whose length runs past the end ends
    the walk. Where the framing itself is broken (an opcode that cannot be),
    the next chunk whose length fits in the file is searched for, and
    ``(-1, None)`` marks the bytes skipped."""
    pos, n = len(MAGIC), len(data)

    def fits(at: int) -> bool:
        return at + _RECORD.size <= n and at + _RECORD.size + _RECORD.unpack_from(data, at)[1] <= n

    while pos + _RECORD.size <= n:
        op, length = _RECORD.unpack_from(data, pos)
        end = pos + _RECORD.size + length
        if 0x01 <= op <= 0x10:
            if end > n:
                return  # cut off mid-record: the end of what was written
            yield op, bytes(data[pos:end])
            pos = end
            continue
        found = data.find(_CHUNK_OP, pos + 1)  # broken framing: the next plausible chunk
        while found >= 0 and not fits(found):
            found = data.find(_CHUNK_OP, found + 1)
        yield -1, None
        if found < 0:
            return
        pos = found


class _Copy:
    """The records of a damaged file, copied into ``writer``: schemas and
    channels under new ids, each message whose channel (and schema) survived."""

    def __init__(self, writer: Writer) -> None:
        self.writer = writer
        self.started = False
        self.schemas: dict[int, int] = {}  # id in the damaged file -> id in the copy
        self.channels: dict[int, int] = {}
        self.kept = self.damaged = 0
        self.cut_off = False

    def run(self, data: Any) -> None:
        """Copy the records of the file's bytes ``data``, then finish the copy."""
        for op, record_bytes in _records(data):
            if op == _DATA_END:
                break  # the summary after it repeats what the data section holds
            if record_bytes is None:
                self.damaged += 1
                continue
            inner = []
            try:
                for record in StreamReader(io.BytesIO(MAGIC + record_bytes), validate_crcs=True).records:
                    inner.append(record)
            except EndOfFile:  # the one record read whole: the stream ends where a file would go on
                pass
            except Exception:  # a damaged record (a chunk's checksum or compression): only its own steps
                self.damaged += op == _CHUNK
                continue
            for record in inner:
                self._add(record)
        else:
            self.cut_off = True
        if not self.started:
            self.writer.start()
        self.writer.finish()

    def _add(self, record: Any) -> None:
        writer = self.writer
        if isinstance(record, Header):
            writer.start(profile=record.profile, library=record.library)
            self.started = True
            return
        if not self.started:
            writer.start()
            self.started = True
        if isinstance(record, Schema) and record.id not in self.schemas:
            self.schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
        elif isinstance(record, Channel) and record.id not in self.channels:
            if record.schema_id != 0 and record.schema_id not in self.schemas:
                return  # its schema was lost: its messages cannot be decoded
            self.channels[record.id] = writer.register_channel(
                record.topic, record.message_encoding, self.schemas.get(record.schema_id, 0), dict(record.metadata)
            )
        elif isinstance(record, Message) and record.channel_id in self.channels:
            writer.add_message(self.channels[record.channel_id], record.log_time, record.data,
                               record.publish_time, record.sequence)
            self.kept += 1
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Attachment):
            writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
