"""Protobuf or JSON for the Foxglove topics? A measurement, not a test.

Foxglove reads its well-known schemas (``foxglove.SceneUpdate``, ...) in either
encoding, so the recorder may choose. This script writes the per-step topic
that dominates a recording, ``/scene`` (one cube and one text label per robot,
full state every step), plus the ``/routes`` replans, both ways through the
same ``mcap`` writer settings as the recorder (zstd chunks of 128 KiB), and
prints the time per step and the bytes on disk per robot-step.

Run it from the project root: ``python bench/encoding.py [robots] [steps]``.
The robots random-walk on a 33 x 46 grid (the size of ``kiva-33x46``); about
one robot in 25 replans a 32-cell route each step, and every robot every 16
steps, as the lifelong scheduler does.
"""

from __future__ import annotations

import io
import json
import sys
import time

import numpy as np
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

PHASES = ("to_pick", "to_station", "waiting", "parked", "crashed")
RGB = {"to_pick": (0.2, 0.5, 0.95), "to_station": (0.95, 0.6, 0.1), "waiting": (0.95, 0.85, 0.2),
       "parked": (0.6, 0.6, 0.6), "crashed": (0.85, 0.1, 0.1)}


def walk(robots: int, steps: int, seed: int = 0):
    """Random-walk states: (cells (n, 2), phases (n,), routes {i: [(r, c), ...]}) per step."""
    rng = np.random.default_rng(seed)
    h, w = 33, 46
    cells = np.stack([rng.integers(0, h, robots), rng.integers(0, w, robots)], axis=1)
    phases = rng.integers(0, 2, robots)
    moves = np.array([(-1, 0), (0, 1), (1, 0), (0, -1), (0, 0)])
    for t in range(steps):
        cells = np.clip(cells + moves[rng.integers(0, 5, robots)], 0, (h - 1, w - 1))
        flip = rng.random(robots) < 0.04
        phases = np.where(flip, rng.integers(0, 5, robots), phases)
        who = range(robots) if t % 16 == 0 else np.flatnonzero(flip)
        routes = {}
        for i in who:
            r, c = cells[i]
            route = [(int(r), int(c))]
            for _ in range(31):
                dr, dc = moves[rng.integers(0, 4)]
                r, c = min(max(r + dr, 0), h - 1), min(max(c + dc, 0), w - 1)
                route.append((int(r), int(c)))
            routes[int(i)] = route
        yield t, cells.tolist(), [PHASES[p] for p in phases], routes


def proto_scene(t_ns: int, cells, phases) -> bytes:
    msg = SceneUpdate()
    sec, nsec = divmod(t_ns, 1_000_000_000)
    for i, ((r, c), ph) in enumerate(zip(cells, phases, strict=True)):
        e = msg.entities.add(frame_id="warehouse", id=f"robot_{i}")
        e.timestamp.seconds, e.timestamp.nanos = sec, nsec
        red, green, blue = RGB[ph]
        cube = e.cubes.add()
        cube.pose.position.x, cube.pose.position.y, cube.pose.position.z = c + 0.5, -r - 0.5, 0.25
        cube.pose.orientation.w = 1.0
        cube.size.x, cube.size.y, cube.size.z = 0.8, 0.8, 0.5
        cube.color.r, cube.color.g, cube.color.b, cube.color.a = red, green, blue, 1.0
        text = e.texts.add(billboard=True, font_size=12.0, scale_invariant=True, text=f"robot_{i}")
        text.pose.position.x, text.pose.position.y, text.pose.position.z = c + 0.5, -r - 0.5, 0.7
        text.pose.orientation.w = 1.0
        text.color.r = text.color.g = text.color.b = text.color.a = 1.0
    return msg.SerializeToString()


def proto_routes(t_ns: int, routes) -> bytes:
    msg = SceneUpdate()
    sec, nsec = divmod(t_ns, 1_000_000_000)
    for i, route in routes.items():
        e = msg.entities.add(frame_id="warehouse", id=f"robot_{i}")
        e.timestamp.seconds, e.timestamp.nanos = sec, nsec
        line = e.lines.add(type=0, thickness=0.1)
        line.pose.orientation.w = 1.0
        for r, c in route:
            p = line.points.add()
            p.x, p.y, p.z = c + 0.5, -r - 0.5, 0.05
        line.color.r, line.color.g, line.color.b, line.color.a = 0.3, 0.3, 0.9, 0.6
    return msg.SerializeToString()


