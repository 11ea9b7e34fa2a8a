"""Fleet metrics of a simulated run, gathered step by step.

``FleetMetrics.observe`` is called once per step with where the robots were
and where they are; ``summary`` gives the figures a warehouse engineer reads:
tasks completed, throughput per step and per hour, task times (from a task's
assignment to its completion: median and 95th percentile), each robot's share
of time moving, waiting (it has a task and did not move), working (picking or
dropping) and idle (no task), waits per cell (the congestion map), station
queues (robots bound for a station waiting while another robot is dropping
there: mean and longest, with each station's busy share), collisions and
planner time. ``add_orders`` adds the order figures of a pick-and-pack run:
orders arrived, delivered and still waiting, orders per hour, and the order
cycle time from arrival to delivery (median and 95th percentile, seconds).

>>> from fleet.envs.maps import load_map
>>> m = FleetMetrics(load_map("seed"), ["robot_0"])
>>> m.observe([(5, 0)], [(5, 1)], {"robot_0": {"goal": (5, 3), "collided": False}}, {"robot_0": -1.0})
>>> m.summary()["robot_shares"]
{'moving': 1.0, 'waiting': 0.0, 'working': 0.0, 'idle': 0.0}
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from fleet.envs.maps import Cell, Warehouse

__all__ = ["HEATMAP_FORMATS", "FleetMetrics", "is_waiting", "save_heatmap"]


def is_waiting(before: Cell, after: Cell, info: Mapping) -> bool:
    """The one definition of a waiting robot, for the metrics, the recorded
    ``/fleet/metrics`` and the robots drawn as waiting: it has a goal, is not
    at work where it stands (picking or dropping), and did not move this step."""
    return before == after and info["goal"] is not None and info.get("busy", 0) == 0


class FleetMetrics:
    """Accumulates per-step observations of a fleet into run metrics.

    Args:
        warehouse: the map (for the congestion grid).
        names: the robots' agent names, in a fixed order.
        step_seconds: simulated seconds per step (for per-hour figures).
    """

    def __init__(self, warehouse: Warehouse, names: Sequence[str], step_seconds: float = 1.0) -> None:
        self.warehouse = warehouse
        self.names = list(names)
        self.step_seconds = float(step_seconds)
        n = len(self.names)
        self.steps = 0
        self.moving = np.zeros(n, dtype=np.int64)
        self.driving_empty = np.zeros(n, dtype=np.int64)  # moves on the way to a pick (pickpack orders)
        self.waiting = np.zeros(n, dtype=np.int64)
        self.idle = np.zeros(n, dtype=np.int64)
        self.working = np.zeros(n, dtype=np.int64)
        self.stations = [tuple(int(v) for v in warehouse.cells[s]) for s in warehouse.station_ids]
        self._station_index = {rc: k for k, rc in enumerate(self.stations)}
        self.station_busy = np.zeros(len(self.stations), dtype=np.int64)
        self.queue_sum = np.zeros(len(self.stations), dtype=np.int64)
        self.queue_max = np.zeros(len(self.stations), dtype=np.int64)
        self.orders: dict | None = None
        self.tasks = np.zeros(n, dtype=np.int64)
        self.waits = np.zeros(warehouse.shape, dtype=np.int64)
        self.collisions = 0
        self.task_times: list[int] = []
        self._assigned = [0] * n
        self.planner_step_seconds: list[float] = []  # every step's

    def observe(
        self,
        before: Sequence[Cell],
        after: Sequence[Cell],
        infos: Mapping[str, Mapping],
        rewards: Mapping[str, float],
        planner_seconds: float = 0.0,
    ) -> None:
        """One step: the robots' cells before and after it, the env's infos and rewards."""
        self.steps += 1
        self.planner_step_seconds.append(planner_seconds)
        index = self._station_index
        serving = [index[after[k]] for k, name in enumerate(self.names)
                   if infos[name].get("phase") == "dropping" and after[k] in index] if index else ()
        queue = np.zeros(len(self.stations), dtype=np.int64)
        for k, name in enumerate(self.names):
            info = infos[name]
            if before[k] != after[k]:
                self.moving[k] += 1
                if info.get("phase") in ("to_pick", "picking"):  # on its way to the pick, or there now
                    self.driving_empty[k] += 1
            elif info.get("busy", 0) > 0:
                self.working[k] += 1
            elif is_waiting(before[k], after[k], info):
                if serving and info.get("phase") == "to_station":
                    s = index.get(info["goal"])
                    if s is not None and s in serving:
                        queue[s] += 1
                self.waiting[k] += 1
                r, c = after[k]
                self.waits[r, c] += 1
            else:
                self.idle[k] += 1
            if info.get("collided"):
                self.collisions += 1
            if rewards.get(name, 0.0) > 0:  # a goal reached (+100, even after a collision penalty)
                self.tasks[k] += 1
                self.task_times.append(self.steps - self._assigned[k])
                self._assigned[k] = self.steps
        if index:
            for s in serving:
                self.station_busy[s] += 1
            self.queue_sum += queue
            np.maximum(self.queue_max, queue, out=self.queue_max)

    def add_orders(self, orders: Sequence, waiting: int) -> None:
        """The order figures, from a pick-and-pack source's order log
        (``fleet.envs.tasks.Order`` records) and the orders still unassigned."""
        cycles = np.array([o.cycle_time for o in orders if o.cycle_time is not None], dtype=float)
        cycles *= self.step_seconds
        span = max(self.steps, 1) * self.step_seconds
        self.orders = {
            "orders_arrived": len(orders),
            # the share of robot time spent driving empty to a pick (the order's cost before it is carried)
            "driving_empty_share": float(self.driving_empty.sum() / (max(self.steps, 1) * max(len(self.names), 1))),
            "orders_delivered": int(cycles.size),
            "orders_waiting": int(waiting),
            "orders_per_hour": cycles.size / span * 3600.0,
            "order_cycle_time_median_s": float(np.median(cycles)) if cycles.size else None,
            "order_cycle_time_p95_s": float(np.percentile(cycles, 95)) if cycles.size else None,
        }

    def summary(self) -> dict:
        """Every figure, as plain JSON-ready values."""
        steps = max(self.steps, 1)
        done = int(self.tasks.sum())
        times = np.array(self.task_times, dtype=float)
        robots = [
            {"id": name, "tasks": int(self.tasks[k]), "moving": self.moving[k] / steps,
             "waiting": self.waiting[k] / steps, "working": self.working[k] / steps, "idle": self.idle[k] / steps}
            for k, name in enumerate(self.names)
        ]
        n = max(len(self.names), 1)
        stations = [
            {"cell": list(rc), "busy": self.station_busy[k] / steps, "queue_mean": self.queue_sum[k] / steps,
             "queue_max": int(self.queue_max[k])}
            for k, rc in enumerate(self.stations)
        ]
        return {
            "tasks_completed": done,
            "steps": self.steps,
            "throughput_per_step": done / steps,
            "throughput_per_hour": done / (steps * self.step_seconds) * 3600.0,
            "task_time_median": float(np.median(times)) if times.size else None,
            "task_time_p95": float(np.percentile(times, 95)) if times.size else None,
            "robot_shares": {
                "moving": float(self.moving.sum() / (steps * n)),
                "waiting": float(self.waiting.sum() / (steps * n)),
                "working": float(self.working.sum() / (steps * n)),
                "idle": float(self.idle.sum() / (steps * n)),
            },
            **(self.orders or {}),
            "station_queue_mean": float(self.queue_sum.sum() / steps),
            "station_queue_max": int(self.queue_max.max()) if self.stations else 0,
            "stations": stations,
            "robots": robots,
            "collisions": self.collisions,
            "ms_per_step": 1000.0 * sum(self.planner_step_seconds) / steps,
            "ms_per_step_max": 1000.0 * max(self.planner_step_seconds, default=0.0),
            "ms_per_step_p99": 1000.0 * float(np.percentile(self.planner_step_seconds, 99))
            if self.planner_step_seconds else 0.0,
            # over the League of Robot Runners' planTimeLimit (the Start-Kit's default, 1 s): a forced wait there
            "steps_over_1s": int(sum(t > 1.0 for t in self.planner_step_seconds)),
            "congestion": self.waits.tolist(),
        }


#: The picture formats ``save_heatmap`` writes (matplotlib's, by the file's suffix).
HEATMAP_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "webp", "tif", "tiff", "eps")


def save_heatmap(warehouse: Warehouse, waits, path, title: str = "") -> str | None:
    """Draw the congestion map over the layout as a PNG; returns a message
    instead when matplotlib is missing (the run's results are unaffected)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return f"matplotlib is not installed: no {path} (in the source tree: pip install -e '.[render]')"
    fig = heatmap_figure(warehouse, waits, title, plt)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return None


def heatmap_figure(warehouse: Warehouse, waits, title: str = "", plt=None):
    """The congestion map over the layout, as a matplotlib figure: shelves
    dark, packaging stations and robot homes marked (in the legend), and a
    colour bar as tall as the map."""
    if plt is None:
        import matplotlib.pyplot as plt
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    from fleet.envs.maps import Kind

    grid = np.asarray(waits, dtype=float)
    shelves = warehouse.kinds == Kind.SHELF
    h, w = warehouse.shape
    fig, ax = plt.subplots(figsize=(max(4.0, w / 5), max(3.0, h / 5)))
    ax.imshow(np.where(shelves, 0.25, 0.95), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    shown = np.ma.masked_where(grid <= 0, grid)
    im = ax.imshow(shown, cmap="YlOrRd", interpolation="nearest", alpha=0.9)
    size = max(8.0, 600.0 / max(h, w))
    for ids, marker, colour, label in ((warehouse.station_ids, "s", "tab:blue", "packaging station"),
                                       (warehouse.home_ids, "o", "tab:green", "robot home")):
        if len(ids):
            rc = warehouse.cells[ids]
            ax.scatter(rc[:, 1], rc[:, 0], s=size, marker=marker, facecolors="none", edgecolors=colour,
                       linewidths=1.2, label=label)
    if len(warehouse.station_ids) or len(warehouse.home_ids):
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.02), ncol=2, frameon=False, fontsize=8)
    cax = make_axes_locatable(ax).append_axes("right", size="3%", pad=0.08)  # as tall as the map
    fig.colorbar(im, cax=cax, label="robot-steps waiting in the cell")
    ax.set_title(title or f"{warehouse.name}: where robots wait")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    fig.tight_layout()
    return fig
