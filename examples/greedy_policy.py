"""Your own planner behind fleet's policy seam: a greedy policy in ten lines.

Every robot steps to the neighbouring cell nearest its goal (by BFS
distance), a robot that stood still last step with a random nudge, and it
waits while it is at work. It plans nothing ahead, so robots block each
other: fleet's loop counts those collisions, validates every step and
measures the run exactly as it does for its own scheduler.

    python examples/greedy_policy.py            # the seed map, 4 robots, 300 steps
"""

import numpy as np

import fleet
from fleet.planners.bfs import distance_table


class Greedy:
    def reset(self, world):  # once, before the first step
        self.w = w = world.warehouse
        d = distance_table(w, np.arange(w.n_cells))  # d[goal, cell]; -1: unreachable
        self.dist = np.hstack([np.where(d < 0, 10**9, d), np.full((w.n_cells, 1), 10**9)])  # last: off the map
        self.rng, self.last = np.random.default_rng(world.seed), None

    def act(self, state, deadline):  # every step: one action per robot
        w, (r, c), (gr, gc) = self.w, state.cells.T, state.goals.T
        cells = w.index[r, c]
        goals = np.where(gr >= 0, w.index[gr, gc], cells)  # no task: stay put
        options = np.column_stack([w.neighbors[cells], cells])  # up, right, down, left, wait
        stuck = (cells == self.last)[:, None] if self.last is not None else False
        self.last = cells
        cost = self.dist[goals[:, None], options] + stuck * self.rng.random(options.shape) * 3
        return np.where(state.busy > 0, 4, cost.argmin(axis=1))


if __name__ == "__main__":
    config = fleet.RunConfig(robots=4, steps=300, seed=1)
    greedy = fleet.simulate(config, policy=Greedy())
    ours = fleet.simulate(config)  # fleet's reservation scheduler, for comparison
    for name, r in (("greedy", greedy), ("fleet's scheduler", ours)):
        print(f"{name:>18}: {r.tasks_completed} tasks, {r.metrics['orders_delivered']} orders delivered, "
              f"{r.collisions} collisions")
