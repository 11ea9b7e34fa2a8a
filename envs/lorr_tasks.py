"""The task sources of League of Robot Runners problems: 2023's strategies and 2026's task pool.

``LoRRTasks`` hands out a 2023 problem's tasks as its
``taskAssignmentStrategy`` says; ``LoRRPool`` reveals a 2026 problem's task
pool and is fleet's dispatcher for it. Both are ``fleet.envs.tasks`` task
sources, and follow the rules ``fleet.envs.lorr``'s docstring lists.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from fleet.envs.errors import EnvError
from fleet.envs.lorr_problem import Problem
from fleet.envs.maps import Warehouse
from fleet.envs.tasks import IDLE, TO_PICK

__all__ = ["LoRRPool", "LoRRTasks"]


def _check_env(p: Problem, warehouse: Warehouse, n_robots: int) -> None:
    """The environment a task source is reset in must have the problem's map and team."""
    if n_robots != p.team_size:
        raise EnvError(f"{p.source}: the problem has teamSize {p.team_size} but the environment has "
                       f"n_robots={n_robots}")
    if warehouse is not p.warehouse and not (warehouse.shape == p.warehouse.shape
                                             and np.array_equal(warehouse.index, p.warehouse.index)):
        raise EnvError(f"{p.source}: the environment's map {warehouse!r} is not the problem's "
                       f"{p.warehouse!r} (cell ids would disagree)")


