"""Tests for the Kiva layout generator, checked against the map text itself.

Connectivity comes from networkx on a grid graph built straight from the
letters (everything but ``@`` is passable), not from the project's neighbour
table; shapes and counts come from the formulas in ``fleet.envs.generate``'s
docstring, written out again here.
"""

from __future__ import annotations

import re

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.envs.errors import MapError
from fleet.envs.generate import WALLS, kiva_layout, kiva_text, parse_size, parse_walls
from fleet.envs.maps import parse_map, read_map
from tests.oracle import grid_graph


# ------------------------------------------------------------- oracles
def grid_of(text: str) -> list[str]:
    """The rows of MovingAI text, after checking its header against them."""
    lines = text.splitlines()
    assert lines[0] == "type octile" and lines[3] == "map"
    rows = lines[4:]
    assert lines[1] == f"height {len(rows)}"
    assert lines[2] == f"width {len(rows[0])}"
    assert all(len(row) == len(rows[0]) for row in rows)
    return rows


def expected_shape(blocks, shelf, aisle, border, homes) -> tuple[int, int]:
    """height = R (h + 2) + (R - 1) aisle + 2 border + 6 n_v;
    width = C w + (C - 1) aisle + 2 border + 6 n_h."""
    (n_rows, n_cols), (h, w) = blocks, shelf
    n_v = sum(wall in homes for wall in ("top", "bottom"))
    n_h = sum(wall in homes for wall in ("left", "right"))
    return (
        n_rows * (h + 2) + (n_rows - 1) * aisle + 2 * border + 6 * n_v,
        n_cols * w + (n_cols - 1) * aisle + 2 * border + 6 * n_h,
    )


def cells(rows: list[str], letter: str) -> list[tuple[int, int]]:
    return [(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch == letter]


def stations_by_wall(rows: list[str]) -> dict[str, int]:
    """Count each 'P' on the wall whose outermost line holds it (none on corners)."""
    h, w = len(rows), len(rows[0])
    out = dict.fromkeys(WALLS, 0)
    for r, c in cells(rows, "P"):
        assert (r, c) not in {(0, 0), (0, w - 1), (h - 1, 0), (h - 1, w - 1)}, (r, c)
        on = [wall for wall, hit in zip(WALLS, (r == 0, r == h - 1, c == 0, c == w - 1), strict=True) if hit]
        assert len(on) == 1, (r, c, on)
        out[on[0]] += 1
    return out


# ------------------------------------------------------------- examples
def test_determinism_same_parameters_same_text():
    params = dict(blocks=(3, 2), shelf=(2, 4), aisle=2, border=1, stations={"top": 2, "left": 1}, homes=("left",))
    first = kiva_text(**params)
    assert all(kiva_text(**params) == first for _ in range(3))
    assert kiva_layout(**params).content_hash == kiva_layout(**params).content_hash


@pytest.mark.parametrize(
    ("params", "shape"),
    [
        ({}, (17, 40)),
        ({"blocks": (8, 3), "shelf": (1, 10), "homes": ("left", "right")}, (33, 46)),
        ({"blocks": (1, 1), "shelf": (1, 1), "homes": ()}, (5, 3)),
        ({"blocks": (2, 3), "shelf": (2, 4), "aisle": 2, "border": 3, "homes": ("top", "bottom")}, (28, 22)),
        ({"blocks": (3, 1), "shelf": (1, 5), "homes": ("top", "left", "right"), "endpoints": False}, (19, 19)),
    ],
)
def test_shape_follows_the_documented_formula(params, shape):
    w = kiva_layout(**params)
    assert w.shape == shape
    defaults = {"blocks": (4, 3), "shelf": (1, 10), "aisle": 1, "border": 1, "homes": ("right",)}
    p = {**defaults, **params}
    assert expected_shape(p["blocks"], p["shelf"], p["aisle"], p["border"], p["homes"]) == shape


def test_reproduces_kiva_33x46(shared_map):
    w = kiva_layout(blocks=(8, 3), shelf=(1, 10), homes=("left", "right"), stations={})
    assert w.content_hash == read_map(shared_map("kiva-33x46.map")).content_hash


def test_default_name_describes_the_parameters():
    assert kiva_layout().name == "kiva-4x3-1x10"
    assert kiva_layout(blocks=(2, 2), shelf=(1, 3), aisle=2, homes=(), endpoints=False).name == (
        "kiva-2x2-1x3-a2-h0-noe"
    )
    assert kiva_layout(blocks=(2, 2), stations={"right": 2, "top": 1}, homes=("right", "left")).name == (
        "kiva-2x2-1x10-Pt1r2-hlr"
    )
    assert kiva_layout(name="mine").name == "mine"


def test_endpoints_false_gives_plain_aisle_rows():
    with_e = grid_of(kiva_text(blocks=(2, 2), shelf=(1, 3)))
    without = grid_of(kiva_text(blocks=(2, 2), shelf=(1, 3), endpoints=False))
    assert not cells(without, "e")
    assert [row.replace("e", ".") for row in with_e] == without


def test_station_positions_are_segment_centres():
    rows = grid_of(kiva_text(blocks=(1, 1), shelf=(1, 7), stations={"top": 3, "left": 1}, homes=()))
    # 9 columns: 7 non-corner cells, centres of 3 segments of 7/3 cells.
    assert rows[0] == "..P.P.P.."
    assert [r for r, c in cells(rows, "P") if c == 0] == [2]


def test_text_round_trips_through_the_parser():
    params = dict(blocks=(2, 3), shelf=(2, 2), stations={"bottom": 2, "right": 1}, homes=("top", "right"))
    text = kiva_text(**params)
    assert parse_map(text).content_hash == kiva_layout(**params).content_hash


# ------------------------------------------------------------- properties
@st.composite
def layouts(draw):
    blocks = (draw(st.integers(1, 4)), draw(st.integers(1, 4)))
    shelf = (draw(st.integers(1, 2)), draw(st.integers(1, 6)))
    aisle = draw(st.integers(1, 2))
    border = draw(st.integers(1, 2))
    homes = tuple(wall for wall in WALLS if draw(st.booleans()))
    endpoints = draw(st.booleans())
    height, width = expected_shape(blocks, shelf, aisle, border, homes)
    stations = {}
    for wall in WALLS:
        room = (width if wall in ("top", "bottom") else height) - 2
        k = draw(st.integers(0, min(room, 4)))
        if k:
            stations[wall] = k
    return dict(
        blocks=blocks, shelf=shelf, aisle=aisle, border=border, stations=stations, homes=homes, endpoints=endpoints
    )


@settings(max_examples=40, deadline=None)
@given(layouts())
def test_generated_layouts_are_connected_and_well_formed(params):
    text = kiva_text(**params)
    rows = grid_of(text)
    assert (len(rows), len(rows[0])) == expected_shape(
        params["blocks"], params["shelf"], params["aisle"], params["border"], params["homes"]
    )
    g = grid_graph(text)
    parts = list(nx.connected_components(g))
    assert len(parts) == 1
    (part,) = parts
    for letter in "Pre":
        assert set(cells(rows, letter)) <= part, letter

    assert stations_by_wall(rows) == {wall: params["stations"].get(wall, 0) for wall in WALLS}
    assert len(cells(rows, "P")) == sum(params["stations"].values())

    shelves = set(cells(rows, "@"))
    for r, c in cells(rows, "e"):
        assert {(r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)} & shelves, (r, c)
    h, w = len(rows), len(rows[0])
    assert all(0 < r < h - 1 and 0 < c < w - 1 for r, c in shelves)

    (n_rows, n_cols), (sh, sw) = params["blocks"], params["shelf"]
    assert len(shelves) == n_rows * n_cols * sh * sw
    assert len(cells(rows, "e")) == (n_rows * n_cols * 2 * sw if params["endpoints"] else 0)
    side = sum(wall in params["homes"] for wall in ("left", "right")) * 4 * n_rows * (sh + 2)
    ends = sum(wall in params["homes"] for wall in ("top", "bottom")) * 4 * n_cols * sw
    assert len(cells(rows, "r")) == side + ends


# ------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"stations": {"up": 1}}, "stations: unknown wall 'up' (expected top, bottom, left, right)"),
        ({"homes": ("left", "middle")}, "homes: unknown wall 'middle' (expected top, bottom, left, right)"),
        ({"homes": ("left", "left")}, "homes: wall 'left' is given twice"),
        ({"homes": "right"}, "homes: expected a sequence of walls such as ('right',), got 'right'"),
        (
            {"blocks": (0, 3)},
            "blocks: expected two positive integers (rows of blocks, columns of blocks), got (0, 3)",
        ),
        ({"shelf": (1, -2)}, "shelf: expected two positive integers (height, width) in cells, got (1, -2)"),
        ({"aisle": 0}, "aisle: expected an integer width of at least 1, got 0"),
        ({"border": 0}, "border: expected an integer width of at least 1, got 0"),
        ({"stations": {"left": 0}}, "stations: the count for wall 'left' must be a positive integer, got 0"),
        (
            {"blocks": (1, 1), "shelf": (1, 2), "homes": (), "stations": {"top": 3}},
            "stations: 3 stations do not fit on the top wall (it has 2 cells that are not corners, so at most 2",
        ),
    ],
)
def test_bad_arguments_raise_map_error(params, message):
    with pytest.raises(MapError, match=re.escape(message)):
        kiva_layout(**params)


