"""Pictures of a world: text for ``ansi`` renders, an RGB image for ``rgb_array`` and ``human``.

>>> from fleet.envs.world import World
>>> w = World("seed", 2, tasks="single")
>>> w.reset(seed=0)
>>> print(ansi(w), end="")  # robots 0 and 1, the goal they share a +
@@@@@+@@@@@
@eeeeeeeee@
@e@@@@@e@e@
@eeeeeee@e@
@@@e@@@e@@@
eeeeeeeeeee
@@@@@e@@@@@
@e1eeeeeee@
@@@e@@@e@@@
e0eeeeeeeee
@@@@@@@@@@@
>>> rgb(w).shape  # 16 pixels a cell
(176, 176, 3)
"""

from __future__ import annotations

import colorsys

import numpy as np

from fleet.envs.errors import FleetError
from fleet.envs.maps import OFFSETS, Cell, Kind
from fleet.envs.world import World

__all__ = ["CELL_COLOURS", "ansi", "palette", "rgb", "show"]

_ARROWS = "^>v<"  # a robot's heading in ansi renders of the turn model
CELL_COLOURS = {  # RGB of each cell kind in rgb_array renders
    Kind.AISLE: (245, 245, 245),
    Kind.SHELF: (60, 60, 70),
    Kind.ENDPOINT: (250, 236, 180),
    Kind.HOME: (205, 225, 250),
    Kind.STATION: (90, 190, 110),
}


def palette(n: int) -> np.ndarray:
    """``(n, 3)`` uint8, one colour per robot, hues spread by the golden ratio."""
    hues = (np.arange(n) * 0.618033988749895) % 1.0
    return (np.array([colorsys.hsv_to_rgb(h, 0.85, 0.9) for h in hues]) * 255).astype(np.uint8)


def ansi(world: World) -> str:
    """The map as text with each live robot (its index mod 10, or its heading's
    arrow in the turn model) and a ``+`` on each goal."""
    w = world.warehouse
    marks: dict[Cell, str] = {}
    if world.ready:
        goals, live = world.goals, world.live
        for i in live:
            if goals[i] >= 0:
                marks[w.cell(int(goals[i]))] = "+"
        for i in live:
            mark = _ARROWS[world.headings[i]] if world.motion == "turn" else str(i % 10)
            marks[tuple(int(v) for v in world.rc[i])] = mark
    return w.show(marks) + "\n"


def rgb(world: World, colours: np.ndarray | None = None) -> np.ndarray:
    """``(H * px, W * px, 3)`` uint8: the cells in their kinds' colours, each
    live robot a square in its colour (``colours``, default ``palette``) with
    a small one on its goal, and in the turn model a dark strip on the side it faces."""
    w = world.warehouse
    px = max(3, min(16, 640 // max(w.height, w.width)))
    kinds = np.zeros((len(Kind), 3), dtype=np.uint8)
    for kind, value in CELL_COLOURS.items():
        kinds[kind] = value
    image = np.repeat(np.repeat(kinds[w.kinds], px, axis=0), px, axis=1)
    if not world.ready:
        return image
    colours = palette(world.n_robots) if colours is None else colours
    m = max(1, px // 5)
    goals, rcs, heads = world.goals, world.rc, world.headings
    for i in world.live:
        colour = colours[i]
        if goals[i] >= 0:  # goal: a small square in the robot's colour
            gr, gc = w.cells[goals[i]] * px
            image[gr + 2 * m:gr + px - 2 * m, gc + 2 * m:gc + px - 2 * m] = colour
        r, c = rcs[i] * px
        image[r + m:r + px - m, c + m:c + px - m] = colour
        if world.motion == "turn":  # the front: a dark strip on the side it faces
            dr, dc = OFFSETS[heads[i]]
            r0, c0 = r + m + (px - 2 * m - m) * (dr > 0), c + m + (px - 2 * m - m) * (dc > 0)
            rows = slice(r0, r0 + m) if dr else slice(r + m, r + px - m)
            cols = slice(c0, c0 + m) if dc else slice(c + m, c + px - m)
            image[rows, cols] = colour // 3
    return image


def show(image: np.ndarray, figure: tuple | None, fps: float) -> tuple:
    """Draw ``image`` in a matplotlib window: ``figure`` is the ``(figure, image
    artist)`` of the last call (None: open one); returns it for the next call."""
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise FleetError(
            "render_mode='human' needs matplotlib: pip install matplotlib (in the source tree: "
            "pip install -e '.[render]')"
        ) from None
    if figure is None:
        fig, ax = plt.subplots()
        ax.set_axis_off()
        figure = (fig, ax.imshow(image))
    else:
        figure[1].set_data(image)
    figure[0].canvas.draw_idle()
    if plt.get_backend().lower() != "agg":
        plt.pause(1.0 / fps)
    return figure
