"""Bounds on a fleet's throughput, for reading a run's figures.

``free_flow`` is the throughput if nobody ever waited: the fleet size over
the mean trip. A sweep's knee, and a run's share of the bound, are read
against it.
"""

from __future__ import annotations

import numpy as np

from fleet.envs.maps import Warehouse

__all__ = ["free_flow"]


def free_flow(warehouse: Warehouse, robots: int, tasks: str = "endpoints", work_steps: int = 0,
               sources: int = 512, seed: int = 0) -> float:
    """Tasks per step if nobody ever waited: robots divided by the mean trip.

    ``endpoints``: the mean BFS distance between distinct endpoints of the
    largest part of the map (exact up to ``sources`` endpoints; beyond, the
    mean over all endpoints seen from ``sources`` of them drawn at random with
    ``seed``: the bound of a 10,000-endpoint map in seconds, not minutes).
    ``pickpack``: a task is a trip between a pick and its nearest station
    (either way), plus half an order's ``work_steps`` (pick and drop time).
    """
    from fleet.planners.bfs import distance_table

    ep = warehouse.endpoint_ids
    ep = ep[np.isin(ep, warehouse.largest_component())]
    if tasks == "pickpack":
        d = distance_table(warehouse, warehouse.require_stations())[:, ep].astype(float)
        d[d < 0] = np.nan
        return robots / (float(np.nanmean(np.nanmin(d, axis=0))) + work_steps / 2.0)
    src = ep if len(ep) <= sources else np.sort(np.random.default_rng(seed).choice(ep, sources, replace=False))
    d = distance_table(warehouse, src)[:, ep].astype(float)
    d[src[:, None] == ep[None, :]] = np.nan
    return robots / float(np.nanmean(d))
