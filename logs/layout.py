"""The Foxglove layout for fleet's recordings, fitted to a map and a task mode.

The package ships ``foxglove-layout.json``: a 3D panel (the map, the robots,
their routes, the congestion map hidden), a plot of throughput, a plot of
waiting robots and orders waiting, and the event log. ``layout`` returns it,
with the top-down camera far enough to frame the whole of ``warehouse`` (the
map is centred on the world's origin, one cell per metre) and, for tasks that
have no orders (``endpoints``), without the orders-waiting series that such a
run never records.

>>> from fleet.envs.maps import parse_map
>>> lay = layout(parse_map("." * 100), tasks="endpoints")
>>> camera(lay)["distance"], [p["value"] for p in plot(lay, "waiting")["paths"]]
(83, ['/fleet/metrics.waiting'])
"""

from __future__ import annotations

import json
import math
from importlib import resources

from fleet.envs.maps import Warehouse

__all__ = ["camera", "layout", "plot", "shipped_text"]

_ASPECT = 1.6  # the 3D panel's width over its height, as the layout splits the window


def shipped_text() -> str:
    """The layout file shipped inside the package, as it is."""
    return resources.files("fleet.logs").joinpath("foxglove-layout.json").read_text(encoding="utf-8")


def camera(lay: dict) -> dict:
    """The 3D panel's camera state in a layout."""
    return next(c for k, c in lay["configById"].items() if k.startswith("3D!"))["cameraState"]


def plot(lay: dict, name: str) -> dict:
    """The plot panel ``Plot!fleet<name>`` of a layout."""
    return lay["configById"][f"Plot!fleet{name}"]


def layout(warehouse: Warehouse | None = None, tasks: str | None = None) -> dict:
    """The shipped layout, its camera fitted to ``warehouse`` and its plots to ``tasks``."""
    lay = json.loads(shipped_text())
    if warehouse is not None:  # the visible height of the top-down view is about distance * 2 tan(fovy / 2)
        cam = camera(lay)
        span = max(warehouse.height, warehouse.width / _ASPECT) * 1.1
        cam["distance"] = max(10, math.ceil(span / (2 * math.tan(math.radians(cam["fovy"]) / 2))))
        cam["far"] = max(cam["far"], 4 * cam["distance"])
    if tasks is not None and tasks != "pickpack":
        waiting = plot(lay, "waiting")
        waiting["paths"] = [p for p in waiting["paths"] if not p["value"].endswith(".orders_waiting")]
        waiting["title"] = "Waiting robots"
    return lay
