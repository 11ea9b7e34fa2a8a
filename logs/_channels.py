"""The file's opening: the ``fleet`` metadata record, the schemas and the channels.

One schema record per schema (``/scene`` and ``/routes`` share
``foxglove.SceneUpdate``) and one channel per topic of ``TOPICS``, in its
order: the protobuf topics carry the descriptor set of their Foxglove message,
the project's own topics the JSON Schemas of ``_schemas``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from importlib.metadata import PackageNotFoundError, version
from typing import IO, Any

from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from fleet.envs.maps import Warehouse
from fleet.logs._schemas import METRICS_SCHEMA, ROBOT_STATES_SCHEMA, schema_bytes
from fleet.logs._types import METADATA_NAME, RESERVED_METADATA, TOPICS, RecordingError

__all__ = ["fleet_version", "run_metadata", "start_file"]

_PROTO = {"/map": Grid, "/tf": FrameTransforms, "/scene": SceneUpdate, "/routes": SceneUpdate, "/fleet/events": Log,
          "/fleet/congestion": Grid}
_JSON = {"/fleet/robots": ROBOT_STATES_SCHEMA, "/fleet/metrics": METRICS_SCHEMA}


def fleet_version() -> str:
    """The installed project's version (``0+unknown`` from an uninstalled tree)."""
    try:
        return version("fleet-planner")  # the distribution's name (the import package is fleet)
    except PackageNotFoundError:
        return "0+unknown"


def run_metadata(path: Any, warehouse: Warehouse, step_seconds: float, step_ns: int,
                 extra: Mapping[str, Any]) -> dict[str, str]:
    """The ``fleet`` metadata record: the map, the step length, the version and
    the caller's ``extra`` (values that are not strings stored as JSON).

    Raises:
        RecordingError: naming ``path``, for a key that is not a string or one
            the recorder writes itself.
    """
    w = warehouse
    meta = {
        "map": w.name,
        "map_hash": w.content_hash,
        "map_shape": f"{w.height}x{w.width}",
        "fleet_version": fleet_version(),
        "step_seconds": repr(step_seconds),
        "step_ns": str(step_ns),
    }
    for key, value in extra.items():
        if not isinstance(key, str):
            raise RecordingError(f"{path}: metadata keys must be strings, got {key!r}")
        if key in RESERVED_METADATA:
            raise RecordingError(f"{path}: metadata key {key!r} is written by the recorder")
        meta[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)
    return meta


def start_file(fp: IO[bytes], metadata: dict[str, str]) -> tuple[Writer, dict[str, int]]:
    """The file's header, metadata, schemas and channels, handed to the OS: the
    writer and the channel id of each topic.

    The writer never closes a chunk by itself (its chunk size is out of reach):
    the recorder does, between two steps, so that every chunk holds whole steps.
    Raises ``OSError`` where the file cannot be written.
    """
    writer = Writer(fp, chunk_size=1 << 40, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
    writer.start(profile="", library=f"fleet/{metadata['fleet_version']} {LIBRARY_IDENTIFIER}")
    writer.add_metadata(METADATA_NAME, metadata)
    channels: dict[str, int] = {}
    schema_ids: dict[str, int] = {}
    for topic, (name, schema_encoding, message_encoding) in TOPICS.items():
        if schema_encoding == "protobuf":
            data = build_file_descriptor_set(_PROTO[topic]).SerializeToString()
        else:
            data = schema_bytes(_JSON[topic])
        if name not in schema_ids:  # /scene and /routes share one schema record
            schema_ids[name] = writer.register_schema(name, schema_encoding, data)
        channels[topic] = writer.register_channel(topic, message_encoding, schema_ids[name])
    fp.flush()
    return writer, channels
