"""The loop's values for one step, checked and encoded: ``/fleet/robots``,
``/fleet/metrics`` and ``/fleet/events``.

Every check raises ``RecordingError`` naming the file, the step and the bad
value, before anything of the step is written. The JSON of ``/fleet/robots``
is assembled from cached pieces (each robot's name, each phase, each goal),
so a step costs one string join per robot.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from operator import index
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Log_pb2 import Log

from fleet.envs.maps import Cell
from fleet.logs._scene import HEADINGS, SceneState
from fleet.logs._types import EVENT_LEVELS, FLEET_WIDE, METRIC_KEYS, PHASES, Event, RecordingError, RobotState

__all__ = ["StepEncoder"]

_LEVELS = {"info": Log.Level.INFO, "warning": Log.Level.WARNING, "error": Log.Level.ERROR}
_KIND = re.compile(r"[a-z][a-z0-9_]*\Z")


class StepEncoder:
    """Checks and encodes the values of each step for the recording at ``path``
    of a map of ``shape`` (rows, columns); keeps the caches across steps."""

    def __init__(self, path: Any, shape: tuple[int, int]) -> None:
        self.path = path
        self.shape = shape
        self._goals: dict[Cell, str] = {}
        self._ids: dict[str, str] = {}
        self._phases = {p: f',"phase":"{p}","goal":' for p in PHASES}
        self._log = Log()

    def cell(self, cell: Any, step: int, what: str) -> Cell:
        """``cell`` as ``(row, col)`` on the map; ``what`` names it in the error."""
        try:
            r, c = cell
            r, c = index(r), index(c)
        except (TypeError, ValueError):
            raise RecordingError(
                f"{self.path}: step {step}: {what} must be two integers (row, col), got {cell!r}"
            ) from None
        height, width = self.shape
        if not (0 <= r < height and 0 <= c < width):
            raise RecordingError(
                f"{self.path}: step {step}: {what} ({r}, {c}) is off the map "
                f"(rows 0..{height - 1}, columns 0..{width - 1})"
            )
        return r, c

    def robots(self, step: int, robots: Sequence[RobotState]) -> tuple[dict[str, SceneState], bytes]:
        """Check the robots; their states by name, and the ``/fleet/robots`` message."""
        height, width = self.shape
        ids, phases, goals = self._ids, self._phases, self._goals
        state: dict[str, SceneState] = {}
        parts = []
        for robot in robots:
            try:
                rid, r, c, phase, goal = robot.id, robot.row, robot.col, robot.phase, robot.goal
            except AttributeError:
                raise RecordingError(f"{self.path}: step {step}: expected RobotState, got {robot!r}") from None
            head = ids.get(rid)
            if head is None:
                if not isinstance(rid, str) or not rid:
                    raise RecordingError(f"{self.path}: step {step}: robot id must be a non-empty string, got {rid!r}")
                head = ids[rid] = '{"id":' + json.dumps(rid) + ',"row":'
            if r.__class__ is not int or c.__class__ is not int:
                r, c = self.cell((r, c), step, f"{rid}'s cell")
            if not (0 <= r < height and 0 <= c < width):
                raise RecordingError(
                    f"{self.path}: step {step}: {rid} at ({r}, {c}) is off the map "
                    f"(rows 0..{height - 1}, columns 0..{width - 1})"
                )
            tail = phases.get(phase)
            if tail is None:
                raise RecordingError(
                    f"{self.path}: step {step}: {rid} has unknown phase {phase!r} (expected one of {', '.join(PHASES)})"
                )
            if goal is None:
                g = "null"
            else:
                try:
                    g = goals.get(goal)
                except TypeError:  # a list
                    g = None
                if g is None:
                    g = self._goal(goal, step, rid)
            if rid in state:
                raise RecordingError(f"{self.path}: step {step}: robot {rid} appears twice")
            heading = getattr(robot, "heading", None)
            if heading is not None and heading not in HEADINGS:
                raise RecordingError(f"{self.path}: step {step}: {rid} has heading {heading!r} (expected N, E, S or W)")
            state[rid] = (r, c, phase, PHASES[phase], heading)
            extra = "" if heading is None else f',"heading":"{heading}"'
            errand = getattr(robot, "errand", None)
            if errand is not None:
                extra += self._errand(errand, step, rid)
            parts.append(f"{head}{r},\"col\":{c}{tail}{g}{extra}}}")
        return state, f'{{"step":{step},"robots":[{",".join(parts)}]}}'.encode()

    def _goal(self, goal: Any, step: int, rid: str) -> str:
        """A goal not seen before, checked: ``[row,col]`` in the JSON (cached where it is a tuple)."""
        gr, gc = self.cell(goal, step, f"{rid}'s goal")
        g = f"[{gr},{gc}]"
        if isinstance(goal, tuple):
            self._goals[goal] = g
        return g

    def _errand(self, errand: Any, step: int, rid: str) -> str:
        """A robot's errand in the JSON, ``,"errand":[task,k,m]``."""
        try:
            task, k, m = (index(v) for v in errand)
        except (TypeError, ValueError):
            task = k = m = -1
        if task < 0 or not 1 <= k <= m:
            raise RecordingError(f"{self.path}: step {step}: {rid} has errand {errand!r} (expected "
                                 "(task id, errand from 1, errands in the task))")
        return f',"errand":[{task},{k},{m}]'

    def metrics(self, step: int, metrics: Mapping[str, float | int]) -> bytes:
        """The ``/fleet/metrics`` message: the step, the four named metrics, then any others."""
        out: dict[str, float | int] = {"step": step}
        try:
            for key in METRIC_KEYS:
                out[key] = metrics[key]
        except KeyError as exc:
            raise RecordingError(
                f"{self.path}: step {step}: metrics lack {exc.args[0]!r} (expected {', '.join(METRIC_KEYS)})"
            ) from None
        except TypeError:
            raise RecordingError(f"{self.path}: step {step}: metrics must be a mapping, got {metrics!r}") from None
        for key, value in metrics.items():
            if key not in out:
                out[key] = value
        for key, value in out.items():
            if value.__class__ is not int and value.__class__ is not float:
                if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                    raise RecordingError(f"{self.path}: step {step}: metric {key!r} must be a number, got {value!r}")
                out[key] = value.item() if hasattr(value, "item") else value
            if value != value or value in (math.inf, -math.inf):
                raise RecordingError(f"{self.path}: step {step}: metric {key!r} is not finite ({value!r})")
        return json.dumps(out, separators=(",", ":")).encode()

    def event(self, event: Event, sec: int, nanos: int, step: int) -> bytes:
        """An ``/fleet/events`` message: a ``foxglove.Log`` named after the robot."""
        try:
            level, robot, kind, text = event.level, event.robot, event.kind, event.message
        except AttributeError:
            raise RecordingError(f"{self.path}: step {step}: expected Event, got {event!r}") from None
        code = _LEVELS.get(level)
        if code is None:
            raise RecordingError(
                f"{self.path}: step {step}: event level {level!r} is not one of {', '.join(EVENT_LEVELS)}"
            )
        if not isinstance(kind, str) or not _KIND.match(kind):
            raise RecordingError(f"{self.path}: step {step}: event kind must be a snake_case word, got {kind!r}")
        if not isinstance(robot, str) or not isinstance(text, str):
            raise RecordingError(f"{self.path}: step {step}: event robot and message must be strings, got {event!r}")
        log = self._log
        log.timestamp.seconds, log.timestamp.nanos = sec, nanos
        log.level = code
        log.name = robot or FLEET_WIDE
        log.message = f"{kind}: {text}"
        return log.SerializeToString()