def _pose(x: float, y: float, z: float) -> dict:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}


def json_scene(t_ns: int, cells, phases) -> bytes:
    sec, nsec = divmod(t_ns, 1_000_000_000)
    stamp = {"sec": sec, "nsec": nsec}
    entities = []
    for i, ((r, c), ph) in enumerate(zip(cells, phases, strict=True)):
        red, green, blue = RGB[ph]
        x, y = c + 0.5, -r - 0.5
        entities.append({
            "timestamp": stamp, "frame_id": "warehouse", "id": f"robot_{i}",
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
            "cubes": [{"pose": _pose(x, y, 0.25), "size": {"x": 0.8, "y": 0.8, "z": 0.5},
                       "color": {"r": red, "g": green, "b": blue, "a": 1}}],
            "texts": [{"pose": _pose(x, y, 0.7), "billboard": True, "font_size": 12, "scale_invariant": True,
                       "color": {"r": 1, "g": 1, "b": 1, "a": 1}, "text": f"robot_{i}"}],
        })
    return json.dumps({"deletions": [], "entities": entities}, separators=(",", ":")).encode()


def json_routes(t_ns: int, routes) -> bytes:
    sec, nsec = divmod(t_ns, 1_000_000_000)
    stamp = {"sec": sec, "nsec": nsec}
    entities = [{
        "timestamp": stamp, "frame_id": "warehouse", "id": f"robot_{i}",
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
        "lines": [{"type": 0, "pose": _pose(0, 0, 0), "thickness": 0.1, "scale_invariant": False,
                   "points": [{"x": c + 0.5, "y": -r - 0.5, "z": 0.05} for r, c in route],
                   "color": {"r": 0.3, "g": 0.3, "b": 0.9, "a": 0.6}, "colors": [], "indices": []}],
    } for i, route in routes.items()]
    return json.dumps({"deletions": [], "entities": entities}, separators=(",", ":")).encode()


def run(encoding: str, states) -> tuple[float, int]:
    """(ms per step, file bytes) for one encoding over pre-generated states."""
    out = io.BytesIO()
    writer = Writer(out, chunk_size=128 * 1024, compression=CompressionType.ZSTD)
    writer.start()
    if encoding == "protobuf":
        schema = writer.register_schema("foxglove.SceneUpdate", "protobuf",
                                        build_file_descriptor_set(SceneUpdate).SerializeToString())
        scene, routes_of = proto_scene, proto_routes
    else:
        schema = writer.register_schema("foxglove.SceneUpdate", "jsonschema", b"{}")
        scene, routes_of = json_scene, json_routes
    scene_ch = writer.register_channel("/scene", encoding if encoding == "json" else "protobuf", schema)
    routes_ch = writer.register_channel("/routes", encoding if encoding == "json" else "protobuf", schema)
    t0 = time.perf_counter()
    for t, cells, phases, routes in states:
        ns = t * 1_000_000_000
        writer.add_message(scene_ch, ns, scene(ns, cells, phases), ns)
        if routes:
            writer.add_message(routes_ch, ns, routes_of(ns, routes), ns)
    writer.finish()
    return 1000 * (time.perf_counter() - t0) / len(states), len(out.getvalue())


def main(argv: list[str]) -> None:
    robots = int(argv[0]) if argv else 100
    steps = int(argv[1]) if len(argv) > 1 else 1000
    states = list(walk(robots, steps))
    print(f"{robots} robots, {steps} steps, /scene every step + /routes on replans, zstd chunks of 128 KiB")
    for encoding in ("protobuf", "json"):
        best = min(run(encoding, states) for _ in range(3))
        ms, size = best
        print(f"{encoding:9s} {ms:6.3f} ms/step  {size / (robots * steps):6.1f} bytes/robot-step  ({size} bytes)")


if __name__ == "__main__":
    main(sys.argv[1:])
