"""``fleet view`` and ``fleet render``: a recording as a web page and as pictures.

The oracle is the recording itself, read back by the mcap reader
(``fleet.logs.iter_steps``), not ``fleet.logs.trajectories`` that the viewers
read: the page's data are decoded here from its bytes (base64, zlib, the
move bytes), and in a real browser (headless Chromium, ``tests.browser``)
the robots' cells and colours are read back from the canvas at sampled steps.
"""

from __future__ import annotations

import base64
import json
import re
import zlib
from pathlib import Path

import numpy as np
import pytest

from fleet.cli import main
from fleet.envs.errors import FleetError
from fleet.logs import iter_steps, read_warehouse
from fleet.logs.trajectories import STATE_COLOURS, STATES, read_trajectories
from fleet.view import page, write_view
from tests.browser import browser, open_view

# What each recorded phase is drawn as, written here from the viewer's legend (not from its code).
DRAWN_AS = {"to_pick": "moving", "to_station": "moving", "waiting": "waiting", "picking": "working",
            "dropping": "working", "idle": "idle", "parked": "idle", "done": "idle", "delayed": "delayed",
            "stopped": "broken down", "crashed": "crashed", "collided": "crashed"}


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """A pickpack run with delays and breakdowns on the built-in Kiva map: every state shows up."""
    path = tmp_path_factory.mktemp("view") / "run.mcap"
    assert main(["simulate", "--map", "kiva-6x4", "--robots", "40", "--steps", "150", "--delay-p", "0.02",
                 "--breakdown-mtbf", "300", "--record", str(path), "--quiet"]) == 0
    return path


def recorded(path: Path) -> tuple[list[int], list[dict[int, str]]]:
    """The steps and, per step, each occupied cell id's drawn state, from the mcap reader."""
    w = read_warehouse(path)
    steps, cells = [], []
    for s in iter_steps(path):
        steps.append(s.step)
        cells.append({r.row * w.width + r.col: DRAWN_AS[r.phase] for r in s.robots})
    return steps, cells


def decode(page: str) -> tuple[dict, np.ndarray]:
    """The page's meta and every robot's cell id at every frame, decoded here from the page's bytes."""
    meta = json.loads(re.search(r'<script type="application/json" id="meta">(.*?)</script>', page, re.S).group(1))

    def blob(name: str) -> bytes:
        text = re.search(rf'<script type="application/octet-stream" id="data-{name}">(.*?)</script>', page, re.S)
        return zlib.decompress(base64.b64decode(text.group(1)))

    n, frames, width = meta["robots"], meta["frames"], meta["width"]
    keys = np.frombuffer(blob("keys"), "<i4").reshape(-1, n)
    moves = np.frombuffer(blob("moves"), np.uint8).reshape(n, frames)
    jumps = {(f, i): c for f, i, c in np.frombuffer(blob("jumps"), "<i4").reshape(-1, 3).tolist()}
    cells = np.zeros((frames, n), np.int64)
    cells[0] = keys[0]
    for f in range(1, frames):
        for i in range(n):
            m = int(moves[i, f])
            cells[f, i] = jumps[(f, i)] if m == 255 else cells[f - 1, i] + ((m >> 4) - 7) * width + ((m & 15) - 7)
    for k in range(len(keys)):  # every keyframe agrees with the moves before it
        assert cells[k * meta["keyEvery"]].tolist() == keys[k].tolist()
    return meta, cells


def test_the_page_holds_every_robots_cell_at_every_step(recording, tmp_path):
    out = tmp_path / "run.html"
    info = write_view(read_trajectories(recording), out)
    steps, want = recorded(recording)
    meta, cells = decode(out.read_text())
    assert info.stride == 1 and meta["frames"] == len(steps) == info.frames and meta["robots"] == 40
    for k in range(len(steps)):
        assert set(cells[k].tolist()) == set(want[k])
    assert "<script" in out.read_text() and "http://" not in out.read_text() and "https://" not in out.read_text()


def test_a_page_over_its_size_keeps_every_kth_step_and_says_so(recording, tmp_path):
    run = read_trajectories(recording)
    out = tmp_path / "small.html"
    full, least = len(page(run)), len(page(run, stride=len(run.steps)))
    cap = (full + 2 * least) // 3  # room for about a third of the frames
    info = write_view(run, out, max_bytes=cap)
    assert info.stride > 1 and info.bytes == len(out.read_bytes()) <= cap
    steps, want = recorded(recording)
    meta, cells = decode(out.read_text())
    kept = list(range(0, len(steps), info.stride))
    if kept[-1] != len(steps) - 1:
        kept.append(len(steps) - 1)
    assert meta["frames"] == len(kept) == info.frames and meta["stride"] == info.stride
    assert f"one frame for every {info.stride} recorded steps" in meta["note"]
    for f, k in enumerate(kept):
        assert set(cells[f].tolist()) == set(want[k])
    with pytest.raises(FleetError, match=r"more than 0.01 MB: give a larger --max-mb"):
        write_view(run, tmp_path / "tiny.html", max_bytes=10_000)


