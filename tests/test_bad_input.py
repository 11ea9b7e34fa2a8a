"""Every mistake a clear error (issue 14): a table of bad inputs through every
subcommand, each of which must print one line, ``fleet: error: ...`` naming
the bad value, and exit with status 2; and the probes that found hangs, lost
results and silently wrong runs. The oracles are the files themselves (their
bytes, the mcap reader, the CSV rows) and the process's exit status."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fleet.cli import main
from fleet.envs.files import MAX_BYTES
from fleet.logs import inspect, iter_steps

SEED_MAP = "type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n"


@pytest.fixture
def files(tmp_path):
    """Bad (and good) input files, made once per test."""
    f = {}

    def put(name, data):
        path = tmp_path / name
        path.write_bytes(data if isinstance(data, bytes) else data.encode())
        f[name] = str(path)

    put("neg.toml", "robots = 2\nsteps = 5\nseed = -1\n")
    put("lots.toml", "robots = 2\nroute_memory = \"lots\"\n")
    put("delay.toml", "steps = 5\n\ndelay_p = 2\n")
    put("forever.toml", "steps = 100000000000000\n")
    put("binary.toml", bytes(range(128, 256)))
    put("six.toml", "robots = 6\nsteps = 20\nstarts = \"random\"\nrecord = \"none\"\n")
    put("empty.npz", b"")
    put("junk.npz", b"not a zip at all")
    put("v99.scen", "version 99\n0\tseed.map\t11\t11\t9\t3\t5\t0\t8\n")
    put("one.map", "type octile\nheight 1\nwidth 1\nmap\n.\n")
    put("small.map", SEED_MAP)
    put("afile", "x")
    put("dup.scen", "version 1\n0\tseed.map\t11\t11\t9\t3\t5\t0\t8\n0\tseed.map\t11\t11\t9\t3\t9\t3\t0\n")
    put("nomap.scen", "version 1\n0\tnowhere.map\t4\t3\t0\t0\t3\t0\t3\n")
    put("deep.json", "[" * 100_000 + "]" * 100_000)
    os.mkfifo(tmp_path / "fifo.map")  # no writer: reading it would wait for ever
    f["fifo.map"] = str(tmp_path / "fifo.map")
    with open(tmp_path / "huge.json", "wb") as out:  # sparse: larger than the cap, a few bytes on disk
        out.seek(MAX_BYTES)
        out.write(b"}")
    f["huge.json"] = str(tmp_path / "huge.json")
    good = tmp_path / "q.npz"
    assert main(["train", "--map", "seed", "--out", str(good), "--quiet"]) == 0
    data = good.read_bytes()
    put("cut.npz", data[: len(data) // 2])
    flipped = bytearray(data)
    for k in range(len(data) // 3, len(data) // 3 + 40):
        flipped[k] ^= 0xFF
    put("flipped.npz", bytes(flipped))
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["q"] = arrays["q"][:, :7]
    np.savez(tmp_path / "shape.npz", **arrays)
    f["shape.npz"] = str(tmp_path / "shape.npz")
    f["dir"] = str(tmp_path)
    f["good"] = str(good)
    return f


# (arguments, a piece of the one error line); {name} is a file of the fixture
PROBES = [
    # a negative seed, everywhere a seed is given
    (["simulate", "--seed", "-1"], "--seed must be a whole number >= 0, got -1"),
    (["plan", "--map", "seed", "--scen", "{v99.scen}", "--seed", "-1"], "--seed must be a whole number >= 0, got -1"),
    (["simulate", "--config", "{neg.toml}"], "neg.toml: line 3: seed must be a whole number >= 0, got -1"),
    # settings checked against their rules, under the file's name and line, not the flag's
    (["simulate", "--config", "{lots.toml}"], "lots.toml: line 2: route_memory must be a size such as 512M or 2G, "
     "got 'lots'"),
    (["simulate", "--config", "{delay.toml}"], "delay.toml: line 3: delay_p must be a chance between 0 and 1, got 2"),
    (["simulate", "--config", "{forever.toml}"], "forever.toml: line 1: steps must be a whole number from 1 to "
     "100,000,000, got 100000000000000"),
    (["simulate", "--steps", "100000001"], "--steps must be a whole number from 1 to 100,000,000"),
    (["sweep", "--map", "seed", "--route-memory", "lots", "--out", "{dir}/s"], "--route-memory must be a size such"),
    (["sweep", "--map", "seed", "--seeds", "-1", "--out", "{dir}/s"], "--seeds"),
    # damaged table files
    (["route", "--map", "seed", "--from", "3,9", "--table", "{empty.npz}"], "empty.npz: not a readable table file "
     "(an empty file)"),
    (["route", "--map", "seed", "--from", "3,9", "--table", "{cut.npz}"], "cut.npz: not a readable table file "
     "(damaged or cut short: BadZipFile"),
    (["route", "--map", "seed", "--from", "3,9", "--table", "{flipped.npz}"], "flipped.npz: not a readable table"),
    (["route", "--map", "seed", "--from", "3,9", "--table", "{junk.npz}"], "junk.npz: not a Q-table file"),
    (["route", "--map", "seed", "--from", "3,9", "--table", "{shape.npz}"], "shape.npz: its q array has shape "
     "(1, 7, 4)"),
    (["route", "--map", "seed", "--from", "3,9", "--table", "{dir}"], "a folder, not a table file"),
    # configuration files that are not text
    (["simulate", "--config", "{binary.toml}"], "binary.toml: line 1: not a TOML text file (byte 0 is not UTF-8)"),
    (["simulate", "--config", "{dir}"], "a folder, not a configuration file"),
    # outputs that cannot be written
    (["simulate", "--steps", "3", "--record", "/proc/no/such/run.mcap"], "--record /proc/no/such/run.mcap: cannot "
     "make the folder"),
    (["simulate", "--steps", "3", "--record", "/proc/run.mcap"], "--record /proc/run.mcap: cannot write there"),
    (["train", "--map", "seed", "--out", "/proc/q.npz", "--quiet"], "--out /proc/q.npz: cannot write there"),
    (["simulate", "--steps", "3", "--record", "none", "--heatmap", "/proc/h.png"], "--heatmap /proc/h.png: cannot "
     "write there"),
    (["simulate", "--steps", "3", "--record", "none", "--heatmap", "{dir}/h.txt"], "the picture's format comes from "
     "its suffix"),
    (["train", "--map", "seed", "--out", "/proc/no/q.npz", "--quiet"], "--out /proc/no/q.npz: cannot make the "
     "folder"),
    (["sweep", "--map", "seed", "--robots", "2", "--seeds", "0", "--starts", "random", "--out", "{afile}"],
     "afile: a file, not a folder"),
    (["simulate", "--map", "{small.map}", "--tasks", "endpoints", "--record", "{small.map}"],
     "that is the --map file of this run"),
    (["simulate", "--config", "{six.toml}", "--record", "{six.toml}"], "that is the --config file of this run"),
    (["inspect", "{dir}/run.mcap", "--recover", "{dir}/run.mcap"], "that is the RUN.mcap file"),
    # maps that would fail inside the sweep's workers: checked before they start, as simulate checks them
    (["sweep", "--map", "{one.map}", "--robots", "1", "--seeds", "0", "--starts", "random", "--tasks", "endpoints",
      "--out", "{dir}/s"], "a map needs at least two passable cells"),
    (["simulate", "--map", "{one.map}", "--robots", "1", "--tasks", "endpoints", "--record", "none"],
     "a map needs at least two passable cells"),
    (["sweep", "--map", "{small.map}", "--robots", "2", "--seeds", "0", "--starts", "random", "--tasks", "pickpack",
      "--out", "{dir}/s"], "pickpack tasks need packaging stations"),
    # unbounded work
    (["simulate", "--pick-time", "1e9"], "--pick-time 1e+09 is 1e+09 steps of work at 1 s per step; at most 100000"),
    (["simulate", "--drop-time", "2e5", "--step-seconds", "1"], "--drop-time 200000 is 2e+05 steps"),
    (["map", "generate", "--blocks", "100000x100000"], "at most 4,000,000 are generated"),
    # settings the sweep and plan took without a word
    (["sweep", "--map", "seed", "--steps", "0", "--out", "{dir}/s"], "--steps must be a whole number from 1 to "
     "100,000,000, got 0"),
    (["sweep", "--map", "seed", "--steps", "-5", "--out", "{dir}/s"], "--steps must be a whole number from 1 to "
     "100,000,000, got -5"),
    (["sweep", "--map", "seed", "--robots", "20,40,...,10", "--out", "{dir}/s"], "20,40,... counts up, so it cannot "
     "end at 10"),
    (["sweep", "--map", "seed", "--seeds", "9-0", "--out", "{dir}/s"], "the range 9-0 runs backwards"),
    (["plan", "--map", "seed", "--scen", "{v99.scen}", "--time-limit", "-1"], "--time-limit must be a number of "
     "seconds > 0, got -1.0"),
    (["plan", "--map", "seed", "--scen", "{v99.scen}", "--time-limit", "0"], "--time-limit must be a number"),
    (["plan", "--map", "seed", "--scen", "{v99.scen}", "--time-limit", "nan"], "--time-limit must be a number of "
     "seconds > 0, got nan"),
    (["plan", "--map", "seed", "--scen", "{v99.scen}", "--improve", "-5"], "--improve must be a number of seconds "
     ">= 0, got -5.0"),
    (["plan", "--map", "seed", "--scen", "{v99.scen}", "--improve", "nan"], "--improve must be a number"),
    (["plan", "--map", "seed", "--scen", "{v99.scen}"], "v99.scen: line 1: MovingAI scenario version 99 is not one "
     "this reader knows"),
    (["route", "--map", "seed", "--from", ""], "--from: expected one R,C, got ''"),
    # found by the reliability probe (issue 24): the same mistake, the same status everywhere; files that
    # are not files, that never end, that are too big or too deep to decode
    (["plan", "--map", "seed", "--scen", "{dup.scen}"], "dup.scen: line 3: start (3, 9) is also the start of the "
     "agent on line 2"),
    (["plan", "--map", "{fifo.map}", "--scen", "{v99.scen}"], "fifo.map: a FIFO, not a map file"),
    (["plan", "--scen", "{nomap.scen}"], "nomap.scen: line 2: the map it names, 'nowhere.map', is not beside it"),
    (["simulate", "--problem", "/dev/zero"], "/dev/zero: a character device, not a problem file"),
    (["simulate", "--problem", "{deep.json}"], "deep.json: JSON nested too deeply to read"),
    (["simulate", "--problem", "{huge.json}"], "huge.json: 1.0 GiB, larger than any problem file read here"),
]


@pytest.mark.parametrize(("argv", "expected"), PROBES, ids=[" ".join(a)[:60] for a, _ in PROBES])
def test_a_mistake_is_one_error_line_and_status_2(files, capsys, tmp_path, monkeypatch, argv, expected):
    from fleet.planners import kernel_cache

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(kernel_cache, "cold", lambda kernels: True)  # a first run: no "compiling" line first
    argv = [re.sub(r"\{([^}]+)\}", lambda m: files[m.group(1)], a) for a in argv]
    before = {p: p.stat().st_size for p in tmp_path.iterdir() if p.is_file()}
    code = main(argv)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (out, err)
    assert len(lines) == 1 and lines[0].startswith("fleet: error: "), err
    assert expected in lines[0], lines[0]
    after = {p: p.stat().st_size for p in tmp_path.iterdir() if p.is_file()}
    assert after == before  # no input overwritten, no empty file left behind


def test_plan_finds_the_map_the_scenario_names_beside_it(tmp_path, capsys, monkeypatch):
    """Without --map, ``fleet plan --scen`` reads the map the .scen names, from
    the scenario's folder, not the current one; --map still wins."""
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "small.map").write_text(SEED_MAP)
    (tmp_path / "maps" / "s.scen").write_text("version 1\n0\tsmall.map\t4\t3\t0\t0\t3\t2\t5\n"
                                              "0\tsmall.map\t4\t3\t3\t2\t0\t0\t5\n")
    monkeypatch.chdir(tmp_path)
    assert main(["plan", "--scen", str(Path("maps") / "s.scen"), "--quiet"]) == 0
    assert capsys.readouterr().out.startswith("solved 2 robots on small: ")
    assert main(["plan", "--map", "seed", "--scen", "maps/s.scen", "--quiet"]) == 2  # the seed map is 11 x 11
    assert "the scenario is for a 4 x 3 map" in capsys.readouterr().err


