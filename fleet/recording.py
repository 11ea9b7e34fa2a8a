"""Recording a run: the loop's steps as MCAP (``fleet.logs``), built in one place.

``RecordingObserver`` watches the loop and hands each step over as a compact
payload: the env's arrays (``info_arrays``), the replanned robots' cell ids
and the few events only the loop can see. ``StepBuilder`` turns a payload
into ``Recorder.step``'s arguments. It is the one step builder: it runs in
the loop's thread for an in-process ``fleet.logs.Recorder``, and in the
writing process for a ``fleet.logs.background.BackgroundRecorder``, so the
two write the same file, byte for byte.
"""

from __future__ import annotations

import numpy as np

from fleet.envs.maps import Warehouse
from fleet.envs.tasks import PickPackTasks
from fleet.metrics import FleetMetrics, is_waiting
from fleet.observers import Observer, StepOutcome

__all__ = ["OrderLog", "RecordingObserver", "StepBuilder", "order_meta", "recorded_metrics", "robot_states",
           "step_events"]


class RecordingObserver(Observer):
    """The recorder's view of each step: robots, metrics, events, routes.

    ``recorder`` is a ``fleet.logs.Recorder`` (the payload is built into a
    step here, by ``StepBuilder``) or a ``BackgroundRecorder`` (its writing
    process builds it, with its own ``StepBuilder``)."""

    def __init__(self, recorder, env, warehouse: Warehouse, names: list[str], orders: PickPackTasks | None,
                 metrics: FleetMetrics, errands=None) -> None:
        self.recorder, self.env, self.names, self.metrics = recorder, env, names, metrics
        self.errands = errands  # each robot's (task, errand, errands), for tasks of several errands
        self.cell_rc = [(int(r), int(c)) for r, c in warehouse.cells]
        self.orders = OrderLog(orders, names, warehouse) if orders is not None else None
        self.build = None if hasattr(recorder, "step_raw") else StepBuilder(warehouse, names)

    def _payload(self, o: StepOutcome, sched) -> tuple:
        events = (self.orders.events(o.step) if self.orders else []) + self._faults(o)
        plans, tail = None, []
        if sched is not None:
            plans = {i: sched.plan_of(i) for i in sched.replanned} or None
            tail = this_steps(sched.events, o.step)
        arrays = self.env.info_arrays()
        keys = tuple(arrays)  # one array of rows pickles in a tenth of the time of eight arrays
        packed = np.vstack([arrays["rc"].T] + [arrays[k] for k in keys[1:]])
        return (o.step, keys, packed, len(sched.replanned) if sched is not None else 0, tail, plans,
                [tuple(e) for e in events], self._orders(), self._errands(), self._closed(o))

    def _hand_over(self, payload: tuple) -> None:
        if self.build is None:
            self.recorder.step_raw(payload)
            return
        from fleet.logs import RobotState

        step, states, metrics, events, routes, closed = self.build(payload)
        self.recorder.step(step, [RobotState._make(r) for r in states], metrics, events, routes, closed)

    def start(self, first: StepOutcome) -> None:
        self._hand_over(self._payload(first, None))

    def step(self, o: StepOutcome) -> None:
        self._hand_over(self._payload(o, o.scheduler))

    def end(self) -> None:
        self.recorder.congestion(self.metrics.waits)  # the metrics' count, by the same definition of waiting

    def _errands(self):
        return self.errands() if self.errands is not None else None

    def _faults(self, o: StepOutcome) -> list:
        """The env's fault events for the coming step, for /fleet/events."""
        from fleet.logs import Event

        out = []
        for kind, who, steps in o.fault_events:
            if kind == "delay":
                out.append(Event("warning", self.names[who], "delay", f"delayed for {steps} steps"))
            elif kind == "breakdown":
                what = "for good" if steps < 0 else f"for {steps} steps"
                out.append(Event("error", self.names[who], "breakdown", f"broken down {what}, blocks its cell"))
            elif kind == "repaired":
                out.append(Event("info", self.names[who], "repaired", "repaired, moving again"))
            else:  # closed, reopened: a cell
                cell = self.cell_rc[who]
                span = "" if kind == "reopened" else (" for good" if steps < 0 else f" for {steps} steps")
                out.append(Event("warning" if kind == "closed" else "info", "", kind, f"cell {cell} {kind}{span}"))
        return out

    def _closed(self, o: StepOutcome) -> list | None:
        """The cells closed for the coming step, when that changed (for /map)."""
        if not any(kind in ("closed", "reopened") for kind, _, _ in o.fault_events):
            return None
        return sorted(self.cell_rc[c] for c in o.closed_next)

    def _orders(self) -> tuple[int, int] | None:
        """Orders delivered and waiting, in pickpack runs."""
        return (self.orders.delivered, self.orders.source.waiting) if self.orders is not None else None