def test_fleet_view_and_render_from_the_command_line(recording, tmp_path, capsys):
    assert main(["view", str(recording), "-o", str(tmp_path / "run.html")]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {tmp_path / 'run.html'}: 40 robots, 151 frames (every step)")
    assert main(["render", str(recording), "-o", str(tmp_path / "f.png"), "--at", "75"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'f.png'}: step 75"
    assert main(["render", str(recording), "-o", str(tmp_path / "run.gif"), "--frames", "12"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'run.gif'}: 12 frames, steps 0 to 150"
    from PIL import Image

    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.n_frames == 12
    for argv, message in [
        (["view", str(recording), "-o", str(recording)], "that is the RUN.mcap file"),
        (["view", str(tmp_path / "none.mcap"), "-o", str(tmp_path / "x.html")], "none.mcap: no such recording file"),
        (["view", str(recording), "-o", str(tmp_path / "x.html"), "--max-mb", "0"], "--max-mb must be"),
        (["render", str(recording), "-o", str(tmp_path / "x.bmpx")], "the format comes from the suffix"),
        (["render", str(recording), "-o", str(tmp_path / "x.png"), "--at", "9999"], "--at 9999: not a recorded step"),
        (["render", str(recording), "-o", str(tmp_path / "x.gif"), "--frames", "0"], "--frames must be"),
    ]:
        assert main(argv) == 2, argv
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert line.startswith("fleet: error: ") and message in line, line


def test_a_picture_shows_each_robot_in_its_states_colour(recording, tmp_path):
    """The PNG's pixels, sampled at each cell's centre, are the recording's robots."""
    from PIL import Image

    from fleet.render import render

    run = read_trajectories(recording)
    render(run, tmp_path / "f.png", at=100)
    steps, want = recorded(recording)
    w = read_warehouse(recording)
    img = np.asarray(Image.open(tmp_path / "f.png").convert("RGB")).astype(int)
    colours = {tuple(c): s for s, c in STATE_COLOURS.items()}
    found = {}
    # the map fills the picture's width; find its rows by the colour of robot cells
    px = img.shape[1] // w.width
    top = next(y for y in range(img.shape[0]) if tuple(img[y, px // 2]) in
               {(245, 245, 245), (60, 60, 70), (250, 228, 150), (190, 215, 250), (90, 190, 110)} | set(colours))
    for r in range(w.height):
        for c in range(w.width):
            y, x = top + r * px + px // 2, c * px + px // 2
            if tuple(img[y, x]) in colours:
                found[r * w.width + c] = colours[tuple(img[y, x])]
    assert found == want[steps.index(100)]


# ------------------------------------------------------------------ in a browser
def test_the_page_draws_the_recorded_robots_in_chromium(recording, tmp_path):
    """Headless Chromium loads the page, steps to three sampled steps and the
    robots' cells and colours read back from its canvas are the recording's;
    following a robot centres it; the heat map changes the floor's colours;
    a screenshot is a picture of the run."""
    page = tmp_path / "run.html"
    write_view(read_trajectories(recording), page)
    steps, want = recorded(recording)
    with browser() as driver:
        open_view(driver, page)
        for k in (1, len(steps) // 2, len(steps) - 1):
            assert driver.execute_script(f"return fleetView.seek({k})") == k
            drawn = driver.execute_script("return fleetView.drawnCells()")
            assert drawn is not None, "the whole map is not in view"
            assert {c: STATES[s] for c, s in drawn} == want[k], f"step {steps[k]}"
        assert driver.execute_script("return fleetView.follow(3)") == 3
        info = driver.find_element("id", "info").text
        assert info.startswith("robot_3 at (")
        assert driver.execute_script("return fleetView.follow(-1)") == -1
        before = driver.get_screenshot_as_png()
        driver.execute_script("fleetView.heat(true)")
        assert driver.get_screenshot_as_png() != before
        driver.execute_script("fleetView.heat(false)")
        shot = tmp_path / "shot.png"
        driver.save_screenshot(str(shot))
    from PIL import Image

    with Image.open(shot) as img:
        pixels = np.asarray(img.convert("RGB")).reshape(-1, 3)
        assert img.size[0] == 1400 and img.size[1] > 600 and len(np.unique(pixels, axis=0)) > 8
