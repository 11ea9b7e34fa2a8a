"""From a ``RunConfig`` to the parts of a run: the one place its defaults are decided.

``prepare(config)`` loads the map or the League of Robot Runners problem,
fills in every setting left at ``None`` (4 robots, 500 steps, pickpack tasks,
random starts and grid moves; a problem's team, starts, tasks and turning
robots), builds the fault model and the shared route table, and checks that
the parts fit together (stations for pickpack runs, homes for ``starts =
"homes"``). ``fleet simulate``, ``fleet sweep`` and ``fleet.simulate()`` all
start here.

>>> s = prepare(RunConfig())
>>> s.warehouse.name, s.robots, s.steps, s.tasks, s.starts, s.motion
('seed', 4, 500, 'pickpack', 'random', 'grid')
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from fleet.config import DROP_TIME, PICK_TIME, RunConfig
from fleet.envs.errors import EnvError, FleetError
from fleet.envs.faults import FaultModel, parse_closure, parse_steps
from fleet.envs.maps import Warehouse, load_map, parse_cells
from fleet.envs.tasks import PickPackTasks
from fleet.planners.qlearning import train

__all__ = ["DEFAULTS", "DENSE_PAIRS", "Setup", "check_stations", "fault_model", "goal_table", "order_source", "prepare"]

#: The largest dense table (goals x cells) ``--learn-congestion`` takes on; its
#: working arrays hold several numbers per (goal, cell, action). For scale:
#: kiva-33x46's 480 endpoints are 0.6 million pairs, warehouse-10-20-10-2-1's 2,776
#: are 16 million, warehouse-20-40-10-2-1's 10,356 are 234 million.
DENSE_PAIRS = 50_000_000

#: What a setting left at ``None`` becomes in a run without a problem file.
DEFAULTS = {"map": "seed", "robots": 4, "steps": 500, "tasks": "pickpack", "starts": "random", "motion": "grid",
            "delay_p": 0.0, "delay_model": "bernoulli", "delay_steps": "2-8", "delay_durations": "uniform"}


@dataclass(frozen=True)
class Setup:
    """A run's parts, every default filled in."""

    config: RunConfig
    warehouse: Warehouse
    problem: Any  # a fleet.envs.lorr problem, or None
    robots: int
    steps: int
    tasks: str  # pickpack, endpoints, or problem
    source: Any  # what the environment draws tasks from: the task model's name or a problem's task source
    starts: Any  # homes, random, or a problem's start cells
    motion: str
    agent_counter: int  # execution ticks per action (2026 problems)
    ticks: int | None  # execution ticks to run (2026 problems), or None
    faults: FaultModel | None
    table: Any  # the shared route table

    def replace(self, **parts: Any) -> Setup:
        """A copy with these parts changed: start cells, a fault model, a task
        source, ticks per action (for callers that build a part themselves)."""
        return dataclasses.replace(self, **parts)

    @property
    def name(self) -> str:
        """The problem's name, else the map's: what a default recording is called."""
        return self.problem.name if self.problem is not None else self.warehouse.name


