"""The map model and parser: letters, ids, neighbours, endpoints, and every bad-map error."""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from fleet.envs.dynamics import move
from fleet.envs.errors import EnvError, MapError, ScenarioError
from fleet.envs.generate import kiva_text
from fleet.envs.lorr import read_problem
from fleet.envs.maps import BUILTIN_MAPS, Kind, load_map, parse_cells, parse_map, read_map
from fleet.envs.scenarios import read_scen
from tests.oracle import grid_graph, passable_cells

TINY = """
type octile
height 3
width 4
map
P..@
.@.e
r..G
"""


def test_seed_is_the_tutorials_warehouse(shared_map):
    seed = load_map("seed")
    shared = read_map(shared_map("seed-11x11.map"))
    assert seed.content_hash == shared.content_hash
    assert seed.shape == (11, 11)
    assert seed.stations == ((0, 5),)
    # The tutorial's aisles dict, row by row (rows 1..9), plus P at (0, 5).
    aisles = {1: range(1, 10), 2: [1, 7, 9], 3: [*range(1, 8), 9], 4: [3, 7], 5: range(11), 6: [5],
              7: range(1, 10), 8: [3, 7], 9: range(11)}
    expected = {(r, c) for r, cols in aisles.items() for c in cols} | {(0, 5)}
    assert set(seed.cells_of(range(seed.n_cells))) == expected
    assert seed.n_cells == 57


def test_letters_and_kinds():
    w = parse_map(TINY)
    assert w.kinds.tolist() == [[4, 0, 0, 1], [0, 1, 0, 2], [3, 0, 0, 0]]
    assert w.stations == ((0, 0),) and w.homes == ((2, 0),) and w.endpoints == ((1, 3),)
    assert not w.endpoints_inferred
    plain = parse_map("type octile\nheight 1\nwidth 8\nmap\n.GSE@OTW\n")
    assert plain.kinds.tolist() == [[0, 0, 2, 2, 1, 1, 1, 1]]  # S and E: LoRR's task locations
    assert plain.station_ids.size == 0


def test_bare_grid_and_header_give_the_same_map():
    bare = parse_map("P..@\n.@.e\nr..G\n")
    assert bare.content_hash == parse_map(TINY).content_hash
    assert parse_map(bare.to_text()).content_hash == bare.content_hash


def test_ids_are_row_major_passable_cells():
    w = parse_map(TINY)
    assert [tuple(c) for c in w.cells] == passable_cells(TINY)
    for i, (r, c) in enumerate(w.cells):
        assert w.index[r, c] == i
    assert (w.index[w.kinds == Kind.SHELF] == -1).all()


def test_neighbours_in_the_tutorials_action_order():
    w = parse_map(TINY)
    p = w.cell_id((0, 0))
    # 0 up: off the map, stay; 1 right: (0, 1); 2 down: (1, 0); 3 left: off the map, stay.
    assert w.neighbors[p].tolist() == [p, w.cell_id((0, 1)), w.cell_id((1, 0)), p]
    # (0, 2): right is a shelf -> the sentinel; down (1, 2).
    assert w.neighbors[w.cell_id((0, 2))].tolist() == [w.cell_id((0, 2)), w.shelf, w.cell_id((1, 2)), w.cell_id((0, 1))]


def test_neighbours_agree_with_the_text_graph(shared_map):
    text = shared_map("random-32-32-10.map").read_text()
    w = parse_map(text)
    g = grid_graph(text)
    for i in range(w.n_cells):
        cell = w.cell(i)
        mine = {w.cell(j) for j in w.neighbors[i] if j != w.shelf and j != i}
        assert mine == set(g.neighbors(cell))


def test_move_crash_block_and_wait():
    w = parse_map(TINY)
    a = w.cell_id((0, 2))
    nxt, hit = move(w, np.array([a, a, a]), np.array([1, 2, 4]))
    assert nxt.tolist() == [w.shelf, w.cell_id((1, 2)), a] and hit.tolist() == [True, False, False]
    nxt, hit = move(w, np.array([a]), np.array([1]), shelves="block")
    assert nxt.tolist() == [a] and hit.tolist() == [True]