def test_as_many_stations_as_the_wall_has_cells_fit():
    rows = grid_of(kiva_text(blocks=(1, 1), shelf=(1, 2), homes=(), stations={"top": 2, "left": 3}))
    assert rows[0] == ".PP."
    assert [row[0] for row in rows] == [".", "P", "P", "P", "."]


@pytest.mark.parametrize(
    ("text", "walls"),
    [
        ("left:2,right:1", {"left": 2, "right": 1}),
        ("left,top", {"left": 1, "top": 1}),
        (" Bottom : 3 ", {"bottom": 3}),
        ("", {}),
    ],
)
def test_parse_walls(text, walls):
    assert parse_walls(text, "--stations-on") == walls


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("left:2,up", "--stations-on: unknown wall 'up' (expected top, bottom, left, right)"),
        ("left:x", "--stations-on: expected WALL or WALL:COUNT, got 'left:x'"),
        ("left:0", "--stations-on: the count for wall 'left' must be at least 1, got 'left:0'"),
        ("left,left:2", "--stations-on: wall 'left' is given twice"),
    ],
)
def test_parse_walls_errors(text, message):
    with pytest.raises(MapError, match=re.escape(message)):
        parse_walls(text, "--stations-on")


def test_parse_size():
    assert parse_size("4x3", "--blocks") == (4, 3)
    assert parse_size(" 1X10 ", "--shelf") == (1, 10)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("4by3", "--blocks: expected ROWSxCOLS with two positive integers (e.g. 4x3), got '4by3'"),
        ("4x", "--blocks: expected ROWSxCOLS with two positive integers (e.g. 4x3), got '4x'"),
        ("-1x3", "--blocks: expected ROWSxCOLS with two positive integers (e.g. 4x3), got '-1x3'"),
        ("0x3", "--blocks: both sizes must be at least 1, got '0x3'"),
    ],
)
def test_parse_size_errors(text, message):
    with pytest.raises(MapError, match=re.escape(message)):
        parse_size(text, "--blocks")
