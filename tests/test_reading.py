"""Recordings read back by the project's own reader (``iter_steps``,
``inspect``), and what faults leave: a valid file after an exception or a
Ctrl-C, and ``recover`` for a file cut off or damaged.

The oracle is the hand-written run of ``tests/recordings.py`` and ``mcap``'s
own reader: chunk boundaries are read off the file's chunk indexes.
"""

from __future__ import annotations

import json
import re
import signal

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from fleet.envs.errors import FleetError
from fleet.logs import Recorder, RecordingError, RobotState, inspect, iter_steps, read_metadata, read_warehouse
from fleet.logs.reader import recover
from fleet.planners.validate import validate_paths
from tests.recordings import MAP, METRICS, RUN, chunk_messages, long_run, write_run


@pytest.fixture
def run_file(tmp_path):
    return write_run(tmp_path / "run.mcap")


# ------------------------------------------------------------ the project's reader
def test_iter_steps_gives_back_what_was_recorded(run_file):
    steps = list(iter_steps(run_file))
    assert [s.step for s in steps] == [s for s, *_ in RUN]
    for got, (step, robots, events, routes) in zip(steps, RUN, strict=True):
        assert got.time_ns == step * 250_000_000
        assert got.robots == tuple(RobotState(*r) for r in robots)
        assert got.metrics == {"tasks_completed": step // 2, "throughput": step / 4, "waiting": step % 2,
                               "collisions": 0}
        assert got.events == tuple(events)
        want = {k: tuple(v) for k, v in (routes or {}).items()}
        if step == 2:
            want["robot_2"] = ()  # its route was deleted as it left
        assert got.routes == want
    assert read_warehouse(run_file).content_hash == MAP.content_hash


def test_inspect_passes_a_good_file(run_file):
    report = inspect(run_file)
    assert report.ok, report.failed
    assert [c.name for c in report.checks] == ["schemas", "time order", "timestamps", "one message per step", "map",
                                               "conflicts"]
    assert (report.steps, report.first_step, report.last_step) == (6, 0, 5)
    assert report.robots == ("robot_0", "robot_1", "robot_2")
    assert (report.start_ns, report.end_ns) == (0, 5 * 250_000_000)
    assert report.last_metrics == {"tasks_completed": 2, "throughput": 1.25, "waiting": 1, "collisions": 0}
    assert {t.topic: t.messages for t in report.topics}["/scene"] == 6
    assert report.metadata["map"] == "tiny"
    assert inspect(run_file, validate=validate_paths).ok
    assert "[ok] conflicts" in str(report) and json.dumps(report.to_dict())


@pytest.mark.parametrize(
    "second, reason",
    [
        # two robots on one cell at step 1
        ([("robot_0", 1, 2, "to_pick", None), ("robot_1", 1, 2, "to_pick", None)],
         r"^robot_0 and robot_1 are both at \(1, 2\) at step 1$"),
        # a head-on swap between step 0 and step 1
        ([("robot_0", 1, 3, "to_pick", None), ("robot_1", 1, 2, "to_pick", None)],
         r"^robot_0 and robot_1 swap cells \(1, 2\) and \(1, 3\) between step 0 and step 1$"),
        # a jump of two cells
        ([("robot_0", 3, 1, "to_pick", None), ("robot_1", 1, 3, "to_pick", None)],
         r"^robot_0 jumps from \(1, 2\) to \(3, 1\) between step 0 and step 1$"),
    ],
)
def test_inspect_names_the_first_conflict(tmp_path, second, reason):
    first = [("robot_0", 1, 2, "to_pick", None), ("robot_1", 1, 3, "to_pick", None)]
    path = write_run(tmp_path / "bad.mcap", [(0, first, [], None), (1, second, [], None)])
    report = inspect(path)
    assert [c.name for c in report.failed] == ["conflicts"]
    assert re.match(reason, report.failed[0].reason), report.failed[0].reason
    assert "[FAILED] conflicts" in str(report)


def test_inspect_with_the_plan_validator_names_steps_not_t(tmp_path):
    run = [(0, [("robot_0", 1, 1, "to_pick", None), ("robot_1", 1, 3, "to_pick", None)], [], None),
           (1, [("robot_0", 1, 2, "to_pick", None), ("robot_1", 1, 3, "to_pick", None)], [], None),
           # robot_2 joins at step 2, onto robot_1's cell
           (2, [("robot_0", 1, 2, "to_pick", None), ("robot_1", 1, 3, "to_pick", None),
                ("robot_2", 1, 3, "to_pick", None)], [], None)]
    path = write_run(tmp_path / "bad.mcap", run)
    (failed,) = inspect(path, validate=validate_paths).failed
    assert failed.name == "conflicts"
    assert failed.reason == "robot_1 and robot_2 are both at (1, 3) at step 2"
    (failed,) = inspect(path).failed
    assert failed.reason == "robot_1 and robot_2 are both at (1, 3) at step 2"


def test_a_robot_leaving_is_not_parked_by_the_validator(run_file):
    # robot_2 left at step 2 from (3, 4), and robot_1 drove onto (3, 4) at step 2
    assert inspect(run_file, validate=validate_paths).ok


