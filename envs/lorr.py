"""League of Robot Runners (LoRR) problems, every edition: the reader and their task sources.

A LoRR problem is a JSON file naming a MovingAI map, an agents file and a
tasks file (paths relative to the JSON file), with ``teamSize`` and
``numTasksReveal``. The agents file is a count line ``n`` and then ``n``
lines of one linear cell index ``row * width + col`` each (a robot's start);
the tasks file is a count line ``m`` and ``m`` lines of a task: one index in
the 2023 edition, one or more separated by commas (the task's errands, done
in order) in the 2024 and 2026 ones. Lines starting with ``#`` are skipped, as the
Start-Kit's reader skips them. ``read_problem`` turns linear indices into the
project's cell ids at this edge; nothing past it sees a linear index.

The edition is told by the JSON: a problem with ``agentCounter``,
``agentSize``, ``delayConfig`` or a ``version`` naming 2026 is a 2026 one; a
``version`` naming 2024 (the 2024 Test Round's ``"2024 LoRR"``) a 2024 one.

2023 (``taskAssignmentStrategy``; ``LoRRTasks``), from its
``Input_Output_Format.md`` and, where it is silent, the Start-Kit's code (tag
``2023-archive``):

- ``numTasksReveal`` defaults to 1 and ``taskAssignmentStrategy`` to
  ``roundrobin`` (the format doc's ``Int (=1)`` and ``String (=roundrobin)``);
  the other keys are required.
- ``teamSize`` robots take the first ``teamSize`` starts of the agents file;
  an agents file with fewer is an error (the Start-Kit's ``read_int_vec``:
  "no enough agents in agent file").
- ``roundrobin``: robot ``i``'s ``k``-th task is the file's task
  ``(i + k * teamSize) mod m`` (the doc's "the i-th robot will get the
  i + n_i*(team size) task", the file read again from its first line for
  "infinite" tasks; the Start-Kit's ``tasks[i % tasks_size]``).
  ``roundrobin-fixed`` (the Start-Kit's spelling ``roundrobin_fixed`` is read
  too): the same without the wrap; a robot past the end of the file is done.
  ``greedy``: "the next unassigned task from task file line by line".
- Each robot holds ``numTasksReveal`` revealed tasks and works on the first;
  a task is finished when the robot stands on its location at the end of a
  step, one task per robot per step (the Start-Kit's ``BaseSystem::move``),
  so a task on the robot's own cell is finished by its next step there.
- Task ids are the Start-Kit's: ``greedy``, the task's position in the file;
  ``roundrobin``, a counter in the order tasks are revealed (robots in index
  order); ``roundrobin-fixed``, robot 0's tasks first, then robot 1's, ...

2026 (a pool of tasks that fleet's dispatcher assigns; ``LoRRPool``), from
its ``Input_Output_Format.md`` and the Start-Kit v3.1.0's code:
``numTasksReveal`` (a number, 1 by default) times ``teamSize`` tasks are
revealed at a time; ``agentCounter`` (default 10) is the execution ticks a
forward drive or a turn takes (the env's ``agent_counter``); ``agentSize``
(default 1, at most 1 here) the side of a robot's safety square, which fleet
takes as 1 (a smaller square only allows more); ``delayConfig`` the random
delays (``DelayConfig``, and ``Problem.fault_model`` for the env).

2024 (the same task pool, from its ``Input_Output_Format.md`` and the
Start-Kit v2.1.2's ``TaskManager``): ``numTasksReveal`` times ``teamSize``
tasks are open at a time, one action a step (no ticks, no delays); the 2026
keys are refused.

Every edition's robots turn (the Start-Kit's ``MAPF_T`` model: forward, turn
either way, wait); ``fleet simulate --problem`` runs them so unless told
``--motion grid``.

>>> import json, tempfile
>>> folder = Path(tempfile.mkdtemp())
>>> _ = (folder / "tiny.map").write_text("type octile\\nheight 2\\nwidth 3\\nmap\\n.@E\\n...\\n")
>>> _ = (folder / "tiny.agents").write_text("2\\n0\\n5\\n")
>>> _ = (folder / "tiny.tasks").write_text("3\\n2\\n3\\n4\\n")
>>> _ = (folder / "tiny.json").write_text(json.dumps({"mapFile": "tiny.map", "agentFile": "tiny.agents",
...     "taskFile": "tiny.tasks", "teamSize": 2, "numTasksReveal": 1, "taskAssignmentStrategy": "roundrobin"}))
>>> problem = read_problem(folder / "tiny.json")
>>> problem.start_cells, problem.warehouse.cells_of(problem.tasks)
(((0, 0), (1, 2)), ((0, 2), (1, 0), (1, 1)))
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from fleet.envs.errors import EnvError, FleetError
from fleet.envs.files import read_json_object
from fleet.envs.indices import read_indices
from fleet.envs.lorr_problem import STRATEGIES, DelayConfig, Problem
from fleet.envs.lorr_tasks import LoRRPool, LoRRTasks
from fleet.envs.maps import Warehouse, read_map

__all__ = ["STRATEGIES", "DelayConfig", "LoRRPool", "LoRRTasks", "Problem", "read_problem"]

_SPELLINGS = {"greedy": "greedy", "roundrobin": "roundrobin", "roundrobin-fixed": "roundrobin-fixed",
              "roundrobin_fixed": "roundrobin-fixed"}
#: Keys that only a 2026-edition problem has.
_KEYS_2026 = ("agentCounter", "agentSize", "delayConfig")

#: delayConfig keys -> (DelayConfig field, type, what is expected)
_DELAY_KEYS = {
    "seed": ("seed", int, "an integer"),
    "minDelay": ("min_delay", int, "an integer of at least 1"),
    "maxDelay": ("max_delay", int, "an integer of at least minDelay"),
    "eventModel": ("event_model", str, "'bernoulli' or 'poisson'"),
    "pDelay": ("p_delay", float, "a number from 0 to 1"),
    "durationModel": ("duration_model", str, "'uniform' or 'gaussian'"),
    "gaussMeanRatio": ("gauss_mean_ratio", float, "a number"),
    "gaussStdRatio": ("gauss_std_ratio", float, "a number of at least 0"),
}



# ------------------------------------------------------------------ reading
def read_problem(path: str | Path) -> Problem:
    """Read a LoRR 2023 problem JSON file and the map, agents and tasks files it names.

    Args:
        path: the problem's JSON file.

    Returns:
        The ``Problem``, starts and tasks as cell ids.

    Raises:
        EnvError: naming the file and line (and the value) for a missing file,
            bad JSON, a missing or wrongly typed key, an unknown strategy, a
            ``teamSize`` larger than the agents file's count, a count line that
            disagrees with the lines after it, a line that is not one integer,
            an index off the map or on an obstacle, two robots on one start, a
            bad map (its ``MapError``'s message), and a 2026-edition problem.
    """
    path = Path(path)
    data, text = read_json_object(path, "problem", "problem keys", EnvError)

    def at(key: str) -> str:
        return f"{path}: line {_key_line(text, key)}"

    edition = _edition(data, at)
    files = _named_files(data, path, text, at)
    team_size = _required(data, "teamSize", int, "an integer", path, text)
    if team_size < 1:
        raise EnvError(f"{at('teamSize')}: teamSize must be at least 1, got {team_size}")
    strategy, reveal, extra = {2023: _rules_2023, 2024: _rules_2024, 2026: _rules_2026}[edition](data, at)
    try:
        warehouse = read_map(files["mapFile"])
    except FleetError as exc:
        raise EnvError(f"{exc} (the mapFile of {path})") from None

    agents, agent_lines, n, n_line = read_indices(files["agentFile"], "robots", "start")
    if n < team_size:
        raise EnvError(f"{files['agentFile']}: line {n_line}: {n} robots, fewer than teamSize {team_size} "
                       f"({at('teamSize')})")
    starts = _cell_ids(warehouse, agents, agent_lines, files["agentFile"], "start")[:team_size]
    _distinct(warehouse, starts, agent_lines, files["agentFile"])
    tasks, task_lines, m, m_line = read_indices(files["taskFile"], "tasks", "task", several=edition != 2023)
    if m == 0:
        raise EnvError(f"{files['taskFile']}: line {m_line}: no tasks (the count is 0)")
    task_ids = _cell_ids(warehouse, tasks, task_lines, files["taskFile"], "task")
    errands = np.concatenate(([0], np.flatnonzero(np.diff(task_lines)) + 1, [len(task_lines)]))
    named = (("problem's map", files["mapFile"]), ("problem's agents", files["agentFile"]),
             ("problem's tasks", files["taskFile"]))
    return Problem(warehouse, starts, task_ids, strategy, team_size, reveal, path, errands=errands, files=named,
                   **extra)


def _named_files(data: dict, path: Path, text: str, at: Callable[[str], str]) -> dict[str, Path]:
    """The map, agents and tasks files the problem names (relative to its own folder), each checked to exist."""
    files = {}
    for key, what in (("mapFile", "map"), ("agentFile", "agents file"), ("taskFile", "tasks file")):
        name = _required(data, key, str, "a path", path, text)
        if not name.strip():
            raise EnvError(f"{at(key)}: {key} is empty (expected the path of the {what})")
        file = path.parent / name
        if not file.is_file():
            raise EnvError(f"{at(key)}: {key} {name!r}: no such {what} ({file})")
        files[key] = file
    return files


def _edition(data: dict, at: Callable[[str], str]) -> int:
    """The problem's edition: 2026 with a 2026 key or version, 2024 with a 2024 version, else 2023."""
    version = data.get("version") if isinstance(data.get("version"), str) else ""
    if "2024" in version:
        extra = [k for k in _KEYS_2026 if k in data]
        if extra:
            raise EnvError(f"{at(extra[0])}: {extra[0]} is a 2026 key, but the problem's version is {version!r}")
        return 2024
    if any(k in data for k in _KEYS_2026) or "2026" in version:
        return 2026
    return 2023


def _rules_2024(data: dict, at: Callable[[str], str]) -> tuple[str, float, dict]:
    """A 2024 problem's ``("pool", numTasksReveal, the Problem's 2024 fields)``, checked."""
    return "pool", _pool_size(data, at), {"edition": 2024}


def _pool_size(data: dict, at: Callable[[str], str]) -> float:
    """``numTasksReveal`` of a task-pool edition: a number above 0 (open tasks per robot)."""
    reveal = data.get("numTasksReveal", 1)
    if isinstance(reveal, bool) or not isinstance(reveal, (int, float)) or not 0 < reveal < 1e6:
        raise EnvError(f"{at('numTasksReveal')}: numTasksReveal must be a number above 0 (tasks in the pool "
                       f"per robot), got {reveal!r}")
    return float(reveal)


def _rules_2023(data: dict, at: Callable[[str], str]) -> tuple[str, int, dict]:
    """A 2023 problem's ``(strategy, numTasksReveal, {})``, checked."""
    reveal = data.get("numTasksReveal", 1)
    if isinstance(reveal, float) and not reveal.is_integer():
        raise EnvError(f"{at('numTasksReveal')}: numTasksReveal {reveal!r} is fractional, the task-pool "
                       "multiplier of the 2024 and 2026 editions, but the problem names neither (a \"version\" of "
                       f"\"2024 LoRR\", or one of the 2026 keys {', '.join(_KEYS_2026)})")
    if isinstance(reveal, bool) or not isinstance(reveal, int) or reveal < 1:
        raise EnvError(f"{at('numTasksReveal')}: numTasksReveal must be an integer of at least 1, "
                       f"got {reveal!r}")
    spelled = data.get("taskAssignmentStrategy", "roundrobin")
    if not isinstance(spelled, str) or spelled not in _SPELLINGS:
        raise EnvError(f"{at('taskAssignmentStrategy')}: unknown taskAssignmentStrategy {spelled!r} "
                       f"(expected one of {', '.join(STRATEGIES)})")
    return _SPELLINGS[spelled], reveal, {}


def _rules_2026(data: dict, at: Callable[[str], str]) -> tuple[str, float, dict]:
    """A 2026 problem's ``("pool", numTasksReveal, the Problem's 2026 fields)``, checked."""
    reveal = _pool_size(data, at)
    counter = data.get("agentCounter", 10)
    if isinstance(counter, bool) or not isinstance(counter, int) or not 1 <= counter <= 1000:
        raise EnvError(f"{at('agentCounter')}: agentCounter must be an integer from 1 to 1000 (ticks per "
                       f"forward or turn), got {counter!r}")
    size = data.get("agentSize", 1.0)
    if isinstance(size, bool) or not isinstance(size, (int, float)) or not 0 < size <= 1:
        raise EnvError(f"{at('agentSize')}: agentSize must be a number above 0 and at most 1 (the side of a "
                       f"robot's safety square, in cells), got {size!r}")
    return "pool", reveal, {"edition": 2026, "agent_counter": counter, "agent_size": float(size),
                                   "delay": _delay_config(data.get("delayConfig"), at("delayConfig"))}


def _delay_config(value, where: str) -> DelayConfig | None:
    """A ``delayConfig`` object as a ``DelayConfig`` (None when absent)."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise EnvError(f"{where}: delayConfig must be an object of delay settings, got {value!r}")
    fields = {}
    for key, got in value.items():
        if key not in _DELAY_KEYS:
            raise EnvError(f"{where}: unknown delayConfig key {key!r} (expected {', '.join(_DELAY_KEYS)})")
        name, kind, expected = _DELAY_KEYS[key]
        ok = not isinstance(got, bool) and isinstance(got, (int, float) if kind is float else kind)
        ok = ok and (kind is not str or got in {"event_model": ("bernoulli", "poisson"),
                                               "duration_model": ("uniform", "gaussian")}[name])
        ok = ok and (kind is str or np.isfinite(got))
        ok = ok and not (name == "p_delay" and not 0 <= got <= 1) and not (name == "min_delay" and got < 1)
        ok = ok and not (name == "gauss_std_ratio" and got < 0)
        if not ok:
            raise EnvError(f"{where}: delayConfig {key} must be {expected}, got {got!r}")
        fields[name] = float(got) if kind is float else got
    config = DelayConfig(**fields)
    if config.max_delay < config.min_delay:
        raise EnvError(f"{where}: delayConfig maxDelay {config.max_delay} is below minDelay {config.min_delay}")
    return config


def _key_line(text: str, key: str) -> int:
    """The line (1-based) where ``"key"`` is first written in the JSON text (1 if nowhere)."""
    at = text.find(f'"{key}"')
    return text.count("\n", 0, at) + 1 if at >= 0 else 1


def _required(data: dict, key: str, kind: type, expected: str, path: Path, text: str):
    """``data[key]``, an ``EnvError`` if it is missing or not of ``kind`` (a bool is no int)."""
    if key not in data:
        raise EnvError(f"{path}: missing key {key!r} (expected {expected})")
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, kind):
        raise EnvError(f"{path}: line {_key_line(text, key)}: {key} must be {expected}, got {value!r}")
    return value


def _cell_ids(warehouse: Warehouse, values: np.ndarray, lines: np.ndarray, path: Path, item: str) -> np.ndarray:
    """Linear indices ``row * width + col`` to cell ids; the first one off the map
    or on an obstacle is an ``EnvError`` naming its line, index and (row, col)."""
    h, w = warehouse.shape
    off = (values < 0) | (values >= h * w)
    if off.any():
        k = int(np.argmax(off))
        v = int(values[k])
        raise EnvError(f"{path}: line {lines[k]}: {item} {v} is off the map: (row, col) = {divmod(v, w)} "
                       f"on a {h} x {w} map (indices 0 to {h * w - 1})")
    ids = warehouse.index.ravel()[values]
    blocked = ids < 0
    if blocked.any():
        k = int(np.argmax(blocked))
        v = int(values[k])
        r, c = divmod(v, w)
        raise EnvError(f"{path}: line {lines[k]}: {item} {v} is (row, col) = ({r}, {c}), an obstacle "
                       f"({warehouse.where((r, c))})")
    return ids.astype(np.int32)


def _distinct(warehouse: Warehouse, starts: np.ndarray, lines: np.ndarray, path: Path) -> None:
    """Two robots on one start cell is an ``EnvError`` naming both lines."""
    order = np.argsort(starts, kind="stable")
    same = np.flatnonzero(starts[order][1:] == starts[order][:-1])
    if same.size:
        pairs = np.stack([order[same], order[same + 1]], axis=1)  # (earlier robot, later robot) with one start
        a, b = (int(x) for x in pairs[np.argmin(pairs[:, 1])])
        cell = warehouse.cell(int(starts[b]))
        raise EnvError(f"{path}: line {lines[b]}: robot {b} starts on {cell[0] * warehouse.width + cell[1]} "
                       f"(row, col) = {cell}, "
                       f"where robot {a} (line {lines[a]}) starts too")
