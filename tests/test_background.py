"""The recorder in a second process (``fleet.logs.background``): the same file as
``Recorder`` writes in the loop's thread, errors surfaced, and a complete
file whatever happens to the loop's process. The oracle is the file itself:
its bytes against the in-thread recorder's, and the mcap reader's checks."""

from __future__ import annotations

import multiprocessing
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from fleet.config import RunConfig
from fleet.envs.faults import FaultModel
from fleet.envs.maps import parse_map
from fleet.logs import Event, Recorder, RecordingError, RobotState, inspect, iter_steps, recover
from fleet.logs.background import BackgroundRecorder
from fleet.setup import prepare
from fleet.sim import simulate

MAP = parse_map(
    """\
type octile
height 5
width 8
map
..@@..@@
..@@..@@
..@@..@@
........
........
""",
    name="tiny",
)
METRICS = {"tasks_completed": 0, "throughput": 0.0, "waiting": 0, "collisions": 0}


def shuttle(steps):
    """One robot shuttling along row 3, a route and an event each step."""
    for t in range(steps):
        c = t % 8 if t % 16 < 8 else 15 - t % 16
        yield (t, [RobotState("robot_0", 3, c, "to_pick", (3, 7))], dict(METRICS, tasks_completed=t // 8),
               [Event("info", "robot_0", "replan", f"step {t}")], {"robot_0": [(3, c), (3, 7)]})


RUNS = {
    "endpoints": {"tasks": "endpoints"},
    "pickpack": {"tasks": "pickpack", "order_rate": 900.0},
    "faults": {"tasks": "pickpack", "delay_p": 0.05, "breakdown_mtbf": 40.0, "repair_steps": 6},
    "turn": {"tasks": "endpoints", "motion": "turn"},
    "ticks": {"tasks": "endpoints", "motion": "turn", "agent_counter": 3},
}


@pytest.mark.parametrize("run", RUNS)
def test_the_second_process_writes_the_bytes_the_loop_thread_writes(tmp_path, run):
    # In the loop's thread the recorder is handed RobotStates and events; the
    # second process builds them itself from the env's arrays: the same bytes.
    inline, background = tmp_path / "inline.mcap", tmp_path / "background.mcap"
    settings = {k: v for k, v in RUNS[run].items() if k != "agent_counter"}
    setups = [prepare(RunConfig(robots=6, steps=90, seed=3, record=path, **settings)) for path in (inline, background)]
    runs = [simulate(setup=s.replace(agent_counter=RUNS[run].get("agent_counter", 1)), record_process=(s is setups[1]))
            for s in setups]
    assert runs[0].tasks_completed == runs[1].tasks_completed
    assert inline.read_bytes() == background.read_bytes()
    assert inspect(background).ok


def test_the_recorders_agree_on_every_call_of_their_own(tmp_path):
    paths = [tmp_path / "a.mcap", tmp_path / "b.mcap"]
    for kind, path in zip((Recorder, BackgroundRecorder), paths, strict=True):
        with kind(path, MAP, 0.5, metadata={"robots": 1}, chunk_size=1024) as rec:
            for step, robots, metrics, events, routes in shuttle(30):
                rec.step(step, robots, metrics, events, routes, closed=[(0, 0)] if step == 7 else None)
            rec.congestion([[step % 3 for step in range(8)]] * 5)
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_values_are_taken_when_the_step_is_handed_over(tmp_path):
    # Steps go over in batches; a caller that reuses its dict must not change what was recorded.
    path = tmp_path / "run.mcap"
    metrics = dict(METRICS)
    with BackgroundRecorder(path, MAP) as rec:
        for step, robots, _, events, routes in shuttle(5):
            metrics["tasks_completed"] = step
            rec.step(step, robots, metrics, events, routes)
    assert [s.metrics["tasks_completed"] for s in iter_steps(path)] == [0, 1, 2, 3, 4]


def test_a_bad_value_surfaces_at_a_later_call_and_keeps_the_steps_before_it(tmp_path):
    path = tmp_path / "run.mcap"
    rec = BackgroundRecorder(path, MAP)
    for step, robots, metrics, events, routes in shuttle(20):
        rec.step(step, robots, metrics, events, routes)
    rec.step(20, [RobotState("robot_0", 3, 99, "to_pick", None)], METRICS)
    with pytest.raises(RecordingError, match=r"run\.mcap: step 20: robot_0 at \(3, 99\) is off the map"):
        for step in range(21, 60):
            rec.step(step, [RobotState("robot_0", 3, 1, "to_pick", None)], METRICS)
        rec.close()
    assert rec.closed
    report = inspect(path)
    assert report.ok, report.failed
    assert report.last_step == 19


def test_a_file_that_cannot_be_created_fails_at_once(tmp_path):
    with pytest.raises(RecordingError, match=r"missing/run\.mcap: cannot write the recording \(No such file"):
        BackgroundRecorder(tmp_path / "missing" / "run.mcap", MAP)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_full_disk_is_a_recording_error_not_a_hang():
    with pytest.raises(RecordingError, match=r"/dev/full: "):
        with BackgroundRecorder("/dev/full", MAP) as rec:
            for step, robots, metrics, events, routes in shuttle(400):
                rec.step(step, robots, metrics, events, routes)


def test_an_exception_in_the_loop_is_logged_as_interrupted(tmp_path):
    path = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt), BackgroundRecorder(path, MAP) as rec:
        for step, robots, metrics, events, routes in shuttle(11):
            rec.step(step, robots, metrics, events, routes)
        raise KeyboardInterrupt
    stop = list(iter_steps(path))[-1].events[-1]
    assert (stop.kind, stop.level) == ("interrupted", "warning")
    assert "after step 10 by KeyboardInterrupt" in stop.message


