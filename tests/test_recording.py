"""Recordings: written by ``logs.Recorder``, read back with ``mcap``'s own reader.

The oracle is the file format, not the project's reader: messages are decoded
with ``mcap.reader.make_reader``, the protobuf decoder factory of
``mcap_protobuf`` and plain ``json``, and the JSON topics are validated with
``jsonschema`` against the schemas stored in the file itself. The expected
values are read off the hand-written run of ``tests/recordings.py``.
"""

from __future__ import annotations

import json
from importlib import resources
from importlib.metadata import version

import jsonschema
import numpy as np
import pytest
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.reader import make_reader

from fleet.config import RunConfig
from fleet.envs.maps import Kind, load_map, parse_map
from fleet.logs import Event, Recorder, RecordingError, RobotState, inspect, iter_steps, read_metadata
from tests.recordings import DRAWN, MAP, METRICS, RUN, H, W, by_topic, ns, read_all, write_run
from tests.recordings import chunk_messages as chunk_messages  # tests/test_bad_input.py imports these from here
from tests.recordings import long_run as long_run


@pytest.fixture
def run_file(tmp_path):
    return write_run(tmp_path / "run.mcap")


# ------------------------------------------------------------ topics and schemas
def test_every_topic_has_its_well_known_schema_and_encoding(run_file):
    # The contract: Foxglove's protobuf messages for what it draws, JSON Schema for the project's own topics.
    protobuf = {"/map": "foxglove.Grid", "/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate",
                "/routes": "foxglove.SceneUpdate", "/fleet/events": "foxglove.Log",
                "/fleet/congestion": "foxglove.Grid"}
    json_schema = {"/fleet/robots": "fleet.RobotStates", "/fleet/metrics": "fleet.Metrics"}
    want = {topic: (name, "protobuf", "protobuf") for topic, name in protobuf.items()}
    want.update({topic: (name, "jsonschema", "json") for topic, name in json_schema.items()})
    with open(run_file, "rb") as fp:
        summary = make_reader(fp).get_summary()
    got = {}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        got[ch.topic] = (schema.name, schema.encoding, ch.message_encoding)
        if schema.encoding == "protobuf":  # the descriptor set defines the named message
            fds = FileDescriptorSet.FromString(schema.data)
            assert any(f"{f.package}.{m.name}" == schema.name for f in fds.file for m in f.message_type)
        else:
            jsonschema.Draft202012Validator.check_schema(json.loads(schema.data))
    assert got == want
    assert summary.statistics.chunk_count >= 1
    assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
    assert all(c.message_index_offsets for c in summary.chunk_indexes)  # full message indexes


def test_messages_per_topic(run_file):
    counts = {}
    for topic, *_ in read_all(run_file):
        counts[topic] = counts.get(topic, 0) + 1
    n = len(RUN)
    events = sum(len(e) for _, _, e, _ in RUN)
    # /routes at steps 0, 2 and 5: robot_2's route is deleted in step 2's message, with robot_1's replan
    assert counts == {"/map": 1, "/tf": 1, "/scene": n, "/routes": 3, "/fleet/robots": n, "/fleet/metrics": n,
                      "/fleet/events": events}


# ------------------------------------------------------------ time
@pytest.mark.parametrize("step_seconds, step_ns", [(0.25, 250_000_000), (0.1, 100_000_000), (2, 2_000_000_000)])
def test_log_publish_and_message_times_are_step_times(tmp_path, step_seconds, step_ns):
    path = write_run(tmp_path / "run.mcap", step_seconds=step_seconds)
    steps = [s for s, *_ in RUN]
    seen_times = set()
    for topic, _, _, msg, decoded in read_all(path):
        t = msg.log_time
        assert isinstance(t, int) and t == msg.publish_time and t % step_ns == 0 and t // step_ns in steps
        seen_times.add(t)
        if topic in ("/fleet/robots", "/fleet/metrics"):
            stamps = [decoded["step"] * step_ns]
        elif topic in ("/scene", "/routes"):
            stamps = [ns(e.timestamp) for e in decoded.entities] + [ns(d.timestamp) for d in decoded.deletions]
        elif topic == "/tf":
            stamps = [ns(tf.timestamp) for tf in decoded.transforms]
        else:
            stamps = [ns(decoded.timestamp)]
        assert stamps and set(stamps) == {t}, topic
    assert seen_times == {s * step_ns for s in steps}