def recorded_metrics(step: int, done: int, waiting: int, collisions: int, orders: tuple[int, int] | None) -> dict:
    """``/fleet/metrics`` of a step: the tasks done so far, throughput, waiting robots,
    collisions so far, and in pickpack runs the orders delivered and waiting."""
    out = {"tasks_completed": done, "throughput": done / step if step else 0.0, "waiting": waiting,
           "collisions": collisions}
    if orders is not None:
        out["orders_delivered"], out["orders_waiting"] = orders
    return out


def this_steps(scheduler_events: list, step: int) -> list:
    """The scheduler's events of the step that led to ``step`` (and any later),
    from the end of its list, in their order."""
    tail = []
    for event in reversed(scheduler_events):
        if event[0] < step - 1:
            break
        tail.append(event)
    return tail[::-1]


class StepBuilder:
    """``RecordingObserver``'s payload turned into ``Recorder.step``'s
    arguments (robots as plain tuples), step after step: the one step
    builder, in the loop's thread or in the writing process."""

    def __init__(self, warehouse: Warehouse, names: list[str]) -> None:
        self.warehouse, self.names = warehouse, names
        self.cell_rc: list | None = None
        self.before = self.infos = self.counts = None
        self.done = self.collisions = 0

    def __call__(self, payload: tuple) -> tuple:
        from types import SimpleNamespace

        from fleet.envs.warehouse_v0 import infos_from_arrays
        from fleet.logs import Event

        step, keys, packed, replanned, tail, plans, extra, orders, errands, closed = payload
        names = self.names
        if self.cell_rc is None:
            self.cell_rc = [tuple(rc) for rc in self.warehouse.cells.tolist()]
        arrays = {"rc": packed[:2].T, **{k: packed[2 + j] for j, k in enumerate(keys[1:])}}
        arrays["collided"] = arrays["collided"].astype(bool)
        infos = infos_from_arrays(self.warehouse, names, arrays)
        after = [tuple(rc) for rc in arrays["rc"].tolist()]
        # a robot finished a task this step where it reached its goal: its count went up (its reward was > 0)
        count = arrays["tasks_completed"]
        done = [] if self.counts is None else [names[k] for k in np.flatnonzero(count > self.counts).tolist()]
        self.counts = count.copy()
        if step == 0:
            events = step_events(0, names, None, infos)
            states = robot_states(names, after, infos, errands=errands)
            waiting = 0
        else:
            wait = [is_waiting(b, a, infos[n]) for n, b, a in zip(names, self.before, after, strict=True)]
            hit = [a for a in names if infos[a]["collided"]]
            self.done += len(done)
            self.collisions += len(hit)
            sched = SimpleNamespace(replanned=range(replanned), events=tail)
            events = step_events(step, names, self.infos, infos, done, hit, sched)
            states = robot_states(names, after, infos, wait, errands)
            waiting = sum(wait)
        events += [Event(*e) for e in extra]
        metrics = recorded_metrics(step, self.done, waiting, self.collisions, orders)
        cell_rc = self.cell_rc
        routes = {names[i]: [cell_rc[c] for c in path] for i, path in plans.items()} if plans else None
        self.before, self.infos = after, infos
        return step, states, metrics, events, routes, closed


