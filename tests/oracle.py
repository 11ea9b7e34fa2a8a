"""Independent oracles for the tests: they read the map *text* and use networkx,
never the project's parser or neighbour table."""

from __future__ import annotations

import networkx as nx
import numpy as np

SHELF_LETTERS = set("@OTW")


def grid_rows(text: str) -> list[str]:
    """The rows of a MovingAI map (or bare grid) text."""
    lines = [ln.rstrip("\r") for ln in text.strip("\n").splitlines()]
    if lines and lines[0].startswith("type"):
        lines = lines[4:]
    return [ln for ln in lines if ln]


def passable_cells(text: str) -> list[tuple[int, int]]:
    """Passable (row, col) cells in row-major order: the project's id order."""
    return [(r, c) for r, row in enumerate(grid_rows(text)) for c, ch in enumerate(row) if ch not in SHELF_LETTERS]


def grid_graph(text: str) -> nx.Graph:
    """4-neighbour graph of the passable cells, straight from the text."""
    rows = grid_rows(text)
    g = nx.Graph()
    for r, c in passable_cells(text):
        g.add_node((r, c))
        for dr, dc in ((1, 0), (0, 1)):
            rr, cc = r + dr, c + dc
            if rr < len(rows) and cc < len(rows[rr]) and rows[rr][cc] not in SHELF_LETTERS:
                g.add_edge((r, c), (rr, cc))
    return g


def bfs_table(text: str, goals: list[tuple[int, int]]) -> np.ndarray:
    """(G, cells) BFS distances by networkx, cells in row-major order, -1 = unreachable."""
    g = grid_graph(text)
    cells = passable_cells(text)
    out = np.full((len(goals), len(cells)), -1, dtype=np.int64)
    for i, goal in enumerate(goals):
        d = nx.single_source_shortest_path_length(g, tuple(goal))
        out[i] = [d.get(c, -1) for c in cells]
    return out


def greedy_lengths(text: str, q: np.ndarray, goals: list[tuple[int, int]]) -> np.ndarray:
    """(G, cells) length of the greedy route (argmax of q[g, cell]) from every cell
    to each goal, following moves computed here from the text (off the edge:
    stay; into a shelf: crash). -1 for a route that crashes or does not arrive."""
    rows = grid_rows(text)
    cells = passable_cells(text)
    pos = {c: i for i, c in enumerate(cells)}
    n = len(cells)
    nxt = np.full((n, 4), -1, dtype=np.int64)  # -1: a shelf
    for i, (r, c) in enumerate(cells):
        for a, (dr, dc) in enumerate(((-1, 0), (0, 1), (1, 0), (0, -1))):
            rr, cc = r + dr, c + dc
            if not (0 <= rr < len(rows) and 0 <= cc < len(rows[0])):
                nxt[i, a] = i
            elif rows[rr][cc] not in SHELF_LETTERS:
                nxt[i, a] = pos[(rr, cc)]
    out = np.full((len(goals), n), -1, dtype=np.int64)
    act = q.argmax(axis=2)
    for gi, goal in enumerate(goals):
        target = pos[tuple(goal)]
        cur = np.arange(n)
        length = np.zeros(n, dtype=np.int64)
        alive = cur != target
        for _ in range(n):
            if not alive.any():
                break
            step = nxt[cur[alive], act[gi, cur[alive]]]
            idx = np.flatnonzero(alive)
            crashed = step < 0
            length[idx[crashed]] = -1
            alive[idx[crashed]] = False
            ok = idx[~crashed]
            cur[ok] = step[~crashed]
            length[ok] += 1
            alive[ok] = cur[ok] != target
        length[alive] = -1  # still walking after n steps: a loop
        out[gi] = length
    return out