def test_map_and_tf_come_at_the_first_step(run_file):
    (grid_msg, _), = by_topic(run_file, "/map")
    (tf_msg, tf), = by_topic(run_file, "/tf")
    assert grid_msg.log_time == tf_msg.log_time == 0
    (transform,) = tf.transforms
    assert (transform.parent_frame_id, transform.child_frame_id) == ("world", "warehouse")
    # world's origin is the map's centre: the warehouse frame's origin (top-left corner) is at (-W/2, H/2)
    assert (transform.translation.x, transform.translation.y, transform.translation.z) == (-W / 2, H / 2, 0)
    q = transform.rotation
    assert (q.x, q.y, q.z, q.w) == (0, 0, 0, 1)


# ------------------------------------------------------------ /map
def grid_cells(grid):
    """{field name: (H, W) array} in map orientation (row 0 at the top, the grid's last row)."""
    rows = len(grid.data) // grid.row_stride
    raw = np.frombuffer(grid.data, dtype=np.uint8).reshape(rows, grid.row_stride)
    return {f.name: raw[:, f.offset: f.offset + grid.column_count * grid.cell_stride: grid.cell_stride][::-1]
            for f in grid.fields}


def test_the_grid_is_the_map_one_cell_per_metre(run_file):
    (_, grid), = by_topic(run_file, "/map")
    assert grid.frame_id == "warehouse"
    assert grid.column_count == W and len(grid.data) == H * grid.row_stride
    assert (grid.cell_size.x, grid.cell_size.y) == (1.0, 1.0)
    # the grid's corner is the map's bottom-left, so that row 0 is at the top: y from -H to 0
    p, q = grid.pose.position, grid.pose.orientation
    assert (p.x, p.y, p.z) == (0, -H, 0) and (q.x, q.y, q.z, q.w) == (0, 0, 0, 1)
    names = {f.name: f.type for f in grid.fields}
    assert names.keys() == {"red", "green", "blue", "alpha", "kind"}
    assert set(names.values()) == {1}  # UINT8
    np.testing.assert_array_equal(grid_cells(grid)["kind"], MAP.kinds)
    colour = rgba(grid)
    by_kind = {}
    for kind in Kind:
        found = {tuple(int(v) for v in px) for px in colour[MAP.kinds == kind]}
        assert len(found) == 1, f"{kind.name} cells have several colours: {found}"
        by_kind[kind] = found.pop()
    assert len(set(by_kind.values())) == len(Kind), f"kinds share a colour: {by_kind}"
    assert all(c[3] == 255 for c in by_kind.values())


def rgba(grid):
    cells = grid_cells(grid)
    return np.stack([cells[c] for c in ("red", "green", "blue", "alpha")], axis=-1)


def test_inferred_endpoints_are_drawn_as_endpoints(tmp_path, run_file):
    seed = load_map("seed")  # marks no 'e': every aisle cell beside a shelf is a pick endpoint
    assert seed.endpoints_inferred
    with Recorder(tmp_path / "seed.mcap", seed) as rec:
        rec.step(0, [RobotState("robot_0", 3, 9, "to_station", (0, 5))], METRICS)
    (_, grid), = by_topic(tmp_path / "seed.mcap", "/map")
    np.testing.assert_array_equal(grid_cells(grid)["kind"], seed.kinds)  # the kinds as they are ...
    (_, tiny), = by_topic(run_file, "/map")
    endpoint = tuple(rgba(tiny)[MAP.kinds == Kind.ENDPOINT][0])
    colours = rgba(grid)
    for r, c in seed.endpoints:  # ... drawn as the marked endpoints of the tiny map are
        assert tuple(colours[r, c]) == endpoint


# ------------------------------------------------------------ /scene
def colour(c):
    return (round(c.r, 6), round(c.g, 6), round(c.b, 6), round(c.a, 6))


