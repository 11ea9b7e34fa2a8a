"""Warehouse maps: one model, one parser, clear errors.

The model is a grid of cells of five kinds (aisle, shelf, pick endpoint,
robot home, packaging station). Every passable cell has an integer id, in
row-major order, so that hot paths index numpy arrays by id; ``(row, col)``
tuples are for the API edge. Neighbours are listed in the tutorial's action
order (0 up, 1 right, 2 down, 3 left); a move off the map's edge keeps the
robot where it is, as in the tutorial, and a move into a shelf gives the
sentinel id ``warehouse.shelf`` (one past the last passable id) so that
arrays padded by one slot can be indexed with it.

The file format is MovingAI's ``.map`` (``type octile``, ``height``,
``width``, ``map``, then the rows) with warehouse letters:

====== ======================== ==========================
letter kind                     notes
====== ======================== ==========================
``.``  aisle                    also ``G`` (MovingAI passable)
``@``  shelf                    also ``O``, ``T``, ``W`` (MovingAI obstacles)
``e``  pick endpoint            passable; also ``S`` and ``E``, the League of
                                Robot Runners' service and emitter points
``r``  robot home               passable
``P``  packaging station        passable, a goal
====== ======================== ==========================

A bare grid of rows with no header loads too (for inline test maps).

>>> w = parse_map("@P@\\n...\\n")
>>> w.shape, w.stations
((2, 3), ((0, 1),))
"""

from __future__ import annotations

import enum
import functools
import hashlib
from collections.abc import Iterable, Sequence
from importlib import resources
from pathlib import Path

import numpy as np

from fleet.envs.errors import MapError
from fleet.envs.files import read_text

__all__ = [
    "ACTIONS",
    "BUILTIN_MAPS",
    "Cell",
    "Kind",
    "OFFSETS",
    "Warehouse",
    "load_map",
    "parse_cells",
    "parse_map",
    "read_map",
]

Cell = tuple[int, int]  # (row, col)

#: The tutorial's action codes: 0 up, 1 right, 2 down, 3 left.
ACTIONS = ("up", "right", "down", "left")
#: (d_row, d_col) of each action, in the order of ``ACTIONS``.
OFFSETS = ((-1, 0), (0, 1), (1, 0), (0, -1))


class Kind(enum.IntEnum):
    """What a cell is. The integer codes are the values of ``Warehouse.kinds``."""

    AISLE = 0
    SHELF = 1
    ENDPOINT = 2
    HOME = 3
    STATION = 4


_LETTERS: dict[str, Kind] = {
    ".": Kind.AISLE,
    "G": Kind.AISLE,
    "S": Kind.ENDPOINT,
    "E": Kind.ENDPOINT,
    "@": Kind.SHELF,
    "O": Kind.SHELF,
    "T": Kind.SHELF,
    "W": Kind.SHELF,
    "e": Kind.ENDPOINT,
    "r": Kind.HOME,
    "P": Kind.STATION,
}
_WRITE = {Kind.AISLE: ".", Kind.SHELF: "@", Kind.ENDPOINT: "e", Kind.HOME: "r", Kind.STATION: "P"}
_EXPECTED = " ".join(_LETTERS)
_LOOKUP = np.full(129, 255, dtype=np.uint8)  # code point -> Kind; 128 stands for anything beyond ASCII
for _ch, _kind in _LETTERS.items():
    _LOOKUP[ord(_ch)] = _kind

#: Maps that ship with the project, by name.
BUILTIN_MAPS = ("seed", "kiva-6x4")


