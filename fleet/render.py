"""``fleet render RUN.mcap -o run.gif|run.mp4|frame.png [--at STEP]``: a recorded run as a picture.

For reports and README files: one frame (any picture format matplotlib
writes, chosen by the suffix; ``--at STEP``, default the last step), or an
animation of ``frames`` frames spread evenly over the run (GIF through
Pillow, MP4 through ffmpeg where it is installed). Each frame is the map with
every robot a cell in its state's colour (``fleet.logs.trajectories``), the
step in the title and the states in a legend below. Needs matplotlib
(``pip install -e '.[render]'``).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fleet.envs.errors import FleetError
from fleet.envs.maps import Kind
from fleet.logs._types import KIND_COLOURS
from fleet.logs.trajectories import STATE_COLOURS, STATES, Trajectories

__all__ = ["PICTURES", "RenderInfo", "check_output", "frame_rgb", "render"]

#: Suffixes of one picture (matplotlib's formats); ``.gif`` and ``.mp4`` are animations.
PICTURES = ("png", "pdf", "svg", "jpg", "jpeg", "webp", "tif", "tiff", "eps")


@dataclass(frozen=True)
class RenderInfo:
    """What ``render`` wrote: the recorded steps drawn, in order."""

    path: Path
    steps: tuple[int, ...]


def frame_rgb(run: Trajectories, k: int) -> np.ndarray:
    """Frame ``k`` of ``run`` as an ``(height, width, 3)`` uint8 picture, one pixel per cell:
    the map's colours, each robot's cell in its state's colour."""
    kinds = np.asarray(run.warehouse.kinds)
    palette = np.array([KIND_COLOURS[Kind(v)][:3] for v in range(len(Kind))], np.uint8)
    rgb = palette[kinds]
    colours = np.array([STATE_COLOURS[s] for s in STATES], np.uint8)
    rgb[run.rows[k], run.cols[k]] = colours[run.states[k]]
    return rgb


def check_output(out: str | Path, frames: int = 200) -> str:
    """What ``render`` can be asked for, checked before a recording is read:
    the suffix (returned), ``frames``, ffmpeg for an MP4 and matplotlib.

    Raises:
        FleetError: an unknown suffix, ``frames`` below 1, an MP4 without
            ffmpeg, or matplotlib missing.
    """
    out = Path(out)
    suffix = out.suffix.lower().lstrip(".")
    if suffix not in (*PICTURES, "gif", "mp4"):
        raise FleetError(f"-o {out}: the format comes from the suffix: .gif or .mp4 for an animation, or a "
                         f"picture: {', '.join('.' + p for p in PICTURES)}")
    if not (isinstance(frames, int) and frames >= 1):
        raise FleetError(f"--frames must be a whole number >= 1, got {frames!r}")
    if suffix == "mp4" and shutil.which("ffmpeg") is None:
        raise FleetError(f"-o {out}: an MP4 needs ffmpeg, which is not on the PATH (Debian: apt-get install "
                         "ffmpeg); write a .gif instead")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401
    except ImportError:
        raise FleetError(f"-o {out}: drawing needs matplotlib, which is not installed: in the source tree, "
                         "pip install -e '.[render]' (or pip install matplotlib)") from None
    return suffix


def render(run: Trajectories, out: str | Path, at: int | None = None, frames: int = 200, fps: float = 10.0,
           width_px: int = 1000) -> RenderInfo:
    """Draw ``run`` into ``out``: a picture of the step ``at`` (default the last),
    or a GIF or MP4 of ``frames`` frames spread over the run at ``fps``;
    about ``width_px`` pixels wide.

    Raises:
        FleetError: an unknown suffix, ``at`` not a recorded step, ``frames``
            below 1, matplotlib missing, or an MP4 without ffmpeg.
    """
    out = Path(out)
    suffix = check_output(out, frames)
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.patches import Patch

    w = run.warehouse
    steps = [int(s) for s in run.steps]
    if suffix in PICTURES:
        if at is None:
            chosen = [len(steps) - 1]
        elif at in steps:
            chosen = [steps.index(at)]
        else:
            raise FleetError(f"--at {at}: not a recorded step (this recording holds steps {steps[0]} to {steps[-1]})")
    else:
        if at is not None:
            raise FleetError("--at is for a picture; an animation runs over the whole recording (--frames)")
        chosen = sorted({int(round(x)) for x in np.linspace(0, len(steps) - 1, min(frames, len(steps)))})
    px = max(1, min(24, width_px // w.width))  # pixels per cell
    dpi = 100
    legend_in = 0.45
    fig = plt.figure(figsize=(w.width * px / dpi, w.height * px / dpi + legend_in + 0.35), dpi=dpi)
    top = 1 - 0.35 / fig.get_figheight()
    bottom = legend_in / fig.get_figheight()
    ax = fig.add_axes((0, bottom, 1, top - bottom))
    ax.set_axis_off()
    image = ax.imshow(frame_rgb(run, chosen[0]), interpolation="nearest", aspect="equal")
    title = fig.text(0.5, 1 - 0.2 / fig.get_figheight(), "", ha="center", va="center", fontsize=10)
    fig.legend(handles=[Patch(color=np.array(STATE_COLOURS[s]) / 255, label=s) for s in STATES],
               loc="lower center", ncol=len(STATES), frameon=False, fontsize=8, handlelength=1.0)
    name = f"{w.name}: {run.robots} robots"

    def show(k: int):
        image.set_data(frame_rgb(run, k))
        title.set_text(f"{name}, step {steps[k]}")
        return image, title

    try:
        if suffix in PICTURES:
            show(chosen[0])
            fig.savefig(out, dpi=dpi)
        else:  # each frame drawn once (FuncAnimation draws it twice)
            writer = animation.PillowWriter(fps=fps) if suffix == "gif" else animation.FFMpegWriter(fps=fps)
            with writer.saving(fig, out, dpi):
                for k in chosen:
                    show(k)
                    writer.grab_frame()
    finally:
        plt.close(fig)
    return RenderInfo(out, tuple(steps[k] for k in chosen))