def test_scene_has_one_stable_entity_per_robot_and_deletes_the_departed(run_file):
    scenes = by_topic(run_file, "/scene")
    assert len(scenes) == len(RUN)
    phase_colours: dict[str, set] = {}
    for (_, scene), (step, robots, _, _) in zip(scenes, RUN, strict=True):
        by_id = {e.id: e for e in scene.entities}
        assert sorted(by_id) == sorted(r[0] for r in robots)
        for rid, r, c, phase, _ in robots:
            e = by_id[rid]
            assert e.frame_id == "warehouse" and e.frame_locked  # the warehouse does not move
            assert ns(e.lifetime) == 0  # lasts until replaced or deleted
            (cube,) = e.cubes
            assert (cube.pose.position.x, cube.pose.position.y) == (c + 0.5, -r - 0.5)
            assert cube.size.z > 0 and cube.pose.position.z == cube.size.z / 2
            (text,) = e.texts
            assert text.text == rid and (text.pose.position.x, text.pose.position.y) == (c + 0.5, -r - 0.5)
            assert {kv.key: kv.value for kv in e.metadata} == {"phase": phase}
            phase_colours.setdefault(DRAWN[phase], set()).add(colour(cube.color))
        deleted = [(d.id, d.type) for d in scene.deletions]
        assert deleted == ([("robot_2", 0)] if step == 2 else [])  # MATCHING_ID, once, when it leaves
    assert phase_colours.keys() == set(DRAWN.values())
    assert all(len(v) == 1 for v in phase_colours.values()), phase_colours  # done = parked, collided = crashed
    assert len({next(iter(v)) for v in phase_colours.values()}) == 5  # five distinct colours


def test_routes_are_line_strips_on_replans_and_deleted_with_their_robot(run_file):
    routes = by_topic(run_file, "/routes")
    assert [m.log_time for m, _ in routes] == [0, 2 * 250_000_000, 5 * 250_000_000]
    expected = {s: r for s, _, _, r in RUN if r}
    for (_, update), step in zip(routes, [0, 2, 5], strict=True):
        drawn = {}
        for e in update.entities:
            assert e.frame_id == "warehouse"
            (line,) = e.lines
            assert line.type == 0 and line.thickness > 0  # LINE_STRIP
            drawn[e.id] = [(round(-p.y - 0.5), round(p.x - 0.5)) for p in line.points]
        assert drawn == {k: v for k, v in expected[step].items() if v}
        deleted = sorted(d.id for d in update.deletions)
        assert deleted == {0: [], 2: ["robot_2"], 5: ["robot_1"]}[step]