def test_endpoints_inferred_beside_shelves():
    w = load_map("seed")
    assert w.endpoints_inferred
    ep = set(w.endpoints)
    assert (1, 1) in ep and (5, 0) in ep and (0, 5) not in ep  # the station is not an endpoint
    for r, c in w.cells_of(range(w.n_cells)):
        beside = any(
            0 <= r + dr < 11 and 0 <= c + dc < 11 and w.kinds[r + dr, c + dc] == Kind.SHELF
            for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1))
        )
        assert ((r, c) in ep) == (beside and w.kinds[r, c] == Kind.AISLE)


def test_kiva_marks_its_endpoints_and_homes(shared_map):
    w = read_map(shared_map("kiva-33x46.map"))
    assert len(w.endpoint_ids) == 480 and len(w.home_ids) == 192
    assert w.counts() == {"aisle": 606, "shelf": 240, "endpoint": 480, "home": 192, "station": 0}


def test_large_warehouse_loads(shared_map):
    w = read_map(shared_map("warehouse-20-40-10-2-1.map"))
    assert w.shape == (123, 321) and w.n_cells == 22599


@pytest.mark.parametrize(
    "text, message",
    [
        ("P.x\n", r"<map>: line 1, column 3: unknown cell 'x' \(expected one of \. G S E @ O T W e r P\)"),
        ("P..\n..\n", r"<map>: line 2: row 1 has 2 cells, expected 3 like the first row"),
        ("type octile\nheight 3\nwidth 3\nmap\nP..\n...\n",
         r"<map>: line 2: header says height 3 but the map has 2 rows"),
        ("type octile\nheight 2\nwidth 4\nmap\nP..\n...\n",
         r"<map>: line 5: row 0 has 3 cells, expected 4 as the header says"),
        ("type octile\nheight x\nwidth 3\nmap\nP..\n", r"<map>: line 2, column 8: expected an integer height, got 'x'"),
        ("type octile\nheight 1\nwidth 3\nmop\nP..\n", r"<map>: line 4: expected 'map', got 'mop'"),
        ("type octile\nheight 1\n", r"<map>: line 1: header ends early"),
        ("\n\n", r"<map>: the map has no rows"),
    ],
)
def test_bad_map_text(text, message):
    with pytest.raises(MapError, match=message):
        parse_map(text)


def test_bad_map_file_names_the_file(tmp_path):
    path = tmp_path / "bad.map"
    path.write_text("type octile\nheight 2\nwidth 3\nmap\nP..\n.#.\n")
    with pytest.raises(MapError, match=r"bad\.map: line 6, column 2: unknown cell '#'"):
        read_map(path)
    with pytest.raises(MapError, match=r"nothere\.map: no such map file"):
        read_map(tmp_path / "nothere.map")
    with pytest.raises(MapError, match=r"no map 'warehouse': not a built-in map \(seed, kiva-6x4\) and no such file"):
        load_map("warehouse")


@pytest.mark.parametrize("read, what, error", [(read_map, "map", MapError), (read_scen, "scenario", ScenarioError),
                                               (read_problem, "problem", EnvError)])
def test_every_kind_of_file_says_the_same_for_the_same_mistake(tmp_path, read, what, error):
    """One reader (``fleet.envs.files.read_text``) for maps, scenarios and problems."""
    (tmp_path / "folder").mkdir()
    with pytest.raises(error, match=rf"folder: a folder, not a {what} file"):
        read(tmp_path / "folder")
    bad = tmp_path / "latin1"
    bad.write_bytes(b"type octile\nheight 1\nwidth 2\nmap\n.\xe9\n")
    with pytest.raises(error, match=r"latin1: line 5: not a .* text file \(byte 34 is not UTF-8\)"):
        read(bad)


def test_a_byte_order_mark_is_not_part_of_the_map(tmp_path):
    path = tmp_path / "bom.map"
    path.write_bytes(b"\xef\xbb\xbftype octile\nheight 1\nwidth 2\nmap\nP.\n")
    assert read_map(path).n_cells == 2


def test_no_station_where_one_is_needed():
    with pytest.raises(MapError, match=r"no packaging station \(expected a 'P' cell in the map, or stations given"):
        parse_map("...\n.@.\n").require_stations()


