"""A run written in the League of Robot Runners Start-Kit's output format (JSON).

``LoRROutput`` takes what each robot did in each execution tick (the turn
model's actions: forward, turn clockwise, turn counter-clockwise, wait) and
writes, when the run ends, the file the Start-Kit v3.1.0 (the 2026 edition)
writes with ``--outputScreen 1``: the keys of its ``Input_Output_Format.md``,
in its order. Where that code and its format description disagree, the code's
form is written, so that the competition's own tools read fleet's files as
they read the Start-Kit's:

- ``start``: ``[row, col, heading letter]``; headings as the Start-Kit
  numbers them, 0 east, 1 south, 2 west, 3 north (fleet's 0 is north).
- ``actualPaths``, ``plannerPaths``: per robot, segments of 100 ticks,
  ``[(t,row,col,ori,counter):(A d,A d,...)]`` with ``A`` one of ``F``, ``R``
  (clockwise), ``C``, ``W`` and ``d`` a number of ticks. Each segment's
  snapshot is the robot's true state at the segment's first tick (the
  Start-Kit v3.1.0 repeats its first segment's snapshot in every segment).
  ``plannerPaths`` are the actions fleet asked for: a drive the world
  refused is an ``F`` there and a ``W`` in ``actualPaths``; a robot held by
  a delay (its own, or the robot in front of it) asked for nothing.
- ``errors``: ``[robot, -1, tick, message]`` for every refused drive (the
  Start-Kit's four fields; it keeps only the last tick's).
- ``events``: ``[tick, robot, task id, errands done]``; ``tasks``: ``[task id,
  tick revealed, [row1, col1, row2, col2, ...]]``; ``delayIntervals``: per
  robot, ``[start, end]`` ticks (delayed in ``start .. end - 1``).
- ``sumOfCost`` (the Start-Kit writes none): robot-ticks spent with a task;
  ``makespan``: ticks simulated, as the Start-Kit's (its ``--simulationTime``);
  ``plannerTimes``: seconds of each planning call (the Start-Kit's is always
  empty); ``numEntryTimeouts``: calls longer than the time limit.
- ``fleetStepBudget`` (fleet's own key, only for a run of the anytime
  planner, ``--step-budget`` / ``--step-iterations``): ``seconds`` or
  ``iterations``, the budget that ran, and ``stepsOver`` /
  ``stepsOver10pct``, the planning calls longer than a budget in seconds
  (and than 1.1 times it).

The file is written whole, to a temporary name first and then renamed, so a
run that stops part way leaves either the previous file or a complete one
with the ticks done so far.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from fleet.envs.maps import OFFSETS
from fleet.logs._types import RecordingError
from fleet.logs.planviz import MAPF_LETTERS

__all__ = ["LETTERS", "LoRROutput"]

#: The Start-Kit's action letters, by the turn model's action codes (forward, clockwise, counter, wait).
LETTERS = "FRCW"
_SK_HEADING = "ESWN"  # the Start-Kit's orientation letters, 0 east .. 3 north
_OFFSETS = np.array(OFFSETS, dtype=np.int64)  # (dr, dc) of fleet's headings N, E, S, W
SEGMENT = 100  # ticks per path segment (the Start-Kit's hard-coded chunk)


def _sk(heading):
    """fleet's heading (0 N, 1 E, 2 S, 3 W) as the Start-Kit's (0 E, 1 S, 2 W, 3 N)."""
    return (np.asarray(heading) + 3) % 4


class LoRROutput:
    """Collects a run tick by tick and writes it in the Start-Kit's format.

    Args:
        path: the JSON file to write.
        starts: ``(n, 2)`` the robots' ``(row, col)`` at the start.
        headings: ``(n,)`` their headings at the start (fleet's numbering).
        ticks_per_action: ticks a forward drive or a turn takes (``agentCounter``).
        time_limit: seconds a planning call may take (``planCommTimeLimit``).
        version: the edition, written as the Start-Kit writes it.
        budget: the anytime planner's budget, for ``fleetStepBudget``.
        action_model: ``MAPF_T`` (turning robots) or ``MAPF`` (a grid run,
            2023's format only: ``fleet.logs.planviz``).
        problem: False for a run that is not a LoRR problem's (its
            ``makespan`` is then the steps run, which PlanViz plays to).
    """

    def __init__(self, path: str | Path, starts, headings, ticks_per_action: int, time_limit: float = 1.0,
                 version: str = "2026 LoRR", budget: dict | None = None, action_model: str = "MAPF_T",
                 problem: bool = True) -> None:
        self.path = Path(path)
        self.problem = problem
        self.budget = budget
        if action_model not in ("MAPF_T", "MAPF") or (action_model == "MAPF" and not version.startswith("2023")):
            raise ValueError(f"action model {action_model!r} with the {version} format: MAPF is written in 2023's")
        self.action_model = action_model
        if self.path.is_dir():
            raise RecordingError(f"{self.path}: is a folder (expected the LoRR output file to write)")
        if not self.path.parent.is_dir():
            raise RecordingError(f"{self.path}: no such folder {self.path.parent} (for the LoRR output)")
        self.starts = np.asarray(starts, dtype=np.int64).reshape(-1, 2)
        self.headings = np.asarray(headings, dtype=np.int64)
        self.k = int(ticks_per_action)
        self.time_limit = float(time_limit)
        self.version = version
        self._actual: list[np.ndarray] = []
        self._asked: list[np.ndarray] = []
        self.planner_times: list[float] = []
        self.busy_ticks = np.zeros(len(self.starts), dtype=np.int64)

    def step(self, actual: np.ndarray, asked: np.ndarray, busy: np.ndarray, planner_seconds: float) -> None:
        """One step: ``(ticks, n)`` actions done and asked for, which robots had a task."""
        self._actual.append(np.asarray(actual, dtype=np.int8))
        self._asked.append(np.asarray(asked, dtype=np.int8))
        self.busy_ticks += np.asarray(busy, dtype=np.int64) * len(actual)
        self.planner_times.append(float(planner_seconds))

    def _snapshots(self, actual: np.ndarray) -> np.ndarray:
        """Replay ``actual`` from the starts: the ``(segments, n, 4)`` states
        ``(row, col, heading, counter)`` at every segment's first tick."""
        rc, head = self.starts.copy(), self.headings.copy()
        count = np.zeros(len(rc), dtype=np.int64)
        snaps = []
        for t, a in enumerate(actual):
            if t % SEGMENT == 0:
                snaps.append(np.column_stack([rc, head, count]))
            go = a != 3
            count[go] += 1
            done = go & (count >= self.k)
            fw = done & (a == 0)
            rc[fw] += _OFFSETS[head[fw]]
            head[done & (a == 1)] = (head[done & (a == 1)] + 1) % 4
            head[done & (a == 2)] = (head[done & (a == 2)] + 3) % 4
            count[done] = 0
        return np.array(snaps, dtype=np.int64).reshape(-1, len(rc), 4)

    def _paths(self, actions: np.ndarray, snaps: np.ndarray) -> list[str]:
        n = actions.shape[1]
        out = [[] for _ in range(n)]
        for s in range(len(snaps)):
            seg = actions[s * SEGMENT:(s + 1) * SEGMENT]
            t0 = s * SEGMENT
            change = np.ones((len(seg), n), dtype=bool)
            change[1:] = seg[1:] != seg[:-1]
            for i in range(n):
                col = seg[:, i]
                at = np.flatnonzero(change[:, i])
                lens = np.diff(np.append(at, len(col)))
                runs = ",".join(f"{LETTERS[col[j]]} {m}" for j, m in zip(at.tolist(), lens.tolist(), strict=True))
                r, c, h, k = snaps[s, i].tolist()
                out[i].append(f"[({t0},{r},{c},{int(_sk(h))},{k}):({runs})]")
        return ["".join(p) for p in out]

    def timing(self) -> dict:
        """What the file says of the planner's calls: ``entry_timeouts`` (its
        ``numEntryTimeouts``, calls over ``time_limit_s``) and the longest
        call in ms."""
        times = [round(s, 6) for s in self.planner_times]  # as the file holds them
        return {"entry_timeouts": sum(1 for t in times if t > self.time_limit), "time_limit_s": self.time_limit,
                "longest_call_ms": round(1000.0 * max(times, default=0.0), 3)}

    def write(self, *, tasks_finished: int, events, tasks, delays, schedule) -> None:
        """Write the file: the run so far. ``tasks``: ``(id, tick revealed,
        [(row, col), ...])``; ``delays``: ``(robot, first tick, ticks)``
        (ticks counted from 1, as fleet counts them); ``schedule``: ``(tick,
        robot, task id)`` assignments."""
        n = len(self.starts)
        actual = np.concatenate(self._actual) if self._actual else np.zeros((0, n), np.int8)
        asked = np.concatenate(self._asked) if self._asked else np.zeros((0, n), np.int8)
        if self.action_model == "MAPF":  # a grid run: its moves as PlanViz's letters, no headings
            refused = np.zeros((0, 2), np.int64)
            start = [[int(r), int(c), "N/A"] for r, c in self.starts.tolist()]
        else:
            refused = np.argwhere((asked == 0) & (actual != 0))
            start = [[int(r), int(c), _SK_HEADING[int(_sk(h))]]
                     for (r, c), h in zip(self.starts.tolist(), self.headings.tolist(), strict=True)]
        errs = [[int(i), -1, int(t) + 1, "Agent waits instead of F: the cell ahead is not free"] for t, i in refused]
        times = [round(s, 6) for s in self.planner_times]
        if self.version.startswith("2023"):
            data = self._edition_2023(actual, asked, start, int(tasks_finished), errs, times, events, tasks, schedule)
        elif self.version.startswith("2024"):
            data = self._edition_2024(actual, asked, start, int(tasks_finished), errs, times, events, tasks, schedule)
        else:
            data = self._edition_2026(actual, asked, start, int(tasks_finished), errs, times, events, tasks,
                                      delays, schedule)
        if self.budget is not None:
            sec = self.budget.get("seconds")
            data["fleetStepBudget"] = {
                "seconds": sec, "iterations": self.budget.get("iterations"),
                "stepsOver": sum(1 for t in self.planner_times if sec and t > sec),
                "stepsOver10pct": sum(1 for t in self.planner_times if sec and t > 1.1 * sec)}
        tmp = self.path.with_name(self.path.name + ".part")
        try:
            with open(tmp, "w", encoding="utf-8") as f:
                json.dump(data, f, separators=(",", ":"))
            os.replace(tmp, self.path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise RecordingError(f"{self.path}: cannot write the LoRR output ({exc.strerror or exc})") from None

    def _edition_2026(self, actual, asked, start, finished, errs, times, events, tasks, delays, schedule) -> dict:
        """The Start-Kit v3.1.0's layout (``--outputScreen 1``)."""
        n = len(self.starts)
        snaps = self._snapshots(actual)
        intervals = [[] for _ in range(n)]
        for robot, first, ticks in delays:
            intervals[robot].append([int(first) - 1, int(first) - 1 + int(ticks)])
        sched = [[] for _ in range(n)]
        for tick, robot, task in schedule:
            sched[robot].append(f"{tick}:{task}")
        sched = [",".join(s) for s in sched]
        return {
            "actionModel": "MAPF_T",
            "version": self.version,
            "teamSize": n,
            "numTaskFinished": finished,
            "sumOfCost": int(self.busy_ticks.sum()),
            "makespan": int(len(actual)),
            "numPlannerErrors": len(errs),
            "numScheduleErrors": 0,
            "numEntryTimeouts": sum(1 for s in self.planner_times if s > self.time_limit),
            "agentMaxCounter": self.k,
            "outputSegmentSize": SEGMENT,
            "delayIntervals": intervals,
            "start": start,
            "actualPaths": self._paths(actual, snaps),
            "events": [[int(t), int(r), int(k), int(q)] for t, r, k, q in events],
            "tasks": [[int(k), int(t), [int(v) for rc in cells for v in rc]] for k, t, cells in tasks],
            "plannerPaths": self._paths(asked, snaps),
            "plannerTimes": times,
            "errors": errs,
            "actualSchedule": sched,
            "plannerSchedule": sched,
            "scheduleErrors": [],
        }

    def _edition_2023(self, actual, asked, start, finished, errs, times, events, tasks, schedule) -> dict:
        """The 2023 Start-Kit's layout (v1.1.5, ``saveResults``), for a 2023
        problem: one action a step, ``actualPaths`` and ``plannerPaths`` as
        comma-separated letters, ``events`` per robot ``[task id, step,
        "assigned" | "finished"]``, ``tasks`` ``[task id, row, col]`` in the
        order assigned, ``sumOfCost`` the robot-steps begun with a task and
        ``makespan`` the most of one robot's."""
        n = len(self.starts)
        per_robot = [[] for _ in range(n)]
        for tick, robot, task in schedule:
            per_robot[robot].append((int(tick), 1, [int(task), int(tick), "assigned"]))
        for tick, robot, task, _ in events:
            per_robot[robot].append((int(tick), 0, [int(task), int(tick), "finished"]))
        cells = {int(k): rc[0] for k, _, rc in tasks}
        order = sorted((tick, task) for tick, _, task in schedule)
        letters = MAPF_LETTERS if self.action_model == "MAPF" else LETTERS
        return {
            "actionModel": self.action_model,
            "AllValid": "Yes" if not errs else "No",
            "teamSize": n,
            "start": start,
            "numTaskFinished": finished,
            "sumOfCost": int(self.busy_ticks.sum()),
            # a LoRR problem's: the most steps one robot spent with a task, as the kit's; any other run's: its
            # steps, which PlanViz plays to
            "makespan": (int(self.busy_ticks.max()) if n else 0) if self.problem else len(actual),
            "actualPaths": [",".join(letters[a] for a in col) for col in actual.T.tolist()],
            "plannerPaths": [",".join(letters[a] for a in col) for col in asked.T.tolist()],
            "plannerTimes": times,
            "errors": [[e[0], e[1], e[2], "vertex conflict"] for e in errs],
            "events": [[e for _, _, e in sorted(evs, key=lambda x: (x[0], x[1]))] for evs in per_robot],
            "tasks": [[task, int(cells[task][0]), int(cells[task][1])] for _, task in order],
        }

    def _edition_2024(self, actual, asked, start, finished, errs, times, events, tasks, schedule) -> dict:
        """The 2024 Start-Kit's layout (v2.1.2, ``saveResults``), for a 2024
        problem: one action a step, ``actualPaths`` and ``plannerPaths`` as
        comma-separated letters; ``actualSchedule`` and ``plannerSchedule``
        per robot ``"step:task id,..."`` (fleet's schedules are all valid, so
        the two are the same; ``-1``: no task); ``events`` ``[step, robot,
        task id, errands done]``; ``tasks`` ``[task id, step revealed, [row1,
        col1, ...]]``; ``makespan`` the most robot-steps one robot spent with
        a task; ``errors`` ``[robot, -1, step, message]``."""
        n = len(self.starts)
        schedules = _kit_schedules_2024(n, len(actual), schedule, events, tasks)
        return {
            "actionModel": "MAPF_T",
            "version": self.version,
            "teamSize": n,
            "numTaskFinished": finished,
            "makespan": int(self.busy_ticks.max()) if n else 0,
            "numPlannerErrors": len(errs),
            "numScheduleErrors": 0,
            "numEntryTimeouts": sum(1 for t in times if t > self.time_limit),
            "start": start,
            "actualPaths": [",".join(LETTERS[a] for a in col) for col in actual.T.tolist()],
            "plannerPaths": [",".join(LETTERS[a] for a in col) for col in asked.T.tolist()],
            "plannerTimes": times,
            "errors": [[e[0], e[1], e[2], e[3]] for e in errs],
            "actualSchedule": schedules,
            "plannerSchedule": schedules,
            "scheduleErrors": [],
            "events": [[int(t), int(r), int(k), int(d)] for t, r, k, d in events],
            "tasks": [[int(k), int(t), [int(v) for rc in cells for v in rc]] for k, t, cells in tasks],
        }


def _kit_schedules_2024(n: int, steps: int, schedule, events, tasks) -> list[str]:
    """Each robot's ``actualSchedule`` as the 2024 Start-Kit logs it: its task at
    every step, logged as ``"t:task"`` when it differs from the one last logged
    (every robot at step 1, ``-1`` for none).

    fleet assigns at the end of step t, on the state after that step's move;
    the kit's entry does so at its call for t, and the task takes effect, and
    is logged, at t + 1. A robot that finishes its task at step t and is given
    none holds -1 from t + 1 (the kit does not log the finish, but its next
    schedule then differs from the last logged). What fleet assigns after the
    last step never takes effect."""
    errands = {int(k): len(cells) for k, _, cells in tasks}  # cells: the errands' (row, col)
    # each robot's task after each tick it changed at: its finishes, then its schedules (the later wins)
    held: list[dict[int, int]] = [{0: -1} if steps else {} for _ in range(n)]
    changes = [(int(t), 0, int(r), -1) for t, r, task, done in events if done == errands[int(task)]]
    changes += [(int(t), 1, int(r), int(task)) for t, r, task in schedule]
    for t, _, robot, task in sorted(changes, key=lambda c: c[:2]):  # stable: a tick's own order kept
        if t < steps:
            held[robot][t] = task
    out = []
    for ticks in held:
        logged, last = [], None
        for tick in sorted(ticks):
            if ticks[tick] != last:
                logged.append(f"{tick + 1}:{ticks[tick]}")
                last = ticks[tick]
        out.append(",".join(logged))
    return out

