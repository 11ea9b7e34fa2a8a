"""``fleet view RUN.mcap -o run.html``: a recorded run as one self-contained web page.

The page needs no network and no install: the map, the stations, every
robot's trajectory and state, and the congestion map travel inside it, and a
browser plays them (``fleet/viewer.html`` holds the page and its script). It
plays at any speed, scrubs along a timeline, colours the robots by state,
follows one robot and toggles the heat map.

How the trajectories are packed, to keep a 10,000-robot run small enough to mail:

* the cell of every robot every ``KEY_EVERY`` frames (``keys``, int32 ids
  ``row * width + col``);
* one move byte per robot and frame, robot by robot (``moves``): the step
  from the frame before as ``(drow + 7) << 4 | (dcol + 7)``, or 255 for a
  longer one, whose cell is in ``jumps`` (frame, robot, cell);
* one state byte per robot and frame (``states``): the state's index in
  ``fleet.logs.trajectories.STATES``, the heading's (N, E, S, W) times 16;
* the map's cell kinds and the congestion map (0..255 of the most waited);

each deflated (zlib) and written as base64; the browser inflates them with
its own ``DecompressionStream``. When the page would outgrow ``max_bytes``,
it keeps every k-th step only and says so at the top.
"""

from __future__ import annotations

import base64
import html
import json
import zlib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from fleet.envs.errors import FleetError
from fleet.envs.maps import Kind
from fleet.logs._types import KIND_COLOURS
from fleet.logs.trajectories import NO_HEADING, STATE_COLOURS, STATES, Trajectories

__all__ = ["KEY_EVERY", "MAX_BYTES", "ViewInfo", "page", "write_view"]

#: Frames between two keyframes of absolute cells (a jump along the timeline decodes at most this many).
KEY_EVERY = 32
#: The largest page ``write_view`` writes by default, in bytes: small enough to mail.
MAX_BYTES = 20 * 1000 * 1000


@dataclass(frozen=True)
class ViewInfo:
    """What ``write_view`` wrote: the page's size, the steps kept (every ``stride``-th), the robots."""

    bytes: int
    stride: int
    frames: int
    robots: int


def page(run: Trajectories, stride: int = 1, title: str | None = None, max_bytes: int = MAX_BYTES) -> str:
    """The viewer page of ``run``, keeping every ``stride``-th recorded step
    (and the last); with ``stride`` > 1 the page says it kept them to stay
    under ``max_bytes``."""
    w = run.warehouse
    n_steps = len(run.steps)
    keep = np.arange(0, n_steps, stride)
    if keep[-1] != n_steps - 1:
        keep = np.append(keep, n_steps - 1)
    rows, cols = run.rows[keep].astype(np.int64), run.cols[keep].astype(np.int64)
    cells = (rows * w.width + cols).astype("<i4")
    frames, n = cells.shape
    moves = np.full((frames, n), 0x77, np.uint8)
    dr, dc = np.diff(rows, axis=0), np.diff(cols, axis=0)
    short = (np.abs(dr) <= 7) & (np.abs(dc) <= 7)
    moves[1:] = np.where(short, ((dr + 7) << 4) | (dc + 7), 255).astype(np.uint8)
    far = np.argwhere(moves == 255)
    jumps = np.column_stack([far[:, 0], far[:, 1], cells[far[:, 0], far[:, 1]]]).astype("<i4")
    heads = run.headings[keep]
    states = (run.states[keep] | (np.where(heads == NO_HEADING, 0, heads) << 4)).astype(np.uint8)
    heat = np.zeros(0, np.uint8)
    if run.congestion is not None and run.congestion.shape == w.shape and float(run.congestion.max()) > 0:
        heat = np.round(255 * np.clip(run.congestion, 0, None) / float(run.congestion.max())).astype(np.uint8)
    ids = list(run.ids)
    note = ""
    if stride > 1:
        note = (f"one frame for every {stride} recorded steps, {frames} of {n_steps} (so that this page stays under "
                f"{max_bytes / 10**6:g} MB)")
    meta = {
        "title": title or f"{w.name}: {n} robots, steps {int(run.steps[0])} to {int(run.steps[-1])}",
        "width": w.width, "height": w.height, "robots": n, "frames": frames, "keyEvery": KEY_EVERY,
        "stride": stride, "firstStep": int(run.steps[0]), "lastStep": int(run.steps[-1]),
        "stepSeconds": run.step_seconds, "headings": bool((heads != NO_HEADING).any()),
        "states": list(STATES), "stateColours": {s: list(c) for s, c in STATE_COLOURS.items()},
        "kindColours": [list(KIND_COLOURS[k]) for k in sorted(Kind)],
        "ids": None if ids == [f"robot_{i}" for i in range(n)] else ids, "note": note,
    }
    blobs = {
        "kinds": np.asarray(w.kinds, np.uint8).ravel(),
        "keys": np.ascontiguousarray(cells[::KEY_EVERY]),
        "moves": np.ascontiguousarray(moves.T),
        "states": np.ascontiguousarray(states.T),
        "jumps": jumps,
        "heat": heat.ravel(),
    }
    data = [f'<script type="application/json" id="meta">{_json_in_script(meta)}</script>']
    for name, arr in blobs.items():
        packed = base64.b64encode(zlib.compress(arr.tobytes(), 9)).decode("ascii")
        data.append(f'<script type="application/octet-stream" id="data-{name}">{packed}</script>')
    template = resources.files("fleet").joinpath("viewer.html").read_text(encoding="utf-8")
    return template.replace("__TITLE__", html.escape(meta["title"])).replace("__DATA__", "\n".join(data))


def write_view(run: Trajectories, out: str | Path, max_bytes: int = MAX_BYTES, title: str | None = None) -> ViewInfo:
    """Write ``run``'s viewer page to ``out``: every step if the page fits in
    ``max_bytes``, else every k-th step for a k that fits (the page says so).

    Raises:
        FleetError: not even the first and the last step fit.
    """
    stride = 1
    text = page(run, stride, title)
    if len(text) > max_bytes:
        least = page(run, max(1, len(run.steps) - 1), title)  # the first and the last step: what every page holds
        if len(least) > max_bytes:
            raise FleetError(f"the page takes {len(least) / 1e6:.2f} MB with two frames of {run.robots} robots, "
                             f"more than {max_bytes / 1e6:g} MB: give a larger --max-mb")
        # the frames' share of the page shrinks as one over the stride
        stride = max(2, int(np.ceil((len(text) - len(least)) / max(1, max_bytes - len(least)))))
        text = page(run, stride, title, max_bytes)
        while len(text) > max_bytes:
            stride += max(1, stride // 8)
            text = page(run, stride, title, max_bytes)
    Path(out).write_text(text, encoding="utf-8")
    frames = len(range(0, len(run.steps), stride)) + (0 if (len(run.steps) - 1) % stride == 0 else 1)
    return ViewInfo(len(text.encode("utf-8")), stride, frames, run.robots)


def _json_in_script(obj) -> str:
    """JSON that cannot end its ``<script>`` element early."""
    return json.dumps(obj, separators=(",", ":")).replace("</", "<\\/")