def test_station_that_no_aisle_can_reach(tmp_path):
    path = tmp_path / "walled.map"
    path.write_text("type octile\nheight 3\nwidth 5\nmap\n@P@..\n@@@..\n.....\n")
    w = read_map(path)
    with pytest.raises(
        MapError, match=r"walled\.map: line 5, column 2: goal \(0, 1\) \(packaging station\) cannot be reached"
    ):
        w.validate_goals(w.station_ids)


def test_endpoint_that_no_aisle_can_reach():
    w = parse_map("P...\n@@@@\n@e@.\n")
    with pytest.raises(MapError, match=r"row 2, column 1: goal \(2, 1\) \(endpoint\) cannot be reached"):
        w.validate_goals(w.endpoint_ids)


def test_aisle_cells_that_cannot_reach_a_station_are_named():
    w = parse_map("P.@..\n..@..\n")
    names = r"\(0, 3\), \(0, 4\), \(1, 3\), \(1, 4\)"
    with pytest.raises(MapError, match=r"4 passable cell\(s\) cannot reach goal \(0, 0\): " + names):
        w.validate_goals(w.station_ids)


def test_cells_on_shelves_or_off_the_map():
    w = load_map("seed")
    with pytest.raises(MapError, match=r"seed\.map: line 7, column 3: start \(2, 2\) is on a shelf"):
        w.cell_id((2, 2), what="start")
    with pytest.raises(MapError, match=r"seed: goal \(11, 0\) is off the map \(rows 0\.\.10, columns 0\.\.10\)"):
        w.cell_id((11, 0), what="goal")


def test_stations_from_the_command_line():
    assert parse_cells("0,5;12,40") == [(0, 5), (12, 40)]
    with pytest.raises(MapError, match=r"--stations: expected R,C \(row, column\), got '12'"):
        parse_cells("0,5;12")
    with pytest.raises(MapError, match=r"--stations: expected R,C \(row, column\), got 'a,b'"):
        parse_cells("a,b")
    w = parse_map("...\n.@.\n")
    w2 = w.with_stations([(0, 0), (1, 2)])
    assert w2.stations == ((0, 0), (1, 2)) and w.station_ids.size == 0
    assert w2.content_hash != w.content_hash
    with pytest.raises(MapError, match=r"row 1, column 1: --stations station \(1, 1\) is on a shelf"):
        w.with_stations([(1, 1)])
    with pytest.raises(MapError, match=r"seed: --stations station \(20, 3\) is off the map"):
        load_map("seed", stations=[(5, 0), (20, 3)])


def test_the_built_in_kiva_map_is_the_generators_layout_and_every_docs_map_is_packaged(tmp_path):
    """kiva-6x4 is what ``fleet map generate --blocks 6x4 --stations-on left:3``
    writes (the packaged file cannot drift from the generator); every bare
    ``--map NAME`` of the README and the docs is a built-in map, and the
    wheel ``pip wheel .`` builds carries each built-in map's file."""
    packaged = resources.files("fleet.envs").joinpath("data", "kiva-6x4.map").read_text()
    assert packaged == kiva_text(blocks=(6, 4), stations={"left": 3})
    assert load_map("kiva-6x4").name == "kiva-6x4" and len(load_map("kiva-6x4").stations) == 3
    root = Path(__file__).resolve().parents[1]
    texts = [root / "README.md", *sorted((root / "docs").rglob("*.md"))]
    fleet_lines = ["\n".join(line for line in p.read_text().splitlines() if "script/run.py" not in line)
                   for p in texts]  # PlanViz's --map is its own
    named = {m for text in fleet_lines for m in re.findall(r"--map ([^\s/`'\"\\]+)(?=[\s`])", text)}
    named |= {m for p in texts for m in re.findall(r'^map = "([^"/]+)"$', p.read_text(), flags=re.M)}
    named -= {"MAP"}  # the placeholder of the command reference
    assert named and all(name in BUILTIN_MAPS for name in named if not name.endswith(".map")), named
    assert not [name for name in named if name.endswith(".map")], "a docs map that only exists on the writer's disk"
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(root),
                           "-w", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (wheel,) = tmp_path.glob("*.whl")
    files = set(zipfile.ZipFile(wheel).namelist())
    assert {f"fleet/envs/data/{name}.map" for name in BUILTIN_MAPS} <= files
