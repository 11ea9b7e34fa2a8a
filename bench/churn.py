"""Benchmark: what a dense turning fleet does with its steps, under the anytime planner.

Why a dense floor finishes few tasks: each robot-step is counted as a drive
forward (towards its goal or away from it, by the route table's distance), a
turn (and a turn that undoes the robot's last step's turn: a flip), or a
wait, and each "deadlock" the scheduler breaks (more than half the fleet
without progress for 20 steps) is printed with the robots that had not moved
at all in the last 10 steps. The planner is ``fleet.planners.operations.OperationScheduler``
with ``--iterations`` LNS neighbourhoods a step (a count: the same run every
time), driven here step by step with the world's own move rule
(``fleet.envs.dynamics.turn_move``), robots starting east as in the env, tasks
round-robin from the problem's task file.

The issue's figure (600 robots on random-32-32-20, 100 steps) came from::

    python bench/instances.py --robots 600 --out DIR
    python bench/churn.py DIR/random-32-32-20_600.json --steps 100

There is no peer figure: WPPL does not report its robots' actions.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("problem", help="a LoRR problem file (bench/instances.py writes dense ones)")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--iterations", type=int, default=100, help="LNS neighbourhoods a step (default 100)")
    args = ap.parse_args()
    from fleet.envs.dynamics import CLOCKWISE, COUNTER, turn_move
    from fleet.envs.errors import EnvError
    from fleet.envs.lorr import read_problem
    from fleet.planners.operations import OperationScheduler
    from fleet.planners.routes import RouteTable

    try:
        p = read_problem(args.problem)
    except (EnvError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    w, n = p.warehouse, p.team_size
    s = OperationScheduler(w, RouteTable(w), step_iterations=args.iterations, motion="turn", seed=0)
    tasks = p.tasks.astype(np.int64)
    cells = p.starts.astype(np.int64).copy()
    heads = np.ones(n, dtype=np.int64)
    goals = tasks[np.arange(n) % len(tasks)]
    given = n
    count, costs, table = Counter(), {}, RouteTable(w)
    last_turn = np.zeros(n, dtype=np.int64)
    moved_at = np.zeros(n, dtype=np.int64)
    done = 0
    for t in range(args.steps):
        seen = len(s.events)
        s.step(cells, goals, None, heads)
        act = s.actions.copy()
        nxt, nheads, _ = turn_move(w, cells, heads, act, shelves="crash")
        moved = nxt != cells
        turned = (act == CLOCKWISE) | (act == COUNTER)
        count["forward"] += int(moved.sum())
        count["turn"] += int(turned.sum())
        count["wait"] += int((~moved & ~turned).sum())
        count["flip"] += int((turned & (last_turn > 0) & (act != last_turn)).sum())
        for i in np.flatnonzero(moved).tolist():
            d = costs.setdefault(int(goals[i]), table.cost(int(goals[i])))
            count["towards" if d[nxt[i]] < d[cells[i]] else "away"] += 1
        last_turn = np.where(turned, act, 0)
        moved_at[moved] = t
        cells, heads = nxt, nheads
        for i in np.flatnonzero(cells == goals).tolist():
            goals[i] = tasks[given % len(tasks)]
            given += 1
            done += 1
        for e in s.events[seen:]:
            if e[1] == "deadlock":
                still = int(np.count_nonzero(t - moved_at >= 10))
                print(f"step {t}: {e[2]}; {still} had not moved for 10 steps")
    share = {k: v / (args.steps * n) for k, v in count.items()}
    print(f"{n} robots, {args.steps} steps, {args.iterations} LNS neighbourhoods a step: {done} tasks finished")
    print("share of robot-steps: " + ", ".join(f"{k} {share.get(k, 0.0):.1%}" for k in
                                               ("forward", "towards", "away", "turn", "flip", "wait")))
    print("(towards / away: drives that bring the robot nearer its goal or take it further; flip: a turn that "
          "undoes the last step's)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