class Warehouse:
    """A warehouse grid: cell kinds, passable-cell ids and the neighbour table.

    Args:
        kinds: ``(height, width)`` array of ``Kind`` codes.
        name: a short name for messages and recordings (the file's stem).
        source: the file the map came from, for error messages.
        first_row_line: the file line (1-based) that holds row 0.

    Attributes:
        kinds: read-only ``(H, W)`` uint8 array of ``Kind`` codes.
        index: read-only ``(H, W)`` int32 array: the id of each passable
            cell, ``-1`` on shelves.
        cells: read-only ``(n_cells, 2)`` int32 array: ``(row, col)`` of each id.
        neighbors: read-only ``(n_cells, 4)`` int32 array: the id reached by
            each action; the cell itself off the map's edge, ``shelf`` into a shelf.
        shelf: the sentinel id meaning "a shelf" (equal to ``n_cells``).
    """

    def __init__(
        self,
        kinds: np.ndarray,
        *,
        name: str = "map",
        source: str | None = None,
        first_row_line: int | None = None,
    ) -> None:
        kinds = np.array(kinds, dtype=np.uint8)
        if kinds.ndim != 2 or kinds.size == 0:
            raise MapError(f"{name}: a map needs at least one row and one column")
        if kinds.max() > max(Kind):
            raise MapError(f"{name}: unknown kind code {int(kinds.max())}")
        kinds.setflags(write=False)
        self.kinds = kinds
        self.name = name
        self.source = source
        self.first_row_line = first_row_line
        h, w = kinds.shape
        passable = kinds != Kind.SHELF
        index = np.full((h, w), -1, dtype=np.int32)
        index[passable] = np.arange(int(passable.sum()), dtype=np.int32)
        self.index = index
        rows, cols = np.nonzero(passable)
        self.cells = np.stack([rows, cols], axis=1).astype(np.int32)
        self.shelf = len(self.cells)
        nbr = np.empty((self.shelf, 4), dtype=np.int32)
        for a, (dr, dc) in enumerate(OFFSETS):
            r, c = rows + dr, cols + dc
            inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            target = index[np.minimum(np.maximum(r, 0), h - 1), np.minimum(np.maximum(c, 0), w - 1)]
            target = np.where(target < 0, self.shelf, target)
            nbr[:, a] = np.where(inside, target, np.arange(self.shelf))
        self.neighbors = nbr
        self.kind_of = kinds[rows, cols]
        for arr in (self.index, self.cells, self.neighbors, self.kind_of):
            arr.setflags(write=False)
        self._endpoints: np.ndarray | None = None
        self._labels: np.ndarray | None = None

    # ----------------------------------------------------------------- shape
    @property
    def height(self) -> int:
        return int(self.kinds.shape[0])

    @property
    def width(self) -> int:
        return int(self.kinds.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        return (self.height, self.width)

    @property
    def n_cells(self) -> int:
        """Number of passable cells (ids run from 0 to ``n_cells - 1``)."""
        return self.shelf

    def __repr__(self) -> str:
        return (
            f"Warehouse(name={self.name!r}, shape={self.shape}, cells={self.n_cells}, "
            f"stations={len(self.station_ids)})"
        )

    # ----------------------------------------------------------------- kinds
    def ids_of(self, kind: Kind) -> np.ndarray:
        """Ids of the passable cells of one kind, ascending."""
        return np.flatnonzero(self.kind_of == kind).astype(np.int32)

    @property
    def station_ids(self) -> np.ndarray:
        return self.ids_of(Kind.STATION)

    @property
    def home_ids(self) -> np.ndarray:
        return self.ids_of(Kind.HOME)

    @property
    def endpoints_inferred(self) -> bool:
        """True when the map marks no ``e`` cell, so endpoints are inferred."""
        return not bool((self.kind_of == Kind.ENDPOINT).any())

    @property
    def endpoint_ids(self) -> np.ndarray:
        """Pick endpoints: the ``e`` cells, or, on a map with none marked, every
        aisle cell beside a shelf (the tutorial's map marks none)."""
        if self._endpoints is None:
            if self.endpoints_inferred:
                beside = (self.neighbors == self.shelf).any(axis=1)
                ep = np.flatnonzero(beside & (self.kind_of == Kind.AISLE))
            else:
                ep = self.ids_of(Kind.ENDPOINT)
            ep = ep.astype(np.int32)
            ep.setflags(write=False)
            self._endpoints = ep
        return self._endpoints

    @property
    def stations(self) -> tuple[Cell, ...]:
        return self.cells_of(self.station_ids)

    @property
    def endpoints(self) -> tuple[Cell, ...]:
        return self.cells_of(self.endpoint_ids)

    @property
    def homes(self) -> tuple[Cell, ...]:
        return self.cells_of(self.home_ids)

    def counts(self) -> dict[str, int]:
        """Number of cells of each kind (endpoints counted as inferred if unmarked)."""
        out = {k.name.lower(): int((self.kinds == k).sum()) for k in Kind}
        if self.endpoints_inferred:
            out["endpoint"] = len(self.endpoint_ids)
        return out

    # ------------------------------------------------------------- cells, ids
    def cell(self, cell_id: int) -> Cell:
        """The ``(row, col)`` of a passable cell id."""
        r, c = self.cells[cell_id]
        return (int(r), int(c))

    def cells_of(self, ids: Iterable[int]) -> tuple[Cell, ...]:
        return tuple((int(r), int(c)) for r, c in self.cells[np.asarray(list(ids), dtype=np.int64)])

    def in_bounds(self, cell: Cell) -> bool:
        r, c = cell
        return 0 <= r < self.height and 0 <= c < self.width

    def cell_id(self, cell: Cell, what: str = "cell") -> int:
        """The id of a passable cell; a ``MapError`` naming ``what`` if it is off
        the map or a shelf.

        >>> parse_map("P.@").cell_id((0, 1))
        1
        """
        r, c = int(cell[0]), int(cell[1])
        if not self.in_bounds((r, c)):
            raise MapError(
                f"{self.name}: {what} ({r}, {c}) is off the map "
                f"(rows 0..{self.height - 1}, columns 0..{self.width - 1})"
            )
        i = int(self.index[r, c])
        if i < 0:
            raise MapError(f"{self.where((r, c))}: {what} ({r}, {c}) is on a shelf")
        return i

    def where(self, cell: Cell) -> str:
        """Where a cell is written: ``file: line L, column C`` when the map came
        from a file, else the map's name and the cell."""
        r, c = cell
        if self.source is not None and self.first_row_line is not None:
            return f"{self.source}: line {self.first_row_line + r}, column {c + 1}"
        return f"{self.name}: row {r}, column {c}"

    # ------------------------------------------------------------ identity
    @property
    def content_hash(self) -> str:
        """SHA-256 of the grid's kinds (not of its letters or file name)."""
        h = hashlib.sha256(f"{self.height}x{self.width}:".encode())
        h.update(self.kinds.tobytes())
        return h.hexdigest()

    def to_text(self) -> str:
        """The map as MovingAI ``.map`` text with warehouse letters."""
        letters = np.array([_WRITE[Kind(k)] for k in range(len(Kind))])
        rows = ["".join(row) for row in letters[self.kinds]]
        return f"type octile\nheight {self.height}\nwidth {self.width}\nmap\n" + "\n".join(rows) + "\n"

    def with_stations(self, cells: Sequence[Cell], what: str = "--stations") -> Warehouse:
        """A copy with the given cells marked as packaging stations (for maps
        that have none); each must be a passable cell on the map."""
        if not cells:
            raise MapError(f"{what}: no station given")
        kinds = self.kinds.copy()
        for cell in cells:
            self.cell_id(cell, what=f"{what} station")
            kinds[cell] = Kind.STATION
        return Warehouse(kinds, name=self.name, source=self.source, first_row_line=self.first_row_line)

    # ------------------------------------------------------------ reachability
    def reach(self, sources: Iterable[int]) -> np.ndarray:
        """Breadth-first depth of every passable cell from a set of source ids
        (``-1`` where unreachable). Moves are symmetric, so this is also the
        distance *to* the nearest source."""
        depth = np.full(self.n_cells + 1, -1, dtype=np.int32)
        seen = np.zeros(self.n_cells + 1, dtype=bool)
        seen[self.shelf] = True  # never entered
        frontier = np.asarray(list(sources), dtype=np.intp)
        seen[frontier] = True
        depth[frontier] = 0
        d = 0
        while frontier.size:
            d += 1
            nxt = self.neighbors[frontier].ravel()
            nxt = nxt[~seen[nxt]]
            seen[nxt] = True  # duplicates in nxt collapse here
            depth[nxt] = d
            frontier = np.flatnonzero(depth == d)
        return depth[:-1]

    def require_stations(self) -> np.ndarray:
        """The station ids; a ``MapError`` if the map has none."""
        ids = self.station_ids
        if ids.size == 0:
            raise MapError(
                f"{self.source or self.name}: no packaging station (expected a 'P' cell in the map, "
                "or stations given with --stations R,C;R,C)"
            )
        return ids

    def components(self) -> np.ndarray:
        """Connected-component label of every passable cell (0, 1, ...), in
        order of each component's first cell (read-only, computed once).

        Union by minimum id with pointer jumping over the right and down
        edges, a few vectorised rounds even on maps with thousands of pockets.

        >>> parse_map("..@.\\n..@.").components().tolist()
        [0, 0, 1, 0, 0, 1]
        """
        if self._labels is None:
            n = self.n_cells
            parent = np.arange(n, dtype=np.int64)
            ids = np.arange(n)
            u = np.concatenate([ids, ids])
            v = np.concatenate([self.neighbors[:, 1], self.neighbors[:, 2]]).astype(np.int64)
            keep = (v != self.shelf) & (v != u)
            u, v = u[keep], v[keep]
            while True:
                pu, pv = parent[u], parent[v]
                differ = pu != pv
                if not differ.any():
                    break
                lo, hi = np.minimum(pu, pv)[differ], np.maximum(pu, pv)[differ]
                np.minimum.at(parent, hi, lo)  # hook each root under the smaller root it touches
                while True:  # pointer jumping: every cell straight to its root
                    up = parent[parent]
                    if np.array_equal(up, parent):
                        break
                    parent = up
            _, labels = np.unique(parent, return_inverse=True)  # roots are each component's smallest id
            labels = labels.astype(np.int32)
            labels.setflags(write=False)
            self._labels = labels
        return self._labels

    def largest_component(self) -> np.ndarray:
        """Ids of the cells of the largest connected part of the map (the
        lowest label on a tie)."""
        labels = self.components()
        return np.flatnonzero(labels == int(np.bincount(labels).argmax())).astype(np.int32)

    def validate_goals(self, goal_ids: Sequence[int], what: str = "goal") -> None:
        """Check that routes to every goal exist from every passable cell.

        Raises ``MapError`` for a goal that no aisle cell can reach (walled in
        by shelves), naming its file position, and for passable cells that
        cannot reach a goal, by position (the first few and how many).
        """
        goal_ids = np.asarray(goal_ids, dtype=np.int32)
        labels = self.components()
        if labels.max() == 0:
            return
        travel = np.isin(self.kind_of, (Kind.AISLE, Kind.HOME))
        for g in goal_ids:
            same = labels == labels[g]
            if not (same & travel).any():
                kind = Kind(int(self.kind_of[g])).name.lower().replace("station", "packaging station")
                raise MapError(
                    f"{self.where(self.cell(int(g)))}: {what} {self.cell(int(g))} ({kind}) "
                    "cannot be reached from any aisle cell"
                )
            cut = np.flatnonzero(~same)
            if cut.size:
                shown = ", ".join(str(self.cell(int(i))) for i in cut[:5])
                more = f" and {cut.size - 5} more" if cut.size > 5 else ""
                raise MapError(
                    f"{self.source or self.name}: {cut.size} passable cell(s) cannot reach "
                    f"{what} {self.cell(int(g))}: {shown}{more}"
                )

    # ------------------------------------------------------------- display
    def show(self, marks: dict[Cell, str] | None = None) -> str:
        """The grid as text (one letter per cell), with optional marks drawn on top."""
        letters = np.array([_WRITE[Kind(k)] for k in range(len(Kind))])
        grid = letters[self.kinds].astype("<U1")
        if self.endpoints_inferred:
            for r, c in self.cells[self.endpoint_ids]:
                grid[r, c] = "e"
        for (r, c), ch in (marks or {}).items():
            grid[r, c] = ch
        return "\n".join("".join(row) for row in grid)


# ---------------------------------------------------------------- parsing
def _loc(source: str, line: int, column: int | None = None) -> str:
    return f"{source}: line {line}" + (f", column {column}" if column is not None else "")


def _header_int(source: str, lineno: int, line: str, key: str) -> int:
    parts = line.split()
    if len(parts) != 2 or parts[0] != key:
        raise MapError(f"{_loc(source, lineno)}: expected '{key} N', got {line.strip()!r}")
    try:
        value = int(parts[1])
    except ValueError:
        col = line.index(parts[1]) + 1
        raise MapError(f"{_loc(source, lineno, col)}: expected an integer {key}, got {parts[1]!r}") from None
    if value <= 0:
        raise MapError(f"{_loc(source, lineno, line.index(parts[1]) + 1)}: {key} must be positive, got {value}")
    return value


def parse_map(text: str, source: str | None = None, name: str | None = None) -> Warehouse:
    """Parse MovingAI ``.map`` text with warehouse letters, or a bare grid of rows.

    Args:
        text: the file's contents.
        source: the file name for error messages (``<map>`` if omitted).
        name: the map's short name (the file's stem, or ``map``).

    Raises:
        MapError: naming the line and column, for a malformed header, a header
            that disagrees with the rows, ragged rows, or an unknown letter.
    """
    src = source or "<map>"
    lines = text.removeprefix("\ufeff").splitlines()  # a byte-order mark (Windows editors) is not a letter
    height = width = None
    first = 0
    # Leading blank lines are tolerated (inline test maps start with a newline).
    while first < len(lines) and not lines[first].strip():
        first += 1
    if first < len(lines) and lines[first].split()[:1] == ["type"]:
        if first + 3 >= len(lines):
            raise MapError(f"{_loc(src, first + 1)}: header ends early (expected type, height, width, map)")
        height = _header_int(src, first + 2, lines[first + 1], "height")
        width = _header_int(src, first + 3, lines[first + 2], "width")
        if lines[first + 3].strip() != "map":
            raise MapError(f"{_loc(src, first + 4)}: expected 'map', got {lines[first + 3].strip()!r}")
        first += 4
    rows = lines[first:]
    while rows and not rows[-1].strip():
        rows.pop()
    rows = [r.rstrip("\r") for r in rows]
    if not rows:
        raise MapError(f"{src}: the map has no rows")
    if height is not None and len(rows) != height:
        raise MapError(f"{_loc(src, first - 2)}: header says height {height} but the map has {len(rows)} rows")
    expected = width if width is not None else len(rows[0])
    for r, row in enumerate(rows):
        if len(row) != expected:
            like = "as the header says" if width is not None else "like the first row"
            raise MapError(f"{_loc(src, first + r + 1)}: row {r} has {len(row)} cells, expected {expected} {like}")
    # One table lookup for the whole grid; 255 marks a letter that is not a cell.
    codes = np.frombuffer("".join(rows).encode("utf-32-le"), dtype=np.uint32)
    kinds = _LOOKUP[np.minimum(codes, len(_LOOKUP) - 1)].reshape(len(rows), expected)
    bad = np.flatnonzero(kinds.ravel() == 255)
    if bad.size:
        r, c = divmod(int(bad[0]), expected)
        raise MapError(f"{_loc(src, first + r + 1, c + 1)}: unknown cell {rows[r][c]!r} (expected one of {_EXPECTED})")
    return Warehouse(kinds, name=name or "map", source=source, first_row_line=first + 1)


def read_map(path: str | Path) -> Warehouse:
    """Read a ``.map`` file (see ``parse_map``)."""
    path = Path(path)
    return parse_map(read_text(path, "map", "map", MapError), source=str(path), name=path.stem)


@functools.cache
def _builtin_text(name: str) -> str:
    return resources.files("fleet.envs").joinpath("data", f"{name}.map").read_text(encoding="utf-8")


def load_map(spec: str | Path | Warehouse, stations: Sequence[Cell] | None = None) -> Warehouse:
    """A map from a built-in name (``seed``), a path, or a ``Warehouse``;
    optionally with packaging stations added at the given cells.

    >>> load_map("seed").stations
    ((0, 5),)
    """
    if isinstance(spec, Warehouse):
        w = spec
    elif str(spec) in BUILTIN_MAPS:
        w = parse_map(_builtin_text(str(spec)), source=f"{spec}.map", name=str(spec))
    elif Path(spec).exists() or str(spec).endswith(".map") or "/" in str(spec):
        w = read_map(spec)
    else:
        raise MapError(f"no map {str(spec)!r}: not a built-in map ({', '.join(BUILTIN_MAPS)}) and no such file")
    if stations:
        w = w.with_stations(stations)
    return w


def parse_cells(text: str, what: str = "--stations") -> list[Cell]:
    """Parse ``"R,C;R,C"`` into cells, naming the bad item on error.

    >>> parse_cells("0,5;12,40")
    [(0, 5), (12, 40)]
    """
    cells: list[Cell] = []
    for item in text.split(";"):
        if not item.strip():
            continue
        parts = item.split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            cells.append((int(parts[0]), int(parts[1])))
        except ValueError:
            raise MapError(f"{what}: expected R,C (row, column), got {item.strip()!r}") from None
    if not cells:
        raise MapError(f"{what}: expected R,C;R,C, got {text!r}")
    return cells
