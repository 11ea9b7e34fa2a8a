"""Benchmark: ``fleet view`` and ``fleet render`` of a 10,000-robot, 1,000-step run.

The recording (``--recording``, made when missing by ``fleet simulate --map
../shared/lorr/2023/maps/warehouse_large.map --robots 10000 --steps 1000
--tasks endpoints --starts random --record FILE``, about an hour here) is
written as a page by ``fleet.view.write_view`` (default cap 20 MB), which
headless Chromium (Debian's, through Selenium: ``tests/browser.py``) loads in
a 1400 x 900 window. Measured, beside the issue's targets:

- the page's size (target: at most 20 MB, or the page says how it subsampled);
- frames drawn per second: ``fleetView.benchmark`` steps frame by frame as
  fast as the page can and flushes the canvas after each, and
  ``fleetView.measurePlayback`` counts the frames ``requestAnimationFrame``
  playback draws in 5 s at 60 steps per second (target: at least 30 fps;
  headless Chromium has no display to wait for, so the first figure is the
  drawing's own ceiling and the second what playback gets);
- the robots' cells and colours read back from the canvas at three sampled
  steps, compared with the recording read by the mcap reader
  (``fleet.logs.iter_steps``);
- ``fleet render`` of the run to a 200-frame GIF (target: at most 60 s).

``--screenshot FILE.png`` saves the page (at the middle step) for the docs;
``--gif FILE.gif`` keeps the rendered GIF. Without Chromium and its driver,
or without the recording and the map to make it, the script says so and
exits 0 (the render is still measured where the recording exists).

Run from the repository root::

    python bench/view.py --recording runs/big.mcap
    python bench/view.py --recording runs/big.mcap --screenshot docs/img/viewer.png
"""

from __future__ import annotations

import argparse
import contextlib
import io
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet.logs import iter_steps  # noqa: E402
from fleet.logs.trajectories import STATES, read_trajectories  # noqa: E402
from fleet.render import render  # noqa: E402
from fleet.view import write_view  # noqa: E402
from tests.browser import binaries, browser, open_view  # noqa: E402

MAP = ROOT.parent / "shared" / "lorr" / "2023" / "maps" / "warehouse_large.map"
DRAWN_AS = {"to_pick": "moving", "to_station": "moving", "waiting": "waiting", "picking": "working",
            "dropping": "working", "idle": "idle", "parked": "idle", "done": "idle", "delayed": "delayed",
            "stopped": "broken down", "crashed": "crashed", "collided": "crashed"}


class Skip(Exception):
    pass


def _skip(reason: str):
    raise Skip(reason)


