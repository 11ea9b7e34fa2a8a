"""Both route tables meet one interface (``fleet.planners.tables.RouteSource``).

Oracles: the Protocol's own method list and signatures (``inspect``), and
networkx BFS on the map text for the routes either table gives.
"""

from __future__ import annotations

import inspect
from importlib import resources

import networkx as nx
import pytest

from fleet.envs.maps import load_map
from fleet.planners.qlearning import train
from fleet.planners.routes import RouteTable
from fleet.planners.tables import RouteSource
from tests.oracle import grid_graph

MEMBERS = [name for name in dir(RouteSource) if not name.startswith("_")]


@pytest.fixture(scope="module")
def tables():
    w = load_map("seed")
    return w, {"QTable": train(w, w.cells_of(w.station_ids), mode="sweep", until_optimal=True),
               "RouteTable": RouteTable(w)}


def test_the_interface_names_what_the_schedulers_use():
    assert {"goals", "learn", "rows", "next_cells", "is_optimal", "route_to", "cost_to_go", "save"} <= set(MEMBERS)


@pytest.mark.parametrize("kind", ["QTable", "RouteTable"])
def test_each_table_meets_the_interface_with_compatible_signatures(tables, kind):
    w, t = tables
    table = t[kind]
    assert isinstance(table, RouteSource) and table.warehouse is w
    for name in MEMBERS:
        want = getattr(RouteSource, name)
        have = getattr(type(table), name)
        if isinstance(want, property):
            assert isinstance(have, property), name
            continue
        wanted = list(inspect.signature(want).parameters.values())
        got = inspect.signature(have).parameters
        for p in wanted:  # every parameter the interface names, by name; anything more has a default
            assert p.name in got, (kind, name, p.name)
        extra = [q for q in got.values() if q.name not in {p.name for p in wanted}]
        assert all(q.default is not inspect.Parameter.empty for q in extra), (kind, name, extra)


@pytest.mark.parametrize("kind", ["QTable", "RouteTable"])
def test_either_table_routes_as_short_as_bfs(tables, kind):
    w, t = tables
    table = t[kind]
    table.learn([int(g) for g in w.station_ids])
    g = grid_graph(resources.files("fleet.envs").joinpath("data", "seed.map").read_text())
    station = w.cell(int(w.station_ids[0]))
    cells = [c for c in sorted(g.nodes) if nx.has_path(g, c, station)][::7]
    assert len(cells) > 5
    for cell in cells:
        assert len(table.route_to(cell, station)) - 1 == nx.shortest_path_length(g, cell, station)
        assert table.cost_to_go(cell, station) == nx.shortest_path_length(g, cell, station)
    assert table.is_optimal()
