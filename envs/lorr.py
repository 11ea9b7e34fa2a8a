"""League of Robot Runners (LoRR) problems, both editions: the reader and their task sources.

A LoRR problem is a JSON file naming a MovingAI map, an agents file and a
tasks file (paths relative to the JSON file), with ``teamSize`` and
``numTasksReveal``. The agents file is a count line ``n`` and then ``n``
lines of one linear cell index ``row * width + col`` each (a robot's start);
the tasks file is a count line ``m`` and ``m`` lines of a task: one index in
the 2023 edition, one or more separated by commas (the task's errands, done
in order) in the 2026 one. Lines starting with ``#`` are skipped, as the
Start-Kit's reader skips them. ``read_problem`` turns linear indices into the
project's cell ids at this edge; nothing past it sees a linear index.

The edition is told by the JSON: a problem with ``agentCounter``,
``agentSize``, ``delayConfig`` or a ``version`` naming 2026 is a 2026 one.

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

Both editions' robots turn (the Start-Kit's ``MAPF_T`` model: forward, turn
either way, wait); ``fleet simulate --problem`` runs them so unless told
``--motion grid``.

>>> import tempfile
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

import json
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fleet.envs.errors import EnvError, FleetError
from fleet.envs.faults import FaultModel
from fleet.envs.files import read_text
from fleet.envs.maps import Cell, Warehouse, read_map
from fleet.envs.tasks import IDLE, TO_PICK

__all__ = ["STRATEGIES", "DelayConfig", "LoRRPool", "LoRRTasks", "Problem", "read_problem"]

#: The task assignment strategies of LoRR 2023, as ``Problem.strategy`` spells them.
STRATEGIES = ("greedy", "roundrobin", "roundrobin-fixed")
_SPELLINGS = {"greedy": "greedy", "roundrobin": "roundrobin", "roundrobin-fixed": "roundrobin-fixed",
              "roundrobin_fixed": "roundrobin-fixed"}
#: Keys that only a 2026-edition problem has.
_KEYS_2026 = ("agentCounter", "agentSize", "delayConfig")

# Byte classes of an agents or tasks file, looked up for the whole file at once.
_DIGIT, _MINUS, _BLANK, _NEWLINE, _OTHER = range(5)
_CLASS = np.full(256, _OTHER, dtype=np.uint8)
_CLASS[np.frombuffer(b"0123456789", dtype=np.uint8)] = _DIGIT
_CLASS[ord("-")] = _MINUS
_CLASS[np.frombuffer(b" \t\r", dtype=np.uint8)] = _BLANK
_CLASS[ord("\n")] = _NEWLINE
_MAX_DIGITS = 18  # int64 holds every 18-digit number; longer ones are off any map anyway


@dataclass(frozen=True)
class DelayConfig:
    """A 2026 problem's ``delayConfig``: random execution delays, in ticks.

    Attributes (the JSON's keys in brackets):
        seed (``seed``): the delay generator's seed.
        min_delay, max_delay (``minDelay``, ``maxDelay``): ticks a delay lasts.
        event_model (``eventModel``): ``bernoulli`` or ``poisson``.
        p_delay (``pDelay``): the chance per robot (``bernoulli``), or the rate
            per robot (``poisson``: ``teamSize * pDelay`` events for the fleet).
        duration_model (``durationModel``): ``uniform`` or ``gaussian``.
        gauss_mean_ratio, gauss_std_ratio (``gaussMeanRatio``,
            ``gaussStdRatio``): the Gaussian's mean and deviation as shares of
            ``max_delay - min_delay``, from ``min_delay``.
    """

    seed: int = 0
    min_delay: int = 1
    max_delay: int = 1
    event_model: str = "bernoulli"
    p_delay: float = 0.0
    duration_model: str = "uniform"
    gauss_mean_ratio: float = 0.5
    gauss_std_ratio: float = 0.25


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


@dataclass(frozen=True, eq=False, repr=False)
class Problem:
    """A LoRR 2023 problem, with every cell as a project cell id.

    Attributes:
        warehouse: the map.
        starts: ``(team_size,)`` read-only int32 array, the start cell id of each robot.
        tasks: ``(m,)`` read-only int32 array, the cell id of each task, in file order.
        strategy: ``greedy``, ``roundrobin`` or ``roundrobin-fixed``.
        team_size: the number of robots.
        tasks_reveal: how many tasks each robot knows at a time (``numTasksReveal``).
        source: the problem's JSON file.

    >>> from fleet.envs.maps import parse_map
    >>> Problem(parse_map("..."), np.array([0]), np.array([2, 1]), "greedy", 1, 1, Path("p.json"))
    Problem(source='p.json', map=Warehouse(name='map', shape=(1, 3), cells=3, stations=0), team_size=1, tasks=2, \
strategy='greedy', tasks_reveal=1)
    """

    warehouse: Warehouse
    starts: np.ndarray
    tasks: np.ndarray
    strategy: str
    team_size: int
    tasks_reveal: float
    source: Path
    errands: np.ndarray | None = None
    edition: int = 2023
    agent_counter: int = 1
    agent_size: float = 1.0
    delay: DelayConfig | None = None

    def __post_init__(self) -> None:
        for name in ("starts", "tasks"):
            arr = np.array(getattr(self, name), dtype=np.int32)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        errands = np.arange(len(self.tasks) + 1) if self.errands is None else np.array(self.errands)
        errands = errands.astype(np.int64)
        errands.setflags(write=False)
        object.__setattr__(self, "errands", errands)
        if self.edition not in (2023, 2026):
            raise EnvError(f"edition must be 2023 or 2026, got {self.edition!r}")
        if self.strategy not in (STRATEGIES if self.edition == 2023 else ("pool",)):
            raise EnvError(f"strategy must be one of {', '.join(STRATEGIES)} (2023) or 'pool' (2026), "
                           f"got {self.strategy!r} for a {self.edition} problem")
        if errands.ndim != 1 or errands[0] != 0 or errands[-1] != len(self.tasks) or np.any(np.diff(errands) < 1):
            raise EnvError("errands must be offsets 0 = e[0] < e[1] < ... < e[-1] = len(tasks) (one task: "
                           "tasks[e[k]:e[k + 1]])")
        if not (isinstance(self.agent_counter, int) and self.agent_counter >= 1):
            raise EnvError(f"agent_counter must be an integer of at least 1, got {self.agent_counter!r}")
        if len(self.starts) != self.team_size:
            raise EnvError(f"{len(self.starts)} starts for team_size {self.team_size}")
        for name in ("starts", "tasks"):
            ids = getattr(self, name)
            if ids.size and (ids.min() < 0 or ids.max() >= self.warehouse.n_cells):
                raise EnvError(f"{name} must be cell ids of the map (0 to {self.warehouse.n_cells - 1})")
        object.__setattr__(self, "source", Path(self.source))

    def fault_model(self, **more) -> FaultModel | None:
        """The ``delayConfig`` as an ``fleet.envs.faults.FaultModel`` whose steps are
        execution ticks (None for a problem without delays); ``more`` adds
        other faults (breakdowns, closures). The draws are fleet's, from
        the run's seed and the config's: the same model, not the Start-Kit's
        generator (to replay its very delays, pass its ``delayIntervals`` as
        ``delays``)."""
        d = self.delay
        if d is None or d.p_delay == 0:
            return FaultModel(**more) if more else None
        return FaultModel(delay_p=d.p_delay, delay_model=d.event_model, delay_steps=(d.min_delay, d.max_delay),
                          delay_durations=d.duration_model, gauss_mean=d.gauss_mean_ratio,
                          gauss_std=d.gauss_std_ratio, seed_offset=0xFA17 + d.seed, **more)

    @property
    def n_tasks(self) -> int:
        """The number of tasks in the file (a 2026 task has one or more errands)."""
        return len(self.errands) - 1

    def task_cells(self, k: int) -> np.ndarray:
        """The errand cells (ids) of the file's task ``k``, in the order they are done."""
        return self.tasks[self.errands[k]:self.errands[k + 1]]

    @property
    def name(self) -> str:
        """The problem's name: its JSON file's stem."""
        return self.source.stem

    @property
    def start_cells(self) -> tuple[Cell, ...]:
        """The robots' starts as ``(row, col)``, for the environment's ``starts``."""
        return self.warehouse.cells_of(self.starts)

    def __repr__(self) -> str:
        more = f", edition=2026, agent_counter={self.agent_counter}" if self.edition == 2026 else ""
        return (f"Problem(source={str(self.source)!r}, map={self.warehouse!r}, team_size={self.team_size}, "
                f"tasks={self.n_tasks}, strategy={self.strategy!r}, tasks_reveal={self.tasks_reveal}{more})")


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
    text = read_text(path, "problem", "JSON", EnvError)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise EnvError(f"{path}: line {exc.lineno}, column {exc.colno}: bad JSON ({exc.msg})") from None
    if not isinstance(data, dict):
        raise EnvError(f"{path}: expected a JSON object of problem keys, got a {type(data).__name__}")

    def at(key: str) -> str:
        return f"{path}: line {_key_line(text, key)}"

    edition = 2026 if any(k in data for k in _KEYS_2026) or (
        isinstance(data.get("version"), str) and "2026" in data["version"]) else 2023

    files = {}
    for key, what in (("mapFile", "map"), ("agentFile", "agents file"), ("taskFile", "tasks file")):
        name = _required(data, key, str, "a path", path, text)
        if not name.strip():
            raise EnvError(f"{at(key)}: {key} is empty (expected the path of the {what})")
        file = path.parent / name
        if not file.is_file():
            raise EnvError(f"{at(key)}: {key} {name!r}: no such {what} ({file})")
        files[key] = file
    team_size = _required(data, "teamSize", int, "an integer", path, text)
    if team_size < 1:
        raise EnvError(f"{at('teamSize')}: teamSize must be at least 1, got {team_size}")
    reveal = data.get("numTasksReveal", 1)
    extra = {}
    if edition == 2023:
        if isinstance(reveal, float) and not reveal.is_integer():
            raise EnvError(f"{at('numTasksReveal')}: numTasksReveal {reveal!r} is fractional, the 2026 edition's "
                           "task-pool multiplier, but the problem has none of the 2026 keys "
                           f"({', '.join(_KEYS_2026)})")
        if isinstance(reveal, bool) or not isinstance(reveal, int) or reveal < 1:
            raise EnvError(f"{at('numTasksReveal')}: numTasksReveal must be an integer of at least 1, "
                           f"got {reveal!r}")
        spelled = data.get("taskAssignmentStrategy", "roundrobin")
        if not isinstance(spelled, str) or spelled not in _SPELLINGS:
            raise EnvError(f"{at('taskAssignmentStrategy')}: unknown taskAssignmentStrategy {spelled!r} "
                           f"(expected one of {', '.join(STRATEGIES)})")
        strategy = _SPELLINGS[spelled]
    else:
        if isinstance(reveal, bool) or not isinstance(reveal, (int, float)) or not 0 < reveal < 1e6:
            raise EnvError(f"{at('numTasksReveal')}: numTasksReveal must be a number above 0 (tasks in the pool "
                           f"per robot), got {reveal!r}")
        strategy, reveal = "pool", float(reveal)
        counter = data.get("agentCounter", 10)
        if isinstance(counter, bool) or not isinstance(counter, int) or not 1 <= counter <= 1000:
            raise EnvError(f"{at('agentCounter')}: agentCounter must be an integer from 1 to 1000 (ticks per "
                           f"forward or turn), got {counter!r}")
        size = data.get("agentSize", 1.0)
        if isinstance(size, bool) or not isinstance(size, (int, float)) or not 0 < size <= 1:
            raise EnvError(f"{at('agentSize')}: agentSize must be a number above 0 and at most 1 (the side of a "
                           f"robot's safety square, in cells), got {size!r}")
        extra = {"edition": 2026, "agent_counter": counter, "agent_size": float(size),
                 "delay": _delay_config(data.get("delayConfig"), at("delayConfig"))}

    try:
        warehouse = read_map(files["mapFile"])
    except FleetError as exc:
        raise EnvError(f"{exc} (the mapFile of {path})") from None

    agents, agent_lines, n, n_line = _read_indices(files["agentFile"], "robots", "start")
    if n < team_size:
        raise EnvError(f"{files['agentFile']}: line {n_line}: {n} robots, fewer than teamSize {team_size} "
                       f"({at('teamSize')})")
    starts = _cell_ids(warehouse, agents, agent_lines, files["agentFile"], "start")[:team_size]
    _distinct(warehouse, starts, agent_lines, files["agentFile"])
    tasks, task_lines, m, m_line = _read_indices(files["taskFile"], "tasks", "task", several=edition == 2026)
    if m == 0:
        raise EnvError(f"{files['taskFile']}: line {m_line}: no tasks (the count is 0)")
    task_ids = _cell_ids(warehouse, tasks, task_lines, files["taskFile"], "task")
    errands = np.concatenate(([0], np.flatnonzero(np.diff(task_lines)) + 1, [len(task_lines)]))
    return Problem(warehouse, starts, task_ids, strategy, team_size, reveal, path, errands=errands, **extra)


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


def _read_indices(path: Path, items: str, item: str,
                  several: bool = False) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The values of a count-then-values file and their lines.

    Returns ``(values, lines, count, count_line)``: int64 values and their
    1-based lines, the count line's value and line. The whole file is checked
    at once, byte by byte with numpy, and the first bad line is named. With
    ``several`` (a 2026 tasks file) a line after the count holds one or more
    values separated by commas, and ``lines`` has one entry per value, so
    a line's values are those with its number.
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise EnvError(f"{path}: cannot read the file ({exc})") from None
    b = np.frombuffer(data, dtype=np.uint8)
    newlines = np.flatnonzero(b == ord("\n"))
    starts = np.concatenate(([0], newlines + 1))
    if starts[-1] == len(b):  # the file ends with a newline: no line after it
        starts = starts[:-1]
    ends = np.concatenate((newlines, [len(b)]))[: len(starts)]

    def line_text(i: int) -> str:
        return data[starts[i]:ends[i]].decode("utf-8", errors="replace").rstrip("\r")

    comment = np.zeros(len(starts), dtype=bool)
    if b"#" in data or several:  # the Start-Kit skips lines that start with '#': blank them out
        comment = (b[np.minimum(starts, max(len(b) - 1, 0))] == ord("#")) & (starts < ends)
        b = b.copy()
        for i in np.flatnonzero(comment):
            b[starts[i]:ends[i]] = ord(" ")
        if several:
            b[b == ord(",")] = ord(" ")
    cls = _CLASS[b]

    number = cls < _BLANK  # digits and minus signs; the first is on the count line
    count_at = int(np.searchsorted(starts, np.argmax(number), side="right")) - 1 if number.any() else len(starts)

    def expected(i: int) -> str:  # what line i should hold: the count, or then one value
        if i <= count_at:
            return f"the number of {items}"
        if several:
            return f"one {item} (its errands' linear cell indices, comma-separated)"
        return f"one {item} (a linear cell index row * width + col)"

    bad = np.flatnonzero(cls == _OTHER)
    if bad.size:
        pos = int(bad[0])
        i = int(np.searchsorted(starts, pos, side="right")) - 1
        if data[pos:pos + 1] == b"," and item == "task":
            raise EnvError(f"{path}: line {i + 1}: {line_text(i)!r} is a task of several errands, which only "
                           f"a LoRR 2026 problem has (its JSON has agentCounter, agentSize or delayConfig)")
        raise EnvError(f"{path}: line {i + 1}, column {pos - starts[i] + 1}: expected {expected(i)}, "
                       f"got {line_text(i)!r}")

    word = cls <= _MINUS
    first = word.copy()
    first[1:] &= ~word[:-1]
    last = word.copy()
    last[:-1] &= ~word[1:]
    at, until = np.flatnonzero(first), np.flatnonzero(last)
    line = np.searchsorted(starts, at, side="right") - 1
    per_line = np.bincount(line, minlength=len(starts))
    if at.size == 0:
        raise EnvError(f"{path}: no numbers in the file (expected the number of {items} on its first line)")
    per = per_line[: line[-1] + 1]
    if several:  # the count line holds one value, the others one or more
        per = np.where(np.arange(len(per)) == line[0], per != 1, per < 1)
    else:
        per = per != 1
    wrong = np.flatnonzero(per & ~comment[: line[-1] + 1])
    if wrong.size:  # a blank line, or two numbers on one line, before the last number
        i = int(wrong[0])
        got = "a blank line" if per_line[i] == 0 else repr(line_text(i))
        raise EnvError(f"{path}: line {i + 1}: expected {expected(i)}, got {got}")
    minus = np.flatnonzero(cls == _MINUS)
    if minus.size:
        nxt = cls[np.minimum(minus + 1, len(cls) - 1)]
        lone = ~first[minus] | (minus + 1 >= len(cls)) | (nxt != _DIGIT)
        if lone.any():
            pos = int(minus[np.argmax(lone)])
            i = int(np.searchsorted(starts, pos, side="right")) - 1
            raise EnvError(f"{path}: line {i + 1}, column {pos - starts[i] + 1}: expected {expected(i)}, "
                           f"got {line_text(i)!r}")
    long = np.flatnonzero(until - at + 1 > _MAX_DIGITS)
    if long.size:
        i = int(line[long[0]])
        raise EnvError(f"{path}: line {i + 1}: {line_text(i)!r} is too large for a cell index")

    values = np.fromstring(b.tobytes().decode("ascii"), dtype=np.int64, sep=" ")
    assert len(values) == len(at), (path, len(values), len(at))
    count, count_line = int(values[0]), count_at + 1
    if count < 0:
        raise EnvError(f"{path}: line {count_line}: the number of {items} must be at least 0, got {count}")
    lines = line[1:] + 1
    rows = int(np.count_nonzero(np.diff(lines)) + 1) if len(lines) else 0  # lines with values after the count
    if count != rows:
        follow = f"{rows} follow" + (f" (lines {lines[0]} to {lines[-1]})" if len(lines) else "")
        raise EnvError(f"{path}: line {count_line}: says {count} {items}, but {follow}")
    return values[1:], lines, count, count_line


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


# ------------------------------------------------------------- task source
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


# ------------------------------------------------------- 2026 task pool
class LoRRPool:
    """The task pool of a LoRR 2026 problem, and fleet's dispatcher for it.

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
    assigns open tasks: every idle robot and open task pair is ranked by
    the robot's Manhattan distance to the task's first errand plus the
    Manhattan length of the errand chain (short tasks close by first), and
    pairs are taken best first, one task per robot. ``events`` logs
    ``(tick, robot, task id, errands done)`` as the Start-Kit's output does.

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

    def __init__(self, problem: Problem) -> None:
        if not isinstance(problem, Problem) or problem.edition != 2026:
            raise EnvError(f"LoRRPool needs a LoRR 2026 Problem (from read_problem), got {problem!r}")
        self.problem = problem
        rc = problem.warehouse.cells[problem.tasks].astype(np.int64)
        steps = np.abs(np.diff(rc, axis=0)).sum(axis=1)
        csum = np.concatenate(([0], np.cumsum(steps)))
        e = problem.errands
        self._chain = csum[e[1:] - 1] - csum[e[:-1]]  # Manhattan length of each task's errand chain
        self._first_rc = rc[e[:-1]]
        self._n_errands = np.diff(e)  # errands of each task of the file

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
        self._reveal(self.size)

    def _reveal(self, k: int) -> None:
        m = self.problem.n_tasks
        for _ in range(k):
            task = len(self.reveal_log)
            self.reveal_log.append((task, self.now, task % m))
            self.open[task] = None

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
        """Open tasks for idle robots, the pairs of least Manhattan cost first (see the class)."""
        if not robots or not self.open:
            return {}
        tasks = np.fromiter(self.open, dtype=np.int64, count=len(self.open))
        lines = np.array([self.reveal_log[t][2] for t in tasks.tolist()], dtype=np.int64)
        at = self._cells[np.asarray(cells, dtype=np.intp)].astype(np.int64)
        cost = np.abs(at[:, None, :] - self._first_rc[lines][None, :, :]).sum(axis=2) + self._chain[lines][None, :]
        out: dict[int, tuple[int, int]] = {}
        order = np.argsort(cost, axis=None, kind="stable")
        took_r = np.zeros(len(robots), dtype=bool)
        took_t = np.zeros(len(tasks), dtype=bool)
        for flat in order.tolist():
            r, t = divmod(flat, len(tasks))
            if took_r[r] or took_t[t]:
                continue
            took_r[r] = took_t[t] = True
            robot, task = robots[r], int(tasks[t])
            del self.open[task]
            self.task_of[robot], self.errand[robot] = task, 0
            self.schedule_log.append((self.now, robot, task))
            out[robot] = (self._errand_cell(robot), TO_PICK)
            if len(out) == min(len(robots), len(tasks)):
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