def make_recording(path: Path, robots: int, steps: int) -> None:
    if not MAP.exists():
        raise Skip(f"{path} is missing and so is {MAP} to make it (../shared/ beside the repository)")
    cmd = [sys.executable, "-m", "fleet.cli", "simulate", "--map", str(MAP), "--robots", str(robots), "--steps",
           str(steps), "--tasks", "endpoints", "--starts", "random", "--record", str(path), "--quiet"]
    print("making the recording:", " ".join(cmd[2:]), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def recorded_cells(path: Path, width: int, steps: set[int]) -> dict[int, dict[int, str]]:
    """At each of ``steps``, each occupied cell id (``row * width + col``) and its drawn state, from the mcap reader."""
    out = {}
    for s in iter_steps(path):
        if s.step in steps:
            out[s.step] = {r.row * width + r.col: DRAWN_AS[r.phase] for r in s.robots}
            if len(out) == len(steps):
                break
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recording", type=Path, default=Path("runs/view-10000x1000.mcap"))
    ap.add_argument("--robots", type=int, default=10_000, help="robots of a recording made here (default 10000)")
    ap.add_argument("--steps", type=int, default=1_000, help="steps of a recording made here (default 1000)")
    ap.add_argument("--max-mb", type=float, default=20.0)
    ap.add_argument("--screenshot", type=Path, help="save the page at its middle step as this PNG")
    ap.add_argument("--gif", type=Path, help="keep the 200-frame GIF here")
    ap.add_argument("--no-render", action="store_true", help="skip the GIF")
    args = ap.parse_args(argv)
    try:
        if not args.recording.exists():
            make_recording(args.recording, args.robots, args.steps)
    except Skip as why:
        print(f"skipped: {why}")
        return 0
    t = time.perf_counter()
    run = read_trajectories(args.recording)
    read_s = time.perf_counter() - t
    print(f"recording {args.recording}: {run.robots} robots, {len(run.steps)} steps, map "
          f"{run.warehouse.height} x {run.warehouse.width}; read in {read_s:.1f} s")
    failed = []
    with tempfile.TemporaryDirectory() as d:
        page = Path(d) / "view.html"
        t = time.perf_counter()
        info = write_view(run, page, max_bytes=int(args.max_mb * 1e6))
        mb = info.bytes / 1e6
        kept = "every step" if info.stride == 1 else f"one step in {info.stride}, and the page says so"
        print(f"fleet view: {mb:.1f} MB ({kept}), {info.frames} frames, written in {time.perf_counter() - t:.1f} s"
              f"    target <= {args.max_mb:g} MB: {'met' if mb <= args.max_mb else 'MISSED'}")
        if mb > args.max_mb:
            failed.append("size")
        if binaries() is None:
            print("Chromium or chromedriver not found (Debian: apt-get install chromium chromium-driver): "
                  "the page's speed is not measured")
        else:
            try:
                with browser(1400, 900, skip=_skip) as driver:
                    t = time.perf_counter()
                    open_view(driver, page)
                    print(f"Chromium: page ready in {time.perf_counter() - t:.1f} s")
                    if args.screenshot is not None:
                        driver.execute_script(f"fleetView.seek({info.frames // 2})")
                        args.screenshot.parent.mkdir(parents=True, exist_ok=True)
                        driver.save_screenshot(str(args.screenshot))
                        print(f"screenshot: {args.screenshot}")
                    raw = [driver.execute_script("return fleetView.benchmark(200)") for _ in range(3)]
                    play = driver.execute_async_script(
                        "fleetView.measurePlayback(5000, 60).then(arguments[arguments.length - 1])")
                    med = sorted(raw)[1]
                    print(f"frames per second: {med:.0f} drawing frame after frame (median of 3 x 200 frames), "
                          f"{play:.0f} in playback    target >= 30: {'met' if min(med, play) >= 30 else 'MISSED'}")
                    if min(med, play) < 30:
                        failed.append("fps")
                    frames = [1, info.frames // 2, info.frames - 1]
                    steps = [min(int(run.steps[0]) + f * info.stride, int(run.steps[-1])) for f in frames]
                    want = recorded_cells(args.recording, run.warehouse.width, set(steps))
                    same = []
                    for f, s in zip(frames, steps, strict=True):
                        driver.execute_script(f"fleetView.seek({f})")
                        drawn = driver.execute_script("return fleetView.drawnCells()")
                        same.append(drawn is not None and {c: STATES[k] for c, k in drawn} == want[s])
                    print(f"cells and colours read back from the canvas at steps {steps}: "
                          f"{'equal to the recording' if all(same) else 'DIFFERENT at ' + str(same)}")
                    if not all(same):
                        failed.append("positions")
            except Skip as why:
                print(f"skipped the browser: {why}")
        if not args.no_render:
            gif = args.gif or Path(d) / "run.gif"
            t = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                render(run, gif, frames=200)
            took = time.perf_counter() - t
            print(f"fleet render: 200-frame GIF in {took:.1f} s, {gif.stat().st_size / 1e6:.1f} MB"
                  f"    target <= 60 s: {'met' if took <= 60 else 'MISSED'}")
            if took > 60:
                failed.append("render")
    if failed:
        print("missed:", ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
