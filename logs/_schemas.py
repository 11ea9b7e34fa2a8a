"""JSON Schemas of the project's own topics (``fleet.RobotStates``, ``fleet.Metrics``).

Stored in each recording, so that Foxglove offers their fields in message
paths and any reader can validate the messages against the file itself.
"""

from __future__ import annotations

import json

__all__ = ["METRICS_SCHEMA", "ROBOT_STATES_SCHEMA", "schema_bytes"]

_CELL = {
    "type": "array",
    "items": {"type": "integer", "minimum": 0},
    "minItems": 2,
    "maxItems": 2,
    "description": "(row, col)",
}

ROBOT_STATES_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "fleet.RobotStates",
    "description": "Every robot on the map at one simulation step; cells are (row, col).",
    "type": "object",
    "properties": {
        "step": {"type": "integer", "minimum": 0},
        "robots": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "id": {"type": "string", "description": "the agent's name"},
                    "row": {"type": "integer", "minimum": 0},
                    "col": {"type": "integer", "minimum": 0},
                    "phase": {
                        "type": "string",
                        "enum": ["to_pick", "to_station", "waiting", "parked", "done", "crashed", "collided",
                                 "picking", "dropping", "idle", "delayed", "stopped"],
                    },
                    "goal": {"oneOf": [_CELL, {"type": "null"}]},
                    "heading": {"type": "string", "enum": ["N", "E", "S", "W"],
                                "description": "where the robot faces (turn model only)"},
                    "errand": {"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 3,
                               "maxItems": 3,
                               "description": "tasks of several errands (LoRR 2026): [task id, the errand it is "
                                              "on (1 = the first), errands in the task]"},
                },
                "required": ["id", "row", "col", "phase", "goal"],
                "additionalProperties": False,
            },
        },
    },
    "required": ["step", "robots"],
    "additionalProperties": False,
}

METRICS_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "fleet.Metrics",
    "description": "Fleet figures at one simulation step, for the Plot panel.",
    "type": "object",
    "properties": {
        "step": {"type": "integer", "minimum": 0},
        "tasks_completed": {"type": "integer", "minimum": 0, "description": "tasks finished so far"},
        "throughput": {"type": "number", "description": "tasks finished per step so far"},
        "waiting": {"type": "integer", "minimum": 0, "description": "robots waiting this step"},
        "collisions": {"type": "integer", "minimum": 0, "description": "collisions so far"},
    },
    "required": ["step", "tasks_completed", "throughput", "waiting", "collisions"],
    "additionalProperties": {"type": "number"},
}


def schema_bytes(schema: dict) -> bytes:
    """The schema as stored in the file: compact, key-sorted UTF-8 JSON."""
    return json.dumps(schema, sort_keys=True, separators=(",", ":")).encode()
