"""Any run in the files PlanViz, the League of Robot Runners' viewer, opens.

A run of a LoRR problem is written in its edition's Start-Kit format
(``fleet.logs.lorr``). Any other run (a built-in or generated map, the
pickpack or endpoints tasks) is written in the 2023 edition's format, the one
PlanViz reads for both of its motion models (its ``PlanConfig2023``):

- ``actionModel`` ``"MAPF"`` for a grid run, one letter a step per robot,
  as PlanViz's ``state_transition_mapf`` moves them: ``U`` row + 1, ``D``
  row - 1, ``R`` col + 1, ``L`` col - 1, ``W`` wait (``MAPF_LETTERS``; its
  ``U`` is down the map, as PlanViz draws it). ``start`` headings are
  ``"N/A"``.
- ``"MAPF_T"`` for a turning run, the Start-Kit's ``F``, ``R``, ``C``,
  ``W``, with the start heading's letter.
- ``tasks``: ``[task id, row, col]``, ids counted from 0 in the order given
  out: in such a run each errand is one task, a goal cell a robot is sent to
  (a pick, a drop at a station, an endpoint). ``events``, per robot,
  ``[task id, step, "assigned" | "finished"]``: given out at the step its
  goal appeared, finished at the step the robot, standing on it, was given
  the next (or none).

``planviz_map`` is the map in the letters PlanViz knows (``.`` free, ``@``
blocked, ``E`` an endpoint or a station; fleet's ``e``, ``r`` and ``P`` are
not among them), written beside the output (``map_beside``).

Example::

    fleet simulate --map kiva-6x4 --lorr-output run.json
    python PlanViz/script/run.py --map run.planviz.map --plan run.json
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fleet.envs.maps import Kind, Warehouse

__all__ = ["MAPF_LETTERS", "ErrandLog", "map_beside", "mapf_codes", "planviz_map"]

#: PlanViz's MAPF letters, by code: U (row + 1), D (row - 1), R (col + 1), L (col - 1), W (wait).
MAPF_LETTERS = "UDRLW"
_MAPF_CODE = {(1, 0): 0, (-1, 0): 1, (0, 1): 2, (0, -1): 3, (0, 0): 4}
_PLANVIZ_LETTER = {Kind.AISLE: ".", Kind.SHELF: "@", Kind.ENDPOINT: "E", Kind.HOME: ".", Kind.STATION: "E"}


def mapf_codes(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The MAPF code of each robot's step from ``before`` to ``after`` (``(n, 2)`` cells).

    >>> mapf_codes(np.array([[3, 3], [3, 3], [1, 1]]), np.array([[4, 3], [3, 2], [1, 1]])).tolist()
    [0, 3, 4]
    """
    d = np.asarray(after, np.int64) - np.asarray(before, np.int64)
    codes = np.full(len(d), 4, dtype=np.int8)
    for (dr, dc), code in _MAPF_CODE.items():
        codes[(d[:, 0] == dr) & (d[:, 1] == dc)] = code
    bad = np.flatnonzero(np.abs(d).sum(axis=1) > 1)
    if len(bad):
        raise ValueError(f"robot {int(bad[0])} jumped from {tuple(before[bad[0]])} to {tuple(after[bad[0]])}")
    return codes


def planviz_map(warehouse: Warehouse) -> str:
    """The map in PlanViz's letters (the MovingAI header, then one row a line).

    >>> from fleet.envs.maps import load_map
    >>> for line in planviz_map(load_map("seed")).splitlines()[3:6]:
    ...     print(line)
    map
    @@@@@E@@@@@
    @.........@
    """
    letters = np.array([_PLANVIZ_LETTER[Kind(k)] for k in range(len(Kind))])
    rows = letters[np.asarray(warehouse.kinds)]
    return (f"type octile\nheight {warehouse.height}\nwidth {warehouse.width}\nmap\n"
            + "".join("".join(r) + "\n" for r in rows))


def map_beside(output: str | Path) -> Path:
    """Where the PlanViz map of an output file goes: ``run.json`` -> ``run.planviz.map``."""
    output = Path(output)
    return output.with_name(output.stem + ".planviz.map")


class ErrandLog:
    """The tasks and events of a run that is not a LoRR problem, from each
    robot's goal step by step (``start`` with the first goals, ``step`` with
    the cells and goals after each step)."""

    def __init__(self) -> None:
        self.tasks: list[tuple[int, int, int]] = []  # (task id, row, col)
        self.schedule: list[tuple[int, int, int]] = []  # (step, robot, task id): assigned
        self.events: list[tuple[int, int, int, int]] = []  # (step, robot, task id, 1): finished
        self._task: list[int] = []  # each robot's task id, -1 none
        self._goal: list[tuple[int, int] | None] = []

    def _give(self, step: int, robot: int, goal: tuple[int, int] | None) -> None:
        self._goal[robot] = goal
        if goal is None:
            self._task[robot] = -1
            return
        k = len(self.tasks)
        self.tasks.append((k, int(goal[0]), int(goal[1])))
        self.schedule.append((step, robot, k))
        self._task[robot] = k

    def start(self, goals: list[tuple[int, int] | None]) -> None:
        self._task, self._goal = [-1] * len(goals), [None] * len(goals)
        for i, g in enumerate(goals):
            self._give(0, i, g)

    def step(self, step: int, cells: list[tuple[int, int]], goals: list[tuple[int, int] | None],
             completed: list[int], completed_before: list[int]) -> None:
        """After ``step``: the robots' cells and goals, and their tasks completed after and before it."""
        for i, (cell, goal) in enumerate(zip(cells, goals, strict=True)):
            old = self._goal[i]
            if goal == old and completed[i] == completed_before[i]:
                continue
            if old is not None and tuple(cell) == tuple(old):
                self.events.append((step, i, self._task[i], 1))
            self._give(step, i, goal)

    @property
    def finished(self) -> int:
        return len(self.events)