def _record_in_daemon(path, queue):
    rec = BackgroundRecorder(path, MAP)
    for step, robots, metrics, events, routes in shuttle(5):
        rec.step(step, robots, metrics, events, routes)
    rec.close()
    queue.put(rec.in_process)


def test_a_daemonic_process_records_in_its_own_thread(tmp_path):
    ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_record_in_daemon, args=(str(tmp_path / "run.mcap"), queue), daemon=True)
    proc.start()
    assert queue.get(timeout=60) is True
    proc.join(60)
    assert inspect(tmp_path / "run.mcap").ok


def _wait_for_a_whole_file(path, seconds=60.0):
    deadline = time.monotonic() + seconds
    while True:
        try:
            report = inspect(path)
            if report.ok:
                return report
        except RecordingError:
            pass
        assert time.monotonic() < deadline, f"{path} was not finished within {seconds} s"
        time.sleep(0.1)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_a_killed_loop_still_leaves_a_whole_file(tmp_path):
    # The loop's process dies by SIGKILL at step 40 of a recorded run; the writing
    # process sees the pipe close and finishes the file with every step handed over.
    path = tmp_path / "run.mcap"
    script = textwrap.dedent(f"""
        import os, signal
        import fleet.recording as rec
        import fleet.sim as sim
        from fleet.config import RunConfig
        real = rec.RecordingObserver.step
        def step(self, o):
            real(self, o)
            if o.step == 40:
                self.recorder._flush()  # what a batch boundary would have sent
                os.kill(os.getpid(), signal.SIGKILL)
        rec.RecordingObserver.step = step
        sim.simulate(RunConfig(robots=4, steps=200, tasks="endpoints", record={str(path)!r}))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    report = _wait_for_a_whole_file(path)
    assert report.last_step == 40
    stop = list(iter_steps(path))[-1].events[-1]
    assert (stop.kind, stop.level) == ("interrupted", "error")
    assert "ended without closing the recording" in stop.message


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_ctrl_c_to_the_whole_group_stops_the_loop_and_the_file_is_whole(tmp_path):
    # A terminal's Ctrl-C reaches every process of the group: the writer must not die of it.
    path = tmp_path / "run.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "fleet", "simulate", "--robots", "4", "--steps", "100000",
                             "--starts", "random", "--quiet", "--record", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not path.exists() or path.stat().st_size < 200_000:  # some chunks written
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() else ""
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "fleet: interrupted"
    report = inspect(path)
    assert report.ok, report.failed
    stop = list(iter_steps(path))[-1].events[-1]
    assert (stop.kind, stop.level) == ("interrupted", "warning")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX resource limits")
@pytest.mark.parametrize("writer", ["process", "inline"])
def test_a_disk_that_fills_mid_run_is_one_error_line_and_the_steps_before_are_recovered(tmp_path, writer):
    # RLIMIT_FSIZE stands in for a full disk: writes past 300 kB fail (EFBIG), in
    # the loop's process and in the writing process it starts.
    path, fixed = tmp_path / "run.mcap", tmp_path / "fixed.mcap"
    script = textwrap.dedent(f"""
        import resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))
        import fleet.sim
        if {writer == "inline"}:
            real = fleet.sim.simulate
            fleet.sim.simulate = lambda *a, **k: real(*a, **dict(k, record_process=False))
        from fleet.cli import main
        sys.exit(main(["simulate", "--robots", "8", "--steps", "3000", "--starts", "random", "--quiet",
                       "--record", {str(path)!r}]))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    m = re.fullmatch(rf"fleet: error: {re.escape(str(path))}: step (\d+): cannot write the recording "
                     rf"\(File too large\); to read back what was written: fleet inspect {re.escape(str(path))} "
                     r"--recover FIXED\.mcap", line)
    assert m, line
    recover(path, fixed)
    report = inspect(fixed)
    assert report.ok, report.failed
    assert 0 < report.last_step <= int(m.group(1))


@pytest.mark.parametrize("kw", [{"shelves": "block"}, {"motion": "turn", "shelves": "block"},
                                {"faults": FaultModel(delay_p=0.1, breakdown_mtbf=20.0), "shelves": "block"},
                                {"tasks": "endpoints", "collisions": "terminate"}], ids=["grid", "turn", "faults",
                                                                                         "leaving"])
def test_the_env_arrays_give_back_its_infos(kw):
    # what the loop hands the writing process, against the env's own infos, step by step
    from fleet.envs.warehouse_v0 import infos_from_arrays, parallel_env

    env = parallel_env(map="seed", n_robots=6, max_cycles=120, **kw)
    _, infos = env.reset(seed=2)
    rng = np.random.default_rng(2)
    keys = ("goal", "phase", "tasks_completed", "collided", "busy", "delayed", "stopped", "heading")
    steps = 0
    while infos:
        names = list(infos)
        got = infos_from_arrays(env.warehouse, names, env.info_arrays(names))
        assert {a: {k: v for k, v in i.items() if k in keys} for a, i in infos.items()} == got
        if not env.agents:
            break
        _, _, _, _, infos = env.step({a: int(rng.integers(env.n_actions)) for a in env.agents})
        steps += 1
    assert steps >= (3 if "collisions" in kw else 100)  # robots driving into shelves leave the "leaving" run