def test_the_command_line_wins_over_the_config_even_at_the_default(files, capsys):
    # robots = 6 in the file; 4 is simulate's default, and still the command line's choice
    for spelling in (["--robots", "4"], ["--robots=4"], ["--rob", "4"]):
        assert main(["simulate", "--config", files["six.toml"], *spelling, "--quiet", "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["robots"] == 4
    assert main(["simulate", "--config", files["six.toml"], "--quiet", "--json"]) == 0
    run = json.loads(capsys.readouterr().out)
    assert (run["robots"], run["steps"]) == (6, 20)


def test_an_input_map_is_never_recorded_over(files, capsys):
    text = Path(files["small.map"]).read_text()
    assert main(["simulate", "--map", files["small.map"], "--tasks", "endpoints", "--record", files["small.map"],
                 "--quiet"]) == 2
    assert Path(files["small.map"]).read_text() == text


def test_train_saves_to_exactly_the_path_given_and_loads_it_back(tmp_path, capsys):
    out = tmp_path / "q.bin"
    assert main(["train", "--map", "seed", "--out", str(out), "--quiet"]) == 0
    assert out.exists() and not (tmp_path / "q.bin.npz").exists()
    assert f"saved {out}" in capsys.readouterr().out
    assert main(["route", "--map", "seed", "--from", "3,9", "--table", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["length"] == 7


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_full_disk_is_named_and_nothing_says_saved(capsys, tmp_path):
    assert main(["train", "--map", "seed", "--out", "/dev/full", "--quiet"]) == 2
    out, err = capsys.readouterr()
    assert "saved" not in out and err.strip() == "fleet: error: --out /dev/full: cannot write the table (No space " \
        "left on device)"
    run = tmp_path / "run.mcap"
    assert main(["simulate", "--steps", "5", "--record", str(run), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["inspect", str(run), "--recover", "/dev/full"]) == 2
    assert capsys.readouterr().err.strip() == "fleet: error: /dev/full: cannot write the recovered file (No space " \
        "left on device)"


@pytest.mark.parametrize("edit", ["string", "array", "binary", "toml"])
def test_a_bad_baseline_is_named(tmp_path, capsys, edit):
    root = Path(__file__).parent / "scenarios"
    (tmp_path / "rotation.toml").write_text((root / "rotation.toml").read_text())
    baseline = tmp_path / "rotation.baseline.json"
    expected = {
        "string": ('{"sum_of_costs": "12"}', "rotation.baseline.json: sum_of_costs must be a number, got '12'"),
        "array": ("[1, 2]", "rotation.baseline.json: expected a JSON object of figures, got a list"),
        "binary": (bytes(range(200, 256)),
                   "rotation.baseline.json: line 1: not a JSON text file (byte 0 is not UTF-8)"),
        "toml": ("", "rotation.baseline.toml: a baseline is NAME.baseline.json"),
    }[edit]
    if edit == "toml":
        (tmp_path / "rotation.baseline.toml").write_text("sum_of_costs = 12\n")
    elif isinstance(expected[0], bytes):
        baseline.write_bytes(expected[0])
    else:
        baseline.write_text(expected[0])
    assert main(["regress", str(tmp_path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("fleet: error: ") and expected[1] in line


def test_update_into_a_folder_that_cannot_be_written_is_named(tmp_path, capsys, monkeypatch):
    root = Path(__file__).parent / "scenarios"
    (tmp_path / "rotation.toml").write_text((root / "rotation.toml").read_text())
    real = Path.write_text

    def read_only(self, *args, **kwargs):  # root writes anywhere: the folder's refusal is simulated
        if self.name.endswith(".baseline.json"):
            raise PermissionError(13, "Permission denied")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", read_only)
    assert main(["regress", str(tmp_path), "--update"]) == 2
    assert capsys.readouterr().err.strip() == (f"fleet: error: {tmp_path}/rotation.baseline.json: cannot write the "
                                               "baseline (Permission denied)")


def test_a_byte_order_mark_does_not_hide_the_map_header(tmp_path, capsys):
    path = tmp_path / "bom.map"
    path.write_bytes(b"\xef\xbb\xbf" + SEED_MAP.encode())
    assert main(["map", "show", str(path)]) == 0
    assert "3 rows x 4 columns" in capsys.readouterr().out
    path.write_bytes(b"\xef\xbb\xbf" + SEED_MAP.replace(".@@.", ".@x.").encode())
    assert main(["map", "show", str(path)]) == 2
    assert "line 6" in capsys.readouterr().err  # the row's own line, counted as in the file


def test_recover_skips_a_damaged_chunk_and_keeps_the_ones_after_it(tmp_path, capsys):
    from tests.test_recording import chunk_messages, long_run, write_run

    path = write_run(tmp_path / "run.mcap", long_run(), chunk_size=1024)
    chunks = chunk_messages(path)
    data = bytearray(path.read_bytes())
    mid = (chunks[1][0] + chunks[2][0]) // 2  # inside the third chunk
    for k in range(mid, mid + 8):
        data[k] ^= 0xFF
    bad, fixed = tmp_path / "bad.mcap", tmp_path / "fixed.mcap"
    bad.write_bytes(bytes(data))
    assert main(["inspect", str(bad), "--recover", str(fixed)]) == 0
    assert "skipped 1 damaged chunk" in capsys.readouterr().out
    steps = [s.step for s in iter_steps(fixed)]
    lost = set(range(40)) - set(steps)
    assert 0 < len(lost) <= 2 and max(steps) == 39  # the chunks after the bad one are kept


def test_a_working_robots_plan_is_bounded_whatever_its_work_time():
    from fleet.envs.maps import load_map
    from fleet.planners.lifelong import LifelongScheduler
    from fleet.planners.routes import RouteTable

    w = load_map("seed")
    s = LifelongScheduler(w, RouteTable(w), window=16)
    cells = [w.cell_id((3, 9)), w.cell_id((9, 9))]
    s.step(cells, [w.cell_id((0, 5)), -1], busy=[10**9, 0])
    assert s.plan_of(0) == [cells[0]] * 17  # the window's length, not a billion cells


# ------------------------------------------------------------ processes and signals
def _fleet(*argv, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "fleet", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, **kwargs)


def _wait_for(predicate, proc, seconds=60.0):
    deadline = time.monotonic() + seconds
    while not predicate():
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline
        time.sleep(0.05)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_ctrl_c_stops_a_sweep_at_once_and_keeps_every_finished_run(tmp_path):
    out = tmp_path / "sweep"
    proc = _fleet("sweep", "--map", "seed", "--robots", "2,3", "--seeds", "0-29", "--steps", "2000", "--starts",
                  "random", "--quiet", "--out", str(out))
    try:
        csv_path = out / "results.csv"
        _wait_for(lambda: csv_path.exists() and len(csv_path.read_text().splitlines()) >= 4, proc)
        os.killpg(proc.pid, signal.SIGINT)
        t = time.monotonic()
        _, err = proc.communicate(timeout=30)
        stopped = time.monotonic() - t
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and err.strip().splitlines()[-1] == "fleet: interrupted", err
    assert stopped < 5
    rows = csv_path.read_text().splitlines()[1:]
    summary = json.loads((out / "summary.json").read_text())
    assert 3 <= len(rows) < 60 and summary["interrupted"] is True
    assert f"{len(rows)} of 60 runs finished" in err
    assert sum(p["runs"] for p in summary["sizes"]) == len(rows)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("gap", [0.0, 0.003, 0.02])
def test_a_double_ctrl_c_during_simulate_exits_130_with_a_whole_file(tmp_path, gap):
    path = tmp_path / "run.mcap"
    proc = _fleet("simulate", "--robots", "6", "--steps", "100000", "--quiet", "--record", str(path))
    try:
        _wait_for(lambda: path.exists() and path.stat().st_size > 100_000, proc)
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(gap)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and err.strip().splitlines() == ["fleet: interrupted"], err
    report = inspect(path)
    assert report.ok, report.failed


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX resource limits")
def test_a_disk_that_fills_at_the_end_of_a_sweep_keeps_its_results(tmp_path):
    # RLIMIT_FSIZE stands in for a full disk: no file may pass 12 kB, so the
    # results (about 2 kB) and the summary are written and the plot is not.
    out = tmp_path / "sweep"
    script = (
        "import resource, signal, sys\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (12_000, 12_000))\n"
        "from fleet.cli import main\n"
        f"sys.exit(main(['sweep', '--map', 'seed', '--robots', '2,3', '--seeds', '0-3', '--steps', '40', "
        f"'--starts', 'random', '--quiet', '--out', {str(out)!r}]))\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line == (f"fleet: error: {out}/throughput.png: cannot write the plot (File too large); results.csv and "
                    "summary.json are written")
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 8 and sum(p["runs"] for p in json.loads((out / "summary.json").read_text())["sizes"]) == 8
    assert not (out / "throughput.png").exists()


def tiny_problem(folder: Path) -> Path:
    """A 2023 LoRR problem of two robots on a 3 x 5 map, its files in ``folder``."""
    (folder / "m.map").write_text("type octile\nheight 3\nwidth 5\nmap\n.....\n.@.@.\n.....\n")
    (folder / "a.agents").write_text("2\n0\n4\n")
    (folder / "t.tasks").write_text("4\n14\n10\n2\n12\n")
    (folder / "p.json").write_text(json.dumps({"mapFile": "m.map", "agentFile": "a.agents", "teamSize": 2,
                                               "taskFile": "t.tasks", "taskAssignmentStrategy": "roundrobin"}))
    return folder / "p.json"


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize(("signum", "group"), [(signal.SIGTERM, False), (signal.SIGTERM, True), (signal.SIGINT, True)])
def test_a_stopped_simulate_closes_its_files_and_reports_the_steps_done(tmp_path, signum, group):
    """SIGTERM, to the process or its whole group, ends a run as Ctrl-C does:
    the recording closed (read whole, no recovery), the LoRR output written
    for the steps done, the summary of those steps printed and marked; exit
    143 (130 for Ctrl-C)."""
    problem = tiny_problem(tmp_path)
    record, lorr = tmp_path / "run.mcap", tmp_path / "out.json"
    proc = _fleet("simulate", "--problem", str(problem), "--steps", "1000000", "--record", str(record),
                  "--lorr-output", str(lorr), "--quiet")
    try:
        _wait_for(lambda: record.exists() and record.stat().st_size > 60_000, proc)
        (os.killpg if group else os.kill)(proc.pid, signum)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    name = "terminated" if signum == signal.SIGTERM else "interrupted"
    assert proc.returncode == 128 + signum and err.strip().splitlines() == [f"fleet: {name}"], err
    first = out.splitlines()[0]
    assert first.startswith("interrupted after ") and first.endswith(" of 1000000 steps: the figures are of the "
                                                                     "steps done"), out
    steps = int(first.split()[2])
    report = inspect(record)
    assert report.ok, report.failed
    assert [s.step for s in iter_steps(record)][-1] == steps  # steps 0 (the start) to the last done
    data = json.loads(lorr.read_text())
    assert data["makespan"] == steps and all(len(p.split(",")) == steps for p in data["actualPaths"])


@pytest.mark.parametrize("option", ["--record", "--lorr-output"])
@pytest.mark.parametrize("named", ["a.agents", "t.tasks", "m.map"])
def test_no_output_may_overwrite_a_file_the_problem_names(tmp_path, capsys, option, named):
    problem = tiny_problem(tmp_path)
    before = (tmp_path / named).read_bytes()
    assert main(["simulate", "--problem", str(problem), "--steps", "5", option, str(tmp_path / named)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    what = {"a.agents": "agents", "t.tasks": "tasks", "m.map": "map"}[named]
    assert f"{option} {tmp_path / named}: that is the problem's {what} file of this run" in line, line
    assert (tmp_path / named).read_bytes() == before


def test_a_heatmap_without_matplotlib_is_an_error_before_the_run(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--steps", "3", "--record", "run.mcap", "--heatmap", "h.png"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == ("fleet: error: --heatmap h.png: drawing it needs matplotlib, which is not installed: in the "
                    "source tree, pip install -e '.[render]' (or pip install matplotlib)")
    assert not (tmp_path / "h.png").exists() and not (tmp_path / "run.mcap").exists()
