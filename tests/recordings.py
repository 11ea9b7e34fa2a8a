"""A hand-written run for the recording tests, and ``mcap``'s own reader around it.

``RUN`` is recorded by ``write_run``; ``read_all`` decodes a file with
``mcap.reader.make_reader``, the protobuf decoder factory of ``mcap_protobuf``
and plain ``json``, not with the project's reader.
"""

from __future__ import annotations

import json

from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

from fleet.envs.maps import parse_map
from fleet.logs import Event, Recorder, RobotState

# Shelves around the edge and in the middle; one of each other kind of cell.
MAP = parse_map(
    """
@@@@@@@
@e...P@
@.@@@.@
@r...e@
@@@@@@@
""",
    name="tiny",
)
H, W = MAP.shape
METRICS = {"tasks_completed": 0, "throughput": 0.0, "waiting": 0, "collisions": 0}

# (step, robots, events, routes). robot_2 leaves after step 1. Every phase
# the recorder colours appears, and "done" / "collided" as their aliases.
RUN = [
    (
        0,
        [("robot_0", 1, 2, "to_pick", (1, 1)), ("robot_1", 3, 2, "to_station", (1, 5)),
         ("robot_2", 3, 4, "waiting", None)],
        [Event("info", "robot_0", "task_assigned", "pick at (1, 1)"),
         Event("info", "robot_1", "task_assigned", "deliver to (1, 5)")],
        {"robot_0": [(1, 2), (1, 1)], "robot_1": [(3, 2), (3, 3), (3, 3), (3, 4), (3, 5), (2, 5), (1, 5)],
         "robot_2": [(3, 4)]},
    ),
    (1, [("robot_0", 1, 1, "to_pick", (1, 1)), ("robot_1", 3, 3, "to_station", (1, 5)),
         ("robot_2", 3, 4, "waiting", None)], [Event("info", "", "replan", "fleet replanned")], None),
    (2, [("robot_0", 1, 1, "parked", None), ("robot_1", 3, 4, "to_station", (1, 5))],
     [Event("info", "robot_0", "task_finished", "picked at (1, 1)")], {"robot_1": [(3, 4), (3, 5), (2, 5), (1, 5)]}),
    (3, [("robot_0", 1, 1, "done", None), ("robot_1", 3, 5, "to_station", (1, 5))], [], None),
    (4, [("robot_0", 1, 1, "done", None), ("robot_1", 2, 5, "collided", (1, 5))],
     [Event("warning", "robot_1", "collision", "blocked at (2, 5)")], None),
    (5, [("robot_0", 1, 1, "done", None), ("robot_1", 2, 5, "crashed", None)],
     [Event("error", "robot_1", "crash", "crashed at (2, 5)"), Event("warning", "", "deadlock", "jam broken")],
     {"robot_1": []}),
]
DRAWN = {"to_pick": "to_pick", "to_station": "to_station", "waiting": "waiting", "parked": "parked",
         "done": "parked", "crashed": "crashed", "collided": "crashed"}


def write_run(path, run=RUN, step_seconds=0.25, **kwargs):
    with Recorder(path, MAP, step_seconds, metadata={"robots": "3", "seed": 7, "scheduler": {"window": 32}},
                  **kwargs) as rec:
        for step, robots, events, routes in run:
            metrics = dict(METRICS, tasks_completed=step // 2, throughput=step / 4, waiting=step % 2)
            rec.step(step, [RobotState(*r) for r in robots], metrics, events, routes)
    return path


class JsonDecoderFactory(McapDecoderFactory):
    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


def read_all(path):
    """[(topic, schema, channel, message, decoded)] in log-time order, with mcap's own reader."""
    with open(path, "rb") as fp:
        reader = make_reader(fp, decoder_factories=[ProtobufDecoderFactory(), JsonDecoderFactory()])
        return [(m.channel.topic, m.schema, m.channel, m.message, m.decoded_message)
                for m in reader.iter_decoded_messages()]


def by_topic(path, topic):
    return [(msg, decoded) for t, _, _, msg, decoded in read_all(path) if t == topic]


def ns(ts):
    return ts.seconds * 1_000_000_000 + ts.nanos


def long_run(steps=40):
    """Two robots shuttling along rows 1 and 3 (never meeting), one cell per step at most."""
    out = []
    for t in range(steps):
        x = 1 + (t % 8 if t % 16 < 8 else 8 - t % 8) // 2
        out.append((t, [("robot_0", 1, x, "to_pick", (1, 5)), ("robot_1", 3, 6 - x, "to_station", (1, 5))],
                    [Event("info", "robot_0", "replan", f"step {t}")], {"robot_0": [(1, x), (1, 5)]}))
    return out


def chunk_messages(path):
    """[(end offset of the chunk record, messages in it)] of a complete file, from its chunk indexes."""
    with open(path, "rb") as fp:
        reader = make_reader(fp)
        summary = reader.get_summary()
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    out = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        n = sum(ci.message_start_time <= t <= ci.message_end_time for t in times)
        out.append((ci.chunk_start_offset + ci.chunk_length, n))
    assert sum(n for _, n in out) == len(times)  # chunks hold whole steps: time ranges do not overlap
    return out