# ------------------------------------------------------------ faults
@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt()])
def test_an_exception_inside_the_run_still_closes_a_valid_file(tmp_path, error):
    path = tmp_path / "run.mcap"
    with pytest.raises(type(error)), Recorder(path, MAP) as rec:
        for step, robots, events, routes in RUN[:3]:
            rec.step(step, [RobotState(*r) for r in robots], METRICS, events, routes)
        raise error
    assert rec.closed
    report = inspect(path)
    assert report.ok, report.failed
    assert report.last_step == 2
    last = list(iter_steps(path))[-1]
    stop = last.events[-1]
    assert (stop.kind, stop.robot) == ("interrupted", "")
    assert stop.level == ("warning" if isinstance(error, KeyboardInterrupt) else "error")
    assert type(error).__name__ in stop.message and "after step 2" in stop.message


def test_ctrl_c_during_a_write_waits_for_the_step_to_be_whole(tmp_path):
    path = tmp_path / "run.mcap"
    rec = Recorder(path, MAP)
    add = rec._writer.add_message
    calls = []

    def interrupted_add(*args):  # the signal arrives after the step's first message
        calls.append(args[0])
        add(*args)
        if len(calls) == 1:
            signal.raise_signal(signal.SIGINT)

    rec._writer.add_message = interrupted_add
    with pytest.raises(KeyboardInterrupt), rec:
        step, robots, events, routes = RUN[0]
        rec.step(step, [RobotState(*r) for r in robots], METRICS, events, routes)
    assert len(calls) > 3  # the whole step was written before the interrupt surfaced
    report = inspect(path)
    assert report.ok, report.failed
    assert {t.topic: t.messages for t in report.topics}["/fleet/metrics"] == 1
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_long_run_is_consistent(tmp_path):
    path = write_run(tmp_path / "long.mcap", long_run(), chunk_size=1024)
    assert inspect(path).ok


def test_a_truncated_file_is_recovered_up_to_its_last_complete_chunk(tmp_path):
    path = write_run(tmp_path / "run.mcap", long_run(), chunk_size=1024)
    data = path.read_bytes()
    chunks = chunk_messages(path)
    assert len(chunks) >= 5
    (end0, _), (end1, _), (end2, _) = chunks[:3]
    cuts = [12, 60, end0 - 7, end0, end0 + 3, end1 + 40, (end1 + end2) // 2, chunks[-1][0], len(data) - 100,
            len(data) - 1]
    for cut in cuts:
        cut_path = tmp_path / f"cut-{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        truncated = rf"^{cut_path}: truncated at byte {cut}; run fleet inspect --recover$"
        with pytest.raises(RecordingError, match=truncated):
            inspect(cut_path)
        out = tmp_path / f"recovered-{cut}.mcap"
        kept = recover(cut_path, out)
        assert kept == sum(n for end, n in chunks if end <= cut), cut
        with open(out, "rb") as fp:  # a valid, indexed file
            reader = make_reader(fp)
            assert reader.get_summary().statistics.message_count == kept
            assert len(list(reader.iter_messages())) == kept
        report = inspect(out)
        assert report.messages == kept
        if kept:  # whole steps, the metadata, the map: every check passes
            assert report.ok, (cut, report.failed)
            assert report.metadata["map_hash"] == MAP.content_hash
    # a complete file is copied whole
    assert recover(path, tmp_path / "copy.mcap") == sum(n for _, n in chunks)


def test_make_reader_alone_fails_on_a_truncated_file(tmp_path):
    # why recover streams: the seeking reader looks for the footer and finds garbage
    path = write_run(tmp_path / "run.mcap", long_run(), chunk_size=1024)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with open(cut, "rb") as fp, pytest.raises(McapError):  # typically "record has length ... exceeds limit"
        list(make_reader(fp).iter_messages())


# ------------------------------------------------------------ bad input
def test_reading_bad_files_names_the_file_and_the_problem(tmp_path):
    missing = tmp_path / "none.mcap"
    with pytest.raises(RecordingError, match=rf"^{missing}: no such recording file$"):
        inspect(missing)
    text = tmp_path / "run.mcap"
    text.write_text("hello, world\n")
    for call in (inspect, iter_steps, read_metadata, lambda p: recover(p, tmp_path / "out.mcap")):
        with pytest.raises(RecordingError, match=rf"^{text}: not an MCAP file$"):
            result = call(text)
            list(result) if not isinstance(result, int) else None
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(RecordingError, match=r"empty.mcap: not an MCAP file \(it is empty\)$"):
        inspect(empty)
    with pytest.raises(RecordingError, match=r"a folder, not a recording file"):
        inspect(tmp_path)
    good = write_run(tmp_path / "good.mcap")
    with pytest.raises(RecordingError, match=r"would overwrite the file being recovered"):
        recover(good, good)
    assert issubclass(RecordingError, FleetError)


def test_a_damaged_chunk_is_reported_not_crashed_on(tmp_path):
    path = write_run(tmp_path / "run.mcap", long_run(), chunk_size=1024)
    (end0, _), (end1, _) = chunk_messages(path)[:2]
    data = bytearray(path.read_bytes())
    data[(end0 + end1) // 2] ^= 0xFF  # one flipped byte inside the second chunk's compressed data
    path.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=rf"^{path}: corrupt MCAP file \(.*\); run fleet inspect --recover$"):
        inspect(path)
    out = tmp_path / "recovered.mcap"
    assert recover(path, out) == chunk_messages(out)[0][1]  # the first chunk, up to the damage
    assert inspect(out).ok