def prepare(config: RunConfig | None = None, table: Any = None) -> Setup:
    """The parts of ``config``'s run (see the module docstring); ``table``: a
    shared route table to reuse instead of a new one (False: none, for a
    caller that only reads the map and the settings)."""
    config = config or RunConfig()
    problem = None
    if config.problem is not None:
        from fleet.envs.lorr import read_problem

        problem = read_problem(config.problem)
        warehouse, robots, tasks = problem.warehouse, problem.team_size, "problem"
    else:
        stations = parse_cells(config.stations) if config.stations else None
        warehouse = load_map(config.map if config.map is not None else DEFAULTS["map"], stations=stations)
        robots = config.robots if config.robots is not None else DEFAULTS["robots"]
        tasks = config.tasks or DEFAULTS["tasks"]
    motion = config.motion or ("turn" if problem is not None else DEFAULTS["motion"])
    agent_counter = problem.agent_counter if problem is not None and motion == "turn" else 1
    steps = config.steps if config.steps is not None else DEFAULTS["steps"]
    if config.ticks is not None:
        ticks = config.ticks
        steps = -(-ticks // agent_counter)
    else:
        ticks = steps * agent_counter if agent_counter > 1 else None
    check_stations(warehouse, tasks)
    faults = fault_model(config, warehouse, problem)
    if config.assign is not None:
        _check_assign(config, problem, tasks)
    if table is False:
        table = None
    elif table is None:
        table = goal_table(warehouse, tasks, config.route_memory, dense=config.learn_congestion, motion=motion)
    if problem is not None:
        from fleet.envs.lorr import LoRRTasks

        source: Any = (_pool(problem, config.assign, table) if problem.edition in (2024, 2026)
                       else LoRRTasks(problem))
        starts: Any = problem.start_cells
    else:
        source, starts = tasks, config.starts or DEFAULTS["starts"]
    return Setup(config, warehouse, problem, robots, steps, tasks, source, starts, motion, agent_counter, ticks,
                 faults, table)


def _pool(problem: Any, assign: str | None, table: Any = None):
    """A task-pool problem's task source, with the assigner ``assign`` names
    (None: the pool's own), costing pairs and errand chains by ``table``
    (the shared route table; None: Manhattan)."""
    from fleet.envs.lorr import LoRRPool

    if assign is None:
        return LoRRPool(problem)
    assigner, costs = _assigner(assign, table)
    # The 2024 rules let a task change robots until its first errand is reached; 2026's keep it with its robot.
    # (Round robin does not look at distances: given again each step, it would only shuffle the tasks.)
    return LoRRPool(problem, assigner, reassign=problem.edition == 2024 and assign != "roundrobin", costs=costs)


def _assigner(assign: str, table: Any) -> tuple[Any, Any]:
    """The assigner ``assign`` names and the ``RouteCosts`` of ``table`` it costs pairs by (None: no
    table, or round robin, which does not look at distances: Manhattan)."""
    from fleet.planners.assignment import RouteCosts, make_assigner

    costs = RouteCosts(table) if table is not None and assign != "roundrobin" else None
    return make_assigner(assign, costs), costs


def _check_assign(config: RunConfig, problem: Any, tasks: str) -> None:
    """``--assign`` needs something to choose: a task pool, or pickpack orders that wait."""
    if problem is not None and problem.edition == 2023:
        if config.assign == "roundrobin" and problem.strategy.startswith("roundrobin"):
            return  # what the file says already
        raise FleetError(f"--assign {config.assign}: a 2023 problem hands out its tasks by its "
                         f"taskAssignmentStrategy ({problem.strategy}); assignment applies to the task pools of 2024 "
                         "and 2026 problems")
    if problem is None and tasks != "pickpack":
        raise FleetError(f"--assign {config.assign}: assignment applies to pickpack orders and to the task pools of "
                         f"LoRR 2024 and 2026 problems, not to {tasks} tasks")
    if problem is None and config.order_rate is None and config.backlog is None:
        raise FleetError(f"--assign {config.assign}: with an endless backlog every free robot takes a new order at "
                         "once, so there is nothing to choose: give --order-rate or --backlog")


def check_stations(warehouse: Warehouse, tasks: str) -> None:
    """Pickpack tasks need packaging stations on the map."""
    if tasks == "pickpack" and warehouse.station_ids.size == 0:
        raise FleetError(f"{warehouse.source or warehouse.name}: pickpack tasks need packaging stations and the map "
                         "has none: add some with --stations R,C;R,C, or use --tasks endpoints")


def fault_model(config: RunConfig, warehouse: Warehouse, problem: Any = None) -> FaultModel | None:
    """The ``FaultModel`` of ``config``'s fault settings (None: no faults); a
    problem's ``delayConfig`` supplies the delays."""
    delay_p = config.delay_p or 0.0
    mtbf = config.breakdown_mtbf or 0.0
    repair = str(config.repair_steps).strip()
    if repair == "never":
        repair_steps = None
    elif repair.isdigit() and int(repair) >= 1:
        repair_steps = int(repair)
    else:
        raise FleetError(f"--repair-steps {config.repair_steps!r}: expected a whole number of steps >= 1 or 'never'")
    closures = []
    for text in config.close:
        rc, start, end = parse_closure(text)
        closures.append((warehouse.cell_id(rc, what=f"--close {text}: the cell"), start, end))
    scripted = []
    for text in config.breakdown:
        robot, _, step = str(text).partition("@")
        if not (robot.strip().isdigit() and step.strip().isdigit() and int(step) >= 1):
            raise FleetError(f"--breakdown {text!r}: expected ROBOT@STEP, e.g. 3@100 (robot 3 at step 100)")
        scripted.append((int(robot), int(step)))
    model = FaultModel(delay_p=delay_p, delay_model=config.delay_model or DEFAULTS["delay_model"],
                       delay_steps=parse_steps(config.delay_steps or DEFAULTS["delay_steps"]),
                       delay_durations=config.delay_durations or DEFAULTS["delay_durations"],
                       breakdown_mtbf=mtbf or None, breakdowns=tuple(scripted), repair_steps=repair_steps,
                       closures=tuple(closures))
    if problem is not None and problem.delay is not None and problem.delay.p_delay > 0:
        mine = [k for k in ("delay_p", "delay_model", "delay_steps", "delay_durations")
                if getattr(config, k) is not None]
        if mine:
            names = ", ".join("--" + k.replace("_", "-") for k in mine)
            raise FleetError(f"{names}: the delays come from the problem's delayConfig ({config.problem}); leave "
                             f"{'it' if len(mine) == 1 else 'them'} out")
        return problem.fault_model(breakdown_mtbf=model.breakdown_mtbf, breakdowns=model.breakdowns,
                                   repair_steps=model.repair_steps, closures=model.closures)
    return model if model.active else None


def goal_table(warehouse: Warehouse, tasks: str, memory: int | str | None = None, dense: bool = False,
               motion: str = "grid"):
    """The shared route table for a task mode: a ``RouteTable`` that learns
    each goal's routes the first time a robot is sent there, under the memory
    cap ``memory`` (bytes, or ``"512M"``, ``"2G"``; default
    ``fleet.planners.routes.DEFAULT_MEMORY``, 1 GiB, and ``TURN_MEMORY``, 2 GiB, for
    turning robots, whose scheduler's table over headings takes the same
    cap). With ``dense`` the dense
    ``QTable`` over every pick endpoint (and the packaging stations, where
    tasks visit them), learned ahead by synchronous sweeps: what
    ``--learn-congestion`` learns again from."""
    if not dense:
        from fleet.planners.routes import DEFAULT_MEMORY, TURN_MEMORY, RouteTable

        if memory is None:
            memory = TURN_MEMORY if motion == "turn" else DEFAULT_MEMORY
        return RouteTable(warehouse, memory=memory)
    goals = [int(g) for g in warehouse.endpoint_ids]
    if tasks in ("pickpack", "single"):
        goals += [int(s) for s in warehouse.require_stations() if int(s) not in set(goals)]
    if len(goals) * warehouse.n_cells > DENSE_PAIRS:
        raise EnvError(f"--learn-congestion re-learns a dense table of every goal, and {len(goals)} goals x "
                       f"{warehouse.n_cells} cells of {warehouse.name} is more than it takes ({DENSE_PAIRS:,} "
                       "goal-cell pairs); run without it on this map")
    return train(warehouse, warehouse.cells_of(goals), mode="sweep", until_optimal=True)


def order_source(
    pick_time: float = PICK_TIME,
    drop_time: float = DROP_TIME,
    order_rate: float | None = None,
    backlog: int | None = None,
    step_seconds: float = 1.0,
    assign: str | None = None,
    table: Any = None,
) -> PickPackTasks:
    """The ``pickpack`` task source for times in seconds (rounded up to whole
    steps of ``step_seconds``) and an order stream (orders per hour);
    ``assign`` names the assigner of waiting orders to idle robots
    (``fleet.planners.assignment``; None: the oldest order to the nearest
    robot), costing the drive to a pick by ``table``, the shared route table
    (None: Manhattan)."""
    def steps_of(value: float, name: str) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise EnvError(f"{name} must be a number of seconds >= 0, got {value!r}")
        return math.ceil(value / step_seconds - 1e-9)

    return PickPackTasks(pick_steps=steps_of(pick_time, "pick_time"), drop_steps=steps_of(drop_time, "drop_time"),
                         order_rate=order_rate, backlog=backlog, step_seconds=step_seconds,
                         assigner=_assigner(assign, table)[0] if assign is not None else None)
