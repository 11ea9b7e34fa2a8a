"""Kiva-style warehouse layouts, generated from a few numbers.

The generator is fully deterministic: the same parameters always give the
same grid (there is no randomness anywhere). The layout is built as MovingAI
text and read back through ``fleet.envs.maps.parse_map``, so the generator and the
parser cannot disagree about what a letter means.

Layout rules
------------

* **Blocks.** The shelf area is a grid of ``blocks = (R, C)`` blocks. A block
  is a shelf rectangle (``@``) of ``shelf = (h, w)`` cells with a row of pick
  endpoints (``e``) directly above and directly below it, as wide as the
  shelf; so a block is ``h + 2`` rows by ``w`` columns. With
  ``endpoints=False`` those two rows are plain aisle (``.``) and the shape
  does not change.
* **Aisles.** Blocks are separated by ``aisle`` cells of aisle, both between
  block rows and between block columns.
* **Border.** The whole layout is surrounded by a ring of aisle ``border``
  cells wide, so no shelf touches the map's edge.
* **Homes.** For each wall named in ``homes``, a band of robot homes (``r``)
  six cells thick lies between the border ring on that side and the shelf
  area. On the left the band's columns are ``r r . r r .``; on the right they
  are mirrored (``. r r . r r``), as in ``kiva-33x46``'s ``.rr.rr.``. Homes
  sit only in the rows that belong to a block (endpoint and shelf rows); the
  aisle rows between blocks run straight through the band. Top and bottom
  bands are the same pattern transposed (rows ``r r . r r .`` from the top,
  mirrored at the bottom), with homes only in the columns of a block. Every
  home touches an aisle column (or row) of its band, so every home is
  reachable.
* **Stations.** For each ``wall: k`` in ``stations``, ``k`` packaging
  stations (``P``) go on the outermost line of that side (row 0 for ``top``,
  the last row for ``bottom``, column 0 for ``left``, the last column for
  ``right``), never on a corner cell. The ``L`` non-corner cells of the line
  are cut into ``k`` equal segments and station ``i`` (0-based) sits at the
  centre of its segment: offset ``1 + (2 i + 1) L // (2 k)`` along the line.
  That line is part of the border ring, so it is all aisle, and stations are
  passable, so they never cut a route off. A wall holds at most ``L``
  stations.

Shape
-----

With ``n_v`` = the number of ``top``/``bottom`` walls in ``homes`` and
``n_h`` = the number of ``left``/``right`` walls in ``homes``::

    height = R (h + 2) + (R - 1) aisle + 2 border + 6 n_v
    width  = C w       + (C - 1) aisle + 2 border + 6 n_h

``kiva-33x46`` is ``blocks=(8, 3), shelf=(1, 10), homes=("left", "right")``
with no stations: ``8 * 3 + 7 + 2 = 33`` rows, ``3 * 10 + 2 + 2 + 12 = 46``
columns.

Example
-------

``kiva_layout(blocks=(2, 2), shelf=(1, 3), stations={"top": 1, "right": 2},
homes=("left",))`` draws as::

    .......P.......
    .rr.rr.eee.eee.
    .rr.rr.@@@.@@@P
    .rr.rr.eee.eee.
    ...............
    .rr.rr.eee.eee.
    .rr.rr.@@@.@@@P
    .rr.rr.eee.eee.
    ...............

>>> w = kiva_layout(blocks=(2, 2), shelf=(1, 3), stations={"top": 1}, homes=())
>>> import pprint
>>> pprint.pprint(w.show().splitlines())
['....P....',
 '.eee.eee.',
 '.@@@.@@@.',
 '.eee.eee.',
 '.........',
 '.eee.eee.',
 '.@@@.@@@.',
 '.eee.eee.',
 '.........']
>>> w.name, w.shape, len(w.homes), len(w.stations)
('kiva-2x2-1x3-Pt1-h0', (9, 9), 0, 1)
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from fleet.envs.errors import MapError
from fleet.envs.maps import Warehouse, parse_map

__all__ = ["WALLS", "kiva_layout", "kiva_text", "parse_size", "parse_walls"]

#: The four walls of a layout, in the order used for names and messages.
WALLS = ("top", "bottom", "left", "right")

#: The most cells ``kiva_layout`` generates: 4,000,000 (a 2000 x 2000 map takes
#: about 100 MB to hold and route on; 100000 x 100000 blocks grew past 6 GB).
MAX_CELLS = 4_000_000
_BAND = 6  # thickness of a home band: r r . r r .
_HOME_AT = (0, 1, 3, 4)  # offsets of the home lines in a band, counted from the border ring
_DEFAULT_STATIONS = {"left": 1}
_DEFAULT_HOMES = ("right",)
_SIZE = re.compile(r"\s*(\d+)\s*[xX]\s*(\d+)\s*")


# ------------------------------------------------------------- validation
def _unknown_wall(what: str, wall: object) -> MapError:
    return MapError(f"{what}: unknown wall {wall!r} (expected {', '.join(WALLS)})")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _pair(value: object, what: str, meaning: str) -> tuple[int, int]:
    """Two positive integers, or a ``MapError`` naming ``what`` and the value."""
    ok = isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2
    if not ok or not all(_is_int(v) and v >= 1 for v in value):  # type: ignore[union-attr]
        raise MapError(f"{what}: expected two positive integers {meaning}, got {value!r}")
    return (int(value[0]), int(value[1]))  # type: ignore[index]


def _width(value: object, what: str) -> int:
    if not _is_int(value) or value < 1:  # type: ignore[operator]
        raise MapError(f"{what}: expected an integer width of at least 1, got {value!r}")
    return int(value)  # type: ignore[arg-type]


def _stations(stations: Mapping[str, int] | None) -> dict[str, int]:
    if stations is None:
        return dict(_DEFAULT_STATIONS)
    if not isinstance(stations, Mapping):
        raise MapError(f"stations: expected a mapping of wall to count such as {{'left': 2}}, got {stations!r}")
    for wall, count in stations.items():
        if wall not in WALLS:
            raise _unknown_wall("stations", wall)
        if not _is_int(count) or count < 1:
            raise MapError(f"stations: the count for wall {wall!r} must be a positive integer, got {count!r}")
    return {wall: int(stations[wall]) for wall in WALLS if wall in stations}


def _homes(homes: Sequence[str]) -> frozenset[str]:
    if isinstance(homes, str) or not isinstance(homes, Sequence):
        raise MapError(f"homes: expected a sequence of walls such as ('right',), got {homes!r}")
    seen: set[str] = set()
    for wall in homes:
        if wall not in WALLS:
            raise _unknown_wall("homes", wall)
        if wall in seen:
            raise MapError(f"homes: wall {wall!r} is given twice")
        seen.add(wall)
    return frozenset(seen)


def _default_name(
    blocks: tuple[int, int],
    shelf: tuple[int, int],
    aisle: int,
    border: int,
    stations: dict[str, int],
    homes: frozenset[str],
    endpoints: bool,
) -> str:
    parts = [f"kiva-{blocks[0]}x{blocks[1]}-{shelf[0]}x{shelf[1]}"]
    if aisle != 1:
        parts.append(f"a{aisle}")
    if border != 1:
        parts.append(f"b{border}")
    if stations != _DEFAULT_STATIONS:
        parts.append("P" + "".join(f"{wall[0]}{k}" for wall, k in stations.items()) if stations else "P0")
    if homes != frozenset(_DEFAULT_HOMES):
        parts.append("h" + "".join(wall[0] for wall in WALLS if wall in homes) if homes else "h0")
    if not endpoints:
        parts.append("noe")
    return "-".join(parts)


# ---------------------------------------------------------------- layout
def _spans(start: int, count: int, size: int, gap: int) -> list[range]:
    """The index ranges of ``count`` blocks of ``size`` separated by ``gap``."""
    return [range(start + i * (size + gap), start + i * (size + gap) + size) for i in range(count)]


def _station_offsets(length: int, k: int) -> list[int]:
    """Offsets along a line of ``length + 2`` cells (corners excluded) of ``k``
    stations at the centres of ``k`` equal segments. Segments are at least one
    cell long (``k <= length``), so the offsets are distinct."""
    return [1 + (2 * i + 1) * length // (2 * k) for i in range(k)]


def kiva_layout(
    blocks: tuple[int, int] = (4, 3),
    shelf: tuple[int, int] = (1, 10),
    aisle: int = 1,
    border: int = 1,
    stations: dict[str, int] | None = None,
    homes: Sequence[str] = _DEFAULT_HOMES,
    endpoints: bool = True,
    name: str | None = None,
) -> Warehouse:
    """A Kiva-style warehouse (see the module docstring for the rules and the shape).

    Args:
        blocks: shelf blocks as ``(rows of blocks, columns of blocks)``.
        shelf: the size of one shelf rectangle in cells, ``(height, width)``.
        aisle: the width of the aisles between blocks (rows and columns), at least 1.
        border: the width of the aisle ring around the layout, at least 1.
        stations: wall -> number of packaging stations on it, e.g.
            ``{"left": 2, "top": 1}``; walls are ``top``, ``bottom``, ``left``,
            ``right``. ``None`` means ``{"left": 1}``; ``{}`` means no station.
        homes: the walls beside which bands of robot homes are placed; may be empty.
        endpoints: mark the pick endpoints ``e`` above and below each shelf
            (else those rows are plain aisle).
        name: the map's name; by default one that describes the parameters:
            ``kiva-RxC-HxW`` for the block grid and shelf size, followed, for
            values other than the defaults, by ``-aN`` (aisle), ``-bN``
            (border), ``-P`` and wall initials with counts (stations, ``P0``
            for none), ``-h`` and wall initials (homes, ``h0`` for none) and
            ``-noe`` (no endpoints).

    Returns:
        The layout as a ``Warehouse``, parsed from its MovingAI text.

    Raises:
        MapError: naming the bad argument and value, for a size that is not a
            positive integer, an aisle or border narrower than 1, an unknown or
            repeated wall, a station count below 1, or more stations than a
            wall has non-corner cells.

    >>> w = kiva_layout()
    >>> w.name, w.shape, w.stations, len(w.homes)
    ('kiva-4x3-1x10', (17, 40), ((8, 0),), 48)
    """
    blocks = _pair(blocks, "blocks", "(rows of blocks, columns of blocks)")
    shelf = _pair(shelf, "shelf", "(height, width) in cells")
    aisle = _width(aisle, "aisle")
    border = _width(border, "border")
    wanted = _stations(stations)
    walls = _homes(homes)
    block_h = shelf[0] + 2  # endpoint row, shelf rows, endpoint row
    top = border + _BAND * ("top" in walls)
    left = border + _BAND * ("left" in walls)
    height, width = _map_size(blocks, shelf, aisle, border, walls)
    for wall, k in wanted.items():
        length = (width if wall in ("top", "bottom") else height) - 2
        if k > length:
            raise MapError(
                f"stations: {k} stations do not fit on the {wall} wall "
                f"(it has {length} cells that are not corners, so at most {length} stations)"
            )
    grid = [["."] * width for _ in range(height)]
    row_spans = _spans(top, blocks[0], block_h, aisle)
    col_spans = _spans(left, blocks[1], shelf[1], aisle)
    _draw_shelves(grid, row_spans, col_spans, endpoints)
    _draw_homes(grid, row_spans, col_spans, walls, border)
    _draw_stations(grid, wanted)
    text = f"type octile\nheight {height}\nwidth {width}\nmap\n" + "".join("".join(row) + "\n" for row in grid)
    return parse_map(text, name=name or _default_name(blocks, shelf, aisle, border, wanted, walls, endpoints))


def _map_size(blocks: tuple[int, int], shelf: tuple[int, int], aisle: int, border: int,
              walls: frozenset[str]) -> tuple[int, int]:
    """``(height, width)`` of the layout; a ``MapError`` above ``MAX_CELLS`` cells."""
    n_rows, n_cols = blocks
    shelf_h, shelf_w = shelf
    area_h = n_rows * (shelf_h + 2) + (n_rows - 1) * aisle
    area_w = n_cols * shelf_w + (n_cols - 1) * aisle
    height = border + _BAND * ("top" in walls) + area_h + border + _BAND * ("bottom" in walls)
    width = border + _BAND * ("left" in walls) + area_w + border + _BAND * ("right" in walls)
    if height * width > MAX_CELLS:
        raise MapError(f"blocks {n_rows}x{n_cols} of shelves {shelf_h}x{shelf_w} make a {height} x {width} map, "
                       f"{height * width:,} cells: at most {MAX_CELLS:,} are generated (the League of Robot "
                       "Runners' largest maps in ../shared/lorr/ have 70,000)")
    return height, width


def _draw_shelves(grid: list[list[str]], row_spans: list[range], col_spans: list[range], endpoints: bool) -> None:
    """Each block: a row of endpoints (or aisle), its shelf rows, a row of endpoints."""
    for rows in row_spans:
        for cols in col_spans:
            for r in rows:
                edge = r in (rows.start, rows.stop - 1)
                letter = ("e" if endpoints else ".") if edge else "@"
                for c in cols:
                    grid[r][c] = letter


def _draw_homes(grid: list[list[str]], row_spans: list[range], col_spans: list[range], walls: frozenset[str],
                border: int) -> None:
    """Home bands: the home lines sit at fixed offsets from the border ring, and
    homes only where a band line crosses a block's rows (or columns), so the
    aisles between blocks continue straight through the band."""
    height, width = len(grid), len(grid[0])
    block_rows = [r for rows in row_spans for r in rows]
    block_cols = [c for cols in col_spans for c in cols]
    for wall in walls:
        if wall in ("left", "right"):
            lines = [border + i if wall == "left" else width - 1 - border - i for i in _HOME_AT]
            for r in block_rows:
                for c in lines:
                    grid[r][c] = "r"
        else:
            lines = [border + i if wall == "top" else height - 1 - border - i for i in _HOME_AT]
            for r in lines:
                for c in block_cols:
                    grid[r][c] = "r"


def _draw_stations(grid: list[list[str]], wanted: dict[str, int]) -> None:
    """Packaging stations on the outermost line of each wall, at the centres of equal segments."""
    height, width = len(grid), len(grid[0])
    for wall, k in wanted.items():
        across = wall in ("top", "bottom")
        length = (width if across else height) - 2
        fixed = {"top": 0, "bottom": height - 1, "left": 0, "right": width - 1}[wall]
        for offset in _station_offsets(length, k):
            r, c = (fixed, offset) if across else (offset, fixed)
            assert grid[r][c] == ".", (wall, r, c)  # the outermost line is border ring
            grid[r][c] = "P"


def kiva_text(*args: Any, **kwargs: Any) -> str:
    """The MovingAI ``.map`` text of ``kiva_layout`` with the same arguments.

    Args:
        blocks, shelf, aisle, border, stations, homes, endpoints, name: as for
            ``kiva_layout``.

    Returns:
        The text, with a ``type octile`` header and warehouse letters.

    Raises:
        MapError: as ``kiva_layout`` does.

    >>> kiva_text(blocks=(1, 1), shelf=(1, 2), stations={"bottom": 1}, homes=()).splitlines()
    ['type octile', 'height 5', 'width 4', 'map', '....', '.ee.', '.@@.', '.ee.', '..P.']
    """
    return kiva_layout(*args, **kwargs).to_text()


# ------------------------------------------------------ argument parsing
def parse_walls(text: str, what: str) -> dict[str, int]:
    """Parse ``"left:2,right:1"`` or ``"left,top"`` into wall -> count.

    A wall without a count counts 1; wall names are case-insensitive and
    spaces are ignored; empty text gives ``{}``.

    Args:
        text: comma-separated ``WALL`` or ``WALL:COUNT`` items.
        what: the option's name for messages, e.g. ``--stations-on``.

    Returns:
        The counts by wall, in the order given.

    Raises:
        MapError: naming ``what`` and the bad item, for an unknown wall, a
            malformed item, a count below 1, or a wall given twice.

    >>> parse_walls("left:2, Top", "--stations-on")
    {'left': 2, 'top': 1}
    """
    out: dict[str, int] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        wall, sep, count_text = (part.strip() for part in item.partition(":"))
        wall = wall.lower()
        if wall not in WALLS:
            raise _unknown_wall(what, wall)
        if not sep:
            count = 1
        else:
            try:
                count = int(count_text)
            except ValueError:
                raise MapError(f"{what}: expected WALL or WALL:COUNT, got {item!r}") from None
            if count < 1:
                raise MapError(f"{what}: the count for wall {wall!r} must be at least 1, got {item!r}")
        if wall in out:
            raise MapError(f"{what}: wall {wall!r} is given twice")
        out[wall] = count
    return out


def parse_size(text: str, what: str) -> tuple[int, int]:
    """Parse ``"4x3"`` into ``(4, 3)``.

    Args:
        text: two positive integers joined by ``x`` (``ROWSxCOLS``).
        what: the option's name for messages, e.g. ``--blocks``.

    Returns:
        The two integers.

    Raises:
        MapError: naming ``what`` and the text, if it is malformed or a size is 0.

    >>> parse_size("4x3", "--blocks")
    (4, 3)
    """
    match = _SIZE.fullmatch(text)
    if match is None:
        raise MapError(f"{what}: expected ROWSxCOLS with two positive integers (e.g. 4x3), got {text!r}")
    size = (int(match.group(1)), int(match.group(2)))
    if min(size) < 1:
        raise MapError(f"{what}: both sizes must be at least 1, got {text!r}")
    return size
