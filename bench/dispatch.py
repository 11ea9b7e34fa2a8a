"""Pick-and-pack dispatch: which robot takes which waiting order, measured in orders an hour.

A warehouse engineer's question: does a real dispatcher (``--assign``)
deliver more than handing each order, oldest first, to the idle robot
nearest its pick (fleet's default)? On ``kiva-33x46`` (``../shared/maps/``)
with 100 robots and 4 packaging stations in its corners, a backlog of orders
waiting from the start, fleet runs each dispatcher with the same seeds and
prints orders an hour, the share of robot time spent driving empty to a
pick, the median order cycle time and collisions; the ratio is to the
default in the same seed. Target (issue 22): matching at least 10 % more
orders an hour than the default.

    python bench/dispatch.py
    python bench/dispatch.py --robots 60 --steps 600 --seeds 0 1 --assign greedy matching --json

It needs ``../shared/maps/kiva-33x46.map`` (without it it says so and exits 0).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, print_columns, print_verdicts

import fleet

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT.parent / "shared" / "maps" / "kiva-33x46.map"
STATIONS = "0,0;32,0;0,45;32,45"
TARGET = 1.10


def run_one(assign: str, robots: int, steps: int, seed: int, backlog: int) -> dict:
    config = fleet.RunConfig(map=str(MAP), stations=STATIONS, robots=robots, steps=steps, seed=seed,
                             backlog=backlog, starts="random", record=None,
                             assign=None if assign == "default" else assign)
    r = fleet.simulate(config)
    m = r.metrics
    return {"orders_per_hour": m["orders_per_hour"], "delivered": m["orders_delivered"],
            "empty": m["driving_empty_share"], "cycle_s": m["order_cycle_time_median_s"],
            "collisions": r.collisions, "ms": r.ms_per_step}


def run(assigners: list[str], robots: int, steps: int, seeds: list[int], backlog: int) -> dict:
    out: dict[str, list[dict]] = {}
    for assign in ["default", *[a for a in assigners if a != "default"]]:
        out[assign] = []
        for seed in seeds:
            print(f"{assign}, seed {seed} ...", file=sys.stderr, flush=True)
            out[assign].append(run_one(assign, robots, steps, seed, backlog))
    return {"robots": robots, "steps": steps, "seeds": seeds, "backlog": backlog, "stations": STATIONS, "runs": out}


def _ratio(res: dict, assign: str) -> float:
    base = res["runs"]["default"]
    return statistics.median(r["orders_per_hour"] / b["orders_per_hour"]
                             for r, b in zip(res["runs"][assign], base, strict=True))


def targets(res: dict) -> list[tuple[str, bool, str]]:
    out = []
    for assign, runs in res["runs"].items():
        if assign == "default":
            continue
        ratio = _ratio(res, assign)
        empty = statistics.median(r["empty"] for r in runs)
        base_empty = statistics.median(r["empty"] for r in res["runs"]["default"])
        if assign == "matching":
            out.append((f"matching: >= {TARGET:.2f} x the default's orders an hour", ratio >= TARGET,
                        f"{ratio:.3f} x (driving empty {empty:.1%} against {base_empty:.1%})"))
        out.append((f"{assign}: no collision", all(r["collisions"] == 0 for r in runs),
                    f"{sum(r['collisions'] for r in runs)} collisions"))
    return out


def print_table(res: dict) -> None:
    print(f"kiva-33x46, {res['robots']} robots, stations {res['stations']}, {res['steps']} steps, backlog "
          f"{res['backlog']}, seeds {res['seeds']} (medians)")
    rows = []
    for assign, runs in res["runs"].items():
        med = {k: statistics.median(r[k] for r in runs) for k in ("orders_per_hour", "empty", "cycle_s", "ms")}
        rows.append([assign, f"{med['orders_per_hour']:.0f}", "1.000" if assign == "default"
                     else f"{_ratio(res, assign):.3f}", f"{med['empty']:.1%}", f"{med['cycle_s']:.0f}",
                     str(sum(r["collisions"] for r in runs)), f"{med['ms']:.1f}"])
    print_columns(["assign", "orders/h", "x default", "driving empty", "cycle s (median)", "collisions",
                   "ms/step"], rows)
    print()
    print_verdicts([(t["target"], t["met"], t["figure"]) for t in res["targets"]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--assign", nargs="+", default=["greedy", "matching", "roundrobin"],
                    choices=("greedy", "matching", "roundrobin"))
    ap.add_argument("--robots", type=int, default=100)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--backlog", type=int, default=5000, help="orders waiting at the start (default 5000)")
    ap.add_argument("--json", action="store_true")
    add_markdown(ap)
    args = ap.parse_args()
    if not MAP.exists():
        print(f"bench/dispatch.py needs {MAP} (the shared maps beside the repository); skipping")
        return 0
    res = run(args.assign, args.robots, args.steps, args.seeds, args.backlog)
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
