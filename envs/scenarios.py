"""MovingAI ``.scen`` scenarios: start and goal cells of many agents on one map.

Each line after ``version 1`` holds, tab-separated: bucket, map file, map
width, map height, start x, start y, goal x, goal y, optimal length. MovingAI
writes x for the column and y for the row; this module converts to
``(row, col)`` here and nowhere else. The optimal length is MovingAI's
(octile, 8-connected) and is kept only as information: this project's robots
move in 4 directions.

>>> agents = parse_scen("version 1\\n0\\tm.map\\t3\\t2\\t0\\t1\\t2\\t0\\t3.0\\n")
>>> agents[0].start, agents[0].goal
((1, 0), (0, 2))
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fleet.envs.errors import ScenarioError
from fleet.envs.files import read_text
from fleet.envs.maps import Cell, Warehouse

__all__ = ["ScenarioAgent", "check_scen", "parse_scen", "read_scen"]


@dataclass(frozen=True)
class ScenarioAgent:
    """One agent of a scenario: where it starts and where it must go."""

    start: Cell  # (row, col)
    goal: Cell  # (row, col)
    bucket: int = 0
    map_name: str = ""
    map_size: tuple[int, int] = (0, 0)  # (height, width) as the file states it
    optimal_length: float = 0.0
    line: int = 0  # line of the file, for messages


def parse_scen(text: str, source: str | None = None) -> list[ScenarioAgent]:
    """Parse ``.scen`` text; ``ScenarioError`` names the line and field on error."""
    src = source or "<scen>"
    agents: list[ScenarioAgent] = []
    names = ("bucket", "map", "width", "height", "start x", "start y", "goal x", "goal y", "optimal length")
    for lineno, raw in enumerate(text.removeprefix("\ufeff").splitlines(), start=1):
        line = raw.strip()
        if lineno == 1 and line.split()[:1] == ["version"]:
            version = line.split()[1:]
            if version not in (["1"], ["1.0"]):
                raise ScenarioError(f"{src}: line 1: MovingAI scenario version {' '.join(version) or '(none)'} is not "
                                    "one this reader knows (version 1: bucket, map, width, height, start x, start "
                                    "y, goal x, goal y, optimal length)")
            continue
        if not line:
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        if len(fields) != 9:
            raise ScenarioError(f"{src}: line {lineno}: expected 9 fields ({', '.join(names)}), got {len(fields)}")
        values = []
        for i, field in enumerate(fields):
            if i == 1:
                values.append(field)
                continue
            try:
                values.append(float(field) if i == 8 else int(field))
            except ValueError:
                raise ScenarioError(f"{src}: line {lineno}: {names[i]} must be a number, got {field!r}") from None
        bucket, map_name, width, height, sx, sy, gx, gy, opt = values
        agents.append(
            ScenarioAgent(
                start=(sy, sx),
                goal=(gy, gx),
                bucket=bucket,
                map_name=map_name,
                map_size=(height, width),
                optimal_length=opt,
                line=lineno,
            )
        )
    if not agents:
        raise ScenarioError(f"{src}: no agents in the scenario")
    return agents


def read_scen(path: str | Path) -> list[ScenarioAgent]:
    """Read a ``.scen`` file (see ``parse_scen``)."""
    path = Path(path)
    return parse_scen(read_text(path, "scenario", "scenario", ScenarioError), source=str(path))


def check_scen(agents: list[ScenarioAgent], warehouse: Warehouse, source: str | None = None) -> None:
    """Check that the scenario fits the map: the size it states, and every
    start and goal on a passable cell. ``ScenarioError`` names the line."""
    src = source or "<scen>"
    for ag in agents:
        if ag.map_size != (0, 0) and ag.map_size != warehouse.shape:
            raise ScenarioError(
                f"{src}: line {ag.line}: the scenario is for a {ag.map_size[1]} x {ag.map_size[0]} map "
                f"(width x height), but {warehouse.name} is {warehouse.width} x {warehouse.height}"
            )
        for what, cell in (("start", ag.start), ("goal", ag.goal)):
            if not warehouse.in_bounds(cell):
                raise ScenarioError(f"{src}: line {ag.line}: {what} {cell} is off the map")
            if warehouse.index[cell] < 0:
                raise ScenarioError(
                    f"{src}: line {ag.line}: {what} {cell} (x={cell[1]}, y={cell[0]}) is on a shelf "
                    f"({warehouse.where(cell)})"
                )