def robot_states(names, cells, infos, waiting=None, errands=None) -> list[tuple]:
    """The robots as the recorder sees them, as plain tuples in ``fleet.logs.RobotState``'s
    order; a waiting robot (``StepOutcome.waiting``) is drawn as ``waiting``;
    ``errands``: each robot's errand (tasks of several errands)."""
    out = []
    for k, a in enumerate(names):
        r, c = cells[k]
        info = infos[a]
        if info["stopped"]:
            phase = "stopped"
        elif info["delayed"]:
            phase = "delayed"
        else:
            phase = "waiting" if waiting is not None and waiting[k] else info["phase"]
        out.append((a, r, c, phase, info["goal"], info.get("heading"), errands[k] if errands is not None else None))
    return out


def order_meta(source: PickPackTasks) -> dict:
    return {"pick_steps": source.pick_steps, "drop_steps": source.drop_steps, "order_rate": source.order_rate,
            "backlog": source.backlog}


class OrderLog:
    """Turns the order source's log into /fleet/events, step by step: each
    order's arrival, assignment, pick and delivery (with its cycle time)."""

    def __init__(self, source: PickPackTasks, names: list[str], warehouse: Warehouse) -> None:
        self.source, self.names, self.cell = source, names, warehouse.cell
        self.seen = 0  # orders announced
        self.held = [None] * len(names)  # the order each robot held, and whether it was picked
        self.delivered = 0

    def events(self, step: int) -> list:
        from fleet.logs import Event

        src, out = self.source, []
        orders = src.orders
        for o in orders[self.seen:]:
            out.append(Event("info", "", "order_arrived", f"order {o.id} for pick {self.cell(o.pick)}"))
        self.seen = len(orders)
        for k, name in enumerate(self.names):
            now = src.order_of(k)
            was = self.held[k]
            if was is not None and (now is None or now.id != was[0]):
                o = orders[was[0]]
                out.append(Event("info", name, "order_delivered",
                                 f"order {o.id} delivered at {self.cell(o.station)}, "
                                 f"{o.cycle_time} steps after it arrived"))
                self.delivered += 1
                was = None
            if now is not None:
                if was is None:
                    out.append(Event("info", name, "order_assigned", f"order {now.id} to pick {self.cell(now.pick)}"))
                    was = (now.id, False)
                if now.picked >= 0 and not was[1]:
                    out.append(Event("info", name, "order_picked",
                                     f"order {now.id} picked, to station {self.cell(now.station)}"))
                    was = (now.id, True)
            self.held[k] = was
        return out


def step_events(step, names, old_infos, infos, finished=(), hit=(), scheduler=None):
    """What happened at a step, for /fleet/events."""
    from fleet.logs import Event

    out = []
    for a in finished:
        out.append(Event("info", a, "task_finished", f"task {infos[a]['tasks_completed']} finished"))
    # A new goal is a new task (at a goal, or after the work there).
    for a in names:
        info = infos[a]
        goal = info["goal"]
        if goal is not None and (old_infos is None or old_infos[a]["goal"] != goal) and (
                info["phase"] in ("to_pick", "to_station")):
            out.append(Event("info", a, "task_assigned", f"{info['phase']} {tuple(goal)}"))
    for a in hit:
        out.append(Event("warning", a, "collision", "move blocked by another robot"))
    if scheduler is not None:
        if len(scheduler.replanned) > 1:
            out.append(Event("info", "", "replan", f"{len(scheduler.replanned)} robots replanned"))
        for t, kind, text in this_steps(scheduler.events, step):
            if t == step - 1 and kind in ("deadlock", "jam"):
                out.append(Event("warning", "", "deadlock", text))
            elif t == step - 1 and kind == "unreachable":
                robot = int(text.split()[1])  # the scheduler's message: "robot {index} cannot reach ..."
                out.append(Event("warning", names[robot], "unreachable", text))
    return out
