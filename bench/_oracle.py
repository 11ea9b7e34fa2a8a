"""The benchmarks' independent oracle: a 4-neighbour graph built from the map
text alone (networkx), never through the project's parser or neighbour table."""

from __future__ import annotations

import networkx as nx

__all__ = ["OBSTACLES", "grid_graph", "map_rows"]

# MovingAI obstacle letters; the project's shelf '@' is one of them. Every other letter is passable.
OBSTACLES = frozenset("@OTW")


def map_rows(text: str) -> list[str]:
    """The grid rows of MovingAI ``.map`` text (the lines after ``map``)."""
    lines = text.splitlines()
    start = lines.index("map") + 1 if "map" in lines else 0
    return [line.rstrip("\r") for line in lines[start:] if line.strip()]


def grid_graph(text: str) -> nx.Graph:
    """4-neighbour graph of the passable cells, built from the map text alone."""
    rows = map_rows(text)
    g = nx.Graph()
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            if ch in OBSTACLES:
                continue
            g.add_node((r, c))
            if r > 0 and c < len(rows[r - 1]) and rows[r - 1][c] not in OBSTACLES:
                g.add_edge((r, c), (r - 1, c))
            if c > 0 and row[c - 1] not in OBSTACLES:
                g.add_edge((r, c), (r, c - 1))
    return g