class LoRRTasks:
    """The tasks of a LoRR problem, handed out as its ``taskAssignmentStrategy`` says.

    A ``TaskSource`` (``fleet.envs.tasks``): every goal is a ``to_pick`` goal. Each
    robot holds ``problem.tasks_reveal`` revealed tasks and works on the first;
    when it reaches it the next one becomes its goal and one more is revealed.
    ``roundrobin`` is lifelong (the file wraps round); under ``greedy`` and
    ``roundrobin-fixed`` a robot is done once no task is left for it. The
    rules and task ids are listed in the module's docstring. Assignment is
    deterministic: the generator the environment passes is not used.

    >>> from pathlib import Path
    >>> from fleet.envs.maps import parse_map
    >>> problem = Problem(parse_map("....."), np.array([0, 1]), np.array([4, 3, 2, 1, 0]), "roundrobin-fixed",
    ...                   2, 1, Path("p.json"))
    >>> src, rng = LoRRTasks(problem), np.random.default_rng(0)
    >>> src.reset(problem.warehouse, 2, rng)
    >>> src.assign(0, 0, rng), src.assign(1, 1, rng), src.task_ids().tolist()
    ((4, 0), (3, 0), [0, 3])
    >>> src.assign(0, 4, rng), src.assign(0, 2, rng), src.assign(0, 0, rng), src.task_ids().tolist()
    ((2, 0), (0, 0), None, [-1, 3])
    """

    def __init__(self, problem: Problem) -> None:
        if not isinstance(problem, Problem):
            raise EnvError(f"LoRRTasks needs a Problem (from read_problem), got {problem!r}")
        self.problem = problem
        #: True under ``roundrobin``: robots get tasks for ever
        self.lifelong = problem.strategy == "roundrobin"
        self._cells = problem.tasks.tolist()
        self._take = {"greedy": self._greedy, "roundrobin": self._roundrobin,
                      "roundrobin-fixed": self._fixed}[problem.strategy]

    def reset(self, warehouse: Warehouse, n_robots: int, rng: np.random.Generator) -> None:
        """Start again: reveal every robot's first tasks, robot 0 first (as the
        Start-Kit does before step 0). The map and number of robots must be
        the problem's."""
        p = self.problem
        _check_env(p, warehouse, n_robots)
        m, n = len(self._cells), n_robots
        self._counter = [0] * n  # tasks revealed to each robot so far (the doc's n_i)
        self._next_id = 0  # roundrobin: ids in order of revealing
        self._next_line = 0  # greedy: the next unassigned task of the file
        # roundrobin-fixed: robot i's tasks are the file's i, i + n, ...; its ids follow robot i - 1's
        per_robot = np.maximum(0, (m - np.arange(n) + n - 1) // n)
        self._first_id = (np.cumsum(per_robot) - per_robot).tolist()
        self._queue: list[deque[tuple[int, int]]] = [deque() for _ in range(n)]
        self._started = [False] * n
        self._current = np.full(n, -1, dtype=np.int64)
        self.now = 0
        self.finished = 0
        #: as ``LoRRPool``'s: ``(step, robot, task id, 1)`` for every task reached,
        #: ``(task id, step revealed, file line)`` and ``(step, robot, task id)`` assignments
        self.events: list[tuple[int, int, int, int]] = []
        self.reveal_log: list[tuple[int, int, int]] = []
        self.schedule_log: list[tuple[int, int, int]] = []
        for robot in range(n):
            self._reveal(robot)
            if self._queue[robot]:
                self._current[robot] = self._queue[robot][0][0]
                self.schedule_log.append((0, robot, int(self._current[robot])))

    def _roundrobin(self, robot: int) -> tuple[int, int] | None:
        k = self._counter[robot]
        self._counter[robot] = k + 1
        task_id, self._next_id = self._next_id, self._next_id + 1
        return task_id, (robot + k * self.problem.team_size) % len(self._cells)

    def _fixed(self, robot: int) -> tuple[int, int] | None:
        k = self._counter[robot]
        line = robot + k * self.problem.team_size
        if line >= len(self._cells):
            return None
        self._counter[robot] = k + 1
        return self._first_id[robot] + k, line

    def _greedy(self, robot: int) -> tuple[int, int] | None:
        line = self._next_line
        if line >= len(self._cells):
            return None
        self._next_line = line + 1
        return line, line

    def _reveal(self, robot: int) -> None:
        queue = self._queue[robot]
        while len(queue) < self.problem.tasks_reveal:
            task = self._take(robot)
            if task is None:
                return
            queue.append(task)
            self.reveal_log.append((task[0], self.now, task[1]))

    def tick(self, t: int, rng: np.random.Generator) -> None:
        """Step ``t`` is under way: the clock of ``events``."""
        self.now = t

    def assign(self, robot: int, cell: int, rng: np.random.Generator) -> tuple[int, int] | None:
        """The robot's current task, ``(cell id, TO_PICK)``: at reset its first
        task; after that, called when it has reached its goal, its next one
        (``None`` when it has none left). A task on the cell the robot stands
        on is returned too: the robot finishes it by its next step there."""
        queue = self._queue[robot]
        if self._started[robot]:
            if queue:
                self.events.append((self.now, robot, queue.popleft()[0], 1))  # reached: finished
                self.finished += 1
            self._reveal(robot)
        self._started[robot] = True
        if not queue:
            self._current[robot] = -1
            return None
        task_id, line = queue[0]
        if self._current[robot] != task_id:
            self.schedule_log.append((self.now, robot, task_id))
        self._current[robot] = task_id
        return self._cells[line], TO_PICK

    def task_ids(self) -> np.ndarray:
        """``(n_robots,)`` int64: the id of the task each robot is working on
        (the Start-Kit's task id, see the module's docstring), ``-1`` for none."""
        return self._current.copy()

    def revealed(self, robot: int) -> list[tuple[int, int]]:
        """The robot's revealed tasks as ``(task id, cell id)``, the current one
        first (``numTasksReveal`` of them while the file lasts)."""
        return [(task_id, self._cells[line]) for task_id, line in self._queue[robot]]


#: Up to this many pairs of robots holding a task they have not opened and
#: open tasks, every such robot is offered again at each dispatch (2024 rules);
#: beyond, only those a newly opened task might suit better (``LoRRPool._free_again``).
REOFFER_PAIRS = 2_000_000
#: Beyond ``REOFFER_PAIRS``, each newly opened task tempts at most this many of its nearest robots.
TEMPTED = 4


# ------------------------------------------------------- 2026 task pool
class LoRRPool:
    """The task pool of a LoRR 2024 or 2026 problem, and fleet's dispatcher for it.

    The rules (the 2026 ``Input_Output_Format.md`` and the Start-Kit v3.1.0's
    ``TaskManager``): ``int(numTasksReveal * teamSize)`` tasks are revealed
    at the start, in file order (the file read again from its first line
    when it runs out); task ids count from 0 in the order revealed. A task
    is a list of errands done in order by the robot it is assigned to; an
    errand is reached when the robot stands on its cell after a tick, in any
    heading, one errand per robot per tick; the task is finished with its
    last errand, and one more task is revealed for each task finished. A
    task once assigned stays with its robot.

    ``dispatch`` (the environment hands it the idle robots once per step)
    assigns open tasks: by the ``assigner`` given (``pairs(robot cells,
    first errands, chain lengths)``, as ``fleet.planners.assignment``'s
    assigners have it), or else every idle robot and open task pair is
    ranked by the robot's Manhattan distance to the task's first errand
    plus the Manhattan length of the errand chain (short tasks close by
    first), and pairs are taken best first, one task per robot. ``events`` logs
    ``(tick, robot, task id, errands done)`` as the Start-Kit's output does.

    >>> from pathlib import Path
    >>> from fleet.envs.maps import parse_map
    >>> w = parse_map(".....\\n.....")
    >>> problem = Problem(w, np.array([0, 9]), np.array([4, 5, 1, 8]), "pool", 2, 1.0, Path("p.json"),
    ...                   errands=np.array([0, 2, 3, 4]), edition=2026)
    >>> pool, rng = LoRRPool(problem), np.random.default_rng(0)
    >>> pool.reset(w, 2, rng)
    >>> pool.assign(0, 0, rng), pool.assign(1, 9, rng)
    ((-1, 7), (-1, 7))
    >>> pool.dispatch([0, 1], [0, 9], rng)  # tasks 0 (cells 4 then 5) and 1 (cell 1) are revealed
    {0: (1, 0), 1: (4, 0)}
    >>> pool.assign(1, 4, rng), pool.assign(1, 5, rng)  # robot 1 reaches task 0's errands: done
    ((5, 0), (-1, 7))
    >>> pool.events, pool.finished, list(pool.open)  # task 2 is revealed in its place
    ([(0, 1, 0, 1), (0, 1, 0, 2)], 1, [2])
    """

    lifelong = True

    def __init__(self, problem: Problem, assigner=None, reassign: bool = False, costs=None) -> None:
        self.assigner = assigner  # anything with pairs(robot_rc, task_rc, chain) (fleet.planners.assignment)
        #: route lengths, as ``fleet.planners.assignment.RouteCosts`` gives them (``distances(src ids, dst ids,
        #: learn=False)``, and ``last_held``: which pairs of the last call came from the table): the errand
        #: chains the assigner is given are then the route table's, not Manhattan
        self.costs = costs
        #: hand a robot's task back to the pool, and the robot a new one, while it has not reached the task's
        #: first errand (the 2024 rules allow it); the environment then offers every robot to ``dispatch``
        self.reassigns = bool(reassign)
        if not isinstance(problem, Problem) or problem.edition not in (2024, 2026):
            raise EnvError(f"LoRRPool needs a LoRR 2024 or 2026 Problem (from read_problem), got {problem!r}")
        self.problem = problem
        rc = problem.warehouse.cells[problem.tasks].astype(np.int64)
        steps = np.abs(np.diff(rc, axis=0)).sum(axis=1)
        csum = np.concatenate(([0], np.cumsum(steps)))
        e = problem.errands
        self._chain = csum[e[1:] - 1] - csum[e[:-1]]  # Manhattan length of each task's errand chain
        self._first_rc = rc[e[:-1]]
        self._n_errands = np.diff(e)  # errands of each task of the file
        self._chain_known = np.full(len(self._n_errands), -1, dtype=np.int64)  # chains costed by the table

    def reset(self, warehouse: Warehouse, n_robots: int, rng: np.random.Generator) -> None:
        """Start again: reveal the first ``int(numTasksReveal * n_robots)`` tasks."""
        p = self.problem
        _check_env(p, warehouse, n_robots)
        self.size = max(1, int(p.tasks_reveal * n_robots))
        self.now = 0
        self.finished = 0
        #: ``(tick, robot, task id, errands done)`` for every errand reached
        self.events: list[tuple[int, int, int, int]] = []
        #: ``(task id, tick revealed, file line k)`` of every task revealed, in order
        self.reveal_log: list[tuple[int, int, int]] = []
        self.open: dict[int, None] = {}  # revealed, not assigned (ids, in order)
        #: ``(tick, robot, task id)`` of every assignment
        self.schedule_log: list[tuple[int, int, int]] = []
        self.task_of = np.full(n_robots, -1, dtype=np.int64)
        self.errand = np.zeros(n_robots, dtype=np.int64)  # errands done of the robot's task
        self._cells = warehouse.cells
        self._fresh: list[int] = []  # tasks opened to the robots (revealed, or given back) since the last dispatch
        self._reveal(self.size)

    def _reveal(self, k: int) -> None:
        m = self.problem.n_tasks
        for _ in range(k):
            task = len(self.reveal_log)
            self.reveal_log.append((task, self.now, task % m))
            self.open[task] = None
            self._fresh.append(task)

    def tick(self, t: int, rng: np.random.Generator) -> None:
        """Tick (or step) ``t`` is under way: the clock of ``events``."""
        self.now = t

    def _errand_cell(self, robot: int) -> int:
        p = self.problem
        line = self.reveal_log[int(self.task_of[robot])][2]
        return int(p.tasks[p.errands[line] + self.errand[robot]])

    def assign(self, robot: int, cell: int, rng: np.random.Generator) -> tuple[int, int]:
        """At reset, nothing (the dispatcher hands out tasks); after that,
        called when the robot stands on its errand: the next errand, or, the
        task finished, nothing (``(-1, IDLE)``) until the dispatcher's next."""
        task = int(self.task_of[robot])
        if task < 0:
            return -1, IDLE
        self.errand[robot] += 1
        self.events.append((self.now, robot, task, int(self.errand[robot])))
        if self.errand[robot] < self._n_errands[self.reveal_log[task][2]]:
            return self._errand_cell(robot), TO_PICK
        self.task_of[robot] = -1
        self.finished += 1
        self._reveal(1)
        return -1, IDLE

    def dispatch(self, robots: list[int], cells: list[int], rng: np.random.Generator) -> dict[int, tuple[int, int]]:
        """Open tasks for idle robots: the assigner's pairs, or the pairs of
        least Manhattan cost first (see the class)."""
        had: dict[int, int] = {}
        if self.reassigns:
            robots, cells, had = self._free_again(robots, cells)
        if not robots or not self.open:
            self.schedule_log.extend((self.now, r, -1) for r in had)
            return {r: (-1, IDLE) for r in had}
        tasks = np.fromiter(self.open, dtype=np.int64, count=len(self.open))
        lines = tasks % self.problem.n_tasks  # task id k is the file's line k % m (``_reveal``)
        at = self._cells[np.asarray(cells, dtype=np.intp)].astype(np.int64)
        if self.assigner is not None:
            chain = self._chain[lines] if self.costs is None else self._routed_chain(lines)
            taken = self.assigner.pairs(at, self._first_rc[lines], chain)
        else:
            taken = self._nearest_first(at, lines)
        out: dict[int, tuple[int, int]] = {}
        for r, t in taken:
            robot, task = robots[r], int(tasks[t])
            del self.open[task]
            self.task_of[robot], self.errand[robot] = task, 0
            if had.get(robot) != task:  # a robot given back the task it had: no new schedule
                self.schedule_log.append((self.now, robot, task))
            out[robot] = (self._errand_cell(robot), TO_PICK)
        for robot in had:  # its task went back to the pool and no other came: idle
            if robot not in out:
                out[robot] = (-1, IDLE)
                self.schedule_log.append((self.now, robot, -1))
        self._fresh = [t for t in had.values() if t in self.open]  # given back and not taken again: new next step
        return out

    def _routed_chain(self, lines: np.ndarray) -> np.ndarray:
        """The errand chains of the tasks of file ``lines`` by ``costs``: each
        leg costed from the row of the errand it starts at (a route reversed
        has the same length), the rows the robots will drive to first. A
        chain costed wholly from the table is kept, and not costed again."""
        out = self._chain_known[lines]
        todo = np.flatnonzero(out < 0)
        if todo.size == 0:
            return out
        e = self.problem.errands
        starts, stops = e[lines[todo]], e[lines[todo] + 1] - 1  # legs: errands starts..stops-1 to the next
        legs = stops - starts
        if not legs.any():
            out[todo] = 0
            return out
        first = np.repeat(starts, legs) + (np.arange(legs.sum()) - np.repeat(np.cumsum(legs) - legs, legs))
        cells = self.problem.tasks
        d = self.costs.distances(cells[first + 1], cells[first], learn=False)
        of = np.repeat(np.arange(todo.size), legs)
        got = np.zeros(todo.size, dtype=np.int64)
        np.add.at(got, of, d)
        guessed = np.zeros(todo.size, dtype=np.int64)
        np.add.at(guessed, of, ~self.costs.last_held)
        out[todo] = got
        exact = guessed == 0
        self._chain_known[lines[todo][exact]] = got[exact]
        return out

    def _free_again(self, robots: list[int], cells: list[int]) -> tuple[list[int], list[int], dict[int, int]]:
        """The robots among ``robots`` that are idle, or have not opened their
        task (reached its first errand) and might do better with a task opened
        since the last dispatch, and the tasks the latter had: those go back
        to the pool, in the order they were revealed.

        Every such robot is offered while they and the open tasks make at
        most ``REOFFER_PAIRS`` pairs. Beyond, incremental: a robot with a task
        is offered again only if it is one of the ``TEMPTED`` nearest to a task
        opened since the last dispatch and that task lies nearer, by Manhattan
        distance plus its chain (a lower bound of its cost), than its own task
        by the pool's ``costs`` (Manhattan without them). The tasks
        given back and not taken again are new for the next dispatch, so a
        chain of better swaps runs on over the steps."""
        fresh = [t for t in self._fresh if t in self.open]
        who = np.asarray(robots, dtype=np.int64)
        where = np.asarray(cells, dtype=np.int64)
        task = self.task_of[who]
        holding = (task >= 0) & (self.errand[who] == 0)
        if holding.sum() * (len(self.open) + holding.sum()) > REOFFER_PAIRS:
            holding[holding] = self._tempted(who[holding], where[holding], fresh)
        offer = (task < 0) | holding
        back = dict(zip(who[holding].tolist(), task[holding].tolist(), strict=True))
        self.task_of[who[holding]] = -1
        if back:
            self.open = dict.fromkeys(sorted([*self.open, *back.values()]))
        return who[offer].tolist(), where[offer].tolist(), back

    def _tempted(self, robots: np.ndarray, cells: np.ndarray, fresh: list[int]) -> np.ndarray:
        """``(len(robots),)`` bool: the robots holding a task (standing on
        ``cells``) that some task of ``fresh`` might suit better than their
        own: of each fresh task's ``TEMPTED`` nearest holders (Manhattan), those
        for which it is nearer than their own."""
        if not fresh:
            return np.zeros(len(robots), dtype=bool)
        at = self._cells[cells].astype(np.int64)
        m = self.problem.n_tasks
        own = self.task_of[robots] % m
        new = np.asarray(fresh, dtype=np.int64) % m
        if self.costs is None:
            now = np.abs(at - self._first_rc[own]).sum(axis=1) + self._chain[own]
        else:
            first = self.problem.tasks[self.problem.errands[own]]
            now = self.costs.distances(cells, first, learn=False) + self._routed_chain(own)
        tempted = np.zeros(len(robots), dtype=bool)
        near = min(TEMPTED, len(robots))
        search = getattr(self.assigner, "nearest", None)  # (points, queries, k) -> indices, as a k-d tree gives
        if search is not None:
            new_rc = self._first_rc[new]
            k = search(at, new_rc, near)
            d = np.abs(new_rc[:, None, :] - at[k]).sum(axis=2) + self._chain[new][:, None]
            tempted[k[d < now[k]]] = True
            return tempted
        rows, cols = at[:, 0].astype(np.int32), at[:, 1].astype(np.int32)
        for lo in range(0, len(new), 64):  # (64 tasks x robots) at a time
            part = new[lo:lo + 64]
            first = self._first_rc[part].astype(np.int32)
            d = np.abs(first[:, :1] - rows) + np.abs(first[:, 1:] - cols) + self._chain[part, None].astype(np.int32)
            k = np.argpartition(d, near - 1, axis=1)[:, :near]  # each new task's nearest holders
            gain = np.take_along_axis(d, k, axis=1) < now[k]
            tempted[k[gain]] = True
        return tempted

    def _nearest_first(self, at: np.ndarray, lines: np.ndarray) -> list[tuple[int, int]]:
        """Every robot-task pair ranked by Manhattan cost, taken best first, one task per robot."""
        cost = np.abs(at[:, None, :] - self._first_rc[lines][None, :, :]).sum(axis=2) + self._chain[lines][None, :]
        order = np.argsort(cost, axis=None, kind="stable")
        n, m = cost.shape
        took_r = np.zeros(n, dtype=bool)
        took_t = np.zeros(m, dtype=bool)
        out = []
        for flat in order.tolist():
            r, t = divmod(flat, m)
            if took_r[r] or took_t[t]:
                continue
            took_r[r] = took_t[t] = True
            out.append((r, t))
            if len(out) == min(n, m):
                break
        return out

    def task_ids(self) -> np.ndarray:
        """``(n_robots,)`` int64: the id of each robot's task, ``-1`` for none."""
        return self.task_of.copy()

    def errands_now(self) -> list[tuple[int, int, int] | None]:
        """Each robot's ``(task id, the errand it is on counting from 1, errands
        in the task)``, ``None`` for a robot without a task."""
        out: list[tuple[int, int, int] | None] = []
        for robot, task in enumerate(self.task_of.tolist()):
            if task < 0:
                out.append(None)
            else:
                out.append((task, int(self.errand[robot]) + 1, int(self._n_errands[self.reveal_log[task][2]])))
        return out