# ------------------------------------------------------------ JSON topics, events, metadata
def test_json_topics_validate_against_the_schemas_in_the_file(run_file):
    seen = {"/fleet/robots": [], "/fleet/metrics": []}
    for topic, schema, _, _, decoded in read_all(run_file):
        if topic in seen:
            jsonschema.validate(decoded, json.loads(schema.data), cls=jsonschema.Draft202012Validator)
            seen[topic].append(decoded)
    robots = [{"step": s, "robots": [dict(zip(("id", "row", "col", "phase", "goal"), r, strict=True)) for r in rs]}
              for s, rs, _, _ in RUN]
    for want in robots:
        for r in want["robots"]:
            r["goal"] = list(r["goal"]) if r["goal"] is not None else None
    assert seen["/fleet/robots"] == robots
    assert seen["/fleet/metrics"] == [
        {"step": s, "tasks_completed": s // 2, "throughput": s / 4, "waiting": s % 2, "collisions": 0}
        for s, *_ in RUN
    ]


def test_events_are_foxglove_logs_named_after_the_robot(run_file):
    logs = [(m.log_time // 250_000_000, d.level, d.name, d.message) for m, d in by_topic(run_file, "/fleet/events")]
    level = {"info": 2, "warning": 3, "error": 4}
    assert logs == [
        (s, level[e.level], e.robot or "fleet", f"{e.kind}: {e.message}") for s, _, events, _ in RUN for e in events
    ]


def test_metadata_records_map_robots_seed_settings_and_version(run_file):
    with open(run_file, "rb") as fp:
        records = list(make_reader(fp).iter_metadata())
    (meta,) = [r for r in records if r.name == "fleet"]
    assert meta.metadata["map"] == "tiny" and meta.metadata["map_hash"] == MAP.content_hash
    assert meta.metadata["map_shape"] == f"{H}x{W}"
    assert meta.metadata["robots"] == "3" and meta.metadata["seed"] == "7"
    assert json.loads(meta.metadata["scheduler"]) == {"window": 32}
    assert meta.metadata["step_ns"] == "250000000" and float(meta.metadata["step_seconds"]) == 0.25
    assert meta.metadata["fleet_version"] == version("fleet-planner")
    assert read_metadata(run_file) == meta.metadata


def test_recorder_arguments_are_checked(tmp_path):
    with pytest.raises(RecordingError, match=r"step_seconds must be positive"):
        Recorder(tmp_path / "a.mcap", MAP, 0)
    with pytest.raises(RecordingError, match=r"step_seconds must be a number, got 'x'"):
        Recorder(tmp_path / "a.mcap", MAP, "x")
    with pytest.raises(RecordingError, match=r"warehouse must be a Warehouse, got str"):
        Recorder(tmp_path / "a.mcap", "tiny")
    with pytest.raises(RecordingError, match=r"no-such-dir/a.mcap: cannot write the recording"):
        Recorder(tmp_path / "no-such-dir" / "a.mcap", MAP)
    with pytest.raises(RecordingError, match=r"metadata key 'map_hash' is written by the recorder"):
        Recorder(tmp_path / "a.mcap", MAP, metadata={"map_hash": "x"})


@pytest.mark.parametrize(
    "robots, metrics, events, match",
    [
        ([("robot_0", 0, 9, "to_pick", None)], METRICS, (), r"step 1: robot_0 at \(0, 9\) is off the map \(rows 0..4"),
        ([("robot_0", 1.5, 1, "to_pick", None)], METRICS, (), r"step 1: robot_0's cell must be two integers"),
        ([("robot_0", 1, 1, "flying", None)], METRICS, (), r"step 1: robot_0 has unknown phase 'flying'"),
        ([("robot_0", 1, 1, "to_pick", (9, 9))], METRICS, (), r"step 1: robot_0's goal \(9, 9\) is off the map"),
        ([("robot_0", 1, 1, "to_pick", None), ("robot_0", 1, 2, "to_pick", None)], METRICS, (),
         r"step 1: robot robot_0 appears twice"),
        ([], {"throughput": 1.0}, (), r"step 1: metrics lack 'tasks_completed'"),
        ([], dict(METRICS, waiting="3"), (), r"step 1: metric 'waiting' must be a number, got '3'"),
        ([], dict(METRICS, throughput=float("nan")), (), r"step 1: metric 'throughput' is not finite"),
        ([], METRICS, [Event("debug", "", "replan", "x")], r"step 1: event level 'debug' is not one of info"),
        ([], METRICS, [Event("info", "", "Re plan", "x")], r"step 1: event kind must be a snake_case word"),
    ],
)
def test_a_bad_step_is_refused_whole(tmp_path, robots, metrics, events, match):
    path = tmp_path / "run.mcap"
    with Recorder(path, MAP) as rec:
        rec.step(0, [RobotState("robot_0", 1, 1, "to_pick", None)], METRICS)
        with pytest.raises(RecordingError, match=rf"^{path}: {match}"):
            rec.step(1, [RobotState(*r) for r in robots], metrics, events)
        rec.step(1, [RobotState("robot_0", 1, 2, "to_pick", None)], METRICS)  # the step was not half-written
    report = inspect(path)
    assert report.ok and report.steps == 2, report.failed


@pytest.mark.parametrize(
    "routes, match",
    [
        ({"robot_0": [(1, 1), (9, 9)]}, r"step 1: robot_0's route cell \(9, 9\) is off the map"),
        ({"robot_0": None}, r"step 1: robot_0's route must be a list of cells, got None"),
        ([("robot_0", [(1, 1)])], r"step 1: routes must map robot names to paths"),
    ],
)
def test_a_bad_route_is_refused_and_the_scene_is_left_as_it_was(tmp_path, routes, match):
    path = tmp_path / "run.mcap"
    two = [RobotState("robot_0", 1, 1, "to_pick", None), RobotState("robot_1", 3, 1, "to_pick", None)]
    with Recorder(path, MAP) as rec:
        rec.step(0, two, METRICS, routes={"robot_1": [(3, 1), (3, 2)]})
        with pytest.raises(RecordingError, match=rf"^{path}: {match}"):
            rec.step(1, two[:1], METRICS, routes=routes)  # robot_1 would have left here
        rec.step(1, two[:1], METRICS)
    (_, scene), (_, second) = by_topic(path, "/scene")
    assert [d.id for d in second.deletions] == ["robot_1"]  # its deletion was not lost with the bad step
    (_, first), (_, gone) = by_topic(path, "/routes")
    assert [d.id for d in gone.deletions] == ["robot_1"] and not gone.entities
    assert inspect(path).ok


def test_numpy_numbers_are_recorded_as_plain_numbers(tmp_path):
    # what a loop reading the env's observations is likely to hand over
    path = tmp_path / "run.mcap"
    goal = np.array([1, 5], dtype=np.int32)
    with Recorder(path, MAP) as rec:
        rec.step(0, [RobotState("robot_0", np.int64(1), np.int32(2), "to_pick", goal)],
                 {"tasks_completed": np.int64(2), "throughput": np.float32(0.5), "waiting": 0, "collisions": 0},
                 routes={"robot_0": [np.array([1, 2]), (1, 3)]})
    (_, robots), = by_topic(path, "/fleet/robots")
    assert robots == {"step": 0, "robots": [{"id": "robot_0", "row": 1, "col": 2, "phase": "to_pick", "goal": [1, 5]}]}
    (_, metrics), = by_topic(path, "/fleet/metrics")
    assert metrics == {"step": 0, "tasks_completed": 2, "throughput": 0.5, "waiting": 0, "collisions": 0}
    (step,) = iter_steps(path)
    assert step.routes == {"robot_0": ((1, 2), (1, 3))}


def test_steps_must_increase_and_a_closed_recorder_refuses(tmp_path):
    path = tmp_path / "run.mcap"
    rec = Recorder(path, MAP)
    rec.step(3, [], METRICS)
    with pytest.raises(RecordingError, match=r"step 3 cannot be recorded after step 3"):
        rec.step(3, [], METRICS)
    with pytest.raises(RecordingError, match=r"step -1 cannot be recorded"):
        rec.step(-1, [], METRICS)
    rec.close()
    rec.close()  # idempotent
    with pytest.raises(RecordingError, match=rf"^{path}: the recording is closed$"):
        rec.step(4, [], METRICS)


# ------------------------------------------------------------ the layout
def test_the_foxglove_layout_is_importable_and_uses_the_topics():
    layout = json.loads(resources.files("fleet.logs").joinpath("foxglove-layout.json").read_text())
    assert {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"} <= layout.keys()

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    panels = leaves(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])
    kinds = {p.split("!")[0]: layout["configById"][p] for p in panels}
    assert kinds.keys() == {"3D", "Plot", "RosOut"}
    assert {"/map", "/scene", "/routes"} <= {t for t, c in kinds["3D"]["topics"].items() if c["visible"]}
    assert kinds["3D"]["topics"]["/map"]["colorMode"] == "rgba-fields"
    assert kinds["3D"]["followTf"] == "world"
    # throughput (about 6) and waiting robots (about 20) on axes of their own
    plots = {p: [q["value"] for q in layout["configById"][p]["paths"]] for p in panels if p.startswith("Plot!")}
    assert plots == {"Plot!fleetthroughput": ["/fleet/metrics.throughput"],
                     "Plot!fleetwaiting": ["/fleet/metrics.waiting", "/fleet/metrics.orders_waiting"]}
    assert kinds["RosOut"]["topicToRender"] == "/fleet/events"


def test_the_layout_frames_the_map_and_fits_the_task_mode(tmp_path):
    """fleet layout --map M --tasks endpoints: the top-down camera sees the
    whole map (its visible height, 2 distance tan(fovy / 2), covers the map
    and its width at the panel's shape), and no series a run of that mode
    never records."""
    import math

    from fleet.logs.layout import camera, layout, plot

    for rows, cols in ((11, 11), (33, 46), (140, 500)):
        lay = layout(parse_map("\n".join("." * cols for _ in range(rows))), tasks="endpoints")
        cam = camera(lay)
        seen = 2 * cam["distance"] * math.tan(math.radians(cam["fovy"]) / 2)
        assert seen >= rows and seen * 1.6 >= cols and seen <= 1.5 * max(rows, cols / 1.6) + 15, (rows, cols)
        assert [p["value"] for p in plot(lay, "waiting")["paths"]] == ["/fleet/metrics.waiting"]
    assert "/fleet/metrics.orders_waiting" in [p["value"] for p in plot(layout(tasks="pickpack"), "waiting")["paths"]]


def test_congestion_map_is_written_at_the_last_step(tmp_path):
    from foxglove_schemas_protobuf.Grid_pb2 import Grid

    from fleet.envs.maps import load_map
    from fleet.sim import simulate

    path = tmp_path / "run.mcap"
    r = simulate(RunConfig(map="seed", robots=6, steps=60, tasks="endpoints", starts="random", seed=2, record=path))
    with open(path, "rb") as fp:
        msgs = [(m.log_time, m.data) for _, ch, m in make_reader(fp).iter_messages(topics=["/fleet/congestion"])]
    assert len(msgs) == 1 and msgs[0][0] == 60 * 1_000_000_000
    grid = Grid.FromString(msgs[0][1])
    w = load_map("seed")
    assert grid.column_count == w.width and grid.cell_stride == 8 and [f.name for f in grid.fields][-1] == "waits"
    raw = np.frombuffer(grid.data, dtype=np.uint8).reshape(w.height, w.width, 8)[::-1]
    waits = raw[..., 4:].copy().view(np.float32)[..., 0]
    assert np.array_equal(waits, np.array(r.metrics["congestion"], dtype=np.float32))
    assert ((raw[..., 3] > 0) == (waits > 0)).all()  # transparent exactly where nobody waited


def test_recorded_waiting_count_agrees_with_the_robots_drawn_waiting(tmp_path):
    """One definition of waiting: /fleet/metrics' count equals the robots drawn as waiting in
    /fleet/robots at every step of a pickpack run (robots at work on a pick or a drop are not
    waiting), and both equal the run's own waiting share."""
    from fleet.logs import iter_steps
    from fleet.sim import simulate

    path = tmp_path / "run.mcap"
    r = simulate(RunConfig(map="seed", robots=6, steps=150, tasks="pickpack", starts="random", seed=4, record=path))
    steps = list(iter_steps(path))
    drawn = [sum(rb.phase == "waiting" for rb in s.robots) for s in steps]
    counted = [s.metrics["waiting"] for s in steps]
    assert drawn == counted
    working = [sum(rb.phase in ("picking", "dropping") for rb in s.robots) for s in steps]
    assert sum(working) > 0 and sum(counted) > 0  # the run had both, so the two could have disagreed
    share = r.metrics["robot_shares"]["waiting"]
    assert abs(sum(counted[1:]) / (150 * 6) - share) < 1e-12


def test_every_grid_in_the_layout_names_a_field_the_recording_has(tmp_path):
    """Foxglove's grid renderer picks a colour field (and mode) itself when
    the layout names none; every grid topic of the layout names one that the
    recorded grid has, and the map's rgba-fields mode finds the channels it
    reads by name (red, green, blue, alpha). Checked on a real recording."""
    from foxglove_schemas_protobuf.Grid_pb2 import Grid

    from fleet.sim import simulate

    path = tmp_path / "run.mcap"
    simulate(RunConfig(map="seed", robots=4, steps=20, tasks="endpoints", starts="random", record=path))
    fields = {}
    with open(path, "rb") as fp:
        for _, ch, m in make_reader(fp).iter_messages(topics=["/map", "/fleet/congestion"]):
            fields[ch.topic] = [f.name for f in Grid.FromString(m.data).fields]
    layout = json.loads(resources.files("fleet.logs").joinpath("foxglove-layout.json").read_text())
    topics = next(c["topics"] for k, c in layout["configById"].items() if k.startswith("3D"))
    assert {"red", "green", "blue", "alpha"} <= set(fields["/map"]) and topics["/map"]["colorMode"] == "rgba-fields"
    for topic in ("/map", "/fleet/congestion"):
        assert topics[topic]["colorField"] in fields[topic], topic
    assert topics["/fleet/congestion"]["visible"] is False and topics["/fleet/congestion"]["colorMode"] == "colormap"
